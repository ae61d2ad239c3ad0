import copy
import json
import math

import numpy as np
import pytest
from _helpers import assert_close

import jaxreasons as jr
from jaxreasons import cli
from jaxreasons.io import scenario_from_dict, scenario_to_dict


def small():
    return {
        "dt": 0.1,
        "road": {"divider": [[0, 0], [100, 0]], "lane_width": 3.5},
        "ego": {"length": 4.5, "width": 2.0},
        "candidates": {
            "A": {"x": [0, 1, 2], "y": [-1.75, -1.5, -1.0]},
            "B": {"x": [0, 1, 2], "y": [-1.75, -1.75, -1.75], "heading": [0, 0, 0]},
        },
        "entities": {"cyclist": {"x": [8, 8.2, 8.4], "y": [-2.8, -2.8, -2.8]}},
        "initial": {"t_elapsed": 1.0, "t_follow": 0.5},
        "parameters": {"d_th": 9.0},
        "weights": {"policymaker": 0.2, "driver": 0.5, "cyclist": 0.3},
    }


def changed(path, value):
    data = copy.deepcopy(small())
    *parents, last = path
    target = data
    for key in parents:
        target = target[key]
    if value is KeyError:
        del target[last]
    else:
        target[last] = value
    return data


BAD = [
    (("dt",), 0.0, "dt: expected a number > 0"),
    (("dt",), -0.1, "dt: expected a number > 0"),
    (("dt",), "fast", "dt: expected a number"),
    (("candidates", "A", "x"), [0, float("nan"), 2], "candidates.A.x: expected finite"),
    (("candidates", "A", "y"), [0, float("inf"), 2], "candidates.A.y: expected finite"),
    (("candidates", "A", "x"), [0, [1, 2], 2], "candidates.A.x: expected a 1-d array"),
    (("candidates", "B", "x"), [0, 1], "candidates.B.x: expected 3 values"),
    (("entities", "cyclist", "y"), [0, 1, 2, 3], "entities.cyclist.y: expected 3 values"),
    (("candidates",), {}, "candidates: expected at least one"),
    (("entities",), {}, "entities: expected at least one"),
    (("weights", "driver"), -0.5, "weights.driver: expected a weight >= 0"),
    (("weights", "driver"), 0.6, "weights: expected weights summing to 1"),
    (("weights", "pedestrian"), 0.0, "weights.pedestrian: expected an agent name"),
    (("parameters", "k9"), 0.2, "parameters.k9: expected one of"),
    (("parameters", "d_th"), float("nan"), "parameters.d_th: expected a finite number"),
    (("road", "lane_width"), 0, "road.lane_width: expected a number > 0"),
    (("road", "divider"), [[0, 0]], "road.divider: expected at least 2 values"),
    (("initial", "t_follow"), -1, "initial.t_follow: expected a number >= 0"),
    (("candidates", "A", "speed"), [1, 2, 3], "candidates.A.speed: expected only x, y"),
    (("road",), KeyError, "road: expected a value"),
    (("colour",), "red", "colour: expected one of the keys"),
]


@pytest.mark.parametrize(
    "path, value, message", BAD, ids=[m.split(":")[0] + str(i) for i, (_, _, m) in enumerate(BAD)]
)
def test_bad_scenarios_name_the_field(path, value, message):
    with pytest.raises(jr.InputError) as info:
        scenario_from_dict(changed(path, value))
    assert str(info.value).startswith(message)
    assert "\n" not in str(info.value)


def test_round_trip_through_a_file(tmp_path):
    s = scenario_from_dict(small())
    path = jr.save_scenario(s, tmp_path / "s.json")
    again = jr.load_scenario(path)
    assert again.candidate_names == ("A", "B")
    assert_close(again.candidates.heading, s.candidates.heading, np.float32)
    assert_close(jr.agent_scores(again), jr.agent_scores(s), np.float32)
    assert scenario_to_dict(again)["parameters"]["d_th"] == 9.0
    assert list(tmp_path.iterdir()) == [path]


def test_heading_is_derived_from_the_path_when_absent():
    s = scenario_from_dict(small())
    assert_close(
        s.candidates.heading[0],
        [math.atan2(0.25, 1), math.atan2(0.5, 1), math.atan2(0.5, 1)],
        np.float32,
    )


def test_evaluate_report_structure_and_weights():
    s = scenario_from_dict(small())
    report = jr.evaluate(s).to_dict()
    json.dumps(report)
    assert set(report["candidates"]) == {"A", "B"}
    for entry in report["candidates"].values():
        assert {"policymaker", "driver", "cyclist", "score"} <= set(entry)
    assert report["selected"] in {"A", "B"}
    assert_close(report["weights"]["driver"], 0.5, np.float32)


def test_cli_evaluate_example_json(example_path, capsys):
    # In-process; tests/test_float32_mode.py runs the same command through the console script.
    capsys.readouterr()
    assert cli.main(["evaluate", str(example_path), "--weights", "0.2,0.6,0.2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    s = jr.load_scenario(example_path)
    expected = jr.evaluate(s, [0.2, 0.6, 0.2])
    assert report["selected"] == expected.selected_name
    assert_close(report["balance"], 0.6 * (1 - np.sqrt(24) / 15), np.float32)
    for k, name in enumerate(s.candidate_names):
        assert_close(report["candidates"][name]["score"], expected.scores[k], np.float32)


@pytest.mark.parametrize(
    "content, message",
    [
        ("{not json", "expected valid JSON"),
        ('{"dt": 0.1}', "road: expected a value"),
        (json.dumps(changed(("dt",), -1)), "dt: expected a number > 0"),
    ],
)
def test_cli_bad_files_exit_2_without_traceback_or_output(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    out_file = tmp_path / "report.json"
    code = cli.main(["evaluate", str(bad), "--out", str(out_file)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out_file.exists()


def test_cli_missing_file_and_bad_weights(tmp_path, capsys):
    assert cli.main(["evaluate", str(tmp_path / "missing.json")]) == 2
    assert "file not found" in capsys.readouterr().err
    good = tmp_path / "good.json"
    good.write_text(json.dumps(small()))
    assert cli.main(["evaluate", str(good), "--weights", "0.5,0.5"]) == 2
    assert "--weights: expected 3 comma-separated weights" in capsys.readouterr().err
    assert cli.main(["evaluate", str(good), "--weights", "0.5,0.6,-0.1"]) == 2
    assert "weights.cyclist: expected a weight >= 0" in capsys.readouterr().err
    assert cli.main(["evaluate", str(good), "--weights", "driver=1,pilot=0,cyclist=0"]) == 2
    assert "weights.pilot: expected an agent name" in capsys.readouterr().err


def test_cli_writes_report_file_atomically(tmp_path, capsys):
    good = tmp_path / "good.json"
    good.write_text(json.dumps(small()))
    out_file = tmp_path / "report.json"
    assert cli.main(["evaluate", str(good), "--out", str(out_file)]) == 0
    assert json.loads(out_file.read_text())["selected"] in {"A", "B"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.json", "report.json"]
    assert "selected" in capsys.readouterr().out
