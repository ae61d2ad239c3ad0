"""Calibration: planted reason parameters and weights are recovered from synthetic choices."""

import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons import inverse

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64


def synthetic_scenes(seed, num, steps=20, k=4):
    """Straight road, a cyclist ahead in the own lane, candidates at random gaps, speeds and
    lateral offsets (some across the divider), random carried-over follow times."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps) * 0.2
    scenes = []
    for _ in range(num):
        cands = {}
        for a in range(k):
            gap, v, lat = rng.uniform(4, 16), rng.uniform(0.5, 6.0), rng.uniform(-2.0, 1.5)
            cands[f"T{a + 1}"] = {"x": (-gap + v * t).tolist(), "y": [lat] * steps}
        scenes.append(
            jr.make_scenario(
                dt=0.2,
                divider=[[-100.0, 0.0], [300.0, 0.0]],
                lane_width=3.5,
                candidates=cands,
                entities={"cyclist": {"x": (1.4 * t).tolist(), "y": [-2.6] * steps}},
                initial={"t_elapsed": rng.uniform(0, 10), "t_follow": rng.uniform(0, 8)},
            )
        )
    return scenes


def argmax_choices(scenes, params, w):
    """Exact choices: argmax of B(w) S_w (B > 0 is the same for all candidates)."""
    return [int(np.argmax(np.asarray(jr.agent_scores(s, params), np.float64) @ w)) for s in scenes]


W_TRUE = np.array([0.25, 0.25, 0.5])
FIT = dict(fit=("d_th",), num_starts=2, steps=150, learning_rate=0.05)


@pytest.fixture(scope="module")
def planted_data():
    scenes = synthetic_scenes(0, 48)
    # built here, under the module's x64, so the planted parameters share the scenes' dtype
    observed = argmax_choices(scenes, jr.Params.default(d_th=7.0), W_TRUE)
    return scenes, observed, inverse.calibrate(scenes, observed, **FIT)


def test_calibration_recovers_planted_threshold_and_weights(planted_data):
    scenes, observed, cal = planted_data
    assert len(set(observed)) >= 3  # the scenes are informative
    # stated tolerances: d_th within 0.75 m of the planted 7 m (start: 10 m), weights within
    # 0.06 (max abs), and the exact (temperature=None) evaluation reproduces >= 90% of choices
    assert abs(cal.params["d_th"] - 7.0) < 0.75
    assert np.abs(cal.weights - W_TRUE).max() < 0.06
    assert cal.accuracy >= 0.9
    assert cal.fitted == ("d_th",) and cal.fit_weights
    # the unfitted parameters stay at the start
    assert cal.params["k3"] == pytest.approx(0.2)
    # the reported accuracy is an exact re-evaluation (independent check here)
    fitted = jr.Params.default(**{k: v for k, v in cal.params.items()})
    again = argmax_choices(scenes, fitted, cal.weights)
    assert np.mean(np.asarray(again) == np.asarray(observed)) == pytest.approx(cal.accuracy)


def test_calibration_is_deterministic(planted_data):
    scenes, observed, cal = planted_data
    again = inverse.calibrate(scenes, observed, **FIT)
    assert again.params == cal.params
    np.testing.assert_array_equal(again.weights, cal.weights)


def test_calibration_bad_input():
    scenes = synthetic_scenes(2, 2)
    with pytest.raises(jr.InputError, match="non-empty list of scenarios"):
        inverse.calibrate([], [])
    with pytest.raises(jr.InputError, match="fit: expected parameter names"):
        inverse.calibrate(scenes, [0, 1], fit=("nope",))
    with pytest.raises(jr.InputError, match="observed\\[1\\]"):
        inverse.calibrate(scenes, [0, "T9"])
