r"""Nearest-segment projection of points on a polyline: exhaustive, and bucketed with a proof.

The exhaustive search evaluates every segment for every point. The bucketed search looks at
``2 w + 1`` consecutive segments per point, picked by the point's coordinate $s$ along the
line's chord (first to last vertex): the vertices' $s$ are cut into equal buckets, and each
bucket has a precomputed window and *reach* $R$, a lower bound on $|s_p - s_z|$ for any
point $p$ of the bucket and any point $z$ of a segment outside the window. Since
$|p - z| \ge |s_p - s_z|$, a window answer at distance $d < R$ (less a rounding allowance)
is the exhaustive one; where any point's answer is not proven, every point is searched
exhaustively (``jaxreasons.engine._geometry.line_margin``).

XLA:CPU turns the bucketed search into two loops over the points when every divide and
square root has one user: the first finds each point's segment index (``-1`` if not
proven), the second evaluates that segment with reciprocals gathered per segment.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

_UNROLL_SEGMENTS = 16
_UNROLL_WINDOW = 4
"""Windows up to this half-width are searched by unrolled code (fastest); wider ones by a
loop over the window's segments, whose compile time does not grow with the window."""
BUCKETS_PER_SEGMENT = 4
"""Buckets of $s$ per segment: a bucket rarely straddles more than one vertex (also the host
proof's, :mod:`jaxreasons.engine._paths`)."""


def hypot(dx: Array, dy: Array) -> Array:
    r"""$\sqrt{dx^2 + dy^2}$ with a finite gradient at 0 (the one hypot of the engine)."""
    sq = dx * dx + dy * dy
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def segment_eval(px, py, ax, ay, dx, dy, first, last, extend: bool, inverse=None):
    """Signed distance (right-positive), arc parameter and 'beyond the line' of points to one
    segment ``a -> a + (dx, dy)``; ``first``/``last`` flag the line's end segments.
    ``inverse``: the segment's ``(1 / |d|^2, 1 / |d|)``, multiplied instead of divided."""
    rx, ry = px - ax, py - ay
    if inverse is None:
        seg_len2 = dx * dx + dy * dy
        t = (rx * dx + ry * dy) / seg_len2
    else:
        t = (rx * dx + ry * dy) * inverse[0]
    lo: Any
    hi: Any
    if extend:
        lo = jnp.where(first, -jnp.inf, 0.0)
        hi = jnp.where(last, jnp.inf, 1.0)
    else:
        lo, hi = 0.0, 1.0
    t_clamped = jnp.clip(t, lo, hi)
    cross = dx * ry - dy * rx
    perpendicular = -cross / jnp.sqrt(seg_len2) if inverse is None else -cross * inverse[1]
    to_vertex = hypot(rx - t_clamped * dx, ry - t_clamped * dy)
    signed = jnp.where(t_clamped != t, jnp.where(cross > 0, -to_vertex, to_vertex), perpendicular)
    beyond = (first & (t < 0)) | (last & (t > 1))
    return signed, jnp.where(first | last, t, t_clamped), beyond


class Segments:
    """A polyline as segment arrays: starts, directions, unit directions, lengths, their
    reciprocals and the arc length at each start."""

    def __init__(self, line: Array):
        self.line = line
        self.ax, self.ay = line[:-1, 0], line[:-1, 1]
        self.dx, self.dy = line[1:, 0] - line[:-1, 0], line[1:, 1] - line[:-1, 1]
        seg = jnp.sqrt(self.dx * self.dx + self.dy * self.dy)
        self.length = seg
        self.ux, self.uy = self.dx / seg, self.dy / seg
        self.inv_len2, self.inv_len = 1.0 / (self.dx * self.dx + self.dy * self.dy), 1.0 / seg
        self.start = jnp.concatenate([jnp.zeros((1,), line.dtype), jnp.cumsum(seg)[:-1]])
        self.count = line.shape[0] - 1

    def at(self, px, py, j, extend):
        n = self.count
        return segment_eval(
            px, py, self.ax[j], self.ay[j], self.dx[j], self.dy[j], j == 0, j == n - 1, extend
        )


def _best(state, cand, j):
    """Keep the nearer of two (signed, t, beyond, index) projections (the earlier on a tie)."""
    signed, t, beyond, idx = state
    s, tt, b = cand
    better = jnp.abs(s) < jnp.abs(signed)
    return (
        jnp.where(better, s, signed),
        jnp.where(better, tt, t),
        jnp.where(better, b, beyond),
        jnp.where(better, j, idx),
    )


