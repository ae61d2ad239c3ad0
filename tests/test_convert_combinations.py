"""Every combination of `convert`'s modes and options gives a scene that loads and evaluates.

The CommonRoad files are built here with commonroad-io (tests/test_adapter_commonroad.py's road
and obstacles), with the recorded states carrying velocity and acceleration, velocity only, or
neither (as files converted from drone datasets do); the expected derived fields are computed
here with plain NumPy differences, independently of the adapter.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from _hostile import garbled

from jaxreasons import InputError
from jaxreasons.cli import main

pytest.importorskip(
    "commonroad", reason='needs the commonroad extra (pip install "jaxreasons[commonroad]")'
)

from commonroad.prediction.prediction import TrajectoryPrediction  # noqa: E402
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType  # noqa: E402
from commonroad.scenario.scenario import Scenario, ScenarioID  # noqa: E402
from commonroad.scenario.state import CustomState, InitialState  # noqa: E402
from commonroad.scenario.trajectory import Trajectory  # noqa: E402
from test_adapter_commonroad import (  # noqa: E402
    DT,
    W,
    add_mover,
    add_road,
    overtake_motion,
    planning_problems,
    rect,
    write,
)

from jaxreasons.io import scenario_from_dict  # noqa: E402


def _mover(sc, oid, kind, size, x, y, heading, v, fields):
    """A dynamic obstacle whose states carry only ``fields`` beyond position and orientation
    (``velocity``, ``acceleration``)."""

    def extra(i):
        out = {}
        if "velocity" in fields:
            out["velocity"] = float(v[i])
        if "acceleration" in fields:
            out["acceleration"] = 0.0
        return out

    init = InitialState(
        time_step=0,
        position=np.array([x[0], y[0]]),
        orientation=float(heading[0]),
        yaw_rate=0.0,
        slip_angle=0.0,
        velocity=float(v[0]),  # commonroad-io's initial state needs a velocity
        acceleration=0.0,
    )
    states = [
        CustomState(
            time_step=i, position=np.array([x[i], y[i]]), orientation=float(heading[i]), **extra(i)
        )
        for i in range(1, len(x))
    ]
    pred = TrajectoryPrediction(Trajectory(1, states), rect(*size))
    sc.add_objects(DynamicObstacle(oid, kind, rect(*size), init, pred))


def _file(tmp_path, fields, declared_dt=DT, problems=None):
    """The overtake of test_adapter_commonroad (ego 100 behind cyclist 200), the ego's states
    with ``fields`` only; ``declared_dt`` is the time step the file declares."""
    sc = Scenario(declared_dt, ScenarioID(map_name="Combos"))
    add_road(sc, speed_limit=13.9)
    t = np.arange(141) * DT
    x, y, h, v = overtake_motion(t)
    _mover(sc, 100, ObstacleType.CAR, (4.5, 1.8), x, y, h, v, fields)
    add_mover(
        sc,
        200,
        ObstacleType.BICYCLE,
        (1.8, 0.6),
        0,
        25.0 + 4.0 * t,
        0 * t - W / 2,
        0 * t,
        0 * t + 4,
    )
    name = f"combo_{'_'.join(fields) or 'bare'}_{declared_dt:g}.xml"
    return write(sc, tmp_path / name, problems), (x, y, v)


def _convert_and_evaluate(tmp_path, capsys, args, out_name="scene.json"):
    out = tmp_path / out_name
    rc = main(["convert", "commonroad", *map(str, args), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    scene = json.loads(out.read_text())
    scenario_from_dict(scene, source=out.name)  # the loader's own check
    rc = main(["evaluate", str(out), "--json"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    report = json.loads(captured.out[captured.out.index("{") :])
    assert set(report["candidates"]) == set(scene["candidates"])
    return scene


def _central(f, dt):
    """Central differences, one-sided at the ends, written out."""
    f = np.asarray(f, float)
    g = np.empty_like(f)
    g[0], g[-1] = (f[1] - f[0]) / dt, (f[-1] - f[-2]) / dt
    g[1:-1] = (f[2:] - f[:-2]) / (2 * dt)
    return g


RECORDED = [
    # (the ego's recorded fields, --alternatives, --dt given on a file that declares 0.5 s)
    (("velocity", "acceleration"), 0, False),
    (("velocity", "acceleration"), 4, False),
    (("velocity",), 0, False),
    (("velocity",), 4, False),  # the case: recorded without a, generated with a
    (("velocity",), 4, True),
    ((), 0, False),
    ((), 4, True),
]


@pytest.mark.parametrize("fields, alternatives, override", RECORDED)
def test_recorded_combinations_load_and_evaluate(tmp_path, capsys, fields, alternatives, override):
    path, (x, y, v) = _file(tmp_path, fields, declared_dt=0.5 if override else DT)
    args = [path, "--ego", "100", "--at", "3", "--horizon", "3"]
    if alternatives:
        args += ["--alternatives", alternatives]
    if override:
        args += ["--dt", DT]
    scene = _convert_and_evaluate(tmp_path, capsys, args)
    rec = scene["candidates"]["recorded"]
    k0, steps = 30, 31
    derived = scene["metadata"].get("derived", {})
    if alternatives:
        assert len(scene["candidates"]) == 1 + alternatives
        # every candidate has v and a, the generated ones their own
        assert all("v" in c and "a" in c for c in scene["candidates"].values())
        assert set(derived) <= {"recorded"}
    else:
        assert derived == {}
    if "velocity" in fields:
        np.testing.assert_allclose(rec["v"], v[k0 : k0 + steps], atol=1e-9)
    elif alternatives:
        speed = np.hypot(_central(x[k0 : k0 + steps], DT), _central(y[k0 : k0 + steps], DT))
        np.testing.assert_allclose(rec["v"], speed, atol=1e-9)
        assert derived["recorded"] == ["v", "a"]
    else:
        assert "v" not in rec
    if "acceleration" in fields:
        assert rec["a"] == [0.0] * steps
    elif alternatives:
        np.testing.assert_allclose(rec["a"], _central(rec["v"], DT), atol=1e-9)
        assert "a" in derived["recorded"]
    else:
        assert "a" not in rec


def test_planning_problem_and_planner_log_combinations(tmp_path, capsys):
    path, _ = _file(tmp_path, ("velocity",), problems=planning_problems())
    scene = _convert_and_evaluate(
        tmp_path, capsys, [path, "--planning-problem", "--alternatives", 4, "--horizon", 3]
    )
    assert "observed" not in scene and "derived" not in scene["metadata"]
    from test_adapter_planner_log import DATA, road_scenario

    sc, _ = road_scenario()
    xml = write(sc, tmp_path / "road.xml")
    log = DATA / "trajectories.csv"
    for extra in ([], ["--alternatives", 3]):
        scene = _convert_and_evaluate(
            tmp_path, capsys, [xml, "--planner-log", log, "--step", 1, *extra]
        )
        assert scene["observed"] == "traj0"
        assert len(scene["candidates"]) == 4 + (3 if extra else 0)


def test_frenetix_alternatives_beside_a_recording_without_acceleration(tmp_path, capsys):
    pytest.importorskip(
        "frenetix", reason='needs the frenetix extra (pip install "jaxreasons[frenetix]")'
    )
    path, _ = _file(tmp_path, ("velocity",))
    args = [path, "--ego", 100, "--at", 3, "--horizon", 3, "--alternatives", 4]
    scene = _convert_and_evaluate(tmp_path, capsys, [*args, "--sampler", "frenetix"])
    assert scene["metadata"]["derived"] == {"recorded": ["a"]}


@pytest.mark.parametrize("key", ["v", "a"])
def test_a_field_given_for_some_candidates_is_named_in_words(key):
    import jaxreasons as jr

    candidates = {
        "A": {"x": [0.0, 1.0, 2.0], "y": [0.0, 0.0, 0.0], key: [1.0, 1.0, 1.0]},
        "B": {"x": [0.0, 1.0, 2.0], "y": [0.5, 0.5, 0.5]},
    }
    with pytest.raises(InputError) as info:
        jr.make_scenario(
            dt=0.1,
            candidates=candidates,
            entities={"c": {"x": [9.0] * 3, "y": [0.0] * 3}},
            divider=[[0.0, 1.0], [9.0, 1.0]],
        )
    message = str(info.value)
    assert info.value.field == f"candidates.B.{key}", info.value.field
    assert garbled(message) is None, message
    word = {"v": "a speed v (m/s)", "a": "an acceleration a (m/s^2)"}[key]
    assert f"expected {word} for every candidate (or for none), got nothing" in message


def test_a_path_too_fast_names_its_quantity_with_the_right_article():
    import jaxreasons as jr

    candidates = {"A": {"x": [0.0, 1.0, 2.0], "y": [0.0, 0.0, 0.0], "a": [0.0, 1e30, 0.0]}}
    with pytest.raises(InputError) as info:
        jr.make_scenario(
            dt=0.1,
            candidates=candidates,
            entities={"c": {"x": [9.0] * 3, "y": [0.0] * 3}},
            divider=[[0.0, 1.0], [9.0, 1.0]],
            dtype="float32",
        )
    assert garbled(str(info.value)) is None, str(info.value)
    assert "got an acceleration of" in str(info.value)


def _noisy_file(tmp_path):
    """The overtake file with an intersection in commonroad-io's deprecated 2020a layout
    (``successorsRight``/``successorsLeft``): commonroad-io logs one line per link."""
    path, _ = _file(tmp_path, ("velocity", "acceleration"))
    links = '<successorsRight ref="2"/><successorsLeft ref="2"/><successorsRight ref="1"/>'
    snippet = f'<intersection id="900"><incoming id="901"><incomingLanelet ref="1"/>{links}'
    text = path.read_text(encoding="utf-8")
    path.write_text(
        text.replace("</commonRoad>", snippet + "</incoming></intersection></commonRoad>"),
        encoding="utf-8",
    )
    return path


def test_library_messages_are_captured_and_summed_up(tmp_path, capsys):
    from jaxreasons.adapters import commonroad

    path = _noisy_file(tmp_path)
    args = ["convert", "commonroad", str(path), "--ego", "100", "--at", "3", "--horizon", "3"]
    assert main([*args, "--out", str(tmp_path / "a.json")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "jaxreasons convert: note: commonroad-io reported 3 messages reading "
        f"{path.name} (2 kinds), 2 like 'successorRight 2 is of deprecated format, thus "
        "mapped to outgoingRight' (--verbose lists them)"
    ]
    assert main([*args, "--verbose", "--out", str(tmp_path / "b.json")]) == 0
    err = capsys.readouterr().err.splitlines()
    prefix = "jaxreasons convert: commonroad-io: "
    assert sorted(err) == sorted(  # one line per message, in the reader's order
        [
            f"{prefix}successorRight 2 is of deprecated format, thus mapped to outgoingRight",
            f"{prefix}successorRight 1 is of deprecated format, thus mapped to outgoingRight",
            f"{prefix}successorLeft 2 is of deprecated format, thus mapped to outgoingLeft",
        ]
    )
    # the API: collected into notes, or one warning
    notes: list[str] = []
    commonroad.read_scenario(path, notes=notes)
    assert len(notes) == 3 and capsys.readouterr().err == ""
    with pytest.warns(commonroad.LibraryNoteWarning, match="reported 3 messages"):
        commonroad.read_scenario(path)
    assert capsys.readouterr().err == ""
