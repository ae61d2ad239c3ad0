r"""The optimiser kit of the inverse searches: vmapped starts, ``lax.fori_loop`` of optax steps,
one ``jax.jit`` per search.

- :func:`project`: Euclidean projection onto the simplex shrunk by the floor
  (``optax.projections.projection_simplex``), so that $B(\mathbf w) > 0$ during a search.
- :func:`optimise`: ``steps`` optax steps in one loop whose carry keeps its dtypes.
- :func:`dual_projection`: exact Euclidean projection of many starts onto a linear set, by
  projected gradient ascent on the dual.
- :func:`penalty_search`: squared-hinge Adam descent into a (possibly non-convex) set.
- :func:`nearest_lagrangian`, :func:`balanced_lagrangian`: augmented-Lagrangian point solves
  (nearest to a reference; largest $B$) for the non-convex (threshold) sets.
- :func:`starts`: Dirichlet starts, a lattice and rows along the simplex edges.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxreasons.engine._aggregate import BalanceVariant, balance
from jaxreasons.inverse._problem import FLOOR, ProblemArrays, bucket


def start_bucket(m: int) -> int:
    """The padded start count: :func:`bucket` up to 512, then the next multiple of 256."""
    return bucket(m) if m <= 512 else -(-m // 256) * 256


def project(w: jax.Array) -> jax.Array:
    """Euclidean projection onto the simplex shrunk by the floor: ``w_i >= FLOOR``, sum 1."""
    import optax  # here, not at the top: importing optax takes 0.12-0.15 s

    n = w.shape[-1]
    room = 1.0 - n * FLOOR
    # optax's projection divides by an integer range inside: allowed under strict promotion
    with jax.numpy_dtype_promotion("standard"):
        out = FLOOR + room * optax.projections.projection_simplex((w - FLOOR) / room)
    return out.astype(w.dtype)


def constraints(w: jax.Array, arrays: ProblemArrays, variant: BalanceVariant):
    """Normalised constraint values ``g(w)`` (>= 0 when satisfied) and their activity mask."""
    lin = arrays.A @ w - arrays.c
    thr = balance(w, arrays.w_star, variant) * (arrays.T @ w) - arrays.theta
    return jnp.concatenate([lin, thr]), jnp.concatenate([arrays.lin_on, arrays.thr_on])


def violation(w: jax.Array, arrays: ProblemArrays, variant: BalanceVariant, target) -> jax.Array:
    g, on = constraints(w, arrays, variant)
    return 0.5 * jnp.sum(jnp.where(on, jax.nn.relu(target - g) ** 2, 0.0))


def _cast_like(tree, like):
    """``tree`` with every leaf cast to the dtype of the matching leaf of ``like``."""
    return jax.tree_util.tree_map(
        lambda x, y: jnp.asarray(x).astype(jnp.result_type(y)), tree, like
    )


def learning_rate(value, dtype):
    """A learning rate (a number or an optax schedule) whose values are ``dtype`` scalars."""
    if callable(value):

        def schedule(count):
            with jax.numpy_dtype_promotion("standard"):
                return jnp.asarray(value(count)).astype(dtype)

        return schedule
    return jnp.asarray(value).astype(dtype)


def optimise(opt, grad_fn, p0, steps, post=lambda p: p):
    """``steps`` optax steps from ``p0`` in one ``lax.fori_loop``:
    ``p <- post(apply_updates(p, update(grad_fn(p))))``.

    The loop carry keeps the dtypes of ``p0`` and of ``opt.init(p0)``: gradients, updates, the
    new parameters and the new optimiser state are cast back to them, so a float32 search
    traces with ``jax_enable_x64`` on (where a Python-float hyperparameter or a default-float
    intermediate would otherwise promote part of the state to float64)."""
    import optax

    state0 = opt.init(p0)

    def body(_, carry):
        p, s = carry
        grad = _cast_like(grad_fn(p), p)
        # optax mixes Python floats and int32 step counts: standard promotion inside it
        with jax.numpy_dtype_promotion("standard"):
            updates, s_new = opt.update(grad, s, p)
            p_new = optax.apply_updates(p, _cast_like(updates, p))
        return _cast_like(post(p_new), p), _cast_like(s_new, s)

    p, _ = lax.fori_loop(0, steps, body, (p0, state0))
    return p


def adam_descent(loss, w0: jax.Array, steps: int, lr_init: float, lr_final: float):
    import optax

    schedule = optax.exponential_decay(
        lr_init, transition_steps=steps, decay_rate=lr_final / lr_init
    )
    opt = optax.adam(learning_rate(schedule, w0.dtype))
    return optimise(opt, jax.grad(loss), project(w0), steps, project)


@jax.jit
def _dual_projection_jit(w0s, offsets, arrays: ProblemArrays, step, steps, target):
    r"""Euclidean projection of every start onto a linear set (vmapped over starts).

    $\min_{\mathbf w \in \Delta} \tfrac12\lVert\mathbf w - \mathbf w_0\rVert^2$ s.t.
    $A\mathbf w \ge \mathbf c + \delta$ (``offsets`` $\mathbf c$ per start, ``(N, M)``) by
    projected gradient ascent on the concave dual: $\mathbf w(\boldsymbol\lambda) =
    \Pi_\Delta(\mathbf w_0 + A^\top\boldsymbol\lambda)$, dual gradient $\mathbf c + \delta -
    A\mathbf w(\boldsymbol\lambda)$ (Danskin), optax SGD with Nesterov momentum and step
    $1/\lVert A\rVert_2^2$, then projection onto $\boldsymbol\lambda \ge 0$. The dual is
    smooth, so this converges to the exact projection.
    """
    import optax

    on = arrays.lin_on
    A = jnp.where(on[:, None], arrays.A, 0.0)
    opt = optax.sgd(learning_rate(step, A.dtype), momentum=0.9, nesterov=True)

    def one(w0, c):
        w0 = w0.astype(A.dtype)

        def neg_dual_gradient(lam):
            w = project(w0 + A.T @ lam)
            return jnp.where(on, A @ w - c - target, 0.0)

        lam = optimise(
            opt,
            neg_dual_gradient,
            jnp.zeros(A.shape[0], A.dtype),
            steps,
            optax.projections.projection_non_negative,
        )
        w = project(w0 + A.T @ lam)
        return w, 0.5 * jnp.sum(jnp.where(on, jax.nn.relu(c - A @ w) ** 2, 0.0))

    return jax.vmap(one)(w0s, offsets)


def _pad_starts(x: np.ndarray, size: int) -> np.ndarray:
    return np.concatenate([x, np.repeat(x[:1], size - x.shape[0], axis=0)])


def dual_step(A: np.ndarray) -> float:
    """The dual ascent's step $1/\\lVert A\\rVert_2^2$ for rows ``A``."""
    norm2 = float(np.linalg.norm(A, 2) ** 2) if A.size else 1.0
    return 1.0 / max(norm2, 1e-12)


