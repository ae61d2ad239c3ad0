r"""Geometry the reasons measure: footprints, signed lateral distance to the divider, distances.

Units are metres and radians. All functions are pure, differentiable (NaN-safe at zero
distance) and batch by ``jax.vmap`` or by broadcasting over leading axes.

The hot functions work on separate x and y component arrays and unroll the short loops
(four corners, a few divider segments) instead of reducing over a short trailing axis:
XLA:CPU vectorises elementwise work over the big axes well and short-axis reductions poorly.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from jaxreasons.engine._line_search import (
    Segments,
    bucket_table,
    bucketed_index,
    hypot,
    nearest_all,
    segment_eval,
    state_at,
)

_UNROLL_SEGMENTS = 16


def _corners_xy(x, y, heading, length, width) -> list[tuple[Array, Array]]:
    c, s = jnp.cos(heading), jnp.sin(heading)
    half_l, half_w = 0.5 * length, 0.5 * width
    out = []
    for sl, sw in ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)):
        lx, ly = sl * half_l, sw * half_w
        out.append((x + c * lx - s * ly, y + s * lx + c * ly))
    return out


def _segment_signed(px, py, a, b, first: Array | bool, last: Array | bool) -> Array:
    """Signed distance of points to segment a-b (a line beyond a first/last end): the one
    segment rule, :func:`jaxreasons.engine._line_search.segment_eval`."""
    first, last = jnp.asarray(first), jnp.asarray(last)
    signed, _, _ = segment_eval(px, py, a[0], a[1], b[0] - a[0], b[1] - a[1], first, last, True)
    return signed


def _signed_distance_xy(px: Array, py: Array, divider: Array) -> Array:
    num_segments = divider.shape[0] - 1
    if num_segments == 1:
        return _segment_signed(px, py, divider[0], divider[1], True, True)

    def nearer(best, j):
        s = _segment_signed(px, py, divider[j], divider[j + 1], j == 0, j == num_segments - 1)
        return jnp.where(jnp.abs(s) < jnp.abs(best), s, best)

    best = _segment_signed(px, py, divider[0], divider[1], True, False)
    if num_segments <= _UNROLL_SEGMENTS:
        for j in range(1, num_segments):
            best = nearer(best, j)
        return best
    return jax.lax.fori_loop(1, num_segments, lambda j, b: nearer(b, j), best)


def signed_lateral_distance(points: Array, divider: Array) -> Array:
    r"""Signed distance from the divider polyline to each point, positive on its right, m.

    The divider runs in the direction of travel; the own lane is on its right. The nearest
    segment decides (the earlier one on an exact tie); the first and last segments extend as
    straight lines beyond the end vertices, so points before the start or after the end still
    get a lateral distance. Inside a segment the value is the perpendicular distance (smooth);
    where the nearest point is an interior vertex it is the distance to that vertex, signed by
    that segment.

    **Arguments:** ``points`` ``(..., 2)``; ``divider`` ``(V, 2)`` with ``V >= 2``.

    **Returns:** ``(...)``.
    """
    return _signed_distance_xy(points[..., 0], points[..., 1], divider)


def lane_margin(
    x: Array, y: Array, heading: Array, length: Array, width: Array, divider: Array
) -> Array:
    r"""$d_{veh}$: signed lateral distance from the divider to the nearest footprint corner, m.

    Positive while the whole footprint is in the own lane (right of the divider); negative by
    how far the footprint reaches across it.
    """
    if divider.shape[0] == 2:
        # A straight divider: the nearest corner is the centre's margin less the footprint's
        # half extent along the line's normal, with one sin and one cos per state.
        dx, dy = divider[1, 0] - divider[0, 0], divider[1, 1] - divider[0, 1]
        norm = jnp.sqrt(dx * dx + dy * dy)
        c, s = jnp.cos(heading), jnp.sin(heading)
        along = (c * dx + s * dy) / norm
        across = (s * dx - c * dy) / norm
        centre = _segment_signed(x, y, divider[0], divider[1], True, True)
        return centre - 0.5 * length * jnp.abs(across) - 0.5 * width * jnp.abs(along)
    margins = [
        _signed_distance_xy(cx, cy, divider) for cx, cy in _corners_xy(x, y, heading, length, width)
    ]
    out = margins[0]
    for m in margins[1:]:
        out = jnp.minimum(out, m)
    return out


def distance(ax: Array, ay: Array, bx: Array, by: Array) -> Array:
    r"""Euclidean distance between reference points, m (used for $d_{vc}$)."""
    return hypot(ax - bx, ay - by)


# --- Format-2 road lines: polylines that apply only alongside themselves -----------------------


def _projection_values(state, side, extend=False):
    signed, t, beyond, _, _, _, seg_length, start = state
    margin = signed if extend else jnp.where(beyond, jnp.inf, side * signed)
    return margin, start + t * seg_length


def _frenet_margin(state, side, heading, length, width):
    """The footprint's margin from the centre's projection: the centre's signed distance less
    the footprint's half extent along the normal of the nearest segment."""
    signed, t, beyond, _, ux, uy, seg_length, start = state
    c, s = jnp.cos(heading), jnp.sin(heading)
    along, across = c * ux + s * uy, s * ux - c * uy
    margin = side * signed - 0.5 * length * jnp.abs(across) - 0.5 * width * jnp.abs(along)
    return jnp.where(beyond, jnp.inf, margin), start + t * seg_length


