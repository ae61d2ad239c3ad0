"""Scenes of a collection built into scenarios quickly, with host (NumPy) leaves.

:func:`jaxreasons.io.scenario_from_dict` checks every candidate on its own and converts each
array on the device, which costs about a tenth of a second for a scene of hundreds of
candidates. Here the candidates of an ordinary scene (every trajectory the same keys, plain
JSON numbers, one length) are checked and converted as ``(K, T)`` arrays at once, and the
rest of the scene (road, road users, agents, settings) goes through ``scenario_from_dict``
with one candidate only (and no search window: it is sized on all the candidates). Anything
unusual, and every error, takes the full path, so a scene is refused with exactly the
message ``scenario_from_dict`` gives. The tests check that both paths give the same leaves,
bit for bit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import jax
import numpy as np

from jaxreasons.engine import Scenario
from jaxreasons.engine._columns import column_arrays, headings, rows
from jaxreasons.engine._construct import (
    DEFAULT_EGO_LENGTH,
    DEFAULT_EGO_WIDTH,
    _check_reach,
    host_build,
)
from jaxreasons.engine._paths import _LONG_LINE, polyline, search_window
from jaxreasons.io import scenario_from_dict

_NUMBER_TYPES = {float, int}
_KEYS = {1: frozenset({"x", "y", "heading"}), 2: frozenset({"x", "y", "heading", "v", "a"})}


def host(scenario: Scenario) -> Scenario:
    """``scenario`` with NumPy leaves (what the buckets pad and stack)."""
    return jax.tree_util.tree_map(np.asarray, scenario)


def _packed_window(candidates: Any, lines: list[np.ndarray]) -> int | None:
    """The window a packed collection sized for the scene, where it is one that
    :func:`search_window` can give for these lines (0, or a power of two that leaves some
    segments out); else ``None``. Any window gives the same answers (the kernel checks each
    and searches every segment where one is not proven); a stale one costs time only."""
    window = getattr(candidates, "window", None)
    if type(window) is not int:
        return None
    segments = max((ln.shape[0] - 1 for ln in lines), default=0)
    if window == 0 or (
        segments > _LONG_LINE and window & (window - 1) == 0 and 2 * window + 1 < segments
    ):
        return window
    return None


def _fast(data: Any, dtype: Any) -> Scenario | None:
    if not isinstance(data, Mapping):
        return None
    version = data.get("format", 1)
    candidates = data.get("candidates")
    if type(version) is not int or version not in _KEYS or not isinstance(candidates, Mapping):
        return None
    packed = column_arrays(candidates)
    if packed is not None:
        if len(candidates) < 2 or not set(packed) <= _KEYS[version]:
            return None
        arrays: dict[str, Any] = dict(packed)
    else:
        trajectories = list(candidates.values())
        if len(trajectories) < 2 or not all(type(t) is dict for t in trajectories):
            return None
        keys = {frozenset(t) for t in trajectories}
        key = next(iter(keys))
        if len(keys) != 1 or not {"x", "y"} <= key <= _KEYS[version]:
            return None
        found = {k: rows(trajectories, k) for k in key}
        arrays = {k: a for k, a in found.items() if a is not None}
        if len(arrays) != len(found) or len({a.shape for a in arrays.values()}) != 1:
            return None
    ego = data.get("ego", {})
    if not isinstance(ego, Mapping) or ego.get("reference", "centre") != "centre":
        return None
    observed = data.get("observed")
    if observed is not None and (type(observed) is not str or observed not in candidates):
        return None
    x, y = arrays["x"], arrays["y"]
    heading: Any = arrays["heading"] if "heading" in arrays else headings(x, y)
    if heading is None:
        return None
    road = data.get("road", {})
    lines = [polyline(line["points"], "") for line in road.get("lines", [])]
    divider = polyline(road["divider"], "") if "divider" in road else None
    if divider is not None:
        lines.append(divider)
    size = (
        float(ego.get("length", DEFAULT_EGO_LENGTH)),
        float(ego.get("width", DEFAULT_EGO_WIDTH)),
    )
    # The first candidate stands in for all (without road lines, its first point is the
    # origin); the road's search window is sized on all of them below.
    names = list(candidates)
    small = {k: v for k, v in data.items() if k != "observed"}
    small["candidates"] = {names[0]: candidates[names[0]]}
    with host_build():
        base = scenario_from_dict(small, dtype=dtype)
    ox, oy = base.origin
    cx, cy = x - ox, y - oy
    # every candidate's coordinates and kinematics within reach (raises: the full path names it)
    kinematics = {"heading": heading, "v": arrays.get("v"), "a": arrays.get("a")}
    groups = [("candidates.x", cx, tuple(names)), ("candidates.y", cy, tuple(names))]
    _check_reach(dtype, float(data["dt"]), groups, kinematics, tuple(names))
    # the window is sized in the re-centred frame, the divider's corners checked (as built)
    shift = np.array([ox, oy])
    others = [ln - shift for ln in (lines[:-1] if divider is not None else lines)]
    window = _packed_window(candidates, lines)
    if window is None:
        window = search_window(
            others, cx, cy, heading, *size, divider=None if divider is None else divider - shift
        )
    # the window is the road's only field that depends on the candidates
    base = dataclasses.replace(base, road=dataclasses.replace(base.road, window=window))
    limit = float(np.finfo(dtype).max)
    values = [cx, cy, heading, arrays.get("v"), arrays.get("a")]
    if any(v is not None and np.any(np.abs(v) > limit) for v in values):
        return None
    cast: list[Any] = [None if v is None else v.astype(dtype) for v in values]
    scenario = host(base)
    return dataclasses.replace(
        scenario,
        candidates=dataclasses.replace(
            scenario.candidates,
            x=cast[0],
            y=cast[1],
            heading=cast[2],
            names=tuple(candidates),
            v=cast[3],
            a=cast[4],
        ),
        observed=observed,
    )


def build(data: Any, source: str, dtype: Any) -> Scenario:
    """The scenario of a parsed scene, with NumPy leaves: what
    ``scenario_from_dict(data, source, dtype)`` gives (its errors too)."""
    dtype = np.dtype(dtype)
    try:
        fast = _fast(data, dtype)
    except Exception:  # noqa: BLE001 - the full path below names whatever is wrong
        fast = None
    if fast is not None:
        return fast
    return host(scenario_from_dict(data, source=source, dtype=dtype))
