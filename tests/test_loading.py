"""Fast loading: the C decoder's JSON and the column reading of candidates give what the strict
reader and the per-candidate checks give, bit for bit, and the same one-line errors.

References: ``jaxreasons.io._json._parse_strict`` (the strict reader, floats parsed one by
one in Python) and ``make_scenario`` with the column path switched off (each candidate
checked on its own). Few shapes: the shipped scenes and small seeded planner steps.
"""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

import jaxreasons as jr
from benchmarks.workloads._planner_step import planner_step_dict
from jaxreasons.engine import _construct
from jaxreasons.io._json import _parse_strict, parse_json


def _same(a, b) -> None:
    leaves_a, tree_a = jax.tree_util.tree_flatten(a)
    leaves_b, tree_b = jax.tree_util.tree_flatten(b)
    assert tree_a == tree_b
    assert (a.observed, a.origin, a.road.window) == (b.observed, b.origin, b.road.window)
    for x, y in zip(leaves_a, leaves_b, strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)


def _per_candidate(monkeypatch, data, **kwargs):
    with monkeypatch.context() as m:
        m.setattr(_construct, "candidate_columns", lambda *args: None)
        return jr.io.scenario_from_dict(data, **kwargs)


@pytest.fixture(scope="module")
def scenes(example_path) -> dict[str, dict]:
    folder = example_path.parent
    out = {p.stem: json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))}
    out["planner_step"] = planner_step_dict(seed=3, K=40, T=12, Q=5, vertices=60)
    rear = planner_step_dict(seed=4, K=9, T=12, Q=2, vertices=30)
    rear["ego"] = {"length": 4.5, "width": 1.8, "reference": "rear_axle", "rear_axle_offset": 1.3}
    out["rear_axle"] = rear
    derived = planner_step_dict(seed=5, K=9, T=12, Q=2, vertices=30)
    for c in derived["candidates"].values():
        del c["heading"]
    out["derived_heading"] = derived
    return out


def test_parse_json_equals_strict_reader(scenes):
    for name, data in scenes.items():
        text = json.dumps(data)
        fast, strict = parse_json(text, name), _parse_strict(text, name)
        assert fast == strict
        assert json.dumps(fast) == json.dumps(strict)  # the same floats, the same key order


@pytest.mark.parametrize(
    "text",
    ['{"a": 1e400}', '{"a": [1, 2], "a": 3}', '{"a": NaN}', "[" * 70 + "]" * 70, "1e400", "{"],
)
def test_parse_json_errors_are_the_strict_readers(text):
    with pytest.raises(jr.InputError) as fast:
        parse_json(text, "f.json")
    with pytest.raises(jr.InputError) as strict:
        _parse_strict(text, "f.json")
    assert str(fast.value) == str(strict.value)


def test_columns_equal_per_candidate_checks(scenes, monkeypatch):
    for data in scenes.values():
        _same(jr.io.scenario_from_dict(data), _per_candidate(monkeypatch, data))


def _bad(scenes) -> list[dict]:
    base = scenes["planner_step"]
    cases = []
    for key, value in (("x", True), ("y", "1.0"), ("v", None), ("heading", [0.0])):
        data = json.loads(json.dumps(base))
        data["candidates"]["s0007"][key][5] = value
        cases.append(data)
    short = json.loads(json.dumps(base))
    short["candidates"]["s0011"]["a"].pop()
    cases.append(short)
    missing = json.loads(json.dumps(base))
    del missing["candidates"]["s0003"]["v"]
    cases.append(missing)
    still = json.loads(json.dumps(base))
    for c in still["candidates"].values():
        del c["heading"]
    still["candidates"]["s0002"]["x"] = [3.0] * 12
    still["candidates"]["s0002"]["y"] = [1.0] * 12
    cases.append(still)
    far = json.loads(json.dumps(base))
    far["candidates"]["s0005"]["x"][6] = 1e30
    cases.append(far)
    return cases


def test_bad_candidates_give_the_per_candidate_error(scenes, monkeypatch):
    for data in _bad(scenes):
        with pytest.raises(jr.InputError) as fast:
            jr.io.scenario_from_dict(data, source="f.json")
        with pytest.raises(jr.InputError) as slow:
            _per_candidate(monkeypatch, data, source="f.json")
        assert str(fast.value) == str(slow.value)
        assert "candidates.s00" in str(fast.value)
