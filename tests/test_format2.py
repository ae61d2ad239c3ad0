"""Scenario format 2, re-centring, format 1 compatibility and the input checks of the new fields."""

import copy
import json
import math
import os
import subprocess
import sys
from importlib import resources
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import assert_close

import jaxreasons as jr
from jaxreasons.cli import main
from jaxreasons.io import scenario_from_dict

RECORDED = json.loads((Path(__file__).parent / "data" / "format1_recorded.json").read_text())
"""Per-step values, agent scores and scores of format-1 scenes, computed by the code at commit
c8e5a08 (before format 2 and re-centring), as float.hex strings."""


def _hex(values):
    return np.vectorize(float.fromhex)(np.asarray(values))


def _example():
    return json.loads((resources.files("jaxreasons") / "data" / "example.json").read_text())


def _real():
    return json.loads((resources.files("jaxreasons") / "data" / "real_scene.json").read_text())


def _bent():
    data = _example()
    data["road"]["divider"] = RECORDED["bent_divider"]
    for c in data["candidates"].values():
        c.pop("heading")
    return data


@pytest.mark.parametrize("scene", ["example", "bent"])
def test_format1_results_equal_the_recorded_ones(dtype, scene):
    data = _example() if scene == "example" else _bent()
    s = scenario_from_dict(data, dtype=dtype)
    rec = RECORDED[f"{scene}/{dtype.name}"]
    per_step = np.asarray(jr.per_step_values(s), np.float64)
    scores = np.asarray(jr.agent_scores(s), np.float64)
    if dtype == np.float64:
        assert np.array_equal(per_step, _hex(rec["per_step"]))
        # The per-step values are the format's: bit for bit. The temporal mean is since summed
        # as a running sum in step order (not the recorded reduction's order), so its last bits
        # move by at most the rounding of T additions.
        T = per_step.shape[-1]
        np.testing.assert_allclose(
            scores, _hex(rec["agent_scores"]), rtol=T * np.finfo(np.float64).eps, atol=0
        )
    else:
        assert_close(per_step, _hex(rec["per_step"]), dtype)
        assert_close(scores, _hex(rec["agent_scores"]), dtype)
    ev = jr.evaluate(s)
    assert ev.selected == rec["selected"]
    assert_close(ev.scores, _hex(rec["scores"]), dtype)


@pytest.mark.parametrize("shift", [(691000.0, 5627000.0), (-4.2e5, 3.3e6)])
def test_utm_sized_coordinates_score_like_the_origin(shift):
    data = _example()
    ox, oy = shift
    data["road"]["divider"] = [[x + ox, y + oy] for x, y in data["road"]["divider"]]
    for item in [*data["candidates"].values(), *data["entities"].values()]:
        item["x"] = [v + ox for v in item["x"]]
        item["y"] = [v + oy for v in item["y"]]
    s = scenario_from_dict(data, dtype=np.float32)
    assert s.candidates.x.dtype == np.float32
    got = np.asarray(jr.agent_scores(s), np.float64)
    want = _hex(RECORDED["example/float32"]["agent_scores"])
    assert np.max(np.abs(got - want)) < 1e-5


def _north_road(candidate, heading=None):
    t = len(candidate[0])
    traj = {"x": candidate[0], "y": candidate[1]}
    if heading is not None:
        traj["heading"] = heading
    return {
        "format": 2,
        "dt": 0.5,
        "road": {"lines": [{"kind": "no_passing", "points": [[0.0, -20.0], [0.0, 200.0]]}]},
        "candidates": {"stopped_then_north": traj},
        "entities": {
            "bike": {
                "type": "cyclist",
                "length": 1.8,
                "width": 0.6,
                "x": [2.8] * t,
                "y": [60.0 + i for i in range(t)],
            }
        },
    }


def test_stopped_candidate_takes_its_first_defined_heading_and_complies(dtype):
    # stands still for three steps, then drives north in the lane right of the line (x > 0)
    y = [0.0, 0.0, 0.0, 0.0, 3.0, 6.0, 9.0, 9.0, 12.0]
    s = scenario_from_dict(_north_road(([1.75] * len(y), y)), dtype=dtype)
    assert_close(s.candidates.heading[0], [math.pi / 2] * len(y), dtype)
    f = np.asarray(jr.per_step_values(s))[0, 0]
    assert_close(f, np.ones(len(y)), dtype)


