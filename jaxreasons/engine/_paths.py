"""NumPy helpers of scenario construction (float64, before the cast to the compute dtype):
headings and speeds derived from paths, masked road-user positions, road lines, re-centring
and the nearest-segment search window."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._line_search import BUCKETS_PER_SEGMENT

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


_SIZING_STATES = 200_000
"""At most this many states (every step of evenly spread candidates) size the window."""
_LONG_LINE = 16
"""Lines of more segments than this are searched by window; shorter ones exhaustively."""


class _BucketProof:
    """The engine's bucketed-search proof for one line, in float64 with a margin (so that the
    engine's float32 rounding passes too), for points given once and windows tried in
    increasing order.

    A window of half-width ``w`` holds the window of every smaller ``w`` and reaches at least
    as far, so a point proven at ``w`` stays proven at every larger window: each doubling only
    looks at the points still unproven, and at the segments the wider window adds.
    """

    def __init__(self, line: np.ndarray, px: np.ndarray, py: np.ndarray, extend: bool):
        n = line.shape[0] - 1
        self.n, self.extend = n, extend
        self.ax, self.ay = line[:-1, 0], line[:-1, 1]
        self.dx, self.dy = np.diff(line[:, 0]), np.diff(line[:, 1])
        chord = line[-1] - line[0]
        norm = math.hypot(*chord)
        dx0, dy0 = self.dx[0], self.dy[0]
        u = chord / norm if norm > 0 else np.array([dx0, dy0]) / math.hypot(dx0, dy0)
        s = (line - line[0]) @ u
        buckets = BUCKETS_PER_SEGMENT * n  # the engine's own constant
        inverse = buckets / max(float(s.max() - s.min()), np.finfo(float).tiny)
        centres = s.min() + (np.arange(buckets) + 0.5) / inverse
        self.guess = np.searchsorted(np.maximum.accumulate(s), centres) - 1
        seg_min, seg_max = np.minimum(s[:-1], s[1:]), np.maximum(s[:-1], s[1:])
        if extend:
            seg_min[[0, n - 1]], seg_max[[0, n - 1]] = np.inf, -np.inf
        self.after_all = np.append(np.minimum.accumulate(seg_min[::-1])[::-1], np.inf)
        self.before_all = np.insert(np.maximum.accumulate(seg_max), 0, -np.inf)
        # each bucket's reach is measured from its edges (the end buckets open), as the engine's
        edges = s.min() + np.arange(buckets + 1) / inverse
        self.upper, self.lower = edges[1:].copy(), edges[:-1].copy()
        self.upper[-1], self.lower[0] = np.inf, -np.inf
        self.px, self.py = px.reshape(-1), py.reshape(-1)
        s_p = (self.px - line[0, 0]) * u[0] + (self.py - line[0, 1]) * u[1]
        self.bucket = np.clip(np.floor((s_p - s.min()) * inverse), 0, buckets - 1).astype(np.intp)
        self.tolerance = 1e-3 * (1.0 + np.abs(line).max())

    def low(self, window: int) -> np.ndarray:
        """Each bucket's first window segment."""
        return np.clip(self.guess - window, 0, self.n - (2 * window + 1))

    def reach(self, window: int, low: np.ndarray) -> np.ndarray:
        after = self.after_all[low + 2 * window + 1]
        before = self.before_all[low]
        with np.errstate(invalid="ignore"):
            right = np.where(after == np.inf, np.inf, after - self.upper)
            left = np.where(before == -np.inf, np.inf, self.lower - before)
        return np.minimum(right, left)

    def distance(self, points: np.ndarray, j) -> np.ndarray:
        px, py = self.px[points], self.py[points]
        dx, dy = self.dx[j], self.dy[j]
        t = ((px - self.ax[j]) * dx + (py - self.ay[j]) * dy) / (dx * dx + dy * dy)
        if self.extend:
            end = (j == 0) & (t < 0) | (j == self.n - 1) & (t > 1)
            t = np.where(end, t, np.clip(t, 0.0, 1.0))
        else:
            t = np.clip(t, 0.0, 1.0)
        return np.hypot(px - self.ax[j] - t * dx, py - self.ay[j] - t * dy)

    def least_window(self) -> int:
        """The least power of two that proves every point, or the first whose window covers
        the line (``2 w + 1 >= n``: searched exhaustively)."""
        window = 1
        if 2 * window + 1 >= self.n:
            return window
        points = np.arange(self.px.size)
        low = self.low(window)[self.bucket]
        best = np.full(points.size, np.inf)
        first = [low + o for o in range(2 * window + 1)]
        for j in first + ([0, self.n - 1] if self.extend else []):
            best = np.minimum(best, self.distance(points, j))
        while True:
            reach = self.reach(window, self.low(window))[self.bucket[points]]
            open_ = ~(reach > 1.01 * best + self.tolerance)
            points, best, low = points[open_], best[open_], low[open_]
            if points.size == 0:
                return window
            wider = 2 * window
            if 2 * wider + 1 >= self.n:
                return wider
            new_low = self.low(wider)[self.bucket[points]]
            # the segments the wider window adds: before the old window, then after it
            before = low - new_low
            for k in range(2 * (wider - window)):
                j = np.where(k < before, new_low + k, low + 2 * window + 1 + (k - before))
                best = np.minimum(best, self.distance(points, j))
            window, low = wider, new_low


def search_window(
    lines: list[np.ndarray],
    xs: np.ndarray,
    ys: np.ndarray,
    hs: np.ndarray,
    length: float,
    width: float,
    *,
    divider: np.ndarray | None = None,
) -> int:
    """Half-width ``w`` of the bucketed nearest-segment search on long road lines (more than
    16 segments): the smallest power of two for which the search proves its answer for the
    candidates' centres (and, on a ``divider``, also their footprint corners), 0 (search
    every segment) where none below half a line's segments does. Any window gives the
    exhaustive answer (the engine checks every answer); this one lets the checks pass.
    Scenes of more than 200,000 states are sized on every step of evenly spread candidates."""
    checks = [(ln, False) for ln in lines if ln.shape[0] - 1 > _LONG_LINE]
    if divider is not None and divider.shape[0] - 1 > _LONG_LINE:
        checks.append((divider, True))
    if not checks or xs.size == 0:
        return 0
    spread = np.linspace(0, xs.shape[0] - 1, max(1, _SIZING_STATES // xs.shape[1]))
    rows = np.unique(spread.astype(np.intp))
    xs, ys, hs = xs[rows], ys[rows], hs[rows]
    centre = [(xs, ys)]
    c, s = np.cos(hs), np.sin(hs)
    corners = [
        (
            xs + c * sl * length / 2 - s * sw * width / 2,
            ys + s * sl * length / 2 + c * sw * width / 2,
        )
        for sl, sw in ((1, 1), (1, -1), (-1, -1), (-1, 1))
    ]
    segments = max(ln.shape[0] - 1 for ln, _ in checks)
    # Proofs only get easier as the window grows, so the window that suits every line and
    # point set is the largest of the least windows that suit each.
    window = 1
    for ln, ext in checks:
        for px, py in centre + corners * ext:
            window = max(window, _BucketProof(ln, px, py, ext).least_window())
            if 2 * window + 1 >= segments:
                return 0
    return window
