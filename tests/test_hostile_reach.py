"""Values that fit the compute dtype but whose squares would not: far coordinates and the
motion they imply are refused naming the field, or the scores stay finite in [0, 1]."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
from _hostile import refused

import jaxreasons as jr
from jaxreasons.engine._construct import _gradient_np
from jaxreasons.engine._motion import gradient as _gradient
from jaxreasons.io import scenario_from_dict


def _scene(name):
    return json.loads((resources.files("jaxreasons") / "data" / f"{name}.json").read_text())


def _reach(dtype):
    # Written out here rather than read from the package: a quarter of sqrt(max).
    return float(np.sqrt(np.finfo(dtype).max)) / 4.0


def _first_point(data):
    road = data["road"]
    return road["divider"][0] if "divider" in road else road["lines"][0]["points"][0]


def _teleported(data, group, name, key, step, offset):
    out = json.loads(json.dumps(data))
    out[group][name][key][step] += offset
    return out


@pytest.mark.parametrize("scene", ["example", "real_scene"])
@pytest.mark.parametrize("offset", [1e3, 1e17, 1e19, 1e30])
def test_a_candidate_teleport_is_refused_or_scores_finite(dtype, scene, offset):
    data = _scene(scene)
    name = list(data["candidates"])[0]
    moved = _teleported(data, "candidates", name, "y", 3, offset)
    far = abs(moved["candidates"][name]["y"][3] - _first_point(data)[1]) > 1.01 * _reach(dtype)
    try:
        result = jr.evaluate(scenario_from_dict(moved, dtype=dtype))
    except jr.InputError as err:
        assert str(err).startswith(f"candidates.{name}"), str(err)
        if far:
            assert f"candidates.{name}.y[3]" in str(err)
        return
    assert not far, "a coordinate beyond the reach was accepted"
    scores = np.asarray(result.scores, np.float64)
    assert np.all(np.isfinite(scores)) and np.all((scores >= 0) & (scores <= 1)), scores
    assert np.all(np.isfinite(np.asarray(result.agent_scores, np.float64)))


def _entity_teleport(offset):
    data = _scene("real_scene")
    name = next(k for k, e in data["entities"].items() if e["x"][3] is not None)
    return _teleported(data, "entities", name, "x", 3, offset), name


@pytest.mark.parametrize("offset", [1e20, 1e30])
def test_an_entity_teleport_beyond_the_reach_is_refused(dtype, offset):
    moved, name = _entity_teleport(offset)
    if offset < _reach(dtype):  # float64 holds it: the scene loads
        assert scenario_from_dict(moved, dtype=dtype).entities.x.dtype == dtype
        return
    with pytest.raises(jr.InputError) as err:
        scenario_from_dict(moved, dtype=dtype)
    assert str(err.value).startswith(f"entities.{name}.x[3]"), str(err.value)


def test_an_entity_teleport_within_the_reach_scores_finite():
    moved, _ = _entity_teleport(1e12)
    scores = np.asarray(jr.evaluate(scenario_from_dict(moved, dtype=np.float32)).scores)
    assert np.all(np.isfinite(scores)) and np.all((scores >= 0) & (scores <= 1)), scores


def test_a_tiny_time_step_is_refused_for_the_speed_it_implies():
    data = _scene("real_scene")
    data["dt"] = 1e-20
    with pytest.raises(jr.InputError) as err:
        scenario_from_dict(data, dtype=np.float32)
    assert "speed" in str(err.value) and "m/s at step" in str(err.value)
    assert str(err.value).startswith("candidates.")


def test_float64_asked_with_x64_off_is_checked_as_float32():
    import jax

    assert not jax.config.jax_enable_x64
    data = _teleported(_scene("real_scene"), "candidates", "follow", "y", 3, 1e20)
    with pytest.raises(jr.InputError, match=r"candidates\.follow\.y\[3\].*float32"):
        scenario_from_dict(data, dtype=np.float64)


def test_comfort_with_zero_weight_is_one_even_when_its_load_overflows(dtype):
    # Bounds of 1e-30 make every square of a moving path overflow the compute dtype.
    data = _scene("real_scene")
    data["agents"] = [
        {"name": "driver", "reasons": [{"reason": "comfort"}]},
        {"name": "other", "reasons": [{"reason": "lane_compliance"}]},
    ]
    data.pop("weights", None)
    data["parameters"] = {
        "k_comfort": 0.0,
        "a_accel_max": 1e-30,
        "a_brake_max": 1e-30,
        "a_lat_max": 1e-30,
        "jerk_max": 1e-30,
    }
    s = scenario_from_dict(data, dtype=dtype)
    assert np.array_equal(np.asarray(jr.agent_scores(s))[:, 0], np.ones(len(data["candidates"])))
    data["parameters"]["k_comfort"] = 0.5
    moving = np.asarray(jr.agent_scores(scenario_from_dict(data, dtype=dtype)))[:, 0]
    assert np.all(np.isfinite(moving)) and np.all((moving >= 0) & (moving < 1))


def test_the_host_gradient_is_the_kernels(dtype):
    rng = np.random.default_rng(3)
    for steps in (1, 2, 3, 17):
        f = rng.normal(size=(4, steps)).astype(dtype)
        want = np.asarray(_gradient(f, np.asarray(0.1, dtype)), np.float64)
        got = _gradient_np(f.astype(np.float64), 0.1)
        np.testing.assert_allclose(got, want, rtol=1e-5 if dtype == np.float32 else 1e-12, atol=0)


def test_cli_refuses_a_teleported_scene_in_one_line(tmp_path, capsys):
    path = tmp_path / "scene.json"
    moved = _teleported(_scene("real_scene"), "candidates", "stop", "x", 5, 1e25)
    path.write_text(json.dumps(moved))
    out = tmp_path / "report.json"
    refused(capsys, ["evaluate", path, "--out", out], "candidates.stop.x[5]", out)
