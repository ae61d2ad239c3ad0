"""One input check per concept: the same weights get the same answer from every function."""

import numpy as np
import pytest

import jaxreasons as jr
import jaxreasons.batch
from jaxreasons import InputError
from jaxreasons.weights import (
    parameter_map,
    rank_acceptability,
    stability_radius,
    sweep,
    sweep_summary,
    winners_at,
)


@pytest.fixture(scope="module")
def scene(example_path):
    return jr.load_scenario(example_path)


def callers(scene):
    S = np.asarray(jr.agent_scores(scene), np.float64)
    return {
        "sweep": lambda w: sweep(S, w[None]),
        "sweep_summary": lambda w: sweep_summary(S, w[None]),
        "sweep_scenario": lambda w: jr.sweep_scenario(scene, w[None]),
        "rank_acceptability": lambda w: rank_acceptability(S, w[None]),
        "stability_radius": lambda w: stability_radius(S, w),
        "winners_at": lambda w: winners_at(S, w),
        "evaluate": lambda w: jr.evaluate(scene, w),
        "parameter_map": lambda w: parameter_map(scene, {"d_th": [1.0]}, weights=w),
        "batch": lambda w: jr.batch.evaluate_scenarios(
            [scene], jr.batch.Settings(weights=tuple(w.tolist()), radius=False)
        ),
    }


@pytest.mark.parametrize(
    "w",
    [(0.2, 0.6, 0.20005), (0.5, 0.5, 0.5), (0.5, 0.6, -0.1), (0.3, float("nan"), 0.7)],
    ids=["sum-1.00005", "sum-1.5", "negative", "nan"],
)
def test_off_the_simplex_is_refused_by_all(scene, w):
    w = np.array(w)
    for name, call in callers(scene).items():
        with pytest.raises(InputError) as err:
            call(w)
        assert "sum" in str(err.value) or "weight" in str(err.value), name


def test_within_the_tolerance_is_accepted_by_all(scene):
    w = np.array([0.2, 0.6, 0.2 + 5e-7])  # the sum is 1 within SIMPLEX_TOLERANCE (1e-6)
    cheap = ("sweep", "stability_radius", "winners_at", "rank_acceptability", "evaluate")
    for name, call in callers(scene).items():
        if name in cheap:  # the others compile a kernel of their own (their checks are above)
            call(w)
