"""Planner candidate logs (Frenetix layout) -> one format-2 scene per planner step.

The fixture tests/data/frenetix/ is a trimmed real log; expected values are read from it here
with the csv module and the README's rear-axle relation, independently of the adapter.
"""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from jaxreasons import InputError
from jaxreasons.adapters.planner_log import VEHICLE_TYPE_2, planner_scenes, read_planner_log
from jaxreasons.cli import main

DATA = Path(__file__).parent / "data" / "frenetix"
B = 1.4227170936


def raw_rows(name="trajectories.csv"):
    with open(DATA / name, newline="") as f:
        return list(csv.DictReader(f, delimiter=";"))


def floats(text):
    return np.array([float(v) for v in text.split(",")])


def test_read_keeps_feasible_rows_and_cost_terms():
    log = read_planner_log(DATA / "trajectories.csv")
    rows = raw_rows()
    assert sorted(log.steps) == [0, 1]
    assert log.steps[0].rows == 5 and log.steps[1].rows == 4
    assert sorted(log.steps[0].candidates) == ["traj0", "traj1", "traj2", "traj3"]
    row = next(r for r in rows if r["time_step"] == "1" and r["trajectory_number"] == "2")
    cand = log.steps[1].candidates["traj2"]
    np.testing.assert_array_equal(cand["x"], floats(row["x_positions_m"]))
    np.testing.assert_array_equal(cand["v"], floats(row["velocities_mps"]))
    np.testing.assert_array_equal(cand["a"], floats(row["accelerations_mps2"]))
    meta = cand["metadata"]
    assert meta["unique_id"] == 594 and meta["trajectory_number"] == 2
    assert meta["cost"]["cumulative_weighted"] == float(row["costs_cumulative_weighted"])
    assert meta["cost"]["distance_to_reference_path"] == float(
        row["distance_to_reference_path_cost"]
    )
    cost_columns = [c for c in row if c.endswith("_cost")]
    assert len(meta["cost"]) == len(cost_columns) + 1
    assert "ego_risk" not in meta  # empty in this log
    # logs.csv beside it: the executed trajectory and the vehicle's centre
    executed = raw_rows("logs.csv")
    np.testing.assert_array_equal(log.steps[1].executed[0], floats(executed[1]["x_positions_m"]))
    assert log.history[0] == (
        float(executed[0]["x_position_vehicle_m"]),
        float(executed[0]["y_position_vehicle_m"]),
    )


def test_rear_axle_offset_matches_the_logged_vehicle_centre():
    """logs.csv gives the vehicle centre; the executed trajectory's first sample is the rear
    axle: their difference is b = 1.4227 m along the heading (vehicle type 2)."""
    assert VEHICLE_TYPE_2[2] == pytest.approx(B)
    for row in raw_rows("logs.csv"):
        x0, y0 = floats(row["x_positions_m"])[0], floats(row["y_positions_m"])[0]
        th = floats(row["theta_orientations_rad"])[0]
        assert x0 + B * math.cos(th) == pytest.approx(float(row["x_position_vehicle_m"]), abs=2e-3)
        assert y0 + B * math.sin(th) == pytest.approx(float(row["y_position_vehicle_m"]), abs=2e-3)


@pytest.mark.parametrize(
    "edit, field, text",
    [
        (
            lambda h, r: (h.replace("velocities_mps", "speeds"), r),
            "velocities_mps",
            "a column of the Frenetix log layout",
        ),
        (lambda h, r: (h, [r[0].replace(";0.1;", ";abc;", 1)]), "dt", "a number"),
        (
            lambda h, r: (h, [r[0].replace("2.85729e+01,", "2.85729e+01,x,", 1)]),
            "x_positions_m",
            "comma-separated numbers",
        ),
        (lambda h, r: (h, [r[0].replace("2.85729e+01,", "", 1)]), "line 2", "arrays of one length"),
        (lambda h, r: (h, [r[4]]), "trajectories.csv", "at least one candidate row"),
        (
            lambda h, r: (h, [r[0].replace("2.85729e+01,", "nan,", 1)]),
            "x_positions_m",
            "finite comma-separated numbers",
        ),
        (lambda h, r: (h, [r[0].replace(";0.1;", ";0;", 1)]), "dt", "a time step > 0"),
        (lambda h, r: (h, [r[0].replace(";0.1;", ";inf;", 1)]), "dt", "a finite number"),
        (lambda h, r: (h, ["1.5" + r[0][1:]]), "time_step", "an integer"),
        (
            lambda h, r: (h, [";".join(r[0].split(";")[:8])]),
            "theta_orientations_rad",
            "fewer cells",
        ),
    ],
)
def test_bad_logs(tmp_path, edit, field, text):
    lines = (DATA / "trajectories.csv").read_text().splitlines()
    header, rows = edit(lines[0], lines[1:])
    if text == "at least one candidate row":
        rows = []
    bad = tmp_path / "trajectories.csv"
    bad.write_text("\n".join([header, *rows]) + "\n")
    with pytest.raises(InputError) as err:
        read_planner_log(bad)
    assert field in err.value.field and text in str(err.value)


