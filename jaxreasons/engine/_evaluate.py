r"""From a scenario to per-step values, trajectory values, agent scores, balanced scores and $T^*$.

Axis order: candidates ``K``, reasons ``R``, agents ``n``, time steps ``T = p + 1``.
The public entry points are jit-compiled once per shape and static flag; weights, reason
parameters, $\alpha$ and the temperature are traced, so new values never retrace.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import (
    BALANCE_VARIANTS,
    PHI_NAMES,
    agent_aggregate,
    balance,
    select,
    temporal_aggregate,
    weighted_score,
)
from jaxreasons.engine._geometry import distance, lane_margin
from jaxreasons.engine._reasons import (
    PAPER_AGENTS,
    Agent,
    Context,
    StepInputs,
    default_alpha,
    flat_reasons,
    run_reason_on_candidates,
)
from jaxreasons.engine._types import Candidates, Entities, Initial, Params, Road, Scenario

DEFAULT_EGO_LENGTH = 4.5
DEFAULT_EGO_WIDTH = 2.0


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


@functools.partial(jax.jit, static_argnames=("phi", "balance_variant"))
def _evaluate_arrays(scenario, weights, params, phi, discount, balance_variant, w_star,
                     temperature):
    per_step, reason_values, s_i = _agent_scores(scenario, params, phi, discount, temperature,
                                                 None)
    per_step = per_step.transpose(2, 0, 1)
    w = weights.astype(s_i.dtype)
    s_w = weighted_score(s_i, w)
    b = balance(w, w_star, balance_variant)
    scores = b * s_w
    return per_step, reason_values, s_i, s_w, b, scores, select(scores)


@dataclass(frozen=True)
class Evaluation:
    r"""The result of :func:`evaluate`.

    - ``per_step``: $f$, ``(K, R, T)``; ``reason_values``: $F$, ``(K, R)``;
      ``agent_scores``: $S_i$, ``(K, n)``; ``weighted``: $S_w$, ``(K,)``;
      ``balance``: $B(\mathbf w, \mathbf w^*)$; ``scores``: $S = B\,S_w$, ``(K,)``;
      ``selected``: index of $T^*$ (exact ties go to the lowest index);
      ``weights``: $\mathbf w$, ``(n,)``; the names of candidates, agents and reasons;
      the settings used (``phi``, ``balance_variant``).
    """

    per_step: Array
    reason_values: Array
    agent_scores: Array
    weighted: Array
    balance: Array
    scores: Array
    selected: int
    weights: Array
    candidate_names: tuple[str, ...]
    agent_names: tuple[str, ...]
    reason_names: tuple[str, ...]
    phi: str = "mean"
    balance_variant: str = "formula"

    @property
    def selected_name(self) -> str:
        return self.candidate_names[self.selected]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable report (plain floats, names as keys, candidate order kept)."""
        s_i = np.asarray(self.agent_scores, dtype=float)
        f = np.asarray(self.reason_values, dtype=float)
        s_w = np.asarray(self.weighted, dtype=float)
        s = np.asarray(self.scores, dtype=float)
        candidates = {}
        for k, name in enumerate(self.candidate_names):
            entry: dict[str, Any] = {a: float(s_i[k, i]) for i, a in enumerate(self.agent_names)}
            entry["weighted"] = float(s_w[k])
            entry["score"] = float(s[k])
            entry["reasons"] = {r: float(f[k, j]) for j, r in enumerate(self.reason_names)}
            candidates[name] = entry
        return {
            "candidates": candidates,
            "weights": {a: float(v) for a, v in zip(self.agent_names, np.asarray(self.weights),
                                                     strict=True)},
            "balance": float(self.balance),
            "balance_variant": self.balance_variant,
            "phi": self.phi,
            "selected": self.selected_name,
            "selected_index": self.selected,
        }


