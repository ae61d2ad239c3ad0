"""Property: a random mutation of the example scenario either loads and evaluates to finite
scores in [0, 1], or is refused with InputError (never another exception, never NaN)."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
from _hostile import garbled
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxreasons as jr

EXAMPLE = json.loads(
    (resources.files("jaxreasons") / "data" / "example.json").read_text(encoding="utf-8")
)
REAL = json.loads(
    (resources.files("jaxreasons") / "data" / "real_scene.json").read_text(encoding="utf-8")
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, (*prefix, i))


PATHS = {id(EXAMPLE): [p for p in _paths(EXAMPLE) if p], id(REAL): [p for p in _paths(REAL) if p]}

values = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e39, -1e39, 1e300, 3.5e38, 0.5, 12.5]),
    st.text(max_size=4),
    st.sampled_from(["12.5", "NaN", "1e400", ""]),
    st.lists(st.floats(-100, 100), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(0, 3), max_size=2),
)


def _get(data, path):
    for key in path:
        data = data[key]
    return data


@st.composite
def mutations(draw, base=EXAMPLE):
    data = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS[id(base)]))
        try:
            parent = _get(data, path[:-1])
            parent[path[-1]]
        except (KeyError, IndexError, TypeError):
            continue
        kind = draw(st.sampled_from(["replace", "scale", "delete", "add"]))
        if kind == "replace":
            parent[path[-1]] = draw(values)
        elif (
            kind == "scale"
            and isinstance(parent[path[-1]], int | float)
            and not isinstance(parent[path[-1]], bool)
        ):
            parent[path[-1]] = parent[path[-1]] * draw(
                st.sampled_from([-1.0, 0.0, 1e-30, 1e30, 1e39, 2.0])
            )
        elif kind == "delete":
            del parent[path[-1]]
        elif kind == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=4))] = draw(values)
    return json.dumps(data, allow_nan=True)


@settings(
    max_examples=50,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(text=mutations())
def test_mutated_example_loads_or_is_refused(tmp_path, text):
    _loads_or_is_refused(tmp_path, text)


@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(text=mutations(base=REAL))
def test_mutated_real_scene_loads_or_is_refused(tmp_path, text):
    _loads_or_is_refused(tmp_path, text)


def _loads_or_is_refused(tmp_path, text):
    path = tmp_path / "mutated.json"
    path.write_text(text, encoding="utf-8")
    try:
        scenario = jr.load_scenario(path)
        result = jr.evaluate(scenario)
    except jr.InputError as err:
        assert garbled(str(err)) is None, str(err)
        return
    for array in (result.scores, result.agent_scores, result.weighted):
        a = np.asarray(array, np.float64)
        assert np.all(np.isfinite(a)) and np.all((a >= 0) & (a <= 1)), a
    assert math.isfinite(float(np.asarray(result.scores)[result.selected]))