def nearest_all(px, py, seg: Segments, extend: bool):
    """Exhaustive projection state ``(signed, t, beyond, index, ux, uy, length, start)`` of
    points ``px, py`` (any shape): the nearest segment, the earlier on a tie."""
    zero = jnp.zeros(jnp.shape(px), jnp.int32)
    s, t, b = seg.at(px, py, zero, extend)
    state = (s, t, b, zero)
    if seg.count <= _UNROLL_SEGMENTS:
        for j in range(1, seg.count):
            jj = jnp.full(jnp.shape(px), j, jnp.int32)
            state = _best(state, seg.at(px, py, jj, extend), jj)
    else:

        def body(j, st):
            jj = jnp.full(jnp.shape(px), j, jnp.int32)
            return _best(st, seg.at(px, py, jj, extend), jj)

        state = jax.lax.fori_loop(1, seg.count, body, state)
    signed, t, beyond, idx = state
    fields = (seg.ux[idx], seg.uy[idx], seg.length[idx], seg.start[idx])
    return (signed, t, beyond, idx, *fields)


def bucket_table(seg: Segments, window: int, extend: bool):
    r"""The bucketed search's table: the line's vertices projected on its chord direction $u$
    (coordinate $s$), cut into equal buckets of $s$; per bucket, the first segment of its
    window of ``2 window + 1`` consecutive segments, the window's vertices, and the bucket's
    reach (module docstring; the extended end segments are left out of it: they are
    evaluated for every point).

    Returns ``(origin, u, s_low, inverse bucket width, coordinate scale, low, reach, xs,
    ys)``: ``xs`` and ``ys`` one ``(buckets,)`` column per window vertex (a gather per column
    is several times cheaper on XLA:CPU than one of a row).
    """
    line = seg.line
    n, width = seg.count, 2 * window + 1
    dtype = line.dtype
    cx, cy = line[-1, 0] - line[0, 0], line[-1, 1] - line[0, 1]
    norm = jnp.sqrt(cx * cx + cy * cy)
    closed = norm <= 0
    # a line that ends where it starts: any unit direction serves (the first segment's)
    ux = jnp.where(closed, seg.ux[0], cx / jnp.where(closed, 1.0, norm))
    uy = jnp.where(closed, seg.uy[0], cy / jnp.where(closed, 1.0, norm))
    s = (line[:, 0] - line[0, 0]) * ux + (line[:, 1] - line[0, 1]) * uy
    s_low, s_high = jnp.min(s), jnp.max(s)
    buckets = BUCKETS_PER_SEGMENT * n
    inverse = buckets / jnp.maximum(s_high - s_low, jnp.finfo(dtype).tiny)
    edges = s_low + jnp.arange(buckets + 1, dtype=dtype) / inverse
    centres = 0.5 * (edges[:-1] + edges[1:])
    guess = jnp.searchsorted(jax.lax.cummax(s), centres) - 1
    low = jnp.clip(guess - window, 0, n - width).astype(jnp.int32)
    inf = jnp.full((1,), jnp.inf, dtype)
    seg_min, seg_max = jnp.minimum(s[:-1], s[1:]), jnp.maximum(s[:-1], s[1:])
    if extend:
        seg_min = seg_min.at[jnp.array([0, n - 1])].set(jnp.inf)
        seg_max = seg_max.at[jnp.array([0, n - 1])].set(-jnp.inf)
    after = jnp.concatenate([jax.lax.cummin(seg_min, reverse=True), inf])[low + width]
    before = jnp.concatenate([-inf, jax.lax.cummax(seg_max)])[low]
    # the first and last buckets also hold every point before and after the line's s range
    upper = jnp.where(jnp.arange(buckets) == buckets - 1, jnp.inf, edges[1:])
    lower = jnp.where(jnp.arange(buckets) == 0, -jnp.inf, edges[:-1])
    right = jnp.where(after == jnp.inf, jnp.inf, after - upper)
    left = jnp.where(before == -jnp.inf, jnp.inf, lower - before)
    reach = jnp.minimum(right, left)
    vertex = low[:, None] + jnp.arange(width + 1, dtype=jnp.int32)[None, :]
    xs, ys = line[vertex, 0], line[vertex, 1]
    scale = jnp.max(jnp.abs(line))
    if window > _UNROLL_WINDOW:
        return line[0], (ux, uy), s_low, inverse, scale, low, reach, xs, ys
    columns = [xs[:, o] for o in range(width + 1)], [ys[:, o] for o in range(width + 1)]
    return line[0], (ux, uy), s_low, inverse, scale, low, reach, *columns


