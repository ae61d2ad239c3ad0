"""Converted planner steps get default agents that tell their candidates apart, and a reason
that is the same for every candidate is reported (API warning, one CLI line)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons.cli import main
from jaxreasons.engine._evaluate import UninformativeReasonWarning

pytest.importorskip(
    "commonroad", reason='needs the commonroad extra (pip install "jaxreasons[commonroad]")'
)


def _planner_step(speed_limit):
    from commonroad.scenario.traffic_sign import (
        TrafficSign,
        TrafficSignElement,
        TrafficSignIDZamunda,
    )
    from test_adapter_planner_log import DATA, road_scenario

    from jaxreasons.adapters.planner_log import planner_scenes, read_planner_log

    sc, _ = road_scenario()
    if speed_limit is not None:
        element = TrafficSignElement(TrafficSignIDZamunda.MAX_SPEED, [str(speed_limit)])
        sc.add_objects(TrafficSign(500, [element], {1}, np.array([0.0, -1.25])), {1})
    log = read_planner_log(DATA / "trajectories.csv")
    return sc, planner_scenes(sc, None, log, steps=[1])[1]


def _reasons(scene):
    return {a["name"]: [r["reason"] for r in a["reasons"]] for a in scene["agents"]}


def test_planner_step_gets_progress_and_gap_safety():
    _, scene = _planner_step(30.0)  # above the logged speeds: progress < 1
    assert _reasons(scene) == {
        "policymaker": ["lane_compliance"],
        "driver": ["progress"],
        "cyclist": ["safety_comfort"],
    }
    assert scene["agents"][2]["reasons"][0]["distance"] == "gap"
    assert "shorter than t_driver 8 s" in scene["metadata"]["default_agents"]
    # the driver's column varies over the candidates now; with the paper's agents it does not
    scenario = jr.io.scenario_from_dict(scene)
    result = jr.evaluate(scenario)
    driver = np.asarray(result.reason_values)[:, result.reason_names.index("progress")]
    assert np.ptp(driver) > 0
    paper = {k: v for k, v in scene.items() if k != "agents"}
    with pytest.warns(UninformativeReasonWarning, match=r"time_efficiency \(agent driver\) is 1"):
        jr.evaluate(jr.io.scenario_from_dict(paper))


def test_without_a_speed_limit_the_driver_keeps_time_efficiency_and_says_so():
    _, scene = _planner_step(None)
    assert _reasons(scene)["driver"] == ["time_efficiency"]
    assert "no speed limit" in scene["metadata"]["default_agents"]


def test_cli_names_a_constant_reason_in_one_line(tmp_path, capsys):
    _, scene = _planner_step(None)
    path = tmp_path / "step.json"
    path.write_text(json.dumps(scene), encoding="utf-8")
    assert main(["evaluate", str(path), "--json"]) == 0
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    # no candidate crosses the line (lane_compliance) and no step is long enough for the
    # driver's counter to pass t_driver (time_efficiency)
    assert lines[0] == (
        "jaxreasons evaluate: warning: lane_compliance (agent policymaker) is 1, "
        "time_efficiency (agent driver) is 1 for every candidate: they carry no information "
        "about the choice"
    )
    json.loads(captured.out)


def test_constant_reasons_reference(example_path):
    """The check from its definition: a column equal for all candidates, two or more of them."""
    from jaxreasons.engine._evaluate import constant_reasons
    from jaxreasons.engine._reasons import flat_reasons

    scenario = jr.load_scenario(example_path)
    reasons, owner = flat_reasons(scenario.agents)
    values = np.array([[1.0, 0.5, 0.2], [1.0, 0.4, 0.2], [1.0, 0.3, 0.2]])
    got = constant_reasons(values, reasons, owner, scenario.agent_names)
    assert [g.split(" ")[0] for g in got] == [reasons[0].name, reasons[2].name]
    assert constant_reasons(values[:1], reasons, owner, scenario.agent_names) == []
