"""CommonRoad scenarios -> format-2 scenes (jaxreasons.adapters.commonroad, `convert`).

The scenarios are built here with commonroad-io's own classes and written to XML; every expected
value is computed from the construction, independently of the adapter.
"""

import json
import math

import numpy as np
import pytest

from jaxreasons import InputError
from jaxreasons.cli import main

cr = pytest.importorskip(
    "commonroad", reason='needs the commonroad extra (pip install "jaxreasons[commonroad]")'
)

from commonroad.common.common_lanelet import LaneletType, LineMarking  # noqa: E402
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile  # noqa: E402
from commonroad.planning.planning_problem import PlanningProblemSet  # noqa: E402
from commonroad.prediction.prediction import TrajectoryPrediction  # noqa: E402
from commonroad.scenario.lanelet import Lanelet  # noqa: E402
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle  # noqa: E402
from commonroad.scenario.scenario import Scenario, ScenarioID  # noqa: E402
from commonroad.scenario.state import CustomState, InitialState  # noqa: E402
from commonroad.scenario.traffic_sign import (  # noqa: E402
    TrafficSign,
    TrafficSignElement,
    TrafficSignIDZamunda,
)
from commonroad.scenario.trajectory import Trajectory  # noqa: E402

from jaxreasons.adapters import commonroad as adapter  # noqa: E402

W = 3.5  # lane width, m
DT = 0.1


def rect(length, width):
    """A rectangle shape in either commonroad-io API (2026: RectObstacleShape; 2024: Rectangle)."""
    try:
        from commonroad.geometry.obstacle_shapes.rect_obstacle_shape import RectObstacleShape
    except ImportError:
        from commonroad.geometry.shape import Rectangle

        return Rectangle(length, width)
    return RectObstacleShape(width=width, length=length)


def write(scenario, path, problems=None):
    kwargs = {}
    try:
        from commonroad.common.util import FileFormat

        kwargs["file_format"] = FileFormat.XML
    except ImportError:
        pass
    writer = CommonRoadFileWriter(
        scenario,
        problems or PlanningProblemSet(),
        author="tests",
        affiliation="tests",
        source="tests",
        tags=set(),
        decimal_precision=10,
        **kwargs,
    )
    writer.write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    return path


def centre_curve(s, radius):
    """Points and left normals of a road centre at arc lengths s: straight (radius None) along +x,
    or a left-hand arc of the given radius starting at the origin along +x."""
    s = np.asarray(s, dtype=float)
    if radius is None:
        return np.column_stack([s, 0 * s]), np.column_stack([0 * s, 1 + 0 * s])
    phi = s / radius
    pts = np.column_stack([radius * np.sin(phi), radius * (1 - np.cos(phi))])
    return pts, np.column_stack([-np.sin(phi), np.cos(phi)])


def add_road(
    sc,
    length=200.0,
    radius=None,
    centre=LineMarking.SOLID,
    dashed_lane=False,
    speed_limit=None,
    n=81,
):
    """A two-way road along the curve: own lane (id 1) right of the centre line, an opposite
    lane (id 2) left of it; with ``dashed_lane`` a second own-direction lane (id 3) between
    them, a dashed line between 1 and 3 and ``centre`` between 3 and 2."""
    s = np.linspace(0.0, length, n)
    p, nrm = centre_curve(s, radius)
    off = lambda d: p + d * nrm  # noqa: E731
    kind = {LaneletType.URBAN}
    if not dashed_lane:
        l1 = Lanelet(
            off(0.0),
            off(-W / 2),
            off(-W),
            1,
            adjacent_left=2,
            adjacent_left_same_direction=False,
            line_marking_left_vertices=centre,
            line_marking_right_vertices=LineMarking.SOLID,
            lanelet_type=kind,
        )
        l2 = Lanelet(
            off(0.0)[::-1],
            off(W / 2)[::-1],
            off(W)[::-1],
            2,
            adjacent_left=1,
            adjacent_left_same_direction=False,
            line_marking_left_vertices=centre,
            line_marking_right_vertices=LineMarking.SOLID,
            lanelet_type=kind,
        )
        lanelets = [l1, l2]
    else:
        l1 = Lanelet(
            off(0.0),
            off(-W / 2),
            off(-W),
            1,
            adjacent_left=3,
            adjacent_left_same_direction=True,
            line_marking_left_vertices=LineMarking.DASHED,
            line_marking_right_vertices=LineMarking.SOLID,
            lanelet_type=kind,
        )
        l3 = Lanelet(
            off(W),
            off(W / 2),
            off(0.0),
            3,
            adjacent_right=1,
            adjacent_right_same_direction=True,
            adjacent_left=2,
            adjacent_left_same_direction=False,
            line_marking_left_vertices=centre,
            line_marking_right_vertices=LineMarking.DASHED,
            lanelet_type=kind,
        )
        l2 = Lanelet(
            off(W)[::-1],
            off(1.5 * W)[::-1],
            off(2 * W)[::-1],
            2,
            adjacent_left=3,
            adjacent_left_same_direction=False,
            line_marking_left_vertices=centre,
            line_marking_right_vertices=LineMarking.SOLID,
            lanelet_type=kind,
        )
        lanelets = [l1, l3, l2]
    for lan in lanelets:
        sc.add_objects(lan)
    if speed_limit is not None:
        sign = TrafficSign(
            500,
            [TrafficSignElement(TrafficSignIDZamunda.MAX_SPEED, [str(speed_limit)])],
            {1},
            p[0] - 4 * nrm[0],
        )
        sc.add_objects(sign, {1})


