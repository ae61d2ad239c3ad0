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

_UNROLL_SEGMENTS = 16


def _hypot(dx: Array, dy: Array) -> Array:
    """$\\sqrt{dx^2 + dy^2}$ with a finite gradient at 0."""
    sq = dx * dx + dy * dy
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def _corners_xy(x, y, heading, length, width) -> list[tuple[Array, Array]]:
    c, s = jnp.cos(heading), jnp.sin(heading)
    half_l, half_w = 0.5 * length, 0.5 * width
    out = []
    for sl, sw in ((1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)):
        lx, ly = sl * half_l, sw * half_w
        out.append((x + c * lx - s * ly, y + s * lx + c * ly))
    return out


def _segment_signed(px, py, a, b, first: Array | bool, last: Array | bool) -> Array:
    """Signed distance of points to segment a-b (a line beyond a first/last end)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    seg_len2 = dx * dx + dy * dy
    rx, ry = px - a[0], py - a[1]
    t = (rx * dx + ry * dy) / seg_len2
    lo = jnp.where(first, -jnp.inf, 0.0)
    hi = jnp.where(last, jnp.inf, 1.0)
    t_clamped = jnp.clip(t, lo, hi)
    cross = dx * ry - dy * rx
    perpendicular = -cross / jnp.sqrt(seg_len2)
    to_vertex = _hypot(rx - t_clamped * dx, ry - t_clamped * dy)
    return jnp.where(t_clamped != t, jnp.where(cross > 0, -to_vertex, to_vertex),
                     perpendicular)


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


def lane_margin(x: Array, y: Array, heading: Array, length: Array, width: Array,
                divider: Array) -> Array:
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
    margins = [_signed_distance_xy(cx, cy, divider)
               for cx, cy in _corners_xy(x, y, heading, length, width)]
    out = margins[0]
    for m in margins[1:]:
        out = jnp.minimum(out, m)
    return out


def distance(ax: Array, ay: Array, bx: Array, by: Array) -> Array:
    r"""Euclidean distance between reference points, m (used for $d_{vc}$)."""
    return _hypot(ax - bx, ay - by)
