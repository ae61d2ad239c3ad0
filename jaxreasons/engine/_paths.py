"""NumPy helpers of scenario construction (float64, before the cast to the compute dtype):
headings and speeds derived from paths, masked road-user positions, road lines, re-centring
and the nearest-segment search window."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError

MIN_STEP = 1e-9
"""A step shorter than this (m) has no direction."""


def heading_from_path(x: np.ndarray, y: np.ndarray, field: str) -> np.ndarray:
    """Heading along the path (rad): the direction of the step to the next sample, the last
    sample repeating the previous one.

    A step shorter than :data:`MIN_STEP` has no direction: it carries the last defined heading
    forward, and samples before the first motion take the first defined heading. A path that
    never moves has no heading: :class:`InputError` naming ``field``.
    """
    dx, dy = np.diff(x), np.diff(y)
    moving = np.hypot(dx, dy) > MIN_STEP
    if x.shape[0] > 1 and not moving.any() or x.shape[0] == 1:
        what = (
            "a heading (a road user that never moves, e.g. a stopped pedestrian, has no "
            "direction to derive, and its footprint's orientation is read by the reasons)"
            if field.startswith("entities.")
            else "a heading (the path never moves, so none can be derived)"
        )
        raise InputError(field, what, "nothing")
    heading = np.empty_like(x)
    current = float(np.arctan2(dy[moving][0], dx[moving][0]))
    for step in range(len(dx)):
        if moving[step]:
            current = float(np.arctan2(dy[step], dx[step]))
        heading[step] = current
    heading[-1] = heading[-2]
    return heading


def masked_series(value: Any, field: str, length: int, valid: np.ndarray) -> np.ndarray:
    """A per-step array whose entries at invalid steps are ignored (``null`` allowed there);
    they are replaced by the nearest valid value (placeholders no reason reads)."""
    if isinstance(value, list | tuple):
        if len(value) != length:
            raise InputError(
                field,
                f"{length} values (the same length as every other trajectory)",
                f"{len(value)}",
            )
        for i, v in enumerate(value):
            if v is None and valid[i]:
                raise InputError(
                    f"{field}[{i}]", "a number (the entity is valid at this step)", "null"
                )
        filled = [0.0 if v is None else v for v in value]
        out = check.array(filled, field, ndim=1, length=length)
    else:
        out = check.array(value, field, ndim=1, length=length)
    if valid.any():
        idx = np.flatnonzero(valid)
        nearest = idx[np.clip(np.searchsorted(idx, np.arange(length)), 0, len(idx) - 1)]
        out = np.where(valid, out, out[nearest])
    return out


def validity(value: Any, field: str, length: int) -> np.ndarray:
    """A per-step boolean mask (JSON booleans), default all true."""
    if value is None:
        return np.ones(length, bool)
    if isinstance(value, np.ndarray) and value.dtype == bool and value.ndim == 1:
        items = value.tolist()
    elif isinstance(value, list | tuple):
        items = list(value)
    else:
        raise InputError(field, f"a list of {length} booleans", type(value).__name__)
    if len(items) != length:
        raise InputError(field, f"{length} booleans (one per step)", f"{len(items)}")
    for i, v in enumerate(items):
        if not isinstance(v, bool):
            raise InputError(f"{field}[{i}]", "true or false", check.plain(v))
    return np.asarray(items, bool)


def masked_heading(x, y, valid, field: str) -> np.ndarray:
    """Heading derived from the valid samples of a path (placeholders elsewhere)."""
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        return np.zeros_like(x)
    sub = heading_from_path(x[idx], y[idx], field)
    out = np.empty_like(x)
    out[idx] = sub
    nearest = idx[np.clip(np.searchsorted(idx, np.arange(len(x))), 0, len(idx) - 1)]
    return np.where(valid, out, out[nearest])


def masked_speed(x, y, valid, dt: float) -> np.ndarray:
    """Path speed (m/s) by central differences between valid neighbours, one-sided where
    only one neighbour is valid, 0 where none is."""
    n = len(x)
    v = np.zeros(n)
    for l in range(n):  # noqa: E741
        if not valid[l]:
            continue
        back = l > 0 and valid[l - 1]
        ahead = l < n - 1 and valid[l + 1]
        if back and ahead:
            v[l] = math.hypot(x[l + 1] - x[l - 1], y[l + 1] - y[l - 1]) / (2 * dt)
        elif ahead:
            v[l] = math.hypot(x[l + 1] - x[l], y[l + 1] - y[l]) / dt
        elif back:
            v[l] = math.hypot(x[l] - x[l - 1], y[l] - y[l - 1]) / dt
    return v


def polyline(value: Any, field: str) -> np.ndarray:
    """``[[x, y], ...]``, at least two vertices, consecutive vertices distinct."""
    line = check.array(value, field, ndim=2, min_length=2)
    if line.shape[1] != 2:
        raise InputError(field, "a list of [x, y] pairs", f"rows of {line.shape[1]}")
    if np.any(np.hypot(*np.diff(line, axis=0).T) <= 0):
        raise InputError(field, "consecutive vertices that differ", "a repeated vertex")
    return line


def search_window(
    lines: list[np.ndarray],
    xs: np.ndarray,
    ys: np.ndarray,
    hs: np.ndarray,
    length: float,
    width: float,
) -> int:
    """Segments either side of the previous step's nearest one that the windowed
    nearest-segment search must look at: how far a footprint corner moves in one step over
    the shortest segment, plus one, rounded up to a power of two (0: search all)."""
    long_lines = [ln for ln in lines if ln.shape[0] - 1 > 16]
    if not long_lines or xs.shape[1] < 2:
        return 0
    shortest = min(float(np.min(np.hypot(*np.diff(ln, axis=0).T))) for ln in long_lines)
    c, s = np.cos(hs), np.sin(hs)
    travel = 0.0
    for sl, sw in ((1, 1), (1, -1), (-1, -1), (-1, 1), (0, 0)):
        px = xs + c * sl * length / 2 - s * sw * width / 2
        py = ys + s * sl * length / 2 + c * sw * width / 2
        travel = max(travel, float(np.max(np.hypot(np.diff(px, axis=1), np.diff(py, axis=1)))))
    window = int(math.ceil(travel / shortest)) + 1
    window = 1 << (window - 1).bit_length()
    segments = max(ln.shape[0] - 1 for ln in long_lines)
    return 0 if 2 * window + 1 >= segments else window
