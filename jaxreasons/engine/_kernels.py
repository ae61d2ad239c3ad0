r"""The jitted kernels: scenario -> step inputs -> per-step values -> trajectory values -> $S_i$.

Axis order: candidates ``K``, entities ``Q``, reasons ``R``, agents ``n``, time steps
``T = p + 1``. The public entry points are jit-compiled once per shape and static flag;
reason parameters (the scenario-wide ones and each reason's overrides), $\alpha$ and the
temperature are traced, so new values never retrace.

Each reason sees the entities its selector picks (resolved in Python before the jitted call,
so names never key the jit cache) as a ``(T, Q)`` batch with a validity mask; what no reason
reads is removed by jit's dead-code elimination, so the paper's case pays for nothing else.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons.engine._aggregate import agent_aggregate, temporal_aggregate
from jaxreasons.engine._geometry import distance, lane_margin, line_margin
from jaxreasons.engine._library import resolve_entities
from jaxreasons.engine._model import agent_model
from jaxreasons.engine._reasons import (
    _PER_CANDIDATE,
    Agent,
    Context,
    StepInputs,
    run_reason_on_candidates,
)
from jaxreasons.engine._types import Candidates, Entities, Initial, Params, Scenario


def _gradient(f: Array, dt: Array) -> Array:
    """Central differences along the last axis, one-sided at the ends (0 for one sample)."""
    steps = f.shape[-1]
    if steps == 1:
        return jnp.zeros_like(f)
    first = (f[..., 1:2] - f[..., 0:1]) / dt
    last = (f[..., -1:] - f[..., -2:-1]) / dt
    if steps == 2:
        return jnp.concatenate([first, last], axis=-1)
    return jnp.concatenate([first, (f[..., 2:] - f[..., :-2]) / (2.0 * dt), last], axis=-1)


def _path_speed(x: Array, y: Array, dt: Array) -> Array:
    return jnp.sqrt(_gradient(x, dt) ** 2 + _gradient(y, dt) ** 2)


def _motion(c: Candidates, dt: Array) -> Array:
    """``(K, T, 5)``: $v$, $a_{lon}$, $a_{lat} = v\\dot\\psi$, $j_{lon}$, $j_{lat}$."""
    v = _path_speed(c.x, c.y, dt) if c.v is None else c.v
    a = _gradient(v, dt) if c.a is None else c.a
    a_lat = v * _gradient(jnp.unwrap(c.heading, axis=-1), dt)
    return jnp.stack([v, a, a_lat, _gradient(a, dt), _gradient(a_lat, dt)], axis=-1)


def _entity_fields(e: Entities, dt: Array):
    shape, dtype = e.x.shape, e.x.dtype
    heading = jnp.zeros(shape, dtype) if e.heading is None else e.heading
    valid = jnp.ones(shape, dtype) if e.valid is None else e.valid
    speed = _path_speed(e.x, e.y, dt) if e.v is None else e.v
    return heading, valid, speed


def _margins(scenario: Scenario) -> tuple[Array, Array, Array]:
    """$d_{veh}$, the road-edge margin and the distance made good, each ``(K, T)``, m."""
    c, road = scenario.candidates, scenario.road
    args = (c.x, c.y, c.heading, c.length, c.width)
    inf = jnp.full(c.x.shape, jnp.inf, c.x.dtype)
    if road.divider is None:
        d_veh = inf
    elif road.window and road.divider.shape[0] - 1 > 2 * road.window + 1:
        # a long divider: the windowed search finds the same nearest segments
        d_veh = line_margin(*args, road.divider, window=road.window, extend=True)[0]
    else:
        d_veh = lane_margin(*args, road.divider)
    d_edge = inf
    for line, kind, side in zip(road.lines, road.kinds, road.road_on, strict=True):
        if kind == "lane_line":
            continue
        sign = -1.0 if kind == "road_edge" and side == "left" else 1.0
        margin = line_margin(*args, line, side=sign, window=road.window)[0]
        if kind == "no_passing":
            d_veh = jnp.minimum(d_veh, margin)
        else:
            d_edge = jnp.minimum(d_edge, margin)
    # The reference line of progress: the divider, else the first no_passing line, else the
    # first line; a road without lines measures the path length.
    passing = road.lines_of("no_passing")
    reference = (
        road.divider
        if road.divider is not None
        else passing[0]
        if passing
        else road.lines[0]
        if road.lines
        else None
    )
    if reference is None:
        step = distance(c.x[:, 1:], c.y[:, 1:], c.x[:, :-1], c.y[:, :-1])
        made_good = jnp.concatenate([jnp.zeros_like(c.x[:, :1]), jnp.cumsum(step, axis=1)], axis=1)
    else:
        arc = line_margin(*args, reference, window=road.window)[1]
        made_good = arc - arc[:, :1]
    return d_veh, d_edge, made_good


def _time_major_inputs(scenario: Scenario) -> StepInputs:
    """:class:`StepInputs` with time leading: ``t (T,)``, ``ego (T, K, 3)``, ``entities
    (T, Q, 2)``, ``d_veh``, ``d_vc``, ``d_edge``, ``made_good`` ``(T, K)``, ``motion
    (T, K, 5)``, entity fields ``(T, Q)``; the layout the scan kernels consume."""
    c, e = scenario.candidates, scenario.entities
    # Geometry in the input layout, then only what the scans read is transposed; arrays that
    # no reason reads are removed by jit's dead-code elimination.
    t = jnp.arange(c.x.shape[1], dtype=c.x.dtype) * scenario.dt
    d_veh, d_edge, made_good = _margins(scenario)
    if scenario.cyclist >= 0:
        cx, cy = e.x[scenario.cyclist][None, :], e.y[scenario.cyclist][None, :]
        d_vc = distance(c.x, c.y, cx, cy).T
    else:
        d_vc = jnp.full(c.x.shape[::-1], jnp.inf, c.x.dtype)
    ego = jnp.stack([c.x.T, c.y.T, c.heading.T], axis=-1)
    entities = jnp.stack([e.x.T, e.y.T], axis=-1)
    heading, valid, speed = _entity_fields(e, scenario.dt)
    motion = _motion(c, scenario.dt).transpose(1, 0, 2)
    return StepInputs(
        t, ego, entities, d_veh.T, d_vc, motion, d_edge.T, made_good.T, heading.T, valid.T, speed.T
    )


def _select(inputs: Any, idx: tuple[int, ...] | None) -> Any:
    if idx is None:
        return inputs
    sel = jnp.asarray(idx, jnp.int32)
    return inputs._replace(
        entities=inputs.entities[:, sel],
        entity_heading=inputs.entity_heading[:, sel],
        entity_valid=inputs.entity_valid[:, sel],
        entity_speed=inputs.entity_speed[:, sel],
    )


def _reason_context(scenario: Scenario, params: Params, temperature, idx, overrides) -> Context:
    c, e = scenario.candidates, scenario.entities
    t_follow = jnp.asarray(scenario.initial.t_follow)
    if idx is None:
        if t_follow.ndim == 1:
            t_follow = t_follow[scenario.cyclist] if scenario.cyclist >= 0 else t_follow[:0].sum()
        sizes = _entity_sizes(e)
    else:
        sel = jnp.asarray(idx, jnp.int32)
        if t_follow.ndim == 1:
            t_follow = t_follow[sel]
        sizes = _entity_sizes(e)[sel]
    if overrides:
        dtype = c.x.dtype
        params = params.replace(**{k: jnp.asarray(v, dtype) for k, v in overrides.items()})
    return Context(
        scenario.dt,
        params,
        Initial(scenario.initial.t_elapsed, t_follow),
        temperature,
        jnp.stack([c.length, c.width]),
        sizes,
        scenario.road.speed_limit,
    )


def _entity_sizes(e: Entities) -> Array:
    count = e.x.shape[0]
    zeros = jnp.zeros((count,), e.x.dtype)
    length = zeros if e.length is None else e.length
    width = zeros if e.width is None else e.width
    return jnp.stack([length, width], axis=-1)


def _run_all(
    scenario, selection, overrides, params, temperature, fold=None, table=False
) -> list[Array]:
    inputs = _time_major_inputs(scenario)
    params = scenario.params if params is None else params
    if temperature is not None:
        temperature = jnp.asarray(temperature, dtype=scenario.candidates.x.dtype)
    reasons = agent_model(scenario.agents).reasons
    jobs = []
    for r, reason in enumerate(reasons):
        idx = selection[r] if selection else None
        ctx = _reason_context(
            scenario, params, temperature, idx, overrides[r] if overrides else None
        )
        jobs.append((reason, _select(inputs, idx), ctx))
    if fold is None:
        return [run_reason_on_candidates(reason, x, ctx) for reason, x, ctx in jobs]
    stateful = [r for r, job in enumerate(jobs) if job[0].init is not None]
    values = _fold_stateful([jobs[r] for r in stateful], fold, table)
    folded = dict(zip(stateful, values, strict=True))
    return [
        folded[r] if r in folded else run_reason_on_candidates(reason, x, ctx, fold)
        for r, (reason, x, ctx) in enumerate(jobs)
    ]


def _is_plain_scalar(leaf, dtype) -> bool:
    """A 0-d array (or tracer) of ``dtype``, not weakly typed: it may travel in a table."""
    if not isinstance(leaf, (jax.Array, np.ndarray)) or np.ndim(leaf) != 0:
        return False
    aval = jax.typeof(leaf)
    return aval.dtype == dtype and not getattr(aval, "weak_type", False)


#: Largest loop state (elements) that :func:`_fold_stateful` carries as one stacked array.
_MERGED_STATE_MAX = 64


def _fold_stateful(jobs, fold: str, table: bool = False) -> list[Array]:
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
    most ``_MERGED_STATE_MAX`` elements is carried as one stacked ``(m, K)`` array (its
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
    steps = [jax.vmap(reason.step, in_axes=(0, _PER_CANDIDATE, None)) for reason, _, _ in jobs]
    carries = tuple(
        jax.tree_util.tree_map(
            lambda c: jnp.broadcast_to(c, (num_candidates, *jnp.shape(c))), reason.init(ctx)
        )
        for reason, _, ctx in jobs
    )

    ctx_leaves, ctx_def = jax.tree_util.tree_flatten([ctx for _, _, ctx in jobs])
    scalar_at = [i for i, leaf in enumerate(ctx_leaves) if table and _is_plain_scalar(leaf, dtype)]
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
        and len(state_leaves) * num_candidates <= _MERGED_STATE_MAX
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


def step_inputs(scenario: Scenario) -> StepInputs:
    r"""The :class:`StepInputs` of every candidate and step, leading axes ``(K, T)``.

    $d_{veh}$, $d_{vc}$ and the other geometry are computed here once, vectorised over
    candidates and time (jit-compiled; the kernels use the same values in time-major layout).
    Entity fields are broadcast over the candidates.
    """
    anon, _, _ = _prepare(scenario)
    return _step_inputs_jit(anon)


def _step_inputs(scenario: Scenario) -> StepInputs:
    x: Any = _time_major_inputs(scenario)
    num_steps, num_candidates = x.d_vc.shape

    def per_entity(a):
        return jnp.broadcast_to(a, (num_candidates, *a.shape))

    return StepInputs(
        jnp.broadcast_to(x.t, (num_candidates, num_steps)),
        x.ego.transpose(1, 0, 2),
        per_entity(x.entities),
        x.d_veh.T,
        x.d_vc.T,
        x.motion.transpose(1, 0, 2),
        x.d_edge.T,
        x.made_good.T,
        per_entity(x.entity_heading),
        per_entity(x.entity_valid),
        per_entity(x.entity_speed),
    )


_step_inputs_jit = jax.jit(_step_inputs)


def _by_agent(scenario: Scenario, reason_values: Array, alpha) -> Array:
    r"""``F (K, R) -> S_i (K, n)`` with the given or the agents' own $\alpha$."""
    model = agent_model(scenario.agents)
    dtype = reason_values.dtype
    alpha = jnp.asarray(model.alpha if alpha is None else alpha, dtype)
    if model.one_per_agent:
        # One reason per agent (the paper's model): S_i = alpha_i F_i, the values of the
        # product with the membership matrix (its other terms are exact zeros) without a
        # matrix product, which XLA:CPU runs as a separate library call.
        return reason_values * alpha[None, :]
    return agent_aggregate(reason_values, alpha, model.owner, model.num_agents)