EXTRA = 'needs the commonroad extra (pip install "jaxreasons[commonroad]")'


def road_scenario(dt=0.1):
    """A straight two-lane road under the logged positions (the own lane y in [-3, 0.5]), a
    cyclist 8 m ahead of the vehicle's logged start on the same line, riding at 5 m/s."""
    pytest.importorskip("commonroad", reason=EXTRA)
    from commonroad.common.common_lanelet import LaneletType, LineMarking
    from commonroad.scenario.lanelet import Lanelet
    from commonroad.scenario.obstacle import ObstacleType
    from commonroad.scenario.scenario import Scenario, ScenarioID
    from test_adapter_commonroad import add_mover

    sc = Scenario(dt, ScenarioID(map_name="PlannerLog"))
    xs = np.linspace(0.0, 250.0, 26)
    f = lambda yy: np.column_stack([xs, 0 * xs + yy])  # noqa: E731
    kind = {LaneletType.URBAN}
    sc.add_objects(
        Lanelet(
            f(0.5),
            f(-1.25),
            f(-3.0),
            1,
            adjacent_left=2,
            adjacent_left_same_direction=True,
            line_marking_left_vertices=LineMarking.DASHED,
            line_marking_right_vertices=LineMarking.SOLID,
            lanelet_type=kind,
        )
    )
    sc.add_objects(
        Lanelet(
            f(4.0),
            f(2.25),
            f(0.5),
            2,
            adjacent_right=1,
            adjacent_right_same_direction=True,
            line_marking_left_vertices=LineMarking.SOLID,
            line_marking_right_vertices=LineMarking.DASHED,
            lanelet_type=kind,
        )
    )
    t = np.arange(60) * dt
    x0 = float(raw_rows("logs.csv")[0]["x_position_vehicle_m"]) + 8.0
    add_mover(
        sc, 50, ObstacleType.BICYCLE, (1.8, 0.6), 0, x0 + 5 * t, 0 * t - 1.15, 0 * t, 0 * t + 5
    )
    return sc, x0


def test_one_scene_per_step_with_the_observed_choice():
    sc, cyc_x0 = road_scenario()
    log = read_planner_log(DATA / "trajectories.csv")
    scenes = planner_scenes(sc, None, log)
    assert sorted(scenes) == [0, 1]
    rows = raw_rows()
    executed = raw_rows("logs.csv")
    for k, scene in scenes.items():
        assert scene["format"] == 2 and scene["dt"] == pytest.approx(0.1)
        assert scene["observed"] == "traj0"  # the optimum, cost equal to logs.csv's
        cost = scene["candidates"]["traj0"]["metadata"]["cost"]["cumulative_weighted"]
        assert cost == float(executed[k]["costs_cumulative_weighted"])
        ox, oy = scene["metadata"]["origin"]
        mine = [r for r in rows if r["time_step"] == str(k) and r["feasible"] == "True"]
        assert len(scene["candidates"]) == len(mine)
        for r in mine:
            c = scene["candidates"]["traj" + r["trajectory_number"]]
            th = floats(r["theta_orientations_rad"])
            np.testing.assert_allclose(
                np.array(c["x"]) + ox, floats(r["x_positions_m"]) + B * np.cos(th), atol=1e-9
            )
            np.testing.assert_allclose(
                np.array(c["y"]) + oy, floats(r["y_positions_m"]) + B * np.sin(th), atol=1e-9
            )
            np.testing.assert_array_equal(c["heading"], th)
            np.testing.assert_array_equal(c["v"], floats(r["velocities_mps"]))
        assert scene["ego"] == {"length": 4.508, "width": 1.61, "reference": "centre"}
        cyc = scene["entities"]["cyclist_50"]
        assert cyc["x"][0] + ox == pytest.approx(cyc_x0 + 5 * 0.1 * k)
        assert len(cyc["x"]) == 31
    # history: step 1 has logs.csv's step 0 (the cyclist 8 m ahead: within d_th and d_driver)
    assert scenes[0]["initial"] == {"t_elapsed": 0.0, "t_follow": {"cyclist_50": 0.0}}
    assert scenes[1]["initial"]["t_follow"]["cyclist_50"] == pytest.approx(0.1)
    assert scenes[1]["initial"]["t_elapsed"] == pytest.approx(0.1)
    kinds = [ln["kind"] for ln in scenes[0]["road"]["lines"]]
    assert kinds == ["road_edge", "lane_line", "road_edge"]


