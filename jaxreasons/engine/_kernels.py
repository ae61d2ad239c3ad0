r"""The jitted kernels: scenario -> step inputs -> per-step values -> trajectory values -> $S_i$.

Axis order: candidates ``K``, reasons ``R``, agents ``n``, time steps ``T = p + 1``.
The public entry points are jit-compiled once per shape and static flag; reason parameters,
$\alpha$ and the temperature are traced, so new values never retrace.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import Array

from jaxreasons.engine._aggregate import agent_aggregate, temporal_aggregate
from jaxreasons.engine._geometry import distance, lane_margin
from jaxreasons.engine._reasons import (
    Context,
    StepInputs,
    default_alpha,
    flat_reasons,
    run_reason_on_candidates,
)
from jaxreasons.engine._types import Candidates, Entities, Params, Scenario


def step_inputs(scenario: Scenario) -> StepInputs:
    r"""The :class:`StepInputs` of every candidate and step, leading axes ``(K, T)``.

    $d_{veh}$ and $d_{vc}$ are computed here once, vectorised over candidates and time
    (jit-compiled; the kernels themselves use the same values in time-major layout).
    """
    return _step_inputs_jit(_anonymous(scenario))


def _step_inputs(scenario: Scenario) -> StepInputs:
    x = _time_major_inputs(scenario)
    num_steps, num_candidates = x.d_vc.shape
    return StepInputs(
        jnp.broadcast_to(x.t, (num_candidates, num_steps)),
        x.ego.transpose(1, 0, 2),
        jnp.broadcast_to(x.entities, (num_candidates, *x.entities.shape)),
        x.d_veh.T,
        x.d_vc.T,
    )


_step_inputs_jit = jax.jit(_step_inputs)


def _time_major_inputs(scenario: Scenario) -> StepInputs:
    """:class:`StepInputs` with time leading: ``t (T,)``, ``ego (T, K, 3)``, ``entities
    (T, Q, 2)``, ``d_veh`` and ``d_vc`` ``(T, K)``; the layout the scan kernels consume."""
    c, e = scenario.candidates, scenario.entities
    # Geometry in the input layout, then only what the scans read is transposed; ego and
    # entity arrays that no reason reads are removed by jit's dead-code elimination.
    t = jnp.arange(c.x.shape[1], dtype=c.x.dtype) * scenario.dt
    d_veh = lane_margin(c.x, c.y, c.heading, c.length, c.width, scenario.road.divider).T
    cx, cy = e.x[scenario.cyclist][None, :], e.y[scenario.cyclist][None, :]
    d_vc = distance(c.x, c.y, cx, cy).T
    ego = jnp.stack([c.x.T, c.y.T, c.heading.T], axis=-1)
    entities = jnp.stack([e.x.T, e.y.T], axis=-1)
    return StepInputs(t, ego, entities, d_veh, d_vc)


def _context(scenario: Scenario, params: Params | None, temperature) -> Context:
    params = scenario.params if params is None else params
    if temperature is not None:
        temperature = jnp.asarray(temperature, dtype=scenario.candidates.x.dtype)
    return Context(scenario.dt, params, scenario.initial, temperature)


def _per_step_time_major(scenario: Scenario, params: Params | None, temperature) -> Array:
    """Per-step values in the kernels' layout, ``(R, T, K)``."""
    inputs = _time_major_inputs(scenario)
    ctx = _context(scenario, params, temperature)
    reasons, _ = flat_reasons(scenario.agents)
    return jnp.stack([run_reason_on_candidates(r, inputs, ctx) for r in reasons], axis=0)


def _per_step(scenario: Scenario, params: Params | None, temperature) -> Array:
    return _per_step_time_major(scenario, params, temperature).transpose(2, 0, 1)


def _agent_scores(scenario, params, phi, discount, temperature, alpha):
    """``(f (R, T, K), F (K, R), S_i (K, n))``; time is reduced in the kernels' layout."""
    per_step = _per_step_time_major(scenario, params, temperature)
    dtype = per_step.dtype
    reason_values = temporal_aggregate(per_step, phi, jnp.asarray(discount, dtype), axis=1).T
    return per_step, reason_values, _by_agent(scenario, reason_values, alpha)


def _by_agent(scenario: Scenario, reason_values: Array, alpha) -> Array:
    """``F (K, R) -> S_i (K, n)`` with the given or the agents' own $\alpha$."""
    _, owner = flat_reasons(scenario.agents)
    dtype = reason_values.dtype
    alpha = jnp.asarray(default_alpha(scenario.agents) if alpha is None else alpha, dtype)
    return agent_aggregate(reason_values, alpha, owner, len(scenario.agents))


def _anonymous(scenario: Scenario) -> Scenario:
    """The scenario without candidate and entity names, so names never key the jit cache.

    Built with the constructors directly: this runs on every call of the public entry points.
    """
    c, e = scenario.candidates, scenario.entities
    if not c.names and not e.names:
        return scenario
    return Scenario(scenario.dt, scenario.road,
                    Candidates(c.x, c.y, c.heading, c.length, c.width, ()),
                    Entities(e.x, e.y, ()), scenario.initial, scenario.params,
                    scenario.weights, scenario.cyclist, scenario.agents)


_per_step_jit = jax.jit(_per_step)


def per_step_values(scenario: Scenario, params: Params | None = None,
                    temperature=None) -> Array:
    r"""Per-step reason values $f_{ib}(s_{al}, \mathcal E_l, t_l)$, shape ``(K, R, T)``.

    One ``lax.scan`` over time per stateful reason, vmapped over the candidates. ``params``
    overrides ``scenario.params``; ``temperature`` ($\tau$, m) relaxes the distance gates.
    """
    return _per_step_jit(_anonymous(scenario), params, temperature)


@functools.partial(jax.jit, static_argnames=("phi",))
def _agent_scores_jit(scenario, params, phi, discount, temperature, alpha):
    if phi not in ("mean", "min"):
        return _agent_scores(scenario, params, phi, discount, temperature, alpha)[2]
    # The mean and the min fold over time inside each scan: no (T, K) values are stored.
    inputs = _time_major_inputs(scenario)
    ctx = _context(scenario, params, temperature)
    reasons, _ = flat_reasons(scenario.agents)
    fold = "sum" if phi == "mean" else "min"
    folded = jnp.stack([run_reason_on_candidates(r, inputs, ctx, fold) for r in reasons], axis=1)
    reason_values = folded / inputs.t.shape[0] if phi == "mean" else folded
    return _by_agent(scenario, reason_values, alpha)


def agent_scores(scenario: Scenario, params: Params | None = None, *, phi: str = "mean",
                 discount=0.95, temperature=None, alpha=None) -> Array:
    r"""Agent scores $S_i(T_a) = \sum_b \alpha_{ib}\,\Phi(f_{ib})$, shape ``(K, n)``.

    The hinge of the system: everything in weight space needs only this matrix. Pure and
    vmappable over ``params`` (a :class:`Params` with batched leaves) or over scenarios with
    batched arrays. ``alpha`` is the flat ``(R,)`` vector of reason weights in agent order
    (default: each agent's own, or equal).
    """
    return _agent_scores_jit(_anonymous(scenario), params, phi, discount, temperature, alpha)

