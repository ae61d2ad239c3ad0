r"""Temporal aggregation $\Phi$, agent and weight aggregation, the balance function $B$, selection.

Axis order in this module: candidates ``K``, reasons ``R``, agents ``n``, time steps ``T = p + 1``.
All functions are pure and batch over leading axes where stated.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
from jax import Array

from jaxreasons import _checks as check
from jaxreasons._errors import InputError

PhiName = Literal["mean", "min", "discounted", "trapezoid"]
BalanceVariant = Literal["formula", "reported"]

PHI_NAMES: tuple[str, ...] = ("mean", "min", "discounted", "trapezoid")
BALANCE_VARIANTS = check.BALANCE_VARIANTS


def temporal_aggregate(
    f: Array,
    phi: PhiName = "mean",
    discount: Array | float = 0.95,
    axis: int = -1,
    num_steps: Array | int | None = None,
) -> Array:
    r"""Trajectory value $F = \Phi(\{f_l\}_{l=0}^{p})$ over the time axis ``axis`` (default last).

    - ``"mean"``: the paper's uniform average $\frac{1}{p+1}\sum_l f_l$.
    - ``"min"``: the worst step, $\min_l f_l$.
    - ``"discounted"``: $\sum_l \gamma^l f_l / \sum_l \gamma^l$ with $\gamma$ = ``discount``
      per step (dimensionless, in (0, 1]); early steps count more.
    - ``"trapezoid"``: the trapezoidal integral $\int f\,dt$ divided by the horizon $p\,\Delta t$,
      i.e. a time average by the trapezoid rule (the end points count half). Multiply by the
      horizon in seconds for the cumulative integral cost in s.

    Every variant maps values in [0, 1] to [0, 1]. ``phi`` is static; ``discount`` may be traced.

    ``num_steps`` (optional, may be traced): only the first ``num_steps`` entries along
    ``axis`` are the trajectory's steps, the rest are padding (scenes of several lengths
    padded to one). Padded entries add exact zeros to the sums and are skipped by the min,
    so the result is ``temporal_aggregate`` of the first ``num_steps`` entries.
    """
    axis = axis % f.ndim
    steps = f.shape[axis]
    if num_steps is not None:
        return _padded_aggregate(f, phi, discount, axis, num_steps)
    if phi == "mean":
        return jnp.mean(f, axis=axis)
    if phi == "min":
        return jnp.min(f, axis=axis)
    if phi == "discounted":
        shape = [1] * f.ndim
        shape[axis] = steps
        gamma = jnp.asarray(discount, dtype=f.dtype) ** jnp.arange(steps, dtype=f.dtype)
        return jnp.sum(f * gamma.reshape(shape), axis=axis) / jnp.sum(gamma)
    if phi == "trapezoid":
        first = jax.lax.index_in_dim(f, 0, axis, keepdims=False)
        if steps == 1:
            return first
        last = jax.lax.index_in_dim(f, steps - 1, axis, keepdims=False)
        total = jnp.sum(f, axis=axis)
        return (total - 0.5 * (first + last)) / (steps - 1)
    raise InputError("phi", f"one of {', '.join(PHI_NAMES)}", repr(phi))


def _padded_aggregate(f: Array, phi: str, discount, axis: int, num_steps) -> Array:
    steps = f.shape[axis]
    count = jnp.asarray(num_steps)
    shape = [1] * f.ndim
    shape[axis] = steps
    valid = (jnp.arange(steps, dtype=count.dtype) < count).reshape(shape)
    length = count.astype(f.dtype)
    if phi == "mean":
        return jnp.sum(jnp.where(valid, f, 0.0), axis=axis) / length
    if phi == "min":
        return jnp.min(jnp.where(valid, f, jnp.inf), axis=axis)
    if phi == "discounted":
        gamma = jnp.asarray(discount, dtype=f.dtype) ** jnp.arange(steps, dtype=f.dtype)
        gamma = jnp.where(valid, gamma.reshape(shape), 0.0)
        return jnp.sum(f * gamma, axis=axis) / jnp.sum(gamma)
    if phi == "trapezoid":
        first = jax.lax.index_in_dim(f, 0, axis, keepdims=False)
        last = jnp.take(f, jnp.maximum(count - 1, 0), axis=axis)
        total = jnp.sum(jnp.where(valid, f, 0.0), axis=axis)
        inner = (total - 0.5 * (first + last)) / jnp.maximum(length - 1, 1)
        return jnp.where(count > 1, inner, first)
    raise InputError("phi", f"one of {', '.join(PHI_NAMES)}", repr(phi))


def agent_aggregate(
    reason_values: Array, alpha: Array, reason_agent: tuple[int, ...], n_agents: int
) -> Array:
    r"""Agent scores $S_i = \sum_b \alpha_{ib} F_{ib}$.

    **Arguments:**

    - ``reason_values``: $F$, shape ``(..., R)``.
    - ``alpha``: $\alpha$, shape ``(R,)``, one weight per reason; those of one agent sum to 1.
    - ``reason_agent``: static, the agent index of each reason.
    - ``n_agents``: static, $n$.

    **Returns:** shape ``(..., n)``.
    """
    # Unrolled adds in reason order, not a matrix product: a product's summation order
    # depends on the batch shape (one scene, a padded batch), which would move the last bit.
    alpha = alpha.astype(reason_values.dtype)
    columns: list[Array] = []
    for i in range(n_agents):
        terms = [alpha[b] * reason_values[..., b] for b, a in enumerate(reason_agent) if a == i]
        column = terms[0] if terms else jnp.zeros(reason_values.shape[:-1], reason_values.dtype)
        for term in terms[1:]:
            column = column + term
        columns.append(column)
    return jnp.stack(columns, axis=-1)


def weighted_score(agent_scores: Array, w: Array) -> Array:
    r"""Unbalanced score $S_w = \sum_i w_i S_i$: ``(..., n) x (n,) -> (...)``, summed in agent
    order (the same bits for one scene and for a padded batch of scenes)."""
    w = w.astype(agent_scores.dtype)
    return _sum_agents(agent_scores * w.reshape((1,) * (agent_scores.ndim - 1) + w.shape))


def _sum_agents(x: Array) -> Array:
    """``x (..., n)`` summed over the last axis by unrolled adds in a fixed order.

    A reduction over a short axis is vectorised differently for different batch shapes,
    which moves the last bit; fixed-order adds keep B bit-identical however a weight sweep
    is chunked or sharded.
    """
    total = x[..., 0]
    for i in range(1, x.shape[-1]):
        total = total + x[..., i]
    return total


def balance(w: Array, w_star: Array | None = None, variant: BalanceVariant = "formula") -> Array:
    r"""Agent balance $B(\mathbf w, \mathbf w^*)$, batched over the leading axes of ``w (..., n)``.

    ``variant="formula"`` is the paper's printed eq. (6):

    $$B = \Big(1 - \frac{\sqrt{\tfrac1n\sum_i (w_i - w^*_i)^2}}{\lVert \mathbf w^*\rVert_2}\Big)
          \cdot \min_i \frac{w_i}{w^*_i}$$

    It gives 1 at $\mathbf w = \mathbf w^*$ and 0.40404 at (0.2, 0.6, 0.2) with uniform
    $\mathbf w^*$. ``variant="reported"`` drops the division by $\lVert\mathbf w^*\rVert_2$,
    $B = (1 - \mathrm{RMS}(\mathbf w - \mathbf w^*)) \cdot \min_i w_i / w^*_i$, which reproduces the
    paper's quoted value 0.487 at that point. Both are 0 when any $w_i = 0$.

    ``w_star`` defaults to uniform weights $1/n$; it must be strictly positive.
    Dimensionless.
    """
    w = jnp.asarray(w)
    if not jnp.issubdtype(w.dtype, jnp.floating):
        w = w.astype(jnp.result_type(float))
    n = w.shape[-1]
    if w_star is None:
        w_star = jnp.full((n,), 1.0 / n, dtype=w.dtype)
    else:
        w_star = jnp.asarray(w_star, dtype=w.dtype)
    w_star = jnp.broadcast_to(w_star, w.shape)
    mean_sq = _sum_agents((w - w_star) ** 2) / n
    # NaN-safe square root: B has a kink at w = w*, and its gradient must stay finite there.
    positive = mean_sq > 0
    rms = jnp.where(positive, jnp.sqrt(jnp.where(positive, mean_sq, 1.0)), 0.0)
    if check.balance_variant(variant, "variant") == "formula":
        deviation = rms / jnp.sqrt(_sum_agents(w_star**2))
    else:
        deviation = rms
    ratio = w / w_star
    smallest = ratio[..., 0]
    for i in range(1, n):
        smallest = jnp.minimum(smallest, ratio[..., i])
    return (1.0 - deviation) * smallest


def select(scores: Array) -> Array:
    r"""$T^* = \arg\max_a S(T_a)$ over the last axis; exact ties go to the lowest index.

    Where every score is equal (for example on the simplex edges, where $B = 0$) the lowest
    index is returned too; callers that must report "no preference" compare the best and
    second-best scores (see :func:`jaxreasons.sweep`). A NaN score is never selected (it
    ranks below every number); where every score is NaN the lowest index is returned.
    """
    return jnp.argmax(jnp.where(jnp.isnan(scores), -jnp.inf, scores), axis=-1)