def evaluate(scenario: Scenario, weights: Any = None, *, params: Params | None = None,
             phi: str = "mean", discount: float = 0.95, balance_variant: str = "formula",
             w_star: Any = None, temperature: float | None = None) -> Evaluation:
    r"""Score every candidate of ``scenario`` and select $T^* = \arg\max_a B\,S_w(T_a)$.

    **Arguments:**

    - ``weights``: $\mathbf w$, by agent name or in agent order (default ``scenario.weights``).
    - ``params``: reason parameters overriding ``scenario.params``.
    - ``phi``: temporal aggregation $\Phi$: ``"mean"`` (the paper's), ``"min"``,
      ``"discounted"`` (per-step factor ``discount``) or ``"trapezoid"``.
    - ``balance_variant``: ``"formula"`` (eq. 6 as printed) or ``"reported"`` (reproduces
      the paper's B = 0.487), see :func:`jaxreasons.balance`.
    - ``w_star``: the ideal weights $\mathbf w^*$ (default uniform).
    - ``temperature``: $\tau$ (m) for smooth gates; ``None`` for the exact reasons.

    **Returns:** an :class:`Evaluation`.
    """
    if phi not in PHI_NAMES:
        raise InputError("phi", f"one of {', '.join(PHI_NAMES)}", repr(phi))
    if balance_variant not in BALANCE_VARIANTS:
        raise InputError("balance_variant", f"one of {', '.join(BALANCE_VARIANTS)}",
                         repr(balance_variant))
    dtype = scenario.candidates.x.dtype
    names = scenario.agent_names
    if weights is None:
        w = jnp.asarray(scenario.weights, dtype)
    else:
        w = jnp.asarray(check.simplex_weights(weights, names, "weights"), dtype)
    if w_star is not None:
        w_star = check.simplex_weights(w_star, names, "w_star")
        if np.any(w_star <= 0):
            raise InputError("w_star", "every ideal weight > 0", "a zero weight")
        w_star = jnp.asarray(w_star, dtype)
    if temperature is not None:
        temperature = check.number(temperature, "temperature", positive=True)
    out = _evaluate_arrays(_anonymous(scenario), w, params, phi, discount, balance_variant, w_star,
                           temperature)
    per_step, reason_values, s_i, s_w, b, scores, selected = out
    reasons, _ = flat_reasons(scenario.agents)
    return Evaluation(per_step, reason_values, s_i, s_w, b, scores, int(selected), w,
                      scenario.candidate_names, names, tuple(r.name for r in reasons),
                      phi, balance_variant)


