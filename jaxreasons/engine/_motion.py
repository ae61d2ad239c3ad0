r"""Finite differences of the candidates' paths: speed, accelerations and jerks.

Axis order: candidates ``K``, time steps ``T`` (last). Units: m, s, m/s, m/s^2, m/s^3.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from jaxreasons.engine._types import Candidates


def gradient(f: Array, dt: Array) -> Array:
    """Central differences along the last axis, one-sided at the ends (0 for one sample)."""
    steps = f.shape[-1]
    if steps == 1:
        return jnp.zeros_like(f)
    first = (f[..., 1:2] - f[..., 0:1]) / dt
    last = (f[..., -1:] - f[..., -2:-1]) / dt
    if steps == 2:
        return jnp.concatenate([first, last], axis=-1)
    return jnp.concatenate([first, (f[..., 2:] - f[..., :-2]) / (2.0 * dt), last], axis=-1)


def path_speed(x: Array, y: Array, dt: Array) -> Array:
    return jnp.sqrt(gradient(x, dt) ** 2 + gradient(y, dt) ** 2)


def motion(c: Candidates, dt: Array) -> Array:
    """``(K, T, 5)``: $v$, $a_{lon}$, $a_{lat} = v\\dot\\psi$, $j_{lon}$, $j_{lat}$."""
    v = path_speed(c.x, c.y, dt) if c.v is None else c.v
    a = gradient(v, dt) if c.a is None else c.a
    a_lat = v * gradient(jnp.unwrap(c.heading, axis=-1), dt)
    return jnp.stack([v, a, a_lat, gradient(a, dt), gradient(a_lat, dt)], axis=-1)