def test_never_moving_candidate_without_heading_is_refused():
    with pytest.raises(jr.InputError) as err:
        scenario_from_dict(_north_road(([1.75] * 4, [0.0] * 4)))
    assert err.value.field == "candidates.stopped_then_north.heading"
    s = scenario_from_dict(_north_road(([1.75] * 4, [0.0] * 4), heading=[math.pi / 2] * 4))
    assert np.asarray(jr.per_step_values(s))[0, 0].min() == 1.0


def test_rear_axle_reference_moves_positions_to_the_centre(dtype):
    data = _north_road(([1.75] * 4, [0.0, 1.0, 2.0, 3.0]))
    data["ego"] = {"length": 4.5, "width": 1.8, "reference": "rear_axle", "rear_axle_offset": 1.3}
    s = scenario_from_dict(data, dtype=dtype)
    assert_close(s.candidates.y[0], [1.3, 2.3, 3.3, 4.3], dtype)
    assert_close(s.candidates.x[0], [1.75] * 4, dtype)


def test_real_scene_loads_and_exposes_observed():
    s = jr.load_scenario(resources.files("jaxreasons") / "data" / "real_scene.json")
    assert s.observed == "follow"
    assert s.agent_names == ("policymaker", "driver", "cyclists", "oncoming_driver")
    assert s.entities.types == ("cyclist", "cyclist", "vehicle")
    assert s.origin != (0.0, 0.0)
    ev = jr.evaluate(s)
    assert np.all(np.isfinite(np.asarray(ev.scores)))
    assert np.all((np.asarray(ev.agent_scores) >= 0) & (np.asarray(ev.agent_scores) <= 1))


def test_shipped_scenes_follow_the_schema():
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((resources.files("jaxreasons.io") / "scenario.schema.json").read_text())
    for data in (_example(), _real()):
        jsonschema.validate(data, schema)
    bad = _real()
    bad["road"]["lines"][0]["kind"] = "solid"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)


def test_format2_round_trip(tmp_path, dtype):
    s = scenario_from_dict(_real(), dtype=dtype)
    path = jr.save_scenario(s, tmp_path / "scene.json")
    again = jr.load_scenario(path, dtype=dtype)
    assert json.loads(Path(path).read_text())["format"] == 2
    assert again.observed == s.observed and again.origin == s.origin
    assert_close(jr.agent_scores(again), jr.agent_scores(s), dtype)


def test_format1_scene_is_saved_as_format1(tmp_path):
    s = scenario_from_dict(_example())
    path = jr.save_scenario(s, tmp_path / "scene.json")
    data = json.loads(Path(path).read_text())
    assert data["format"] == 1
    assert data["road"]["divider"] == _example()["road"]["divider"]


def test_invalid_steps_are_ignored(dtype):
    """An entity's positions at invalid steps do not matter (they may be null)."""
    a, b = _real(), _real()
    car_a, car_b = a["entities"]["car_oncoming"], b["entities"]["car_oncoming"]
    invalid = [i for i, ok in enumerate(car_a["valid"]) if not ok]
    assert invalid
    for i in invalid:
        car_b["x"][i], car_b["y"][i] = 0.0, 0.0
    sa, sb = scenario_from_dict(a, dtype=dtype), scenario_from_dict(b, dtype=dtype)
    assert np.array_equal(np.asarray(jr.agent_scores(sa)), np.asarray(jr.agent_scores(sb)))


def test_nan_is_never_selected():
    scores = jnp.asarray([0.2, jnp.nan, 0.5, jnp.nan], jnp.float32)
    assert int(jr.select(scores)) == 2


def _set(data, path, value):
    target = data
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value