def add_mover(sc, oid, kind, size, first_step, x, y, heading, v, static=False):
    """An obstacle with states at first_step, first_step + 1, ... (positions = shape centre)."""
    init = InitialState(
        time_step=first_step,
        position=np.array([x[0], y[0]]),
        orientation=float(heading[0]),
        velocity=float(v[0]),
        acceleration=0.0,
        yaw_rate=0.0,
        slip_angle=0.0,
    )
    if static:
        sc.add_objects(StaticObstacle(oid, kind, rect(*size), init))
        return
    states = [
        CustomState(
            time_step=first_step + i,
            position=np.array([x[i], y[i]]),
            orientation=float(heading[i]),
            velocity=float(v[i]),
            acceleration=0.0,
        )
        for i in range(1, len(x))
    ]
    pred = TrajectoryPrediction(Trajectory(first_step + 1, states), rect(*size))
    sc.add_objects(DynamicObstacle(oid, kind, rect(*size), init, pred))


def smooth5(u):
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def overtake_motion(t):
    """The ego's recorded overtake: 4 m/s behind the cyclist until 3 s, then out across the
    centre line (3-6 s), alongside, back (8-11 s), accelerating to 8 m/s (3-6 s)."""
    v = 4.0 + 4.0 * smooth5((t - 3.0) / 3.0)
    x = 17.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * DT)])
    y = -W / 2 + W * (smooth5((t - 3.0) / 3.0) - smooth5((t - 8.0) / 3.0))
    vy = np.gradient(y, t)
    return x, y, np.arctan2(vy, v), np.hypot(v, vy)


def overtake_scenario(dt=DT, speed_limit=13.9):
    """Ego 100 follows cyclist 200 for 3 s at 8 m (centre to centre 8.0 m), then overtakes; an
    oncoming car 300 is in the scene from step 40 to 120; a parked car 400 far ahead."""
    sc = Scenario(dt, ScenarioID(map_name="Overtake"))
    add_road(sc, speed_limit=speed_limit)
    t = np.arange(141) * DT
    x, y, h, v = overtake_motion(t)
    add_mover(sc, 100, ObstacleType.CAR, (4.5, 1.8), 0, x, y, h, v)
    cx = 25.0 + 4.0 * t
    add_mover(sc, 200, ObstacleType.BICYCLE, (1.8, 0.6), 0, cx, 0 * t - W / 2, 0 * t, 0 * t + 4)
    tc = t[40:121]
    add_mover(
        sc,
        300,
        ObstacleType.CAR,
        (4.6, 1.9),
        40,
        200.0 - 10.0 * (tc - 4.0),
        0 * tc + W / 2,
        0 * tc + math.pi,
        0 * tc + 10,
    )
    add_mover(
        sc,
        400,
        ObstacleType.PARKED_VEHICLE,
        (4.0, 1.8),
        0,
        [190.0],
        [-2.5],
        [0.0],
        [0.0],
        static=True,
    )
    return sc, (t, x, y, h, v, cx)


@pytest.fixture
def overtake_file(tmp_path):
    sc, motion = overtake_scenario()
    return write(sc, tmp_path / "overtake.xml"), motion


