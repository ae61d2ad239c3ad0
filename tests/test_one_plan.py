"""One evaluation plan: evaluate, agent_scores and sweep_scenario give the same bits."""

import numpy as np
import pytest

import jaxreasons as jr


@pytest.mark.parametrize("phi", ["mean", "min"])
def test_evaluate_and_agent_scores_same_bits(example_path, dtype, phi):
    scene = jr.load_scenario(example_path)
    ev = jr.evaluate(scene, phi=phi)
    direct = np.asarray(jr.agent_scores(scene, phi=phi))
    assert direct.dtype == dtype
    np.testing.assert_array_equal(np.asarray(ev.agent_scores), direct)
    # and F against the stored per-step values (an independent reduction, to round-off)
    f = np.asarray(ev.per_step, np.float64)
    if phi == "mean":
        np.testing.assert_allclose(ev.reason_values, f.mean(axis=-1), rtol=1e-5)
    elif phi == "min":
        np.testing.assert_array_equal(np.asarray(ev.reason_values, np.float64), f.min(axis=-1))


def test_sweep_scenario_and_sweep_of_agent_scores_same_bits(example_path, dtype):
    scene = jr.load_scenario(example_path)
    W = jr.simplex_grid(3, 12, dtype=dtype)
    one = jr.sweep_scenario(scene, W)
    two = jr.sweep(jr.agent_scores(scene), W)
    np.testing.assert_array_equal(np.asarray(one.winner), np.asarray(two.winner))
    np.testing.assert_array_equal(np.asarray(one.scores), np.asarray(two.scores))