def _per_step_time_major(scenario, selection, overrides, params, temperature) -> Array:
    """Per-step values in the kernels' layout, ``(R, T, K)``."""
    return jnp.stack(_run_all(scenario, selection, overrides, params, temperature), axis=0)


def _agent_scores(scenario, selection, overrides, params, phi, discount, temperature, alpha):
    """``(f (R, T, K), F (K, R), S_i (K, n))``; time is reduced in the kernels' layout."""
    per_step = _per_step_time_major(scenario, selection, overrides, params, temperature)
    dtype = per_step.dtype
    reason_values = temporal_aggregate(per_step, phi, jnp.asarray(discount, dtype), axis=1).T
    return per_step, reason_values, _by_agent(scenario, reason_values, alpha)


@functools.lru_cache(maxsize=256)
def _stripped_agents(agents: tuple[Agent, ...]):
    """Agents without their reasons' parameter values (static), and those values (traced)."""
    stripped, overrides = [], []
    for agent in agents:
        reasons = []
        for reason in agent.reasons:
            overrides.append(dict(reason.parameters))
            reasons.append(reason._replace(parameters=()) if reason.parameters else reason)
        stripped.append(agent._replace(reasons=tuple(reasons)))
    return tuple(stripped), tuple(overrides)


@functools.lru_cache(maxsize=256)
def _selection(agents, names, types):
    reasons = agent_model(agents).reasons
    if all(r.entities is None for r in reasons):
        return ()
    types = types or ("cyclist",) * len(names)
    return tuple(resolve_entities(r, names, types, f"reasons.{r.name}") for r in reasons)


