r"""Points on the weight simplex $\Delta^{n-1} = \{\mathbf w : w_i \ge 0,\ \sum_i w_i = 1\}$.

Axis order in this module: weight points ``W``, agents ``n``.

- :func:`simplex_grid`: the regular lattice $w_i = k_i / N$ (``divisions`` $= N$); the paper's
  0.02 grid is ``divisions=50`` (1,326 points for $n = 3$).
- :func:`simplex_grid_blocks`: the same lattice, in the same order, as a generator of blocks, so a
  lattice too large for memory can be streamed through :func:`jaxreasons.sweep_summary`.
- :func:`dirichlet_samples` / :func:`dirichlet_blocks`: seeded samples, uniform on the simplex for
  ``concentration=1``.
- :func:`to_plane` / :func:`from_plane`: barycentric $\leftrightarrow$ Cartesian coordinates of the
  equilateral triangle used by every ternary figure (``n = 3``). The corners are

  ====================  ==============  =====================================
  agent (column of w)   weight          plane point (x, y)
  ====================  ==============  =====================================
  0 (first agent)       (1, 0, 0)       (0, 0), bottom left
  1 (second agent)      (0, 1, 0)       (1, 0), bottom right
  2 (third agent)       (0, 0, 1)       (1/2, sqrt(3)/2), top
  ====================  ==============  =====================================

  so $(x, y) = w_1 (1, 0) + w_2 (\tfrac12, \tfrac{\sqrt3}{2})$ (0-based $w_0, w_1, w_2$) and the
  side length is 1. For the paper's agents (policymaker, driver, cyclist) the cyclist is at the top.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons import _checks as check
from jaxreasons._errors import InputError

#: Cartesian coordinates of the triangle's corners, one row per agent (see the module docstring).
TRIANGLE_VERTICES = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, math.sqrt(3.0) / 2.0]])

#: Largest lattice :func:`simplex_grid` builds in one array (beyond: :func:`simplex_grid_blocks`).
MAX_GRID_POINTS = 50_000_000


def _check_n(n, field: str = "n") -> int:
    return check.integer(n, field, minimum=2)


def _check_divisions(divisions, field: str = "divisions") -> int:
    return check.integer(divisions, field)


def grid_size(n: int, divisions: int) -> int:
    r"""Number of lattice points $\binom{N + n - 1}{n - 1}$ of :func:`simplex_grid`."""
    n = _check_n(n)
    divisions = _check_divisions(divisions)
    return math.comb(divisions + n - 1, n - 1)


def _compositions(n: int, total: int) -> np.ndarray:
    """All ``(k_0..k_{n-1})`` with ``k_i >= 0`` and sum ``total``, lexicographic in k_0, k_1, ..."""
    if n == 1:
        return np.array([[total]], dtype=np.int64)
    if n == 2:
        first = np.arange(total + 1, dtype=np.int64)
        return np.stack([first, total - first], axis=1)
    parts = []
    for head in range(total + 1):
        rest = _compositions(n - 1, total - head)
        parts.append(np.concatenate([np.full((rest.shape[0], 1), head, np.int64), rest], axis=1))
    return np.concatenate(parts, axis=0)


def _composition_slabs(n: int, total: int, max_points: int) -> Iterator[np.ndarray]:
    """:func:`_compositions` in order, in pieces of at most ``max(max_points, total + 1)`` rows."""
    if n <= 2 or math.comb(total + n - 1, n - 1) <= max_points:
        yield _compositions(n, total)
        return
    for first in range(total + 1):
        for rest in _composition_slabs(n - 1, total - first, max_points):
            yield np.concatenate([np.full((rest.shape[0], 1), first, np.int64), rest], axis=1)


def simplex_grid(n: int, divisions: int, dtype=None) -> Array:
    r"""The regular simplex lattice $\{\mathbf k / N : k_i \in \mathbb N,\ \sum_i k_i = N\}$.

    **Arguments:**

    - ``n``: number of agents $n \ge 2$.
    - ``divisions``: $N \ge 1$; the spacing is $1/N$ (``50`` is the paper's 0.02 grid).
    - ``dtype``: floating dtype (default: JAX's default float).

    **Returns:** ``(W, n)`` with $W = \binom{N+n-1}{n-1}$ rows, ordered lexicographically in
    $(k_0, k_1, \dots)$; the corners and edges ($w_i = 0$) are included. Dimensionless.
    """
    n = _check_n(n)
    divisions = _check_divisions(divisions)
    size = math.comb(divisions + n - 1, n - 1)
    if size > MAX_GRID_POINTS:
        raise InputError(
            "divisions",
            f"a lattice of at most {MAX_GRID_POINTS} points in one array "
            "(stream larger ones with simplex_grid_blocks)",
            f"{size} points",
        )
    dtype = dtype or jnp.result_type(float)
    return jnp.asarray(_compositions(n, divisions) / divisions, dtype=dtype)


def simplex_grid_blocks(
    n: int, divisions: int, block_size: int = 1 << 20, dtype=np.float64
) -> Iterator[np.ndarray]:
    """:func:`simplex_grid` as NumPy blocks of ``block_size`` rows (the last may be shorter).

    Memory stays at a few blocks whatever the lattice size. The rows come in the same order as
    :func:`simplex_grid`.
    """
    n = _check_n(n)
    divisions = _check_divisions(divisions)
    block_size = check.integer(block_size, "block_size")
    pending: list[np.ndarray] = []
    count = 0
    for slab in _composition_slabs(n, divisions, block_size):
        pending.append(slab)
        count += slab.shape[0]
        while count >= block_size:
            joined = np.concatenate(pending, axis=0)
            yield (joined[:block_size] / divisions).astype(dtype)
            rest = joined[block_size:]
            pending = [rest] if rest.shape[0] else []
            count = rest.shape[0]
    if count:
        yield (np.concatenate(pending, axis=0) / divisions).astype(dtype)


def _check_num(num, field: str = "num") -> int:
    return check.integer(num, field)


def _check_concentration(concentration, n: int) -> np.ndarray:
    c = np.asarray(concentration, dtype=np.float64)
    if c.ndim not in (0, 1) or (c.ndim == 1 and c.shape[0] != n):
        raise InputError("concentration", f"a positive scalar or {n} values", repr(c.shape))
    if not np.all(np.isfinite(c)) or np.any(c <= 0):
        raise InputError("concentration", "positive finite values", repr(c.tolist()))
    return np.broadcast_to(c, (n,))


def dirichlet_samples(
    seed: int | Array, n: int, num: int, concentration: float | Array = 1.0, dtype=None
) -> Array:
    r"""``num`` seeded samples of $\mathbf w \sim \mathrm{Dirichlet}(\boldsymbol\alpha)$.

    **Arguments:**

    - ``seed``: an integer seed or a ``jax.random`` key.
    - ``n``: number of agents.
    - ``num``: number of samples.
    - ``concentration``: $\alpha$, a scalar or ``(n,)``; ``1`` is uniform on the simplex (the
      SMAA "no preference information" prior), larger values concentrate near
      $\boldsymbol\alpha / \sum\alpha$.

    **Returns:** ``(num, n)``, rows on the simplex. The same seed gives the same samples.
    """
    n = _check_n(n)
    num = _check_num(num)
    alpha = _check_concentration(concentration, n)
    dtype = dtype or jnp.result_type(float)
    key = jax.random.key(seed) if isinstance(seed, (int, np.integer)) else seed
    return _dirichlet(key, alpha, num, dtype)


def _dirichlet(key, alpha: np.ndarray, num: int, dtype) -> Array:
    """Normalised exponentials when every alpha is 1 (exactly uniform, and much faster than the
    gamma sampler), normalised gammas otherwise."""
    uniform = bool(np.all(alpha == 1.0))
    return _dirichlet_jit(key, jnp.asarray(alpha, dtype), num=num, uniform=uniform)


@partial(jax.jit, static_argnames=("num", "uniform"))
def _dirichlet_jit(key, alpha, *, num, uniform):
    if uniform:
        e = jax.random.exponential(key, (num, alpha.shape[0]), dtype=alpha.dtype)
        return e / jnp.sum(e, axis=-1, keepdims=True)
    return jax.random.dirichlet(key, alpha, shape=(num,), dtype=alpha.dtype)


def dirichlet_blocks(
    seed: int,
    n: int,
    num: int,
    block_size: int = 1 << 20,
    concentration: float | Array = 1.0,
    dtype=None,
) -> Iterator[Array]:
    """``num`` Dirichlet samples as blocks of ``block_size`` rows, block ``b`` drawn from
    ``fold_in(key(seed), b)``; memory stays at one block whatever ``num``."""
    n = _check_n(n)
    num = _check_num(num)
    block_size = check.integer(block_size, "block_size")
    alpha = _check_concentration(concentration, n)
    dtype = dtype or jnp.result_type(float)
    key = jax.random.key(seed)
    for b, start in enumerate(range(0, num, block_size)):
        block = _dirichlet(jax.random.fold_in(key, b), alpha, block_size, dtype)
        yield block[: min(block_size, num - start)]


def to_plane(w) -> np.ndarray:
    """Barycentric ``(..., 3)`` -> Cartesian ``(..., 2)`` in the triangle of the module docstring.

    Rows need not be normalised: they are divided by their sum first.
    """
    w = np.asarray(w, dtype=np.float64)
    if w.shape[-1] != 3:
        raise InputError("w", "barycentric coordinates with 3 columns", repr(w.shape))
    w = w / np.sum(w, axis=-1, keepdims=True)
    return w @ TRIANGLE_VERTICES


def from_plane(xy) -> np.ndarray:
    """Cartesian ``(..., 2)`` -> barycentric ``(..., 3)``; the inverse of :func:`to_plane`.

    Points outside the triangle get a negative coordinate.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.shape[-1] != 2:
        raise InputError("xy", "plane coordinates with 2 columns", repr(xy.shape))
    w2 = xy[..., 1] / TRIANGLE_VERTICES[2, 1]
    w1 = xy[..., 0] - 0.5 * w2
    return np.stack([1.0 - w1 - w2, w1, w2], axis=-1)