def dual_projection(w0s, offsets, arrays: ProblemArrays, step: float, steps: int, target: float):
    """:func:`_dual_projection_jit` with the start count padded to a bucket (few compiles);
    ``offsets`` ``(N, M)`` or ``None`` (the problem's own ``c`` for every start)."""
    dtype = arrays.A.dtype
    w0s = np.asarray(w0s)
    count = w0s.shape[0]
    if offsets is None:
        offsets = np.broadcast_to(np.asarray(arrays.c), (count,) + arrays.c.shape)
    size = start_bucket(count)
    w, loss = _dual_projection_jit(
        jnp.asarray(_pad_starts(w0s, size), dtype),
        jnp.asarray(_pad_starts(np.asarray(offsets), size), dtype),
        arrays,
        jnp.asarray(step, dtype),
        jnp.asarray(steps),
        jnp.asarray(target, dtype),
    )
    return np.asarray(w)[:count], np.asarray(loss)[:count]


@functools.partial(jax.jit, static_argnames=("variant", "steps"))
def _penalty_search_jit(w0s, arrays: ProblemArrays, variant, steps, target):
    """Push every start into the (possibly non-convex) set by squared-hinge descent (Adam)."""

    def one(w0):
        w = adam_descent(lambda w: violation(w, arrays, variant, target), w0, steps, 0.05, 1e-6)
        return w, violation(w, arrays, variant, 0.0)

    return jax.vmap(one)(w0s)


def penalty_search(w0s, arrays: ProblemArrays, variant: BalanceVariant, steps: int, target: float):
    """:func:`_penalty_search_jit` with the start count padded (to at least 512)."""
    dtype = arrays.A.dtype
    w0s = np.asarray(w0s)
    count = w0s.shape[0]
    size = max(512, start_bucket(count))
    w, loss = _penalty_search_jit(
        jnp.asarray(_pad_starts(w0s, size), dtype),
        arrays,
        variant,
        steps,
        jnp.asarray(target, dtype),
    )
    return np.asarray(w)[:count], np.asarray(loss)[:count]


