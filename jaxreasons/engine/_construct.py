"""Scenario construction: :func:`make_scenario` checks plain Python / NumPy values and builds
the frozen :class:`Scenario` pytree; every failure names the field."""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._reasons import PAPER_AGENTS, Agent
from jaxreasons.engine._types import Candidates, Entities, Initial, Params, Road, Scenario

DEFAULT_EGO_LENGTH = 4.5
DEFAULT_EGO_WIDTH = 2.0


def _heading_from_path(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Heading along the path (rad): forward differences, the last step repeats the previous.

    Steps without motion keep the previous heading (0 before the first motion).
    """
    dx, dy = np.diff(x), np.diff(y)
    heading = np.zeros_like(x)
    current = 0.0
    moving = np.hypot(dx, dy) > 1e-9
    for step in range(len(dx)):
        if moving[step]:
            current = float(np.arctan2(dy[step], dx[step]))
        heading[step] = current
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