def _prepare(scenario: Scenario):
    """``(scenario without names and reason parameter values, entity selection, overrides)``.

    Built with the constructors directly: this runs on every call of the public entry points.
    """
    c, e = scenario.candidates, scenario.entities
    selection = _selection(scenario.agents, e.names, e.types)
    agents, overrides = _stripped_agents(scenario.agents)
    if not any(overrides):
        overrides = ()
    anon = Scenario(
        scenario.dt,
        scenario.road,
        Candidates(c.x, c.y, c.heading, c.length, c.width, (), c.v, c.a),
        Entities(e.x, e.y, (), e.heading, e.length, e.width, e.valid, (), e.v),
        scenario.initial,
        scenario.params,
        scenario.weights,
        scenario.cyclist,
        agents,
    )
    return anon, selection, overrides


@functools.partial(jax.jit, static_argnames=("selection",))
def _per_step_jit(scenario, selection, overrides, params, temperature):
    return _per_step_time_major(scenario, selection, overrides, params, temperature).transpose(
        2, 0, 1
    )


def per_step_values(scenario: Scenario, params: Params | None = None, temperature=None) -> Array:
    r"""Per-step reason values $f_{ib}(s_{al}, \mathcal E_l, t_l)$, shape ``(K, R, T)``.

    One ``lax.scan`` over time per stateful reason, vmapped over the candidates. ``params``
    overrides ``scenario.params``; ``temperature`` ($\tau$, m) relaxes the distance gates.
    """
    anon, selection, overrides = _prepare(scenario)
    return _per_step_jit(anon, selection, overrides, params, temperature)