def test_executed_trajectory_must_match(tmp_path):
    for name in ("trajectories.csv", "logs.csv"):
        (tmp_path / name).write_text((DATA / name).read_text())
    text = (tmp_path / "logs.csv").read_text().replace("28.572949260282595,", "29.6,", 1)
    (tmp_path / "logs.csv").write_text(text)
    sc, _ = road_scenario()
    log = read_planner_log(tmp_path / "trajectories.csv")
    with pytest.raises(InputError, match="within 0.05 m of a feasible candidate") as err:
        planner_scenes(sc, None, log, steps=[0])
    assert err.value.field == "logs.csv step 0"
    assert planner_scenes(sc, None, log, steps=[1])[1]["observed"] == "traj0"


def test_without_logs_csv_there_is_no_observed_choice(tmp_path):
    (tmp_path / "trajectories.csv").write_text((DATA / "trajectories.csv").read_text())
    sc, _ = road_scenario()
    scene = planner_scenes(sc, None, read_planner_log(tmp_path / "trajectories.csv"), steps=[1])[1]
    assert "observed" not in scene and scene["initial"]["t_elapsed"] == 0.0


def test_step_and_dt_errors(tmp_path):
    sc, _ = road_scenario()
    log = read_planner_log(DATA / "trajectories.csv")
    with pytest.raises(InputError, match="a time step of the planner log") as err:
        planner_scenes(sc, None, log, steps=[7])
    assert err.value.field == "--step"
    log.steps[0].dt = 0.2
    with pytest.raises(InputError, match="the scenario's time step 0.1 s") as err:
        planner_scenes(sc, None, log, steps=[0])


def test_cli_every_step_into_a_folder(tmp_path, capsys):
    sc, _ = road_scenario()
    from test_adapter_commonroad import write

    xml = write(sc, tmp_path / "road.xml")
    out = tmp_path / "steps"
    rc = main(
        [
            "convert",
            "commonroad",
            str(xml),
            "--planner-log",
            str(DATA / "trajectories.csv"),
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["step_0000.json", "step_0001.json"]
    assert "2 scenes (steps 0 to 1)" in capsys.readouterr().out
    scene = json.loads((out / "step_0001.json").read_text())
    assert scene["observed"] == "traj0" and scene["metadata"]["planner_step"] == 1
    one = tmp_path / "one.json"
    assert (
        main(
            [
                "convert",
                "commonroad",
                str(xml),
                "--planner-log",
                str(DATA / "trajectories.csv"),
                "--step",
                "1",
                "--out",
                str(one),
            ]
        )
        == 0
    )
    assert json.loads(one.read_text()) == scene
    assert main(["evaluate", str(one), "--json"]) == 0
    report = json.loads(capsys.readouterr().out.split("\n", 1)[1])
    assert set(report["candidates"]) == {"traj0", "traj1", "traj2", "traj3"}


def test_cli_step_errors(tmp_path, capsys):
    sc, _ = road_scenario()
    from test_adapter_commonroad import write

    xml = write(sc, tmp_path / "road.xml")
    rc = main(
        [
            "convert",
            "commonroad",
            str(xml),
            "--planner-log",
            str(DATA / "trajectories.csv"),
            "--step",
            "9",
            "--out",
            str(tmp_path / "o.json"),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--step: expected a time step" in err
    rc = main(
        [
            "convert",
            "commonroad",
            str(xml),
            "--planner-log",
            str(DATA / "trajectories.csv"),
            "--ego",
            "1",
            "--out",
            str(tmp_path / "o.json"),
        ]
    )
    assert rc == 2 and "either --planner-log or --ego/--at" in capsys.readouterr().err


def test_executed_trajectory_of_unequal_x_and_y_is_refused(tmp_path):
    (tmp_path / "trajectories.csv").write_text((DATA / "trajectories.csv").read_text())
    header, *rows = (DATA / "logs.csv").read_text().splitlines()
    cells = rows[1].split(";")
    column = header.split(";").index("y_positions_m")
    cells[column] = ",".join(cells[column].split(",")[:-3])
    rows[1] = ";".join(cells)
    (tmp_path / "logs.csv").write_text("\n".join([header, *rows]) + "\n")
    with pytest.raises(InputError) as err:
        read_planner_log(tmp_path / "trajectories.csv")
    assert err.value.field == "logs.csv line 3: y_positions_m", err.value.field
    assert "like x_positions_m" in str(err.value)
