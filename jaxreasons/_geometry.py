r"""Geometry the reasons measure: footprints, signed lateral distance to the divider, distances.

Units are metres and radians. All functions are pure, differentiable (NaN-safe at zero
distance) and batch by ``jax.vmap`` or by broadcasting over leading axes.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def _safe_norm(v: Array) -> Array:
    """Euclidean norm over the last axis with a finite gradient at 0."""
    sq = jnp.sum(v * v, axis=-1)
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def footprint_corners(x: Array, y: Array, heading: Array, length: Array, width: Array) -> Array:
    """Corners of the rectangular footprint centred at (x, y), heading-aware.

    **Arguments:** ``x``, ``y`` (m), ``heading`` (rad, counter-clockwise from +x), broadcastable;
    ``length``, ``width`` (m).

    **Returns:** ``(..., 4, 2)``: front-left, front-right, rear-right, rear-left.
    """
    half_l = 0.5 * length
    half_w = 0.5 * width
    local = jnp.stack([
        jnp.stack([half_l, half_w]),
        jnp.stack([half_l, -half_w]),
        jnp.stack([-half_l, -half_w]),
        jnp.stack([-half_l, half_w]),
    ])
    c = jnp.cos(heading)[..., None]
    s = jnp.sin(heading)[..., None]
    gx = x[..., None] + c * local[:, 0] - s * local[:, 1]
    gy = y[..., None] + s * local[:, 0] + c * local[:, 1]
    return jnp.stack([gx, gy], axis=-1)


def signed_lateral_distance(points: Array, divider: Array) -> Array:
    r"""Signed distance from the divider polyline to each point, positive on its right, m.

    The divider runs in the direction of travel; the own lane is on its right. The nearest
    segment decides; the first and last segments extend as straight lines beyond the end
    vertices, so points before the start or after the end still get a lateral distance.
    Inside a segment the value is the perpendicular distance (smooth); where the nearest
    point is an interior vertex it is the distance to that vertex, signed by that segment.

    **Arguments:** ``points`` ``(..., 2)``; ``divider`` ``(V, 2)`` with ``V >= 2``.

    **Returns:** ``(...)``.
    """
    # Segments on a leading axis, components rather than a trailing (..., 2) axis, and no
    # argmin: each of these keeps XLA:CPU vectorised over the points.
    px, py = points[..., 0], points[..., 1]
    expand = (slice(None),) + (None,) * px.ndim
    ax, ay = divider[:-1, 0][expand], divider[:-1, 1][expand]
    dx, dy = (divider[1:, 0] - divider[:-1, 0])[expand], (divider[1:, 1] - divider[:-1, 1])[expand]
    seg_len2 = dx * dx + dy * dy
    rx, ry = px - ax, py - ay
    t = (rx * dx + ry * dy) / seg_len2
    segment = jnp.arange(divider.shape[0] - 1)[expand]
    lo = jnp.where(segment == 0, -jnp.inf, 0.0)
    hi = jnp.where(segment == divider.shape[0] - 2, jnp.inf, 1.0)
    t_clamped = jnp.clip(t, lo, hi)
    ox, oy = rx - t_clamped * dx, ry - t_clamped * dy
    cross = dx * ry - dy * rx
    perpendicular = -cross / jnp.sqrt(seg_len2)
    sq = ox * ox + oy * oy
    positive = sq > 0
    to_vertex = jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)
    signed = jnp.where(t_clamped != t, jnp.where(cross > 0, -to_vertex, to_vertex),
                       perpendicular)
    if signed.shape[0] == 1:
        return signed[0]
    magnitude = jnp.abs(signed)
    nearest = magnitude == jnp.min(magnitude, axis=0, keepdims=True)
    return jnp.max(jnp.where(nearest, signed, -jnp.inf), axis=0)


def lane_margin(x: Array, y: Array, heading: Array, length: Array, width: Array,
                divider: Array) -> Array:
    r"""$d_{veh}$: signed lateral distance from the divider to the nearest footprint corner, m.

    Positive while the whole footprint is in the own lane (right of the divider); negative by
    how far the footprint reaches across it.
    """
    corners = footprint_corners(x, y, heading, length, width)
    return jnp.min(signed_lateral_distance(corners, divider), axis=-1)


def distance(ax: Array, ay: Array, bx: Array, by: Array) -> Array:
    r"""Euclidean distance between reference points, m (used for $d_{vc}$)."""
    return _safe_norm(jnp.stack([ax - bx, ay - by], axis=-1))