def line_margin(
    x: Array,
    y: Array,
    heading: Array,
    length: Array,
    width: Array,
    line: Array,
    *,
    side: float = 1.0,
    window: int = 0,
    extend: bool = False,
) -> tuple[Array, Array]:
    r"""Footprint margin to a road line and the centre's arc coordinate along it, ``(K, T)``.

    Each state is projected onto the line once, at its centre: the nearest segment gives the
    centre's signed distance (positive on the line's right, times ``side``) and its arc
    coordinate (m, from the first vertex, continued along the end segments beyond the ends).
    The margin (m) is that distance less the footprint's half extent along the segment's
    normal, $\tfrac L2 |\sin(\psi - \theta)| + \tfrac W2 |\cos(\psi - \theta)|$ (exactly
    the nearest corner's distance while the footprint is alongside one segment). A centre
    whose nearest point lies beyond an end of the line is not affected (+inf).

    ``extend=True`` (format 1's divider, ends extended as straight lines): the margin is the
    smallest signed distance of the four corners, each projected on its own, as
    :func:`lane_margin` computes it.

    With ``window > 0`` (and more than ``2 window + 1`` segments) the nearest segment is
    searched among ``2 window + 1`` consecutive segments, picked per point by its coordinate
    along the line's chord (a bucket table), with no loop over time; each answer is proven
    (every segment outside the window is farther along the chord than the answer's
    distance), and if any point's proof fails every point is searched exhaustively, so the
    result is the exhaustive search's either way (docs/reasons.md, *Scale*).
    :func:`jaxreasons.make_scenario` sizes the window so that its candidates' proofs pass.
    """
    seg = Segments(line)

    def finish(states):
        if not extend:
            return _frenet_margin(states[0], side, heading, length, width)
        values = [_projection_values(st, side, extend) for st in states]
        margin = values[1][0]
        for m, _ in values[2:]:
            margin = jnp.minimum(margin, m)
        return margin, values[0][1]

    points = [(x, y), *_corners_xy(x, y, heading, length, width)] if extend else [(x, y)]

    def exhaustive():
        return finish([nearest_all(px, py, seg, extend) for px, py in points])

    if window == 0 or 2 * window + 1 >= seg.count or x.size == 0:
        return exhaustive()
    table = bucket_table(seg, window, extend)

    def search():
        return [bucketed_index(px, py, seg, table, window, extend) for px, py in points]

    def unproven():
        return [jnp.full(jnp.shape(px), -1, jnp.int32) for px, _ in points]

    # The search in a conditional of its own (false only for a NaN first coordinate, which
    # the exhaustive search then gives): with its result read twice, XLA:CPU would split
    # it into a dozen loops, about three times slower.
    x0 = x.reshape(-1)[0]
    found = jax.lax.cond(x0 == x0, search, unproven)
    proven = jnp.all(jnp.stack([jnp.all(j >= 0) for j in found]))

    def searched():
        states = [
            state_at(px, py, seg, j, extend) for (px, py), j in zip(points, found, strict=True)
        ]
        return finish(states)

    # a point whose answer is not proven: every point is searched exhaustively
    return jax.lax.cond(proven, searched, exhaustive)


def footprint_gap(ax, ay, ah, al, aw, bx, by, bh, bl, bw) -> Array:
    r"""Distance between two rectangular footprints (0 where they overlap), m.

    Each footprint: centre ``(x, y)`` (m), heading (rad), length and width (m); broadcastable.
    Separation by the separating-axis test on the four edge normals; otherwise the distance
    of the nearest corner-edge pair (for convex polygons the nearest points are a corner and
    an edge).
    """
    ca, sa, cb, sb = jnp.cos(ah), jnp.sin(ah), jnp.cos(bh), jnp.sin(bh)
    dx, dy = bx - ax, by - ay
    overlap = True
    for ux, uy in ((ca, sa), (-sa, ca), (cb, sb), (-sb, cb)):
        ra = 0.5 * al * jnp.abs(ux * ca + uy * sa) + 0.5 * aw * jnp.abs(-ux * sa + uy * ca)
        rb = 0.5 * bl * jnp.abs(ux * cb + uy * sb) + 0.5 * bw * jnp.abs(-ux * sb + uy * cb)
        overlap = overlap & (jnp.abs(dx * ux + dy * uy) <= ra + rb)
    corners_a = _corners_xy(ax, ay, ah, al, aw)
    corners_b = _corners_xy(bx, by, bh, bl, bw)
    best = jnp.full(jnp.shape(dx), jnp.inf, jnp.result_type(dx))
    for pts, poly in ((corners_a, corners_b), (corners_b, corners_a)):
        for i in range(4):
            (qx, qy), (rx, ry) = poly[i], poly[(i + 1) % 4]
            ex, ey = rx - qx, ry - qy
            e2 = ex * ex + ey * ey
            safe = jnp.where(e2 > 0, e2, 1.0)
            for px, py in pts:
                t = jnp.clip(((px - qx) * ex + (py - qy) * ey) / safe, 0.0, 1.0)
                d = hypot(px - qx - t * ex, py - qy - t * ey)
                best = jnp.minimum(best, d)
    return jnp.where(overlap, 0.0, best)
