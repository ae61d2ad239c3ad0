"""The online scoring call (jaxreasons.online_scorer): a template built once, then arrays only.

Reference: :func:`jaxreasons.evaluate` on the scene file of the same cycle (the template's
road, agents and settings with that cycle's candidates and road users), built the ordinary
way (:func:`jaxreasons.io.scenario_from_dict`); scores, agent scores and the selection must
be equal bit for bit, and the margin is checked against a sort of those scores.
"""

from __future__ import annotations

import numpy as np
import pytest

import jaxreasons as jr
from benchmarks.workloads._planner_step import planner_step_dict

K, T = 13, 12  # padded to 16 candidates


def _arrays(data):
    c = list(data["candidates"].values())
    cand = tuple(np.array([t[k] for t in c]) for k in ("x", "y", "heading", "v", "a"))
    ents = {}
    for key in ("x", "y", "heading"):
        ents[key] = np.array(
            [[0.0 if v is None else v for v in e[key]] for e in data["entities"].values()]
        )
    ents["valid"] = np.array([e["valid"] for e in data["entities"].values()])
    return cand, ents


@pytest.fixture(scope="module")
def cycles():
    template = planner_step_dict(seed=21, K=K, T=T, Q=5, vertices=40)
    later = planner_step_dict(seed=22, K=K, T=T, Q=5, vertices=40)
    later["road"], later["agents"] = template["road"], template["agents"]
    return template, later


@pytest.fixture(scope="module")
def scorer(cycles):
    return jr.online_scorer(jr.io.scenario_from_dict(cycles[0]))


def _same(result, expected, k=K):
    assert np.array_equal(result.scores, np.asarray(expected.scores))
    assert np.array_equal(result.agent_scores, np.asarray(expected.agent_scores))
    assert np.array_equal(result.weighted, np.asarray(expected.weighted))
    assert result.selected == expected.selected
    top = np.sort(np.asarray(expected.scores, np.float64))
    if k > 1:
        assert result.margin == top[-1] - top[-2]  # exact: two close float32 values


@pytest.mark.parametrize("cycle", [0, 1])
def test_online_equals_evaluate(cycles, scorer, cycle):
    data = cycles[cycle]
    (x, y, h, v, a), ents = _arrays(data)
    expected = jr.evaluate(jr.io.scenario_from_dict(data))
    _same(scorer(x, y, h, v, a, entities=ents), expected)


def test_weights_and_fewer_candidates(cycles, scorer):
    data = cycles[1]
    (x, y, h, v, a), ents = _arrays(data)
    w = [0.1, 0.2, 0.3, 0.4]
    expected = jr.evaluate(jr.io.scenario_from_dict(data), w)
    _same(scorer(x, y, h, v, a, entities=ents, weights=w), expected)
    few = dict(data, candidates=dict(list(data["candidates"].items())[:10]))  # still 16 rows
    expected = jr.evaluate(jr.io.scenario_from_dict(few), w)
    result = scorer(x[:10], y[:10], h[:10], v[:10], a[:10], entities=ents, weights=w)
    _same(result, expected, 10)
    assert result.scores.shape == (10,)


def test_template_entities_and_one_candidate(cycles, scorer):
    data = cycles[0]
    (x, y, h, v, a), _ = _arrays(data)
    one = dict(data, candidates=dict(list(data["candidates"].items())[3:4]))
    result = scorer(x[3:4], y[3:4], h[3:4], v[3:4], a[3:4])
    _same(result, jr.evaluate(jr.io.scenario_from_dict(one)), 1)
    assert result.margin == np.inf and result.selected == 0


def test_shapes_are_checked(scorer, cycles):
    (x, y, h, v, a), ents = _arrays(cycles[0])
    with pytest.raises(jr.InputError, match=r"^x: expected an array of shape \(K, 12\)"):
        scorer(x[:, :5], y, h, v, a)
    with pytest.raises(jr.InputError, match=r"^y: expected an array of shape \(13, 12\)"):
        scorer(x, y[:4], h, v, a)
    with pytest.raises(jr.InputError, match=r"^a: expected an array"):
        scorer(x, y, h, v)
    with pytest.raises(jr.InputError, match=r"^entities.x: expected an array of shape \(5, 12\)"):
        scorer(x, y, h, v, a, entities=dict(ents, x=ents["x"][:2]))
    with pytest.raises(jr.InputError, match=r"^weights"):
        scorer(x, y, h, v, a, weights=[0.5, 0.5])
    with pytest.raises(jr.InputError, match=r"^phi"):
        jr.online_scorer(scorer.template, phi="max")