def trajectory_scores(
    scenario, selection, overrides, params, phi, discount, temperature, alpha, table=False
) -> tuple[Array, Array]:
    """``(F (K, R), S_i (K, n))`` by the one evaluation plan, shared by :func:`agent_scores`,
    :func:`jaxreasons.evaluate` and :func:`jaxreasons.sweep_scenario`, so that they give the
    same bits: the mean and the min fold over time inside each scan (no ``(T, K)`` values
    are stored); the other aggregations reduce the stored per-step values."""
    if phi not in ("mean", "min"):
        _, reason_values, s_i = _agent_scores(
            scenario, selection, overrides, params, phi, discount, temperature, alpha
        )
        return reason_values, s_i
    fold = "sum" if phi == "mean" else "min"
    folded = _run_all(scenario, selection, overrides, params, temperature, fold, table)
    folded = jnp.stack(folded, axis=1)
    steps = scenario.candidates.x.shape[1]
    reason_values = folded / steps if phi == "mean" else folded
    return reason_values, _by_agent(scenario, reason_values, alpha)


@functools.partial(jax.jit, static_argnames=("phi", "selection", "table"))
def _agent_scores_jit(
    scenario, selection, overrides, params, phi, discount, temperature, alpha, table=False
):
    return trajectory_scores(
        scenario, selection, overrides, params, phi, discount, temperature, alpha, table
    )[1]


def agent_scores(
    scenario: Scenario,
    params: Params | None = None,
    *,
    phi: str = "mean",
    discount=0.95,
    temperature=None,
    alpha=None,
) -> Array:
    r"""Agent scores $S_i(T_a) = \sum_b \alpha_{ib}\,\Phi(f_{ib})$, shape ``(K, n)``.

    The hinge of the system: everything in weight space needs only this matrix. Pure and
    vmappable over ``params`` (a :class:`Params` with batched leaves) or over scenarios with
    batched arrays. ``alpha`` is the flat ``(R,)`` vector of reason weights in agent order
    (default: each agent's own, or equal).
    """
    anon, selection, overrides = _prepare(scenario)
    return _agent_scores_jit(anon, selection, overrides, params, phi, discount, temperature, alpha)