_DELETE = object()
BAD = [
    (("road", "lines", 0, "kind"), "solid", "road.lines[0].kind"),
    (("road", "lines", 0, "points"), [[0, 0]], "road.lines[0].points"),
    (("road", "lines", 0, "points"), [[0, 0], [0, 0]], "road.lines[0].points"),
    (("road", "lines", 0, "road_on"), "left", "road.lines[0].road_on"),
    (("road", "lines", 2, "road_on"), "up", "road.lines[2].road_on"),
    (("road", "lines", 0, "colour"), "white", "road.lines[0].colour"),
    (("road", "speed_limit"), -3.0, "road.speed_limit"),
    (("road", "lane_width"), "wide", "road.lane_width"),
    (("ego", "reference"), "front", "ego.reference"),
    (("ego", "reference"), "rear_axle", "ego.rear_axle_offset"),
    (("ego", "rear_axle_offset"), 1.2, "ego.rear_axle_offset"),
    (("ego", "length"), 0, "ego.length"),
    (("candidates", "follow", "v"), [1.0, 2.0], "candidates.follow.v"),
    (("candidates", "follow", "a"), "fast", "candidates.follow.a"),
    (("candidates", "follow", "metadata"), [1, 2], "candidates.follow.metadata"),
    (("entities", "cyclist_1", "type"), "tram", "entities.cyclist_1.type"),
    (("entities", "cyclist_1", "length"), -1.8, "entities.cyclist_1.length"),
    (("entities", "cyclist_1", "width"), _DELETE, "entities.cyclist_1.width"),
    (("entities", "cyclist_1", "valid"), [1, 0], "entities.cyclist_1.valid"),
    (("entities", "car_oncoming", "valid", 0), True, "entities.car_oncoming.x[0]"),
    (("entities", "cyclist_1", "heading"), [0.0], "entities.cyclist_1.heading"),
    (("initial", "t_follow"), {"nobody": 1.0}, "initial.t_follow.nobody"),
    (("initial", "t_follow", "cyclist_1"), -1.0, "initial.t_follow.cyclist_1"),
    (("agents",), [], "agents"),
    (("agents", 0, "reasons", 0, "reason"), "happiness", "agents[0].reasons[0]"),
    (("agents", 0, "reasons", 0, "entities"), ["car_oncoming"], "agents[0].reasons[0].entities"),
    (
        ("agents", 2, "reasons", 0, "entities"),
        {"type": "pedestrian"},
        "agents[2].reasons[0].entities",
    ),
    (("agents", 2, "reasons", 0, "combine"), "sum", "agents[2].reasons[0].combine"),
    (
        ("agents", 2, "reasons", 0, "parameters"),
        {"d_th": -1},
        "agents[2].reasons[0].parameters.d_th",
    ),
    (("agents", 0, "alpha"), [0.5, 0.5], "agents[0].alpha"),
    (("agents", 1, "name"), "policymaker", "agents[1].name"),
    (("observed",), "teleport", "observed"),
    (("observed",), 3, "observed"),
    (("format",), True, "format"),
    (("format",), 3, "format"),
]


@pytest.mark.parametrize("path, value, field", BAD, ids=[b[2] + "=" + repr(b[1])[:12] for b in BAD])
def test_bad_format2_field_is_named(path, value, field):
    data = copy.deepcopy(_real())
    _set(data, path, value)
    with pytest.raises(jr.InputError) as err:
        scenario_from_dict(data)
    assert err.value.field.startswith(field), err.value.field


@pytest.mark.parametrize(
    "path, value, field",
    [
        (("candidates", "follow", "x", 3), 1e39, "candidates.follow.x[3]"),
        (("entities", "cyclist_1", "y", 2), -1e39, "entities.cyclist_1.y[2]"),
        (("dt",), 1e300, "dt"),
        (("parameters",), {"k3": 1e300}, "parameters.k3"),
        (("ego", "length"), 1e300, "ego.length"),
        (("road", "speed_limit"), 1e300, "road.speed_limit"),
    ],
)
def test_values_the_compute_dtype_cannot_hold_are_refused(path, value, field):
    data = copy.deepcopy(_real())
    _set(data, path, value)
    with pytest.raises(jr.InputError) as err:
        scenario_from_dict(data, dtype=np.float32)
    assert err.value.field.startswith(field), err.value.field


CLI_BAD = BAD[::3] + [(("dt",), 1e300, "dt")]


@pytest.mark.parametrize(
    "path, value, field", CLI_BAD, ids=[b[2] for b in BAD[::3]] + ["dt-overflow"]
)
def test_cli_refuses_bad_format2_files_in_one_line(tmp_path, capsys, path, value, field):
    """In-process, x64 off (a user's float32): exit 2, one line naming the field, no output."""
    data = copy.deepcopy(_real())
    _set(data, path, value)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    capsys.readouterr()
    code = main(["evaluate", str(bad)])
    out = capsys.readouterr()
    assert code == 2, out.err
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.err
    assert field in lines[0]
    assert out.out == ""


@pytest.mark.slow
def test_entry_point_refuses_a_bad_format2_file_in_one_line(tmp_path):
    """The same refusal through ``python -m jaxreasons.cli`` in a fresh float32 process."""
    data = copy.deepcopy(_real())
    _set(data, ("dt",), 1e300)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    out = subprocess.run(
        [sys.executable, "-m", "jaxreasons.cli", "evaluate", str(bad)],
        capture_output=True,
        text=True,
        env={**os.environ, "JAX_ENABLE_X64": "0"},
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert "dt" in lines[0]
    assert out.stdout == ""
