r"""Per-step reason functions $f_{ib}$ and their ``lax.scan`` kernels.

A reason is a pair of pure functions in the manner of ``init_fn, step_fn``:

- ``init(ctx) -> carry``: the counter state at $t_0$ (``None`` for a stateless reason);
- ``step(carry, x, ctx) -> (carry, f)``: the value $f \in [0, 1]$ at one time step, from the
  :class:`StepInputs` ``x`` of that step, and the carry for the next step.

Stateful reasons run as one ``jax.lax.scan`` over time whose carry is the counter; stateless
ones are mapped over time. Both are vmapped over candidates. Parameters arrive in
:class:`Context` as traced arrays, so new values never recompile.

Counter order (the paper's): the value at step $l$ uses the counter $t_l$ and only then the
counter moves, $t_{l+1} = t_l + \Delta t\,[d_{vc,l} \le d]$. Hence
$t_l = t_0 + \Delta t\,\#\{j < l : d_{vc,j} \le d\}$.

``ctx.temperature`` ($\tau$, m) is ``None`` for the exact reasons. A positive $\tau$ replaces
each distance gate $[d_{vc} \le d]$ by the sigmoid $\sigma((d - d_{vc})/\tau)$, in the value
and in the counter increment, so that gradients reach $d_{th}$ and $d_{driver}$; every other
piece of the reasons is already continuous.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from jaxreasons.engine._types import Initial, Params


class StepInputs(NamedTuple):
    r"""What a reason sees at one time step $t_l$ (leading axes are added when batched).

    - ``t``: $t_l = l\,\Delta t$, s.
    - ``ego``: ``(3,)`` ego state ``[x (m), y (m), heading (rad)]``, footprint centre.
    - ``entities``: ``(Q, 2)`` entity positions, m.
    - ``d_veh``: $d_{veh}$, signed lateral margin of the footprint to the divider, m.
    - ``d_vc``: $d_{vc}$, distance from the ego's centre to the cyclist, m.
    - ``motion``: ``(5,)`` ego speed $v$ (m/s), longitudinal and lateral acceleration
      $a_{lon}$, $a_{lat}$ (m/s^2), longitudinal and lateral jerk $j_{lon}$, $j_{lat}$ (m/s^3).
    - ``d_edge``: signed margin of the footprint to the road edges, m (positive inside).
    - ``made_good``: distance made good along the road's reference line since $t_0$, m.
    - ``entity_heading``, ``entity_valid``, ``entity_speed``: ``(Q,)`` heading (rad), 1/0
      presence, speed (m/s) of each entity the reason looks at.
    """

    t: Any
    ego: Any
    entities: Any
    d_veh: Any
    d_vc: Any
    motion: Any = None
    d_edge: Any = None
    made_good: Any = None
    entity_heading: Any = None
    entity_valid: Any = None
    entity_speed: Any = None


class Context(NamedTuple):
    r"""Scenario-wide inputs of every step: $\Delta t$ (s), parameters, counters, $\tau$ (m).

    Also ``ego_size`` ``(2,)`` (length, width, m), ``entity_size`` ``(Q, 2)`` of the entities
    the reason looks at, and the road's ``speed_limit`` (m/s, or ``None``).
    """

    dt: Array
    params: Params
    initial: Initial
    temperature: Any = None
    ego_size: Any = None
    entity_size: Any = None
    speed_limit: Any = None


class Reason(NamedTuple):
    """A reason: its name and its ``init``/``step`` pair (see the module docstring).

    - ``entities``: which entities the step sees in ``StepInputs.entities``: ``None`` (all),
      ``("names", (NAME, ...))`` or ``("type", TYPE)``; see :func:`jaxreasons.with_entities`.
    - ``parameters``: per-reason parameter overrides, ``((NAME, value), ...)``; applied to
      ``ctx.params`` for this reason only (traced, so new values do not recompile).
    - ``requires``: what the scenario must provide (``"speed_limit"``), checked on construction.
    """

    name: str
    init: Callable[[Context], Any] | None
    step: Callable[[Any, StepInputs, Context], tuple[Any, Array]]
    entities: tuple | None = None
    parameters: tuple = ()
    requires: tuple[str, ...] = ()


class Agent(NamedTuple):
    r"""A human agent $h_i$: a name, its reasons $r_{ib}$ and their weights $\alpha_{ib}$.

    ``alpha`` is ``None`` for equal weights; otherwise one non-negative value per reason,
    summing to 1.
    """

    name: str
    reasons: tuple[Reason, ...]
    alpha: tuple[float, ...] | None = None


def _close(d_vc: Array, threshold: Array, temperature: Array | None) -> Array:
    """The distance gate $[d_{vc} \\le d]$, exact or sigmoid-relaxed."""
    if temperature is None:
        return (d_vc <= threshold).astype(d_vc.dtype)
    return jax.nn.sigmoid((threshold - d_vc) / temperature)


def _lane_compliance_step(carry, x: StepInputs, ctx: Context):
    value = jnp.exp(ctx.params.k1 * jnp.minimum(x.d_veh, 0.0))
    return carry, value


def _time_efficiency_init(ctx: Context) -> Array:
    return jnp.asarray(ctx.initial.t_elapsed)


def _time_efficiency_step(t_elapsed: Array, x: StepInputs, ctx: Context):
    p = ctx.params
    close = _close(x.d_vc, p.d_driver, ctx.temperature)
    overdue = jnp.maximum(t_elapsed - p.t_driver, 0.0)
    if ctx.temperature is None:
        # With a 0/1 gate, 1 - g (1 - e^{-a}) = e^{-g a}: one exp, the same value.
        value = jnp.exp(-p.k2 * close * overdue)
    else:
        value = 1.0 - close * (1.0 - jnp.exp(-p.k2 * overdue))
    return t_elapsed + ctx.dt * close, value


def _safety_comfort_init(ctx: Context) -> Array:
    return jnp.asarray(ctx.initial.t_follow)


def _safety_comfort_step(t_follow: Array, x: StepInputs, ctx: Context):
    p = ctx.params
    shortfall = jnp.maximum(p.d_th - x.d_vc, 0.0)
    close = _close(x.d_vc, p.d_th, ctx.temperature)
    overdue = jnp.maximum(t_follow - p.t_th, 0.0)
    if ctx.temperature is None:
        # R_sa R_cp as one exp: with a 0/1 gate the comfort factor is e^{-g k4 overdue}.
        value = jnp.exp(-(p.k3 * shortfall + p.k4 * close * overdue))
    else:
        value = jnp.exp(-p.k3 * shortfall) * (1.0 - close * (1.0 - jnp.exp(-p.k4 * overdue)))
    return t_follow + ctx.dt * close, value


lane_compliance = Reason("lane_compliance", None, _lane_compliance_step)
time_efficiency = Reason("time_efficiency", _time_efficiency_init, _time_efficiency_step)
safety_comfort = Reason("safety_comfort", _safety_comfort_init, _safety_comfort_step)

PAPER_AGENTS: tuple[Agent, ...] = (
    Agent("policymaker", (lane_compliance,)),
    Agent("driver", (time_efficiency,)),
    Agent("cyclist", (safety_comfort,)),
)
"""The paper's three agents, one reason each (alpha = 1):