def bucketed_index(px, py, seg: Segments, table, window: int, extend: bool) -> Array:
    """Index of the nearest segment of each point among its bucket's window (and, extended,
    the two end segments), the earlier on a tie; ``-1`` where the answer is not proven.
    Segments are compared by squared distance (no square root), so where two tie to
    rounding (a vertex both share) the pick may differ from the exhaustive search's by
    that rounding."""
    n = seg.count
    origin, (ux, uy), s_low, inverse, scale, low_t, reach_t, xs_t, ys_t = table
    buckets = low_t.shape[0]
    s_p = (px - origin[0]) * ux + (py - origin[1]) * uy
    bucket = jnp.clip(jnp.floor((s_p - s_low) * inverse), 0, buckets - 1).astype(jnp.int32)

    def take(column):
        return column.at[bucket].get(mode="promise_in_bounds")

    low = take(low_t)

    def squared(ax, ay, dx, dy, first, last):
        # squared distance (to the line beyond an extended end): no square root or sign
        rx, ry = px - ax, py - ay
        t = (rx * dx + ry * dy) / (dx * dx + dy * dy)
        if extend:
            t = jnp.clip(t, jnp.where(first, -jnp.inf, 0.0), jnp.where(last, jnp.inf, 1.0))
        else:
            t = jnp.clip(t, 0.0, 1.0)
        ex, ey = rx - t * dx, ry - t * dy
        return ex * ex + ey * ey

    def end(j):
        first, last = j == 0, j == n - 1
        return squared(seg.ax[j], seg.ay[j], seg.dx[j], seg.dy[j], first, last), j

    def keep_nearer(state, candidate):
        best, index = state
        d2, j = candidate
        better = d2 < best
        return jnp.where(better, d2, best), jnp.where(better, j, index)

    # in increasing segment order, so that ties keep the earlier one
    if window > _UNROLL_WINDOW:

        def vertex(i):
            return tuple(take(jax.lax.dynamic_index_in_dim(t, i, 1, False)) for t in (xs_t, ys_t))

        def offset(o, carry):
            # the segment's end vertex is the next segment's start: one gather per vertex
            state, (x0, y0) = carry
            x1, y1 = vertex(o + 1)
            j = low + o
            d2 = squared(x0, y0, x1 - x0, y1 - y0, j == 0, j == n - 1)
            return keep_nearer(state, (d2, j)), (x1, y1)

        if extend:
            start = end(0)[0], jnp.zeros(jnp.shape(px), jnp.int32)
        else:
            start = jnp.full(jnp.shape(px), jnp.inf, px.dtype), low
        state, _ = jax.lax.fori_loop(0, 2 * window + 1, offset, (start, vertex(0)))
        if extend:
            state = keep_nearer(state, end(n - 1))
        best, index = state
    else:
        xs, ys = [take(c) for c in xs_t], [take(c) for c in ys_t]
        candidates = [end(0)] if extend else []
        for o in range(2 * window + 1):
            j = low + o
            dx, dy = xs[o + 1] - xs[o], ys[o + 1] - ys[o]
            candidates.append((squared(xs[o], ys[o], dx, dy, j == 0, j == n - 1), j))
        if extend:
            candidates.append(end(n - 1))
        state = candidates[0][0], jnp.broadcast_to(candidates[0][1], jnp.shape(px))
        for candidate in candidates[1:]:
            state = keep_nearer(state, candidate)
        best, index = state
    # float rounding of s and of the distances, from the magnitudes of the coordinates
    tol = 64 * jnp.finfo(px.dtype).eps * (jnp.abs(px) + jnp.abs(py) + 4 * scale)
    reach = take(reach_t) - tol
    return jnp.where((reach > 0) & (best < reach * reach), index, -1)


def state_at(px, py, seg: Segments, index, extend: bool):
    """Projection state ``(signed, t, beyond, index, ux, uy, length, start)`` of points on
    their segments ``index`` (one gather per field, reciprocals instead of divisions)."""
    n = seg.count

    def take(a):
        return a.at[index].get(mode="promise_in_bounds")

    dx, dy = take(seg.dx), take(seg.dy)
    inverse = take(seg.inv_len2), take(seg.inv_len)
    first, last = index == 0, index == n - 1
    ax, ay = take(seg.ax), take(seg.ay)
    signed, t, beyond = segment_eval(px, py, ax, ay, dx, dy, first, last, extend, inverse)
    return signed, t, beyond, index, take(seg.ux), take(seg.uy), take(seg.length), take(seg.start)