def _lagrangian_solve(
    objective: Callable,
    w0s,
    arrays: ProblemArrays,
    variant: BalanceVariant,
    target,
    outer: int = 25,
    inner: int = 120,
    rho: float = 10.0,
):
    r"""Local solves of $\min f(\mathbf w)$ s.t. $g(\mathbf w) \ge \delta$ on the simplex by the
    augmented Lagrangian method (vmapped over starts): outer multiplier updates
    $\lambda \leftarrow \max(0, \lambda - \rho(g - \delta))$, inner projected Adam on
    $f + \tfrac1{2\rho}\sum[\max(0, \lambda - \rho(g - \delta))^2 - \lambda^2]$ with a learning
    rate shrinking by 0.7 per outer step."""
    import optax

    def lagrangian(w, lam):
        g, on = constraints(w, arrays, variant)
        psi = jnp.where(on, jax.nn.relu(lam - rho * (g - target)) ** 2 - lam**2, 0.0)
        return objective(w) + jnp.sum(psi) / (2.0 * rho)

    def one(w0):
        w = project(w0.astype(arrays.A.dtype))
        lam = jnp.zeros_like(constraints(w, arrays, variant)[0])

        def outer_body(k, carry):
            w, lam = carry
            opt = optax.adam(learning_rate(0.02 * 0.7 ** k.astype(w.dtype), w.dtype))
            w = optimise(opt, lambda w: jax.grad(lagrangian)(w, lam), w, inner, project)
            g, on = constraints(w, arrays, variant)
            lam = jnp.where(on, jax.nn.relu(lam - rho * (g - target)), 0.0).astype(lam.dtype)
            return w, lam

        w, _ = lax.fori_loop(0, outer, outer_body, (w, lam))
        return w

    return jax.vmap(one)(w0s)


@functools.partial(jax.jit, static_argnames=("variant",))
def nearest_lagrangian(w0s, arrays: ProblemArrays, variant: BalanceVariant, reference, target):
    r"""Augmented-Lagrangian solves of $\min \tfrac12\lVert\mathbf w - \mathbf r\rVert^2$."""
    return _lagrangian_solve(
        lambda w: 0.5 * jnp.sum((w - reference) ** 2), w0s, arrays, variant, target
    )


@functools.partial(jax.jit, static_argnames=("variant",))
def balanced_lagrangian(w0s, arrays: ProblemArrays, variant: BalanceVariant, target):
    r"""Augmented-Lagrangian solves of $\max B(\mathbf w, \mathbf w^*)$."""
    return _lagrangian_solve(
        lambda w: -balance(w, arrays.w_star, variant), w0s, arrays, variant, target
    )


def with_rows(arrays: ProblemArrays, A_extra: np.ndarray, c_extra: np.ndarray) -> ProblemArrays:
    """``arrays`` with extra active linear rows ``A_extra w >= c_extra``."""
    dtype = arrays.A.dtype
    return dataclasses.replace(
        arrays,
        A=jnp.concatenate([arrays.A, jnp.asarray(A_extra, dtype)]),
        c=jnp.concatenate([arrays.c, jnp.asarray(c_extra, dtype)]),
        lin_on=jnp.concatenate([arrays.lin_on, jnp.ones(A_extra.shape[0], bool)]),
    )


def edge_rows(n: int, margin: float) -> tuple[np.ndarray, np.ndarray]:
    r"""The rows $w_i \ge$ ``margin`` normalised: ``(A (n, n), c (n,))``."""
    centred = np.eye(n) - 1.0 / n
    norm = np.linalg.norm(centred, axis=1)
    return centred / norm[:, None], (margin - 1.0 / n) / norm


def starts(n: int, num: int, seed: int, dtype, lattice: int = 0) -> np.ndarray:
    """``num`` uniform Dirichlet starts (``seed``), plus for ``lattice`` > 0 a simplex lattice
    and finer rows along the edges; ``(N, n)`` in ``dtype``. Cached (read-only)."""
    return _starts_cached(
        int(n), int(num), int(seed), jax.dtypes.canonicalize_dtype(dtype).name, int(lattice)
    )


@functools.lru_cache(maxsize=32)
def _starts_cached(n: int, num: int, seed: int, dtype: str, lattice: int) -> np.ndarray:
    from jaxreasons.weights._simplex import dirichlet_samples, simplex_grid

    # a bucketed number of samples, the first `num` kept: one compile for many sizes
    parts = [np.asarray(dirichlet_samples(seed, n, bucket(max(num, 256)), dtype=dtype))[:num]]
    if lattice:
        parts.append(np.asarray(simplex_grid(n, lattice, dtype=dtype)))
        # finer rows of starts along every edge, so that regions touching the boundary get
        # their boundary faces covered
        t = np.linspace(0.0, 1.0, 8 * lattice + 1)
        for i in range(n):
            for j in range(i + 1, n):
                edge = np.zeros((t.size, n))
                edge[:, i], edge[:, j] = t, 1.0 - t
                parts.append(edge)
    out = np.concatenate(parts, axis=0).astype(dtype)
    out.flags.writeable = False
    return out
