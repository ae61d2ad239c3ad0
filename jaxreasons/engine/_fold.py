r"""The time-loop drivers of the reason kernels: every reason's per-step values (stored), or
their trajectory values $F = \Phi(f)$ folded in ONE ``lax.scan`` over time (the plan of
:func:`jaxreasons.agent_scores`, :func:`jaxreasons.evaluate` and the batch).

Axis order: reasons ``R``, time steps ``T``, candidates ``K``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons._errors import InputError
from jaxreasons.engine._inputs import reason_context, select_entities, time_major_inputs_jit
from jaxreasons.engine._model import agent_model
from jaxreasons.engine._reasons import candidate_step, run_reason_on_candidates

#: The aggregations $\Phi$ that :func:`fold_over_time` folds (the others reduce stored values).
FOLDS = ("mean", "min")


def reason_jobs(scenario, selection, overrides, params, temperature) -> list[tuple]:
    """``(reason, its time-major inputs, its context)`` for every reason in agent order."""
    inputs = time_major_inputs_jit(scenario)
    params = scenario.params if params is None else params
    if temperature is not None:
        temperature = jnp.asarray(temperature, dtype=scenario.candidates.x.dtype)
    jobs = []
    for r, reason in enumerate(agent_model(scenario.agents).reasons):
        idx = selection[r] if selection else None
        ctx = reason_context(
            scenario, params, temperature, idx, overrides[r] if overrides else None
        )
        jobs.append((reason, select_entities(inputs, idx), ctx))
    return jobs


def run_all(scenario, selection, overrides, params, temperature, jobs=None) -> list[Array]:
    """Every reason's per-step values $f$, ``(T, K)`` each (``jobs``: those of
    :func:`reason_jobs`, when the program has traced them already)."""
    if jobs is None:
        jobs = reason_jobs(scenario, selection, overrides, params, temperature)
    return [run_reason_on_candidates(reason, x, ctx) for reason, x, ctx in jobs]


def is_plain_scalar(leaf, dtype) -> bool:
    """A 0-d array (or tracer) of ``dtype``, not weakly typed: it may travel in a table."""
    if not isinstance(leaf, (jax.Array, np.ndarray)) or np.ndim(leaf) != 0:
        return False
    aval = jax.typeof(leaf)
    return aval.dtype == dtype and not getattr(aval, "weak_type", False)


#: Largest loop state (elements) that :func:`fold_over_time` carries as one stacked array.
MERGED_STATE_MAX = 64


def fold_over_time(
    scenario,
    selection,
    overrides,
    params,
    temperature,
    phi: str = "mean",
    table: bool = False,
    num_steps=None,
    jobs=None,
) -> Array:
    r"""$F$ ``(K, R)``: every reason's values folded over time in ONE ``lax.scan``, the
    ``"mean"`` $\sum_l f_l / (p+1)$ as a running sum in step order, or the ``"min"``.

    A reduction over stored ``(T, K)`` values is vectorised by XLA differently for different
    shapes, which moves the last bit; the running sum adds in step order whatever the number
    of candidates or steps. ``num_steps`` (traced) counts the real steps of a scene padded in
    time (the batch's buckets): a padded step adds an exact zero (the min skips it).

    One loop for all reasons, stateful or not, because on XLA:CPU each loop iteration has a
    fixed cost that dominates at the paper's size (four candidates). The paper's counters
    also have a closed form, $t_l = t_0 + \Delta t \sum_{j<l} g_j$, as an exclusive ``cumsum``
    over time with the values mapped over all steps at once; measured on XLA:CPU (2 cores) it
    was slower than this scan at every size tried (85 against 107 us for the paper's four
    candidates, 1.8 against 4.2 ms at 1,000 x 100 and 30 against 93 ms at 10,000 x 100).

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
    if phi not in FOLDS:
        raise InputError("phi", f"one of {', '.join(FOLDS)}", repr(phi))
    if jobs is None:
        jobs = reason_jobs(scenario, selection, overrides, params, temperature)
    num_candidates, total_steps = scenario.candidates.x.shape
    dtype = scenario.candidates.x.dtype
    use_min = phi == "min"
    identity = jnp.inf if use_min else 0.0
    start = jnp.full((num_candidates,), identity, dtype)
    real = None
    if num_steps is not None:
        count = jnp.asarray(num_steps)
        real = jnp.arange(total_steps, dtype=count.dtype) < count

    def stepper(reason):
        if reason.init is None:
            stateless = candidate_step(reason.step, False)
            return lambda carry, x, ctx: (carry, stateless(x, ctx))
        return candidate_step(reason.step, True)

    steps = [stepper(reason) for reason, _, _ in jobs]
    carries = tuple(
        None
        if reason.init is None
        else jax.tree_util.tree_map(
            lambda c: jnp.broadcast_to(c, (num_candidates, *jnp.shape(c))), reason.init(ctx)
        )
        for reason, _, ctx in jobs
    )

    ctx_leaves, ctx_def = jax.tree_util.tree_flatten([ctx for _, _, ctx in jobs])
    scalar_at = [i for i, leaf in enumerate(ctx_leaves) if table and is_plain_scalar(leaf, dtype)]
    rows = (
        jnp.broadcast_to(
            jnp.stack([ctx_leaves[i] for i in scalar_at]), (total_steps, len(scalar_at))
        )
        if scalar_at
        else jnp.zeros((total_steps, 0), dtype)
    )

    def body(state, xs):
        inner, acc = state
        step_inputs, row, ok = xs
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
            if ok is not None:
                value = jnp.where(ok, value, identity)
            new_inner.append(carry)
            new_acc.append(jnp.minimum(total, value) if use_min else total + value)
        return (tuple(new_inner), tuple(new_acc)), None

    xs = (tuple(x for _, x, _ in jobs), rows, real)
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
    else:
        (_, acc), _ = jax.lax.scan(body, state, xs)
    folded = jnp.stack(acc, axis=1)
    if use_min:
        return folded
    return folded / (total_steps if num_steps is None else jnp.asarray(num_steps).astype(dtype))
