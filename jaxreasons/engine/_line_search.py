r"""Nearest-segment projection of points on a polyline: exhaustive, and bucketed with a proof.

The exhaustive search evaluates every segment for every point. The bucketed search looks at
``2 w + 1`` consecutive segments per point, placed by arc length: the point's coordinate along
the line's chord (first to last vertex) picks a bucket whose guess segment gives the point's
foot an arc coordinate, which picks a cell of arc length and its window. The segments outside
the window are bounded in groups (:data:`GROUP_SIZES` on each side, then the rest), each by
the box of its vertices (in the window's frame; the rest in the line's axes); since a point is
at least its box distance from every segment of a group, a window answer at distance $d$ below
the least box distance (less a rounding allowance) is the exhaustive one; where any point's
answer is not proven, every point is searched exhaustively
(``jaxreasons.engine._geometry.line_margin``).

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


def gather(column: Array, index: Array) -> Array:
    """``column[index]`` for a 1-D ``column`` and in-bounds integer ``index`` of any shape: one
    gather primitive (NumPy-style indexing costs milliseconds of tracing per call, and the
    searches take hundreds of such columns)."""
    numbers = jax.lax.GatherDimensionNumbers(
        offset_dims=(), collapsed_slice_dims=(0,), start_index_map=(0,)
    )
    return jax.lax.gather(
        column,
        index[..., None],
        numbers,
        (1,),
        mode=jax.lax.GatherScatterMode.PROMISE_IN_BOUNDS,
    )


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


GROUP_SIZES = (4, 16)
"""Segments outside a bucket's window are bounded in groups: on each side the nearest 4, the
next 16, then the rest (each group by one box in the bucket's own frame)."""


def _group_ranges(low, n: int, width: int, extend: bool, xp):
    """Per bucket, the vertex ranges ``[a, b]`` of the groups of segments outside its window
    (left side outwards, then right side outwards), empty as ``a > b``. With ``extend`` the
    two end segments are left out: they are evaluated for every point."""
    first, last = (1, n - 1) if extend else (0, n)  # vertices of the groupable segments
    out = []
    edge = low
    for size in (*GROUP_SIZES, None):
        start = xp.maximum(edge - size, first) if size is not None else first + 0 * low
        out.append((start, edge))  # segments start..edge-1: vertices start..edge
        edge = start
    edge = low + width
    for size in (*GROUP_SIZES, None):
        stop = xp.minimum(edge + size, last) if size is not None else last + 0 * low
        out.append((edge, stop))
        edge = stop
    return out


def bucket_table(seg: Segments, window: int, extend: bool):
    r"""The bucketed search's table: the line's vertices projected on its chord direction $u$
    (coordinate $s$), cut into equal buckets of $s$; per bucket, the first segment of its
    window of ``2 window + 1`` consecutive segments, the window's vertices, and the boxes that
    bound the segments outside the window (module docstring; the extended end segments are
    left out of them: they are evaluated for every point).

    Each bucket has its own frame: origin the window's first vertex, axes along and across
    the window's chord. The segments outside the window are grouped by index
    (:data:`GROUP_SIZES` on each side, then the rest), and each group is bounded by the box of
    its vertices in that frame, ``(s_min, s_max, n_min, n_max)``; a point's distance to any
    segment of a group is at least its distance to the group's box, which uses both the
    along and the across gap (a lateral offset alone proves an answer).

    Returns ``(origin, u, s_low, inverse bucket width, coordinate scale, low, frame, boxes,
    xs, ys)``: ``frame`` the buckets' ``(ux, uy)`` columns, ``boxes`` four ``(buckets,)``
    columns per group; ``xs`` and ``ys`` one ``(buckets,)`` column per window vertex (a gather
    per column is several times cheaper on XLA:CPU than one of a row).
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
    guess = jnp.clip(jnp.searchsorted(jax.lax.cummax(s), centres) - 1, 0, n - 1)
    # stage 1, per chord bucket: its guess segment's start, direction and arc coordinate,
    # which place a point's foot on the line by arc length (a lateral offset on a curve moves
    # the chord coordinate, not this)
    first = (seg.ax[guess], seg.ay[guess], seg.ux[guess], seg.uy[guess], seg.start[guess])
    # stage 2, per cell of arc length: the window around the cell's segment
    total = seg.start[-1] + seg.length[-1]
    per_arc = buckets / jnp.maximum(total, jnp.finfo(dtype).tiny)
    middle = (jnp.arange(buckets, dtype=dtype) + 0.5) / per_arc
    home = jnp.clip(jnp.searchsorted(seg.start, middle, side="right") - 1, 0, n - 1)
    low = jnp.clip(home - window, 0, n - width).astype(jnp.int32)
    vertex = low[:, None] + jnp.arange(width + 1, dtype=jnp.int32)[None, :]
    xs, ys = line[vertex, 0], line[vertex, 1]
    # each bucket's frame: along the window's chord (its first segment where that is 0)
    fx, fy = xs[:, -1] - xs[:, 0], ys[:, -1] - ys[:, 0]
    fn = jnp.sqrt(fx * fx + fy * fy)
    flat = fn <= 0
    bx = jnp.where(flat, seg.ux[low], fx / jnp.where(flat, 1.0, fn))
    by = jnp.where(flat, seg.uy[low], fy / jnp.where(flat, 1.0, fn))
    # the near groups: boxes in the frame, over a block of vertices around the window
    reach = sum(GROUP_SIZES)
    offsets = jnp.arange(-reach, width + reach + 1, dtype=jnp.int32)
    index = jnp.clip(low[:, None] + offsets[None, :], 0, n)
    rx, ry = line[index, 0] - xs[:, :1], line[index, 1] - ys[:, :1]
    along, across = rx * bx[:, None] + ry * by[:, None], ry * bx[:, None] - rx * by[:, None]
    boxes = []
    ranges = _group_ranges(low, n, width, extend, jnp)
    near = len(GROUP_SIZES)
    for start, stop in ranges[:near] + ranges[near + 1 : 2 * near + 1]:
        inside = (index >= start[:, None]) & (index <= stop[:, None]) & (stop > start)[:, None]
        for values in (along, across):
            boxes.append(jnp.min(jnp.where(inside, values, jnp.inf), axis=1))
            boxes.append(jnp.max(jnp.where(inside, values, -jnp.inf), axis=1))
    # the rest on each side: the box of its vertices in the line's own axes (running extremes)
    far = []
    (left, edge_l), (edge_r, right) = ranges[near], ranges[2 * near + 1]
    vertices = jnp.arange(n + 1, dtype=jnp.int32)
    for coord in (line[:, 0], line[:, 1]):
        lo_from_start = jax.lax.cummin(jnp.where(vertices >= left[0], coord, jnp.inf))
        hi_from_start = jax.lax.cummax(jnp.where(vertices >= left[0], coord, -jnp.inf))
        end = right[0]
        lo_to_end = jax.lax.cummin(jnp.where(vertices <= end, coord, jnp.inf), reverse=True)
        hi_to_end = jax.lax.cummax(jnp.where(vertices <= end, coord, -jnp.inf), reverse=True)
        far.append((lo_from_start[edge_l], hi_from_start[edge_l], edge_l > left))
        far.append((lo_to_end[edge_r], hi_to_end[edge_r], right > edge_r))
    # (x_min, x_max, y_min, y_max) of the left rest, then of the right rest; empty: inf
    far_boxes = []
    for side in (0, 1):
        (x0, x1, ok), (y0, y1, _) = far[side], far[2 + side]
        far_boxes += [jnp.where(ok, x0, jnp.inf), x1, y0, y1]
    boxes += far_boxes
    scale = jnp.max(jnp.abs(line))
    table = (line[0], (ux, uy), s_low, inverse, first, per_arc, scale, low, (bx, by), tuple(boxes))
    if window > _UNROLL_WINDOW:
        return (*table, xs, ys)
    columns = [xs[:, o] for o in range(width + 1)], [ys[:, o] for o in range(width + 1)]
    return (*table, *columns)


def box_bound(px, py, ox, oy, bx, by, boxes):
    """Least distance of points to the groups' boxes (module docstring), squared: the near
    groups' boxes in the frame at ``(ox, oy)`` along ``(bx, by)``, the two last ones in the
    line's own axes; an empty group (first bound ``inf``) is infinitely far."""
    rx, ry = px - ox, py - oy
    s, n = rx * bx + ry * by, ry * bx - rx * by
    best = None
    count = len(boxes) // 4
    for g in range(count):
        a0, a1, b0, b1 = boxes[4 * g : 4 * g + 4]
        u, v = (s, n) if g < count - 2 else (px, py)
        gu = jnp.maximum(jnp.maximum(a0 - u, u - a1), 0.0)
        gv = jnp.maximum(jnp.maximum(b0 - v, v - b1), 0.0)
        d2 = jnp.where(a0 == jnp.inf, jnp.inf, gu * gu + gv * gv)
        best = d2 if best is None else jnp.minimum(best, d2)
    return best


def bucketed_index(px, py, seg: Segments, table, window: int, extend: bool) -> Array:
    """Index of the nearest segment of each point among its bucket's window (and, extended,
    the two end segments), the earlier on a tie; ``-1`` where the answer is not proven.
    Segments are compared by squared distance (no square root), so where two tie to
    rounding (a vertex both share) the pick may differ from the exhaustive search's by
    that rounding."""
    n = seg.count
    origin, (ux, uy), s_low, inverse, first_t, per_arc, scale, low_t = table[:8]
    (bx_t, by_t), boxes_t, xs_t, ys_t = table[8:]
    buckets = low_t.shape[0]
    s_p = (px - origin[0]) * ux + (py - origin[1]) * uy
    bucket = jnp.clip(jnp.floor((s_p - s_low) * inverse), 0, buckets - 1).astype(jnp.int32)
    gx, gy, gux, guy, garc = (gather(c, bucket) for c in first_t)
    arc = garc + (px - gx) * gux + (py - gy) * guy
    cell = jnp.clip(jnp.floor(arc * per_arc), 0, buckets - 1).astype(jnp.int32)

    def take(column):
        return gather(column, cell)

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
    # the window's first vertex is each bucket's frame origin
    if window > _UNROLL_WINDOW:
        ox, oy = vertex(0)
    else:
        ox, oy = xs[0], ys[0]
    bound2 = box_bound(px, py, ox, oy, take(bx_t), take(by_t), [take(b) for b in boxes_t])
    # float rounding of the frame, the boxes and the distances, from the coordinates' size
    tol = 64 * jnp.finfo(px.dtype).eps * (jnp.abs(px) + jnp.abs(py) + 4 * scale)
    reach = jnp.sqrt(bound2) - tol
    return jnp.where((reach > 0) & (best < reach * reach), index, -1)


def state_at(px, py, seg: Segments, index, extend: bool):
    """Projection state ``(signed, t, beyond, index, ux, uy, length, start)`` of points on
    their segments ``index`` (one gather per field, reciprocals instead of divisions)."""
    n = seg.count

    def take(a):
        return gather(a, index)

    dx, dy = take(seg.dx), take(seg.dy)
    inverse = take(seg.inv_len2), take(seg.inv_len)
    first, last = index == 0, index == n - 1
    ax, ay = take(seg.ax), take(seg.ay)
    signed, t, beyond = segment_eval(px, py, ax, ay, dx, dy, first, last, extend, inverse)
    return signed, t, beyond, index, take(seg.ux), take(seg.uy), take(seg.length), take(seg.start)