def test_recorded_overtake_scene(overtake_file):
    path, (t, x, y, h, v, cx) = overtake_file
    scene = adapter.convert(path, ego=100, at=3.0)
    k0 = 30
    ox, oy = x[k0], y[k0]
    assert scene["format"] == 2 and scene["dt"] == pytest.approx(DT)
    assert scene["observed"] == "recorded"
    assert scene["metadata"]["origin"] == pytest.approx([ox, oy])
    rec = scene["candidates"]["recorded"]
    assert len(rec["x"]) == 141 - k0
    np.testing.assert_allclose(np.array(rec["x"]) + ox, x[k0:], atol=1e-9)
    np.testing.assert_allclose(np.array(rec["y"]) + oy, y[k0:], atol=1e-9)
    np.testing.assert_allclose(rec["heading"], h[k0:], atol=1e-9)
    np.testing.assert_allclose(rec["v"], v[k0:], atol=1e-9)
    assert scene["ego"] == {"length": 4.5, "width": 1.8, "reference": "centre"}
    assert scene["road"]["speed_limit"] == pytest.approx(13.9)
    assert scene["road"]["lane_width"] == pytest.approx(W)
    # the lines: right edge, the solid centre line, left edge; in the direction of travel
    kinds = [(ln["kind"], ln.get("road_on")) for ln in scene["road"]["lines"]]
    assert kinds == [("road_edge", None), ("no_passing", None), ("road_edge", "right")]
    for line, yy in zip(scene["road"]["lines"], (-W, 0.0, W), strict=True):
        pts = np.array(line["points"]) + [ox, oy]
        np.testing.assert_allclose(pts[:, 1], yy, atol=1e-9)
        assert pts[0, 0] == pytest.approx(0.0) and pts[-1, 0] == pytest.approx(200.0)
        assert np.all(np.diff(pts[:, 0]) > 0)
    ents = scene["entities"]
    assert set(ents) == {"cyclist_200", "vehicle_300", "vehicle_400"}
    cyc = ents["cyclist_200"]
    assert (cyc["type"], cyc["length"], cyc["width"]) == ("cyclist", 1.8, 0.6)
    np.testing.assert_allclose(np.array(cyc["x"]) + ox, cx[k0:], atol=1e-9)
    assert all(cyc["valid"])
    car = ents["vehicle_300"]
    steps = np.arange(k0, 141)
    expected_valid = (steps >= 40) & (steps <= 120)
    assert car["valid"] == expected_valid.tolist()
    assert all((p is None) == (not ok) for p, ok in zip(car["x"], car["valid"], strict=True))
    first = int(np.argmax(expected_valid))
    assert car["x"][first] + ox == pytest.approx(200.0)
    assert car["heading"][first] == pytest.approx(math.pi)
    parked = ents["vehicle_400"]
    assert all(parked["valid"]) and parked["x"][0] + ox == pytest.approx(190.0)
    # counters: 30 history steps, the cyclist 8 m ahead on the same line throughout
    dist = np.hypot(x[:k0] - cx[:k0], y[:k0] + W / 2)
    assert scene["initial"]["t_follow"]["cyclist_200"] == pytest.approx(DT * np.sum(dist <= 10))
    assert scene["initial"]["t_elapsed"] == pytest.approx(DT * np.sum(dist <= 12))
    assert scene["initial"]["t_follow"]["cyclist_200"] == pytest.approx(3.0)
    assert scene["initial"]["t_follow"]["vehicle_300"] == 0.0
    json.dumps(scene)  # plain JSON values only


def test_horizon_and_decision_time(overtake_file):
    path, (t, x, *_rest) = overtake_file
    scene = adapter.convert(path, ego=100, at=0.5, horizon=3.0)
    rec = scene["candidates"]["recorded"]
    assert len(rec["x"]) == 31
    assert rec["x"][0] == 0.0 and rec["x"][-1] + x[5] == pytest.approx(x[35])
    assert all(len(e["x"]) == 31 for e in scene["entities"].values())
    # the oncoming car enters at 4 s, after the window (0.5 to 3.5 s): not an entity
    assert "vehicle_300" not in scene["entities"]


