"""Candidate trajectories read as ``(K, T)`` columns at once.

:func:`jaxreasons.make_scenario` checks each candidate on its own so that an error names the
candidate and the field; for hundreds of candidates that loop costs several times the
evaluation. :func:`candidate_columns` reads an ordinary set of candidates (every trajectory
an object with the same keys, each a list of JSON numbers of one length, all finite) with one
array per key, and answers ``None`` for anything else, where the per-candidate loop then runs
and names what is wrong. Both give the same arrays, bit for bit (tests/test_loading.py).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from jaxreasons.engine._paths import MIN_STEP

_NUMBER_TYPES = {float, int}


class CandidateColumns(Mapping[str, Mapping[str, Any]]):
    """Candidates held as ``(K, T)`` float64 ``arrays`` by key (``x``, ``y`` and any of
    ``heading``, ``v``, ``a``) with their ``names``: a packed collection's scene.

    As a mapping it is a scene file's ``candidates`` object (``{name: {key: list}}``, each
    trajectory built on access), so every reader takes it; :func:`candidate_columns` and
    the batch builder take the arrays as they are. ``window``: the road's search window
    sized when the collection was packed (a hint; ``None`` where there is none)."""

    __slots__ = ("_index", "arrays", "names", "window")

    def __init__(
        self, names: tuple[str, ...], arrays: dict[str, np.ndarray], window: int | None = None
    ):
        self.names = names
        self.arrays = arrays
        self.window = window
        self._index = {name: k for k, name in enumerate(names)}

    def __getitem__(self, name: str) -> dict[str, list]:
        k = self._index[name]
        return {key: values[k].tolist() for key, values in self.arrays.items()}

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Mapping):
            return NotImplemented
        return len(other) == len(self) and all(
            name in other and other[name] == self[name] for name in self.names
        )

    __hash__ = None  # type: ignore[assignment]

    def to_json(self) -> dict[str, dict[str, list]]:
        """The plain ``{name: {key: list}}`` object."""
        return {name: self[name] for name in self.names}


def column_arrays(candidates: Any) -> dict[str, np.ndarray] | None:
    """The finite ``(K, T)`` arrays of :class:`CandidateColumns` (``None`` for any other
    value, or where a value is not finite: the per-candidate path names it)."""
    if not isinstance(candidates, CandidateColumns) or not candidates.names:
        return None
    arrays = candidates.arrays
    if not {"x", "y"} <= set(arrays) or len({a.shape for a in arrays.values()}) != 1:
        return None
    if not all(np.all(np.isfinite(a)) for a in arrays.values()):
        return None
    return arrays


_KEYS = frozenset({"x", "y", "heading", "v", "a"})


def rows(trajectories: list[Any], key: str) -> np.ndarray | None:
    """The ``(K, T)`` float64 array of ``key`` over all trajectories, or ``None`` unless
    every entry is a list of JSON numbers (no bools), all of one non-zero length, all finite."""
    values = [t[key] for t in trajectories]
    if not all(type(r) is list for r in values) or len(set(map(len, values))) != 1:
        return None
    if not values[0] or not set(map(type, itertools.chain.from_iterable(values))) <= _NUMBER_TYPES:
        return None
    out = np.array(values, np.float64)
    return out if np.all(np.isfinite(out)) else None


def headings(x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """:func:`jaxreasons.engine._paths.heading_from_path` of every row at once (``None``
    where a path never moves: the per-candidate path names that error)."""
    if x.shape[1] < 2:
        return None
    dx, dy = np.diff(x, axis=1), np.diff(y, axis=1)
    moving = np.hypot(dx, dy) > MIN_STEP
    if not np.all(moving.any(axis=1)):
        return None
    angle = np.arctan2(dy, dx)
    steps = np.arange(dx.shape[1])
    # the last moving step at or before each step; before the first motion, the first one
    last = np.maximum.accumulate(np.where(moving, steps, -1), axis=1)
    last = np.where(last < 0, np.argmax(moving, axis=1)[:, None], last)
    h = np.take_along_axis(angle, last, axis=1)
    return np.concatenate([h, h[:, -1:]], axis=1)


def candidate_columns(candidates: Any, reference: str, offset: float) -> dict[str, Any] | None:
    """``{"x", "y", "heading", "v", "a"}`` as ``(K, T)`` float64 arrays (``v``, ``a``:
    ``None`` when absent), what ``make_scenario``'s per-candidate loop gives, or ``None``
    where the candidates are not ordinary (see the module's docstring)."""
    packed = column_arrays(candidates)
    if packed is not None:
        arrays = dict(packed)
    else:
        if not isinstance(candidates, Mapping) or not candidates:
            return None
        trajectories = list(candidates.values())
        if not all(type(t) is dict for t in trajectories):
            return None
        keys = {frozenset(t) for t in trajectories}
        key = next(iter(keys))
        if len(keys) != 1 or not {"x", "y"} <= key <= _KEYS:
            return None
        arrays = {}
        for name in key:
            found = rows(trajectories, name)
            if found is None:
                return None
            arrays[name] = found
        if len({a.shape for a in arrays.values()}) != 1:
            return None
    x, y = arrays["x"], arrays["y"]
    h = arrays["heading"] if "heading" in arrays else headings(x, y)
    if h is None:
        return None
    if reference == "rear_axle":
        x, y = x + offset * np.cos(h), y + offset * np.sin(h)
    return {"x": x, "y": y, "heading": h, "v": arrays.get("v"), "a": arrays.get("a")}