def _heading_from_path(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Heading along the path (rad): forward differences, the last step repeats the previous.

    Steps without motion keep the previous heading (0 before the first motion).
    """
    dx, dy = np.diff(x), np.diff(y)
    heading = np.zeros_like(x)
    current = 0.0
    moving = np.hypot(dx, dy) > 1e-9
    for l in range(len(dx)):
        if moving[l]:
            current = float(np.arctan2(dy[l], dx[l]))
        heading[l] = current
    if len(x) > 1:
        heading[-1] = heading[-2]
    return heading


def _check_agents(agents: Any) -> tuple[Agent, ...]:
    if not isinstance(agents, Sequence) or not agents:
        raise InputError("agents", "a non-empty sequence of Agent")
    seen = set()
    for i, agent in enumerate(agents):
        if not isinstance(agent, Agent):
            raise InputError(f"agents[{i}]", "an Agent", type(agent).__name__)
        if agent.name in seen:
            raise InputError(f"agents[{i}].name", "a unique agent name", repr(agent.name))
        seen.add(agent.name)
        if not agent.reasons:
            raise InputError(f"agents.{agent.name}.reasons", "at least one reason")
        if agent.alpha is not None:
            alpha = check.array(agent.alpha, f"agents.{agent.name}.alpha", ndim=1,
                                length=len(agent.reasons))
            if np.any(alpha < 0) or abs(alpha.sum() - 1) > check.WEIGHT_SUM_TOLERANCE:
                raise InputError(f"agents.{agent.name}.alpha",
                                 "non-negative reason weights summing to 1")
    return tuple(agents)


def make_scenario(*, dt: float, divider: Any, lane_width: float,
                  candidates: Mapping[str, Mapping[str, Any]],
                  entities: Mapping[str, Mapping[str, Any]],
                  ego_length: float = DEFAULT_EGO_LENGTH, ego_width: float = DEFAULT_EGO_WIDTH,
                  initial: Mapping[str, float] | None = None,
                  parameters: Mapping[str, float] | None = None,
                  weights: Any = None, agents: Sequence[Agent] | None = None,
                  cyclist: str | None = None, dtype: Any = None) -> Scenario:
    r"""Build a checked :class:`Scenario` from plain Python / NumPy values.

    **Arguments:**

    - ``dt``: $\Delta t$, s, > 0.
    - ``divider``: ``[[x, y], ...]`` the dividing line in the direction of travel (own lane on
      its right), m, at least two distinct vertices.
    - ``lane_width``: m, > 0.
    - ``candidates``: ``{name: {"x": [...], "y": [...], "heading": [...] (optional)}}``, m and
      rad; heading is derived from the path when absent.
    - ``entities``: ``{name: {"x": [...], "y": [...]}}``, m.
    - ``ego_length``, ``ego_width``: footprint size, m.
    - ``initial``: ``{"t_elapsed": s, "t_follow": s}``, default 0.
    - ``parameters``: any of ``k1..k4, d_th, t_th, d_driver, t_driver``.
    - ``weights``: $\mathbf w$ by agent name or in agent order (default equal).
    - ``agents``: the agent model (default :data:`PAPER_AGENTS`).
    - ``cyclist``: the entity $d_{vc}$ is measured to (default ``"cyclist"``, or the only one).
    - ``dtype``: float dtype of the arrays (default JAX's default float).

    Every array of a scenario has the same length $p + 1$. Raises :class:`InputError`.
    """
    dt = check.number(dt, "dt", positive=True)
    lane_width = check.number(lane_width, "road.lane_width", positive=True)
    divider = check.array(divider, "road.divider", ndim=2, min_length=2)
    if divider.shape[1] != 2:
        raise InputError("road.divider", "a list of [x, y] pairs", f"rows of {divider.shape[1]}")
    if np.any(np.hypot(*np.diff(divider, axis=0).T) <= 0):
        raise InputError("road.divider", "consecutive vertices that differ", "a repeated vertex")
    ego_length = check.number(ego_length, "ego.length", positive=True)
    ego_width = check.number(ego_width, "ego.width", positive=True)
    agents = _check_agents(PAPER_AGENTS if agents is None else agents)
    agent_names = tuple(a.name for a in agents)

    if not isinstance(candidates, Mapping) or not candidates:
        raise InputError("candidates", "at least one named candidate trajectory")
    if not isinstance(entities, Mapping) or not entities:
        raise InputError("entities", "at least one named entity (the cyclist)")
    length = None
    cx, cy, ch = [], [], []
    for name, traj in candidates.items():
        field = f"candidates.{name}"
        if not isinstance(traj, Mapping):
            raise InputError(field, "an object with x, y and optional heading")
        unknown = set(traj) - {"x", "y", "heading"}
        if unknown:
            raise InputError(f"{field}.{sorted(unknown)[0]}", "only x, y and heading")
        for key in ("x", "y"):
            if key not in traj:
                raise InputError(f"{field}.{key}", "an array of positions (m)", "nothing")
        x = check.array(traj["x"], f"{field}.x", ndim=1, length=length)
        length = x.shape[0]
        y = check.array(traj["y"], f"{field}.y", ndim=1, length=length)
        if traj.get("heading") is None:
            h = _heading_from_path(x, y)
        else:
            h = check.array(traj["heading"], f"{field}.heading", ndim=1, length=length)
        cx.append(x)
        cy.append(y)
        ch.append(h)
    ex, ey = [], []
    for name, ent in entities.items():
        field = f"entities.{name}"
        if not isinstance(ent, Mapping):
            raise InputError(field, "an object with x and y")
        unknown = set(ent) - {"x", "y"}
        if unknown:
            raise InputError(f"{field}.{sorted(unknown)[0]}", "only x and y")
        for key in ("x", "y"):
            if key not in ent:
                raise InputError(f"{field}.{key}", "an array of positions (m)", "nothing")
        ex.append(check.array(ent["x"], f"{field}.x", ndim=1, length=length))
        ey.append(check.array(ent["y"], f"{field}.y", ndim=1, length=length))
    entity_names = tuple(entities)
    if cyclist is None:
        if "cyclist" in entities:
            cyclist = "cyclist"
        elif len(entities) == 1:
            cyclist = entity_names[0]
        else:
            raise InputError("entities", "an entity named 'cyclist' (or exactly one entity)")
    if cyclist not in entities:
        raise InputError("cyclist", f"an entity name ({', '.join(entity_names)})", repr(cyclist))

    initial = dict(initial or {})
    unknown = set(initial) - {"t_elapsed", "t_follow"}
    if unknown:
        raise InputError(f"initial.{sorted(unknown)[0]}", "only t_elapsed and t_follow")
    t_elapsed = check.number(initial.get("t_elapsed", 0.0), "initial.t_elapsed",
                             nonnegative=True)
    t_follow = check.number(initial.get("t_follow", 0.0), "initial.t_follow", nonnegative=True)
    params = check.parameters_or_default(parameters)
    if weights is None:
        w = np.full(len(agents), 1.0 / len(agents))
    else:
        w = check.simplex_weights(weights, agent_names, "weights")

    dtype = dtype or jnp.result_type(float)
    arr = functools.partial(jnp.asarray, dtype=dtype)
    return Scenario(
        dt=arr(dt),
        road=Road(arr(divider), arr(lane_width)),
        candidates=Candidates(arr(np.stack(cx)), arr(np.stack(cy)), arr(np.stack(ch)),
                              arr(ego_length), arr(ego_width), tuple(candidates)),
        entities=Entities(arr(np.stack(ex)), arr(np.stack(ey)), entity_names),
        initial=Initial(arr(t_elapsed), arr(t_follow)),
        params=Params.default(dtype, **params),
        weights=arr(w),
        cyclist=entity_names.index(cyclist),
        agents=agents,
    )


def scenario_with_dtype(scenario: Scenario, dtype: Any) -> Scenario:
    """The same scenario with every float array cast to ``dtype``."""
    return jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), scenario)


def replace_candidates(scenario: Scenario, **arrays: Any) -> Scenario:
    """A copy with some candidate arrays (``x``, ``y``, ``heading``) replaced (may be traced)."""
    return scenario.replace(candidates=dataclasses.replace(scenario.candidates, **arrays))
