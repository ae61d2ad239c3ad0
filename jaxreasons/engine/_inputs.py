r"""Step inputs of the reason kernels: road-line semantics, entity defaults and contexts.

Axis order: candidates ``K``, entities ``Q``, time steps ``T``. :func:`time_major_inputs` is the
layout the scans consume (time leading); :func:`step_inputs_of` the ``(K, T)`` layout of
:func:`jaxreasons.step_inputs`.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

from jaxreasons.engine._geometry import distance, lane_margin, line_margin
from jaxreasons.engine._motion import motion, path_speed
from jaxreasons.engine._reasons import Context, StepInputs
from jaxreasons.engine._types import Entities, Initial, Params, Scenario


def entity_fields(e: Entities, dt: Array):
    shape, dtype = e.x.shape, e.x.dtype
    heading = jnp.zeros(shape, dtype) if e.heading is None else e.heading
    valid = jnp.ones(shape, dtype) if e.valid is None else e.valid
    speed = path_speed(e.x, e.y, dt) if e.v is None else e.v
    return heading, valid, speed


def road_margins(scenario: Scenario) -> tuple[Array, Array, Array]:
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
    arcs = {}  # a line's arc coordinates, from the projection its margin made already
    for index, (line, kind, side) in enumerate(
        zip(road.lines, road.kinds, road.road_on, strict=True)
    ):
        if kind == "lane_line":
            continue
        sign = -1.0 if kind == "road_edge" and side == "left" else 1.0
        margin, arcs[index] = line_margin(*args, line, side=sign, window=road.window)
        if kind == "no_passing":
            d_veh = jnp.minimum(d_veh, margin)
        else:
            d_edge = jnp.minimum(d_edge, margin)
    # The reference line of progress: the divider, else the first no_passing line, else the
    # first line; a road without lines measures the path length.
    passing = [i for i, kind in enumerate(road.kinds) if kind == "no_passing"]
    at, reference = None, road.divider
    if reference is None and road.lines:
        at = passing[0] if passing else 0
        reference = road.lines[at]
    if at in arcs:
        made_good = arcs[at] - arcs[at][:, :1]
    elif reference is None:
        step = distance(c.x[:, 1:], c.y[:, 1:], c.x[:, :-1], c.y[:, :-1])
        made_good = jnp.concatenate([jnp.zeros_like(c.x[:, :1]), jnp.cumsum(step, axis=1)], axis=1)
    else:
        arc = line_margin(*args, reference, window=road.window)[1]
        made_good = arc - arc[:, :1]
    return d_veh, d_edge, made_good


def time_major_inputs(scenario: Scenario) -> StepInputs:
    """:class:`StepInputs` with time leading: ``t (T,)``, ``ego (T, K, 3)``, ``entities
    (T, Q, 2)``, ``d_veh``, ``d_vc``, ``d_edge``, ``made_good`` ``(T, K)``, ``motion
    (T, K, 5)``, entity fields ``(T, Q)``; the layout the scan kernels consume."""
    c, e = scenario.candidates, scenario.entities
    # Geometry in the input layout, then only what the scans read is transposed; arrays that
    # no reason reads are removed by jit's dead-code elimination.
    t = jnp.arange(c.x.shape[1], dtype=c.x.dtype) * scenario.dt
    d_veh, d_edge, made_good = road_margins(scenario)
    if scenario.cyclist >= 0:
        cx, cy = e.x[scenario.cyclist][None, :], e.y[scenario.cyclist][None, :]
        d_vc = distance(c.x, c.y, cx, cy).T
    else:
        d_vc = jnp.full(c.x.shape[::-1], jnp.inf, c.x.dtype)
    ego = jnp.stack([c.x.T, c.y.T, c.heading.T], axis=-1)
    entities = jnp.stack([e.x.T, e.y.T], axis=-1)
    heading, valid, speed = entity_fields(e, scenario.dt)
    ego_motion = motion(c, scenario.dt).transpose(1, 0, 2)
    return StepInputs(
        t,
        ego,
        entities,
        d_veh.T,
        d_vc,
        ego_motion,
        d_edge.T,
        made_good.T,
        heading.T,
        valid.T,
        speed.T,
    )


def select_entities(inputs: Any, idx: tuple[int, ...] | None) -> Any:
    if idx is None:
        return inputs
    sel = jnp.asarray(idx, jnp.int32)
    return inputs._replace(
        entities=inputs.entities[:, sel],
        entity_heading=inputs.entity_heading[:, sel],
        entity_valid=inputs.entity_valid[:, sel],
        entity_speed=inputs.entity_speed[:, sel],
    )


def reason_context(scenario: Scenario, params: Params, temperature, idx, overrides) -> Context:
    c, e = scenario.candidates, scenario.entities
    t_follow = jnp.asarray(scenario.initial.t_follow)
    if idx is None:
        if t_follow.ndim == 1:
            t_follow = t_follow[scenario.cyclist] if scenario.cyclist >= 0 else t_follow[:0].sum()
        sizes = entity_sizes(e)
    else:
        sel = jnp.asarray(idx, jnp.int32)
        if t_follow.ndim == 1:
            t_follow = t_follow[sel]
        sizes = entity_sizes(e)[sel]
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


def entity_sizes(e: Entities) -> Array:
    count = e.x.shape[0]
    zeros = jnp.zeros((count,), e.x.dtype)
    length = zeros if e.length is None else e.length
    width = zeros if e.width is None else e.width
    return jnp.stack([length, width], axis=-1)


def step_inputs_of(scenario: Scenario) -> StepInputs:
    x: Any = time_major_inputs(scenario)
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


step_inputs_jit = jax.jit(step_inputs_of)

#: :func:`time_major_inputs` as a program of its own, called inside the evaluation programs:
#: JAX keeps its trace per input shape, so the programs of one scene (evaluate, agent_scores,
#: per_step_values, sweep_scenario, each aggregation) trace the geometry once per process.
#: XLA inlines it, so the compiled programs are those of the inlined code.
time_major_inputs_jit = jax.jit(time_major_inputs, inline=True)
