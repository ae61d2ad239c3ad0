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


_GROUP_CELL = 0.25
"""The host proof groups points by grid cells of this many median segment lengths."""


class _BucketProof:
    """The engine's bucketed-search proof for one line (jaxreasons.engine._line_search), in
    float64 with a margin (so that the engine's float32 rounding passes too), for points given
    once and windows tried in increasing order: a point's answer within its bucket's window is
    proven when its distance to every box bounding the segments outside the window is larger.
    """

    def __init__(self, line: np.ndarray, px: np.ndarray, py: np.ndarray, extend: bool):
        from jaxreasons.engine._line_search import GROUP_SIZES

        n = line.shape[0] - 1
        self.line, self.n, self.extend, self.groups = line, n, extend, GROUP_SIZES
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
        guess = np.clip(np.searchsorted(np.maximum.accumulate(s), centres) - 1, 0, n - 1)
        self.px, self.py = px.reshape(-1), py.reshape(-1)
        s_p = (self.px - line[0, 0]) * u[0] + (self.py - line[0, 1]) * u[1]
        bucket = np.clip(np.floor((s_p - s.min()) * inverse), 0, buckets - 1).astype(np.intp)
        # stage 1: the foot's arc coordinate from the bucket's guess segment; stage 2: its cell
        length = np.hypot(self.dx, self.dy)
        start = np.concatenate([[0.0], np.cumsum(length)[:-1]])
        g = guess[bucket]
        arc = (
            start[g]
            + ((self.px - self.ax[g]) * self.dx[g] + (self.py - self.ay[g]) * self.dy[g])
            / length[g]
        )
        per_arc = buckets / max(float(start[-1] + length[-1]), np.finfo(float).tiny)
        cell = np.clip(np.floor(arc * per_arc), 0, buckets - 1).astype(np.intp)
        middle = (np.arange(buckets) + 0.5) / per_arc
        home = np.clip(np.searchsorted(start, middle, side="right") - 1, 0, n - 1)
        self.home = home[cell]
        # the arc cell's boundaries may fall either way in float32: both neighbours must pass
        near = np.clip(np.floor(arc * per_arc + np.array([[-1e-3], [1e-3]])), 0, buckets - 1)
        # each point is proven for its home segment, then again only where a neighbouring
        # cell's home differs from it (rarely: near a cell boundary)
        self.homes = [home[c.astype(np.intp)] for c in near]
        homes, points = [self.home], [np.arange(self.px.size)]
        for other in self.homes:
            moved = np.flatnonzero(other != self.home)
            homes.append(other[moved])
            points.append(moved)
        self.tolerance = 1e-3 * (1.0 + np.abs(line).max())
        cell = _GROUP_CELL * float(np.median(length)) if n else 0.0
        self._group(np.concatenate(homes), np.concatenate(points), cell)
        self.verdicts: dict[int, bool] = {}

    def _group(self, home: np.ndarray, points: np.ndarray, cell: float) -> None:
        """The (point, home) pairs to check, in groups: the points of one grid cell (of side
        ``cell``) that share a home, each group by its box's centre and half-diagonal."""
        px, py = self.px[points], self.py[points]
        self.members = home, px, py
        # every pair its own group until enough points share a cell
        self.first = (
            home,
            px,
            py,
            np.zeros(px.size),
            np.arange(px.size),
            np.ones(px.size, np.intp),
        )
        if not cell > 0 or px.size < 2:
            return
        ix = np.floor((px - px.min()) / cell)
        iy = np.floor((py - py.min()) / cell)
        span_x, span_y = float(ix.max()) + 1.0, float(iy.max()) + 1.0
        if span_x * span_y * self.n >= 2.0**62:
            return
        key = ((home * span_x + ix) * span_y + iy).astype(np.int64)
        order = np.argsort(key, kind="stable")
        key = key[order]
        starts = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
        if 2 * starts.size > px.size:
            return  # too few points share a cell for the groups to pay
        sx, sy = px[order], py[order]
        x0, x1 = np.minimum.reduceat(sx, starts), np.maximum.reduceat(sx, starts)
        y0, y1 = np.minimum.reduceat(sy, starts), np.maximum.reduceat(sy, starts)
        self.first = (
            home[order[starts]],
            0.5 * (x0 + x1),
            0.5 * (y0 + y1),
            0.5 * np.hypot(x1 - x0, y1 - y0),
            order,
            np.diff(np.append(starts, px.size)),
        )

    def distance(self, px: np.ndarray, py: np.ndarray, j) -> np.ndarray:
        dx, dy = self.dx[j], self.dy[j]
        t = ((px - self.ax[j]) * dx + (py - self.ay[j]) * dy) / (dx * dx + dy * dy)
        if self.extend:
            end = (j == 0) & (t < 0) | (j == self.n - 1) & (t > 1)
            t = np.where(end, t, np.clip(t, 0.0, 1.0))
        else:
            t = np.clip(t, 0.0, 1.0)
        return np.hypot(px - self.ax[j] - t * dx, py - self.ay[j] - t * dy)

    def _bound(self, window: int, px: np.ndarray, py: np.ndarray, low: np.ndarray) -> np.ndarray:
        """Each point's distance to the nearest box of its bucket's outside groups (the boxes
        are computed once per distinct window, then read per point)."""
        from jaxreasons.engine._line_search import _group_ranges

        line, width = self.line, 2 * window + 1
        low, back = np.unique(low, return_inverse=True)
        ox, oy = line[low, 0], line[low, 1]
        fx, fy = line[low + width, 0] - ox, line[low + width, 1] - oy
        fn = np.hypot(fx, fy)
        flat = fn <= 0
        safe = np.where(flat, 1.0, fn)
        seg_len = np.hypot(self.dx[low], self.dy[low])
        bx = np.where(flat, self.dx[low] / seg_len, fx / safe)
        by = np.where(flat, self.dy[low] / seg_len, fy / safe)
        rx, ry = px - ox[back], py - oy[back]
        ps, pn = rx * bx[back] + ry * by[back], ry * bx[back] - rx * by[back]
        best = np.full(px.size, np.inf)
        # the vertices in each window's frame, one group at a time (vertex ranges are short)
        ranges = _group_ranges(low, self.n, width, self.extend, np)
        rest = (len(self.groups), 2 * len(self.groups) + 1)
        for g, (start, stop) in enumerate(ranges):
            nonempty = stop > start
            # the rest on each side is boxed in the line's own axes, the near groups in the frame
            local = g not in rest
            if not nonempty.any():
                continue
            if local:
                # every window's group vertices at once: (windows, the longest group's count)
                v = np.minimum(
                    start[:, None] + np.arange(int((stop - start).max()) + 1), stop[:, None]
                )
                vx, vy = line[v, 0] - ox[:, None], line[v, 1] - oy[:, None]
                vs = vx * bx[:, None] + vy * by[:, None]
                vn = vy * bx[:, None] - vx * by[:, None]
                gmin_s, gmax_s = vs.min(axis=1), vs.max(axis=1)
                gmin_n, gmax_n = vn.min(axis=1), vn.max(axis=1)
            else:
                # the rest reaches a fixed end vertex: its box from running extremes, as the
                # kernel's table has it (a loop over its vertices costs seconds per line)
                (gmin_s, gmax_s), (gmin_n, gmax_n) = (
                    self._rest_box(line[:, axis], start, stop, g == rest[0]) for axis in (0, 1)
                )
            us, un = (ps, pn) if local else (px, py)
            gs = np.maximum(np.maximum(gmin_s[back] - us, us - gmax_s[back]), 0.0)
            gn = np.maximum(np.maximum(gmin_n[back] - un, un - gmax_n[back]), 0.0)
            best = np.minimum(best, np.where(nonempty[back], np.hypot(gs, gn), np.inf))
        return best

    @staticmethod
    def _rest_box(coord: np.ndarray, start, stop, left: bool):
        """Least and greatest ``coord`` over vertices ``start..stop`` (inclusive) per point,
        where ``start`` (left rest) or ``stop`` (right rest) is the same for every point."""
        vertices = np.arange(coord.size)
        if left:
            keep = vertices >= start[0]
            low = np.minimum.accumulate(np.where(keep, coord, np.inf))
            high = np.maximum.accumulate(np.where(keep, coord, -np.inf))
            at = np.clip(stop, 0, coord.size - 1)
        else:
            keep = vertices <= stop[0]
            low = np.minimum.accumulate(np.where(keep, coord, np.inf)[::-1])[::-1]
            high = np.maximum.accumulate(np.where(keep, coord, -np.inf)[::-1])[::-1]
            at = np.clip(start, 0, coord.size - 1)
        return low[at], high[at]

    def proven(self, window: int, home, px, py, slack=0.0) -> np.ndarray:
        """Whether each point's answer within its home's window is proven, for every point
        within ``slack`` of it: both the box bound and the window's best distance move by at
        most the distance moved, so a margin of ``2.01 slack`` covers the disc."""
        low = np.clip(home - window, 0, self.n - (2 * window + 1))
        best = np.full(px.size, np.inf)
        for o in range(2 * window + 1):
            best = np.minimum(best, self.distance(px, py, low + o))
        if self.extend:
            for j in (0, self.n - 1):
                best = np.minimum(best, self.distance(px, py, np.full(px.size, j)))
        bound = self._bound(window, px, py, low)
        return bound - slack > 1.01 * (best + slack) + self.tolerance

    def proves(self, window: int) -> bool:
        """Whether every point's answer within its bucket's window is proven: a group's
        points at once by its box's centre, the points of a group that fails one by one."""
        if window not in self.verdicts:
            home, qx, qy, radius, order, counts = self.first
            failed = ~self.proven(window, home, qx, qy, radius)
            members = order[np.repeat(failed, counts)]
            home, px, py = (a[members] for a in self.members)
            self.verdicts[window] = not failed.any() or (
                bool(radius[failed].all()) and bool(self.proven(window, home, px, py).all())
            )
        return self.verdicts[window]

    def least_window(self, start: int = 1) -> int:
        """The least power of two from ``start`` on that proves every point, or the first
        whose window covers the line (``2 w + 1 >= n``: searched exhaustively)."""
        window = start
        while 2 * window + 1 < self.n and not self.proves(window):
            window *= 2
        return window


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
    proofs = []
    for ln, ext in checks:
        sets = centre + corners * ext
        px, py = (np.concatenate([p[i].ravel() for p in sets]) for i in (0, 1))
        proofs.append(_BucketProof(ln, px, py, ext))
    # One window serves every line and point set: widen until it proves them all (a wider
    # window usually proves more, but its boxes differ, so each is checked again).
    window = 1
    while True:
        wider = window
        for proof in proofs:
            wider = proof.least_window(wider)
            if 2 * wider + 1 >= segments:
                return 0
        if wider == window:
            return window
        window = wider