def test_curved_road(tmp_path):
    radius = 60.0
    sc = Scenario(DT, ScenarioID(map_name="Curve"))
    add_road(sc, length=150.0, radius=radius, n=121)
    t = np.arange(61) * DT
    s = 10.0 + 8.0 * t
    p, nrm = centre_curve(s, radius)
    ego = p - W / 2 * nrm
    add_mover(sc, 11, ObstacleType.CAR, (4.5, 1.8), 0, ego[:, 0], ego[:, 1], s / radius, 0 * t + 8)
    pc, nc = centre_curve(s + 15.0, radius)
    bike = pc - 2.4 * nc
    add_mover(
        sc,
        12,
        ObstacleType.BICYCLE,
        (1.8, 0.6),
        0,
        bike[:, 0],
        bike[:, 1],
        (s + 15.0) / radius,
        0 * t + 8,
    )
    scene = adapter.convert(write(sc, tmp_path / "curve.xml"), ego=11, at=1.0)
    ox, oy = scene["metadata"]["origin"]
    centre = np.array([0.0, radius])
    kinds = [ln["kind"] for ln in scene["road"]["lines"]]
    assert kinds == ["road_edge", "no_passing", "road_edge"]
    for line, r in zip(scene["road"]["lines"], (radius + W, radius, radius - W), strict=True):
        pts = np.array(line["points"]) + [ox, oy]
        np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), r, atol=1e-9)
        # in the direction of travel: counter-clockwise about the centre
        ang = np.unwrap(np.arctan2(pts[:, 1] - radius, pts[:, 0]))
        assert np.all(np.diff(ang) > 0)


def test_dashed_lane_line(tmp_path):
    sc = Scenario(DT, ScenarioID(map_name="ThreeLanes"))
    add_road(sc, dashed_lane=True)
    t = np.arange(31) * DT
    add_mover(sc, 11, ObstacleType.CAR, (4.5, 1.8), 0, 10 + 8 * t, 0 * t - W / 2, 0 * t, 0 * t + 8)
    scene = adapter.convert(write(sc, tmp_path / "three.xml"), ego=11, at=0.5)
    oy = scene["metadata"]["origin"][1]
    got = [(ln["kind"], np.array(ln["points"])[0, 1] + oy) for ln in scene["road"]["lines"]]
    assert [k for k, _ in got] == ["road_edge", "lane_line", "no_passing", "road_edge"]
    np.testing.assert_allclose([y for _, y in got], [-W, 0.0, W, 2 * W], atol=1e-9)
    assert "speed_limit" not in scene["road"]
    assert scene["entities"] == {}


def test_successor_lanelets_join(tmp_path):
    """Two consecutive lanelet pairs: the route follows the successor and each line is one
    polyline through both; a dashed centre part after a solid one starts a new line."""
    sc = Scenario(DT, ScenarioID(map_name="Join"))
    kind = {LaneletType.URBAN}
    for lid, opp, x0, x1, mark in (
        (1, 2, 0.0, 100.0, LineMarking.SOLID),
        (3, 4, 100.0, 200.0, LineMarking.DASHED),
    ):
        xs = np.linspace(x0, x1, 11)
        f = lambda yy: np.column_stack([xs, 0 * xs + yy])  # noqa: E731, B023
        sc.add_objects(
            Lanelet(
                f(0.0),
                f(-W / 2),
                f(-W),
                lid,
                adjacent_left=opp,
                adjacent_left_same_direction=False,
                successor=[3] if lid == 1 else None,
                predecessor=[1] if lid == 3 else None,
                line_marking_left_vertices=mark,
                line_marking_right_vertices=LineMarking.SOLID,
                lanelet_type=kind,
            )
        )
        sc.add_objects(
            Lanelet(
                f(0.0)[::-1],
                f(W / 2)[::-1],
                f(W)[::-1],
                opp,
                adjacent_left=lid,
                adjacent_left_same_direction=False,
                successor=[2] if opp == 4 else None,
                predecessor=[4] if opp == 2 else None,
                line_marking_left_vertices=mark,
                line_marking_right_vertices=LineMarking.SOLID,
                lanelet_type=kind,
            )
        )
    t = np.arange(101) * DT
    add_mover(sc, 9, ObstacleType.CAR, (4.5, 1.8), 0, 50 + 10 * t, 0 * t - W / 2, 0 * t, 0 * t + 10)
    scene = adapter.convert(write(sc, tmp_path / "join.xml"), ego=9, at=1.0)
    assert scene["metadata"]["route_lanelets"] == [1, 3]
    ox = scene["metadata"]["origin"][0]
    lines = scene["road"]["lines"]
    assert sorted(ln["kind"] for ln in lines) == [
        "lane_line",
        "no_passing",
        "road_edge",
        "road_edge",
    ]
    for ln in lines:
        xs = np.array(ln["points"])[:, 0] + ox
        span = {"road_edge": (0, 200), "no_passing": (0, 100), "lane_line": (100, 200)}
        assert (xs[0], xs[-1]) == pytest.approx(span[ln["kind"]])
        assert np.all(np.diff(xs) > 0)  # joined without a repeated vertex


