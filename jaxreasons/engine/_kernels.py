r"""The jitted entry points: scenario -> step inputs -> per-step values -> F -> $S_i$.

The step inputs are built in :mod:`~jaxreasons.engine._inputs` (road-line semantics, entity
defaults, contexts; finite differences in :mod:`~jaxreasons.engine._motion`), the time loop runs
in :mod:`~jaxreasons.engine._fold`; here are the static caches (:func:`prepare`), the one
evaluation plan (:func:`trajectory_scores`) and the jit wrappers.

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

import jax
import jax.numpy as jnp
from jax import Array

from jaxreasons._stored_programs import stored
from jaxreasons.engine._aggregate import agent_aggregate, temporal_aggregate
from jaxreasons.engine._fold import FOLDS, fold_over_time, run_all
from jaxreasons.engine._inputs import step_inputs_jit
from jaxreasons.engine._library import resolve_entities
from jaxreasons.engine._model import agent_model
from jaxreasons.engine._reasons import Agent, StepInputs
from jaxreasons.engine._types import Candidates, Entities, Params, Scenario


def step_inputs(scenario: Scenario) -> StepInputs:
    r"""The :class:`StepInputs` of every candidate and step, leading axes ``(K, T)``.

    $d_{veh}$, $d_{vc}$ and the other geometry are computed here once, vectorised over
    candidates and time (jit-compiled; the kernels use the same values in time-major layout).
    Entity fields are broadcast over the candidates.
    """
    anon, _, _ = prepare(scenario)
    return step_inputs_jit(anon)


def by_agent(scenario: Scenario, reason_values: Array, alpha) -> Array:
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


def per_step_time_major(scenario, selection, overrides, params, temperature, jobs=None) -> Array:
    """Per-step values in the kernels' layout, ``(R, T, K)``."""
    return jnp.stack(run_all(scenario, selection, overrides, params, temperature, jobs), axis=0)


@functools.lru_cache(maxsize=256)
def stripped_agents(agents: tuple[Agent, ...]):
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
def entity_selection(agents, names, types):
    reasons = agent_model(agents).reasons
    if all(r.entities is None for r in reasons):
        return ()
    types = types or ("cyclist",) * len(names)
    return tuple(resolve_entities(r, names, types, f"reasons.{r.name}") for r in reasons)


def prepare(scenario: Scenario):
    """``(scenario without names and reason parameter values, entity selection, overrides)``.

    Built with the constructors directly: this runs on every call of the public entry points.
    """
    c, e = scenario.candidates, scenario.entities
    selection = entity_selection(scenario.agents, e.names, e.types)
    agents, overrides = stripped_agents(scenario.agents)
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
def per_step_jit(scenario, selection, overrides, params, temperature):
    return per_step_time_major(scenario, selection, overrides, params, temperature).transpose(
        2, 0, 1
    )


_per_step_program = stored(per_step_jit, ("selection",))


def per_step_values(scenario: Scenario, params: Params | None = None, temperature=None) -> Array:
    r"""Per-step reason values $f_{ib}(s_{al}, \mathcal E_l, t_l)$, shape ``(K, R, T)``.

    One ``lax.scan`` over time per stateful reason, vmapped over the candidates. ``params``
    overrides ``scenario.params``; ``temperature`` ($\tau$, m) relaxes the distance gates.
    """
    anon, selection, overrides = prepare(scenario)
    return _per_step_program(anon, selection, overrides, params, temperature)


def trajectory_scores(
    scenario,
    selection,
    overrides,
    params,
    phi,
    discount,
    temperature,
    alpha,
    table=False,
    num_steps=None,
    jobs=None,
    per_step=None,
) -> tuple[Array, Array]:
    """``(F (K, R), S_i (K, n))`` by the one evaluation plan, shared by :func:`agent_scores`,
    :func:`jaxreasons.evaluate`, :func:`jaxreasons.sweep_scenario`, the online scorer and
    the batch, so that they give the same bits: the mean and the min fold every reason over
    time in one scan (no ``(T, K)`` values are stored), the other aggregations reduce the
    stored per-step values. ``num_steps`` (traced) counts the real steps of a scene
    padded in time (the batch's buckets): the padded steps are left out, the bits of the
    unpadded scene unchanged. A program that also reports the per-step values passes the
    ``jobs`` of :func:`~jaxreasons.engine._fold.reason_jobs` and ``per_step`` ``(R, T, K)``
    it has traced, so that the geometry is traced (and lowered) once."""
    if phi in FOLDS:
        reason_values = fold_over_time(
            scenario, selection, overrides, params, temperature, phi, table, num_steps, jobs
        )
    else:
        if per_step is None:
            per_step = per_step_time_major(
                scenario, selection, overrides, params, temperature, jobs
            )
        discount = jnp.asarray(discount, per_step.dtype)
        reason_values = temporal_aggregate(per_step, phi, discount, 1, num_steps).T
    return reason_values, by_agent(scenario, reason_values, alpha)


@functools.partial(jax.jit, static_argnames=("phi", "selection", "table"))
def agent_scores_jit(
    scenario, selection, overrides, params, phi, discount, temperature, alpha, table=False
):
    return trajectory_scores(
        scenario, selection, overrides, params, phi, discount, temperature, alpha, table
    )[1]


_agent_scores_program = stored(agent_scores_jit, ("phi", "selection", "table"))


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
    anon, selection, overrides = prepare(scenario)
    return _agent_scores_program(
        anon, selection, overrides, params, phi, discount, temperature, alpha
    )