- policymaker, ``lane_compliance``: $f_1 = 1$ if $d_{veh} > 0$ else $e^{k_1 d_{veh}}$;
- driver, ``time_efficiency``: $f_2 = 1$ if $t_{elapsed} < t_{driver}$ or $d_{vc} > d_{driver}$,
  else $e^{-k_2 (t_{elapsed} - t_{driver})}$;
- cyclist, ``safety_comfort``: $f_3 = R_{sa} R_{cp}$ with $R_{sa} = 1$ if $d_{vc} > d_{th}$ else
  $e^{-k_3 (d_{th} - d_{vc})}$ and $R_{cp} = 1$ if $t_{follow} < t_{th}$ or $d_{vc} > d_{th}$ else
  $e^{-k_4 (t_{follow} - t_{th})}$.
"""


PER_CANDIDATE = StepInputs(
    t=None,
    ego=0,
    entities=None,
    d_veh=0,
    d_vc=0,
    motion=0,
    d_edge=0,
    made_good=0,
    entity_heading=None,
    entity_valid=None,
    entity_speed=None,
)


@functools.lru_cache(maxsize=1024)
def candidate_step(step: Callable, stateful: bool) -> Callable:
    """A reason's ``step`` over ``K`` candidates at one time step: ``(carry (K, ...), inputs,
    ctx) -> (carry, values (K,))`` (``stateful``), else ``(inputs, ctx) -> values (K,)``.

    Jit-wrapped with ``inline=True``: JAX keeps the trace per input shape, so the programs of
    one scene that run the reason (its per-step values, the fold, each aggregation) trace its
    Python once per process, and the inlined code compiles to the same program."""
    if stateful:
        return jax.jit(jax.vmap(step, in_axes=(0, PER_CANDIDATE, None)), inline=True)
    return jax.jit(
        jax.vmap(lambda x, ctx: step(None, x, ctx)[1], in_axes=(PER_CANDIDATE, None)),
        inline=True,
    )


def run_reason_on_candidates(reason: Reason, inputs: StepInputs, ctx: Context) -> Array:
    """Per-step values ``(T, K)`` of one reason over time-major inputs of ``K`` candidates.

    ``inputs`` has ``t (T,)``, ``ego (T, K, 3)``, ``entities (T, Q, 2)``, ``d_veh (T, K)``,
    ``d_vc (T, K)``. The step sees one candidate (vmapped over ``K``); the scan runs over
    time with a carry of shape ``(K, ...)``, so no array is transposed inside the loop.
    Where only the trajectory values $F$ are wanted,
    :func:`~jaxreasons.engine._fold.fold_over_time` folds every reason in one scan instead,
    without storing the ``(T, K)`` values.
    """
    with jax.named_scope(reason.name):
        if reason.init is None:
            one = candidate_step(reason.step, False)
            return jax.vmap(lambda x: one(x, ctx))(inputs)
        num_candidates = inputs.d_vc.shape[1]
        carry = jax.tree_util.tree_map(
            lambda c: jnp.broadcast_to(c, (num_candidates, *jnp.shape(c))), reason.init(ctx)
        )
        step = candidate_step(reason.step, True)
        _, values = jax.lax.scan(lambda c, x: step(c, x, ctx), carry, inputs)
        return values


def flat_reasons(agents: tuple[Agent, ...]) -> tuple[tuple[Reason, ...], tuple[int, ...]]:
    """All reasons in agent order, and the agent index of each."""
    reasons: list[Reason] = []
    owner: list[int] = []
    for i, agent in enumerate(agents):
        reasons.extend(agent.reasons)
        owner.extend([i] * len(agent.reasons))
    return tuple(reasons), tuple(owner)


def default_alpha(agents: tuple[Agent, ...]) -> tuple[float, ...]:
    r"""The flat $\alpha$ vector: each agent's own, or equal weights over its reasons."""
    out: list[float] = []
    for agent in agents:
        m = len(agent.reasons)
        out.extend(agent.alpha if agent.alpha is not None else [1.0 / m] * m)
    return tuple(out)