def test_wrong_declared_time_step(tmp_path):
    sc, _ = overtake_scenario(dt=0.5)  # the positions move at 0.1 s steps
    path = write(sc, tmp_path / "wrong_dt.xml")
    with pytest.raises(InputError) as err:
        adapter.convert(path, ego=100, at=3.0)
    assert err.value.field == "dt" and "0.5 s declared, 0.1 s implied" in str(err.value)
    with pytest.warns(adapter.TimeStepWarning, match="instead of the declared time step 0.5"):
        scene = adapter.convert(path, ego=100, at=3.0, dt=0.1)
    assert scene["dt"] == 0.1 and scene["metadata"]["declared_dt"] == 0.5
    assert len(scene["candidates"]["recorded"]["x"]) == 111


@pytest.mark.parametrize(
    "kwargs, field, text",
    [
        ({"ego": 999, "at": 3.0}, "--ego", "the id of a dynamic obstacle"),
        ({"ego": 400, "at": 3.0}, "--ego", "the id of a dynamic obstacle"),
        ({"ego": 100, "at": 14.0}, "--at", "0 to 13.9 s"),
        ({"ego": 100, "at": -1.0}, "--at", "0 to 13.9 s"),
        ({"ego": 300, "at": 1.0}, "--at", "4 to 11.9 s"),
        ({"ego": 100, "at": 3.05}, "--at", "a multiple of the time step"),
        ({"ego": 100}, "--ego", "--ego ID and --at SECONDS"),
    ],
)
def test_bad_inputs(overtake_file, kwargs, field, text):
    path, _ = overtake_file
    with pytest.raises(InputError) as err:
        adapter.convert(path, **kwargs)
    assert err.value.field == field and text in str(err.value)


def test_no_lanelet_under_ego(tmp_path, capsys):
    sc = Scenario(DT, ScenarioID(map_name="OffRoad"))
    add_road(sc)
    t = np.arange(21) * DT
    add_mover(sc, 5, ObstacleType.PEDESTRIAN, (0.5, 0.5), 0, 20 + t, 0 * t - 12.0, 0 * t, 0 * t + 1)
    path = write(sc, tmp_path / "off.xml")
    with pytest.raises(InputError, match="on no lanelet") as err:
        adapter.convert(path, ego=5, at=1.0)
    assert err.value.field == "ego"
    out = tmp_path / "off.json"
    assert (
        main(["convert", "commonroad", str(path), "--ego", "5", "--at", "1", "--out", str(out)])
        == 2
    )
    err_text = capsys.readouterr().err
    assert err_text == (
        "jaxreasons convert: error: ego: expected a position on a lanelet of the "
        "scenario at the decision time, got (21.00, -12.00), on no lanelet\n"
    )
    assert not out.exists()


