r"""The time-loop driver of the reason kernels: every reason over time, the stateful ones
folded in one ``lax.scan`` (the fold strategy of :func:`jaxreasons.agent_scores`).

Axis order: reasons ``R``, time steps ``T``, candidates ``K``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons.engine._inputs import reason_context, select_entities, time_major_inputs
from jaxreasons.engine._model import agent_model
from jaxreasons.engine._reasons import PER_CANDIDATE, run_reason_on_candidates


def run_all(
    scenario, selection, overrides, params, temperature, fold=None, table=False
) -> list[Array]:
    inputs = time_major_inputs(scenario)
    params = scenario.params if params is None else params
    if temperature is not None:
        temperature = jnp.asarray(temperature, dtype=scenario.candidates.x.dtype)
    reasons = agent_model(scenario.agents).reasons
    jobs = []
    for r, reason in enumerate(reasons):
        idx = selection[r] if selection else None
        ctx = reason_context(
            scenario, params, temperature, idx, overrides[r] if overrides else None
        )
        jobs.append((reason, select_entities(inputs, idx), ctx))
    if fold is None:
        return [run_reason_on_candidates(reason, x, ctx) for reason, x, ctx in jobs]
    stateful = [r for r, job in enumerate(jobs) if job[0].init is not None]
    values = fold_stateful([jobs[r] for r in stateful], fold, table)
    folded = dict(zip(stateful, values, strict=True))
    return [
        folded[r] if r in folded else run_reason_on_candidates(reason, x, ctx, fold)
        for r, (reason, x, ctx) in enumerate(jobs)
    ]


def is_plain_scalar(leaf, dtype) -> bool:
    """A 0-d array (or tracer) of ``dtype``, not weakly typed: it may travel in a table."""
    if not isinstance(leaf, (jax.Array, np.ndarray)) or np.ndim(leaf) != 0:
        return False
    aval = jax.typeof(leaf)
    return aval.dtype == dtype and not getattr(aval, "weak_type", False)


#: Largest loop state (elements) that :func:`fold_stateful` carries as one stacked array.
MERGED_STATE_MAX = 64


def fold_stateful(jobs, fold: str, table: bool = False) -> list[Array]:
    r"""Every stateful reason's values folded over time (``"sum"`` or ``"min"``), ``(K,)`` each,
    in ONE ``lax.scan`` whose carry holds all their counters.

    The same arithmetic per reason and step as :func:`run_reason_on_candidates` with
    ``reduce=fold`` (so the same values, bit for bit); one loop over time instead of one per
    reason, because on XLA:CPU each loop iteration has a fixed cost that dominates at the
    paper's size (four candidates). The paper's counters also have a closed form,
    $t_l = t_0 + \Delta t \sum_{j<l} g_j$, as an exclusive ``cumsum`` over time with the
    values mapped over all steps at once; measured on XLA:CPU (2 cores) it was slower than
    this scan for ``agent_scores`` at every size tried (85 against 107 us for the paper's four
    candidates, 1.8 against 4.2 ms at 1,000 x 100 and 30 against 93 ms at 10,000 x 100),
    so the scan stays.

    ``table`` (static) is for programs whose scenario scalars are computed values, such as
    :func:`jaxreasons.sweep_scenario`'s slices of its packed vector. XLA:CPU materialises
    each loop constant and each part of the loop state in a kernel of its own before the
    loop; at the paper's size those dozen tiny kernels cost more than the loop. So the
    contexts' scalars (parameters, $\Delta t$, counter starts) enter the loop as one
    ``(T, m)`` per-step table whose rows are read inside the fused step, and a state of at
    most ``MERGED_STATE_MAX`` elements is carried as one stacked ``(m, K)`` array (its
    per-step stacking grows with ``K``: at ``K = 100`` it was slower than separate parts).
    Where the scalars are the program's own arguments they cost nothing as constants, so
    :func:`agent_scores` leaves ``table`` off. Same values, same arithmetic, same bits.
    """
    if not jobs:
        return []
    num_candidates = jobs[0][1].d_vc.shape[1]
    dtype = jobs[0][1].d_vc.dtype
    combine = jnp.add if fold == "sum" else jnp.minimum
    start = jnp.full((num_candidates,), 0.0 if fold == "sum" else jnp.inf, dtype)
    steps = [jax.vmap(reason.step, in_axes=(0, PER_CANDIDATE, None)) for reason, _, _ in jobs]
    carries = tuple(
        jax.tree_util.tree_map(
            lambda c: jnp.broadcast_to(c, (num_candidates, *jnp.shape(c))), reason.init(ctx)
        )
        for reason, _, ctx in jobs
    )

    ctx_leaves, ctx_def = jax.tree_util.tree_flatten([ctx for _, _, ctx in jobs])
    scalar_at = [i for i, leaf in enumerate(ctx_leaves) if table and is_plain_scalar(leaf, dtype)]
    num_steps = jobs[0][1].d_vc.shape[0]
    rows = (
        jnp.broadcast_to(jnp.stack([ctx_leaves[i] for i in scalar_at]), (num_steps, len(scalar_at)))
        if scalar_at
        else jnp.zeros((num_steps, 0), dtype)
    )

    def body(state, xs):
        inner, acc = state
        step_inputs, row = xs
        leaves = list(ctx_leaves)
        for j, i in enumerate(scalar_at):
            leaves[i] = row[j]
        ctxs = jax.tree_util.tree_unflatten(ctx_def, leaves)
        new_inner, new_acc = [], []
        for (reason, _, _), ctx, step, carry, total, x in zip(
            jobs, ctxs, steps, inner, acc, step_inputs, strict=True
        ):
            with jax.named_scope(reason.name):
                carry, value = step(carry, x, ctx)
            new_inner.append(carry)
            new_acc.append(combine(total, value))
        return (tuple(new_inner), tuple(new_acc)), None

    xs = (tuple(x for _, x, _ in jobs), rows)
    state = (carries, (start,) * len(jobs))
    state_leaves, state_def = jax.tree_util.tree_flatten(state)
    merge = (
        table
        and len(state_leaves) * num_candidates <= MERGED_STATE_MAX
        and all(leaf.shape == (num_candidates,) and leaf.dtype == dtype for leaf in state_leaves)
    )
    if merge:

        def merged_body(merged, xs):
            parts = jax.tree_util.tree_unflatten(
                state_def, [merged[j] for j in range(len(state_leaves))]
            )
            new, _ = body(parts, xs)
            return jnp.stack(jax.tree_util.tree_leaves(new)), None

        merged, _ = jax.lax.scan(merged_body, jnp.stack(state_leaves), xs)
        _, acc = jax.tree_util.tree_unflatten(state_def, list(merged))
        return list(acc)
    (_, acc), _ = jax.lax.scan(body, state, xs)
    return list(acc)