def test_cli_convert_then_evaluate(overtake_file, tmp_path, capsys):
    path, _ = overtake_file
    out = tmp_path / "scene.json"
    rc = main(
        [
            "convert",
            "commonroad",
            str(path),
            "--ego",
            "100",
            "--at",
            "3",
            "--horizon",
            "8",
            "--alternatives",
            "12",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    scene = json.loads(out.read_text())
    assert scene["observed"] == "recorded" and len(scene["candidates"]) >= 2
    assert "candidates (observed: recorded)" in capsys.readouterr().out
    rc = main(["evaluate", str(out), "--json"])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report["candidates"]) == set(scene["candidates"])
    # inverse asks about the scene's observed choice when --observed is not given
    rc = main(["inverse", str(out), "--json", "--resolution", "30", "--no-figure"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "recorded" in captured.out


@pytest.mark.parametrize(
    "args, text",
    [
        (["--ego", "999", "--at", "3"], "--ego: expected the id of a dynamic obstacle"),
        (["--ego", "100", "--at", "99"], "--at: expected a time within obstacle 100's recording"),
        (["--ego", "100", "--at", "3", "--dt", "0"], "--dt: expected a time step > 0"),
        (["--ego", "100", "--at", "3", "--alternatives", "-1"], "--alternatives"),
    ],
)
def test_cli_bad_input_one_line(overtake_file, tmp_path, capsys, args, text):
    path, _ = overtake_file
    out = tmp_path / "scene.json"
    rc = main(["convert", "commonroad", str(path), *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists()
    assert err.count("\n") == 1 and err.startswith("jaxreasons convert: error: ")
    assert text in err and "Traceback" not in err


def test_cli_wrong_dt_file_and_override(tmp_path, capsys):
    sc, _ = overtake_scenario(dt=0.5)
    path = write(sc, tmp_path / "wrong_dt.xml")
    out = tmp_path / "s.json"
    assert (
        main(["convert", "commonroad", str(path), "--ego", "100", "--at", "3", "--out", str(out)])
        == 2
    )
    assert "dt: expected a declared time step" in capsys.readouterr().err and not out.exists()
    assert (
        main(
            [
                "convert",
                "commonroad",
                str(path),
                "--ego",
                "100",
                "--at",
                "3",
                "--dt",
                "0.1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert err.startswith("jaxreasons convert: warning: using --dt 0.1 s") and out.exists()


def test_cli_unreadable_file(tmp_path, capsys):
    bad = tmp_path / "bad.xml"
    bad.write_text("<commonRoad><nonsense")
    assert (
        main(
            [
                "convert",
                "commonroad",
                str(bad),
                "--ego",
                "1",
                "--at",
                "0",
                "--out",
                str(tmp_path / "o.json"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a CommonRoad scenario file" in err


def test_cli_frenetix_sampler(overtake_file, tmp_path, capsys):
    pytest.importorskip(
        "frenetix", reason='needs the frenetix extra (pip install "jaxreasons[frenetix]")'
    )
    path, _ = overtake_file
    out = tmp_path / "fx.json"
    rc = main(
        [
            "convert",
            "commonroad",
            str(path),
            "--ego",
            "100",
            "--at",
            "3",
            "--horizon",
            "3",
            "--alternatives",
            "10",
            "--sampler",
            "frenetix",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    names = list(json.loads(out.read_text())["candidates"])
    assert names[0] == "recorded" and 1 < len(names) <= 11
    assert all(n.startswith("fx_") for n in names[1:])


def test_set_based_prediction_refused():
    from commonroad.prediction.prediction import SetBasedPrediction

    sc, _ = overtake_scenario()
    init = InitialState(
        time_step=0,
        position=np.array([60.0, -1.75]),
        orientation=0.0,
        velocity=0.0,
        acceleration=0.0,
        yaw_rate=0.0,
        slip_angle=0.0,
    )
    sc.add_objects(
        DynamicObstacle(700, ObstacleType.CAR, rect(4.5, 1.8), init, SetBasedPrediction(1, {}))
    )
    with pytest.raises(InputError, match="a recorded trajectory, got a SetBasedPrediction") as e:
        adapter.scene_from_recording(sc, ego=100, at=3.0)
    assert e.value.field == "obstacle 700 prediction"


def planning_problems(x=10.0, speed=8.0):
    from commonroad.common.util import Interval
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem

    init = InitialState(
        time_step=0,
        position=np.array([x, -W / 2]),
        orientation=0.0,
        velocity=speed,
        acceleration=0.0,
        yaw_rate=0.0,
        slip_angle=0.0,
    )
    goal = GoalRegion([CustomState(time_step=Interval(20, 60))])
    return PlanningProblemSet([PlanningProblem(7, init, goal)])


def test_planning_problem_scene(tmp_path, capsys):
    sc, (t, x, y, h, v, cx) = overtake_scenario()
    path = write(sc, tmp_path / "pp.xml", planning_problems())
    scene = adapter.convert(path, planning_problem=True, alternatives=15, horizon=4.0)
    assert "observed" not in scene and 1 <= len(scene["candidates"]) <= 15
    assert scene["metadata"]["origin"] == pytest.approx([10.0, -W / 2])
    assert scene["metadata"]["planning_problem"] == 7
    for c in scene["candidates"].values():
        assert len(c["x"]) == 41 and c["x"][0] == pytest.approx(0.0, abs=1e-9)
        assert c["v"][0] == pytest.approx(8.0)
    assert scene["ego"] == {"length": 4.508, "width": 1.61, "reference": "centre"}
    assert scene["initial"]["t_elapsed"] == 0.0
    assert set(scene["initial"]["t_follow"].values()) == {0.0}
    # every obstacle is an entity here, the recorded car 100 included
    assert {"vehicle_100", "cyclist_200"} <= set(scene["entities"])
    out = tmp_path / "pp.json"
    assert (
        main(
            [
                "convert",
                "commonroad",
                str(path),
                "--planning-problem",
                "--alternatives",
                "5",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert len(json.loads(out.read_text())["candidates"]) <= 5
    assert (
        main(
            [
                "convert",
                "commonroad",
                str(path),
                "--planning-problem",
                "9",
                "--alternatives",
                "5",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert "--planning-problem: expected one of the ids 7, got 9" in capsys.readouterr().err


def test_planning_problem_errors(overtake_file, tmp_path, capsys):
    path, _ = overtake_file
    with pytest.raises(InputError, match="a scenario file with a planning problem"):
        adapter.convert(path, planning_problem=True, alternatives=5)
    sc, _ = overtake_scenario()
    with_problem = write(sc, tmp_path / "pp.xml", planning_problems())
    with pytest.raises(InputError, match="an integer >= 1") as err:
        adapter.convert(with_problem, planning_problem=True)
    assert err.value.field == "--alternatives"
    assert (
        main(
            [
                "convert",
                "commonroad",
                str(with_problem),
                "--planning-problem",
                "--ego",
                "1",
                "--out",
                str(tmp_path / "o.json"),
            ]
        )
        == 2
    )
    assert "no --ego, --at or --step with it" in capsys.readouterr().err


def test_route_reaches_beyond_the_path(tmp_path):
    """A planning problem has no path: the route follows first successors for as far as the
    fastest candidate goes (here 4 s x (8 + 6) m/s + 20 m = 76 m: one successor)."""
    sc = Scenario(DT, ScenarioID(map_name="Reach"))
    kind = {LaneletType.URBAN}
    for lid, x0, x1 in ((1, 0.0, 100.0), (3, 100.0, 200.0), (5, 200.0, 300.0)):
        xs = np.linspace(x0, x1, 11)
        f = lambda yy: np.column_stack([xs, 0 * xs + yy])  # noqa: E731, B023
        sc.add_objects(
            Lanelet(
                f(0.0),
                f(-W / 2),
                f(-W),
                lid,
                successor=[lid + 2] if lid < 5 else None,
                predecessor=[lid - 2] if lid > 1 else None,
                line_marking_left_vertices=LineMarking.SOLID,
                line_marking_right_vertices=LineMarking.SOLID,
                lanelet_type=kind,
            )
        )
    path = write(sc, tmp_path / "reach.xml", planning_problems(x=90.0))
    scene = adapter.convert(path, planning_problem=True, alternatives=3, horizon=4.0)
    assert scene["metadata"]["route_lanelets"] == [1, 3]
    scene = adapter.convert(path, planning_problem=True, alternatives=3, horizon=10.0)
    assert scene["metadata"]["route_lanelets"] == [1, 3, 5]


def _edited(path, old, new, count=1):
    text = path.read_text()
    assert old in text
    edited = path.with_name("edited.xml")
    edited.write_text(text.replace(old, new, count))
    return edited


@pytest.mark.parametrize(
    "old, new, args, text",
    [
        ('timeStepSize="0.1"', 'timeStepSize="nan"', [], "dt: expected a declared time step"),
        ('timeStepSize="0.1"', 'timeStepSize="0"', [], "dt: expected a declared time step"),
        ('timeStepSize="0.1"', 'timeStepSize="-0.1"', [], "dt: expected a declared time step"),
        ("<x>145.0</x>", "<x>-inf</x>", [], "lanelet 1: expected finite vertices"),
        ("<x>145.0</x>", "<x>nan</x>", [], "lanelet 1: expected finite vertices"),
        ("<x>145.0</x>", "<x>1e30</x>", ["--alternatives", "3"], "road: expected a reference"),
    ],
)
def test_cli_malformed_file_values_one_line(overtake_file, tmp_path, capsys, old, new, args, text):
    path, _ = overtake_file
    edited = _edited(path, old, new)
    out = tmp_path / "scene.json"
    rc = main(
        [
            "convert",
            "commonroad",
            str(edited),
            "--ego",
            "100",
            "--at",
            "3",
            *args,
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists(), err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert text in err, err
