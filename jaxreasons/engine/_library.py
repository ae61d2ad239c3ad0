r"""The reason library beyond the paper's three, the reason registry and entity selection.

Every reason here is an ``init``/``step`` pair as in :mod:`jaxreasons.engine._reasons`: one
``lax.scan`` over time where it has a counter, vmapped over candidates. Reasons that look at
road users see the entities of their selection as ``(Q,)`` arrays at each step
(``StepInputs.entities``, ``entity_valid``, ``entity_heading``, ``entity_speed`` and
``Context.entity_size``); an entity that is not valid at a step contributes 1 there and its
counter does not move. Formulas and units: docs/reasons.md.

Library names (:func:`make_reason`, scenario files): ``lane_compliance``, ``time_efficiency``,
``safety_comfort``, ``road_edge_compliance``, ``speed_compliance``, ``progress``, ``comfort``,
``headway``; more with :func:`register_reason`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import jax.numpy as jnp
from jax import Array

from jaxreasons._errors import InputError
from jaxreasons.engine._geometry import distance, footprint_gap
from jaxreasons.engine._reasons import (
    Agent,
    Context,
    Reason,
    StepInputs,
    _close,
    lane_compliance,
)

ENTITY_TYPES: list[str] = ["cyclist", "pedestrian", "vehicle"]
COMBINE_RULES: tuple[str, ...] = ("min", "product")
DISTANCE_MODES: tuple[str, ...] = ("centre", "gap")


def register_entity_type(name: str) -> None:
    """Allow ``name`` as an entity ``type`` (besides cyclist, pedestrian, vehicle)."""
    if not isinstance(name, str) or not name:
        raise InputError("entity type", "a non-empty string", repr(name))
    if name not in ENTITY_TYPES:
        ENTITY_TYPES.append(name)


def _combine(values: Array, rule: str) -> Array:
    """Per-entity values ``(Q,)`` -> one value: ``min`` or ``product``; 1 with no entity."""
    if values.shape[0] == 0:
        return jnp.ones((), values.dtype)
    return jnp.min(values, axis=0) if rule == "min" else jnp.prod(values, axis=0)


def _entity_distance(x: StepInputs, ctx: Context, mode: str) -> Array:
    """Distance from the ego to each selected entity, ``(Q,)``, m: ``centre`` ($d_{vc}$) or
    ``gap`` (footprint to footprint, 0 where they overlap)."""
    ex, ey = x.entities[:, 0], x.entities[:, 1]
    if mode == "centre":
        return distance(x.ego[0], x.ego[1], ex, ey)
    return footprint_gap(
        x.ego[0],
        x.ego[1],
        x.ego[2],
        ctx.ego_size[0],
        ctx.ego_size[1],
        ex,
        ey,
        x.entity_heading,
        ctx.entity_size[:, 0],
        ctx.entity_size[:, 1],
    )


@functools.cache
def _safety_comfort(combine: str, mode: str) -> Reason:
    def init(ctx: Context) -> Array:
        count = ctx.entity_size.shape[0]
        return jnp.broadcast_to(jnp.asarray(ctx.initial.t_follow), (count,))

    def step(t_follow: Array, x: StepInputs, ctx: Context):
        p = ctx.params
        d = _entity_distance(x, ctx, mode)
        shortfall = jnp.maximum(p.d_th - d, 0.0)
        close = _close(d, p.d_th, ctx.temperature)
        overdue = jnp.maximum(t_follow - p.t_th, 0.0)
        if ctx.temperature is None:
            value = jnp.exp(-(p.k3 * shortfall + p.k4 * close * overdue))
        else:
            value = jnp.exp(-p.k3 * shortfall) * (1.0 - close * (1.0 - jnp.exp(-p.k4 * overdue)))
        valid = x.entity_valid
        value = jnp.where(valid > 0, value, 1.0)
        return t_follow + ctx.dt * close * valid, _combine(value, combine)

    return Reason("safety_comfort", init, step, ("type", "cyclist"))


def _time_efficiency_init(ctx: Context) -> Array:
    return jnp.asarray(ctx.initial.t_elapsed)


def _time_efficiency_step(t_elapsed: Array, x: StepInputs, ctx: Context):
    p = ctx.params
    d = distance(x.ego[0], x.ego[1], x.entities[:, 0], x.entities[:, 1])
    gates = _close(d, p.d_driver, ctx.temperature) * x.entity_valid
    close = jnp.max(gates, axis=0, initial=0.0)
    overdue = jnp.maximum(t_elapsed - p.t_driver, 0.0)
    if ctx.temperature is None:
        value = jnp.exp(-p.k2 * close * overdue)
    else:
        value = 1.0 - close * (1.0 - jnp.exp(-p.k2 * overdue))
    return t_elapsed + ctx.dt * close, value


def _road_edge_step(carry, x: StepInputs, ctx: Context):
    return carry, jnp.exp(ctx.params.k_edge * jnp.minimum(x.d_edge, 0.0))


def _speed_step(carry, x: StepInputs, ctx: Context):
    excess = jnp.maximum(x.motion[0] - ctx.speed_limit, 0.0)
    return carry, jnp.exp(-ctx.params.k_speed * excess)


def _progress_step(carry, x: StepInputs, ctx: Context):
    allowed = ctx.speed_limit * x.t
    started = x.t > 0
    ratio = jnp.maximum(x.made_good, 0.0) / jnp.where(started, allowed, 1.0)
    return carry, jnp.where(started, jnp.minimum(ratio, 1.0), 1.0)


def _comfort_step(carry, x: StepInputs, ctx: Context):
    p = ctx.params
    a_lon, a_lat, j_lon, j_lat = x.motion[1], x.motion[2], x.motion[3], x.motion[4]
    r_lon = jnp.where(a_lon >= 0, a_lon / p.a_accel_max, a_lon / p.a_brake_max)
    load = (
        r_lon * r_lon
        + (a_lat / p.a_lat_max) ** 2
        + (j_lon / p.jerk_max) ** 2
        + (j_lat / p.jerk_max) ** 2
    )
    # A square that overflows is the largest finite load, so that k_comfort = 0 still gives 1.
    load = jnp.minimum(load, jnp.finfo(load.dtype).max)
    return carry, jnp.exp(-p.k_comfort * load)


def _soft_positive(z: Array, temperature: Array | None) -> Array:
    """The gate $[z > 0]$ (z in m), exact or sigmoid-relaxed."""
    if temperature is None:
        return (z > 0).astype(z.dtype)
    return 1.0 / (1.0 + jnp.exp(-z / temperature))


def _headway_step(carry, x: StepInputs, ctx: Context):
    p = ctx.params
    px, py, ph, v = x.ego[0], x.ego[1], x.ego[2], x.motion[0]
    c, s = jnp.cos(ph), jnp.sin(ph)
    dx, dy = x.entities[:, 0] - px, x.entities[:, 1] - py
    lon = dx * c + dy * s
    lat = -dx * s + dy * c
    length, width = ctx.entity_size[:, 0], ctx.entity_size[:, 1]
    gap = jnp.maximum(lon - 0.5 * (ctx.ego_size[0] + length), 0.0)
    corridor = 0.5 * (ctx.ego_size[1] + width) - jnp.abs(lat)
    ahead = _soft_positive(lon, ctx.temperature) * _soft_positive(corridor, ctx.temperature)
    along = x.entity_speed * jnp.cos(x.entity_heading - ph)
    moving = v > 0
    time_gap_deficit = jnp.where(
        moving & (along >= 0), jnp.maximum(p.t_headway - gap / jnp.where(moving, v, 1.0), 0.0), 0.0
    )
    closing = v - along
    approaching = closing > 0
    ttc_deficit = jnp.where(
        approaching, jnp.maximum(p.t_ttc - gap / jnp.where(approaching, closing, 1.0), 0.0), 0.0
    )
    value = 1.0 - ahead * (1.0 - jnp.exp(-p.k_headway * (time_gap_deficit + ttc_deficit)))
    value = jnp.where(x.entity_valid > 0, value, 1.0)
    return carry, _combine(value, "min")


road_edge_compliance = Reason("road_edge_compliance", None, _road_edge_step)
speed_compliance = Reason("speed_compliance", None, _speed_step, requires=("speed_limit",))
progress = Reason("progress", None, _progress_step, requires=("speed_limit",))
comfort = Reason("comfort", None, _comfort_step)
headway = Reason("headway", None, _headway_step, ("type", "vehicle"))
time_efficiency_entities = Reason(
    "time_efficiency", _time_efficiency_init, _time_efficiency_step, ("type", "cyclist")
)


def safety_comfort_entities(combine: str = "min", distance: str = "centre") -> Reason:
    r"""``safety_comfort`` over several road users: a follow-time counter per entity, combined
    by ``combine`` (``"min"`` or ``"product"``), distance ``"centre"`` ($d_{vc}$) or ``"gap"``
    (footprint to footprint). With one cyclist valid throughout it is the paper's $f_3$."""
    if combine not in COMBINE_RULES:
        raise InputError("combine", f"one of {', '.join(COMBINE_RULES)}", repr(combine))
    if distance not in DISTANCE_MODES:
        raise InputError("distance", f"one of {', '.join(DISTANCE_MODES)}", repr(distance))
    return _safety_comfort(combine, distance)


def _fixed(reason: Reason) -> Callable[..., Reason]:
    def build() -> Reason:
        return reason

    return build


_REGISTRY: dict[str, Callable[..., Reason]] = {
    "lane_compliance": _fixed(lane_compliance),
    "time_efficiency": _fixed(time_efficiency_entities),
    "safety_comfort": safety_comfort_entities,
    "road_edge_compliance": _fixed(road_edge_compliance),
    "speed_compliance": _fixed(speed_compliance),
    "progress": _fixed(progress),
    "comfort": _fixed(comfort),
    "headway": _fixed(headway),
}
_TAKES_ENTITIES = {"time_efficiency", "safety_comfort", "headway"}

FORMAT2_AGENTS = (
    Agent("policymaker", (lane_compliance,)),
    Agent("driver", (time_efficiency_entities,)),
    Agent("cyclist", (_safety_comfort("min", "centre"),)),
)
"""Format 2's default agents: the paper's three, the driver's and the cyclist's reason looking
at every cyclist (with one cyclist valid throughout, the paper's $f_1, f_2, f_3$)."""


def reason_names() -> tuple[str, ...]:
    """The names :func:`make_reason` and scenario files accept."""
    return tuple(_REGISTRY)


def register_reason(
    name: str,
    reason: Reason | Callable[..., Reason],
    *,
    takes_entities: bool = False,
    replace: bool = False,
) -> None:
    """Make a reason usable by name (:func:`make_reason`, a scenario file's ``agents``).

    ``reason`` is a :class:`Reason` or a builder ``(**options) -> Reason`` whose keyword
    options a file may give beside ``reason``, ``entities`` and ``parameters``.
    ``takes_entities``: whether the reason accepts an ``entities`` selector.
    """
    if not isinstance(name, str) or not name:
        raise InputError("name", "a non-empty string", repr(name))
    if name in _REGISTRY and not replace:
        raise InputError("name", "a name not yet registered (or replace=True)", repr(name))
    if isinstance(reason, Reason):
        builder = _fixed(reason)
    elif callable(reason):
        builder = reason
    else:
        raise InputError("reason", "a Reason or a builder returning one", type(reason).__name__)
    _REGISTRY[name] = builder
    if takes_entities or (isinstance(reason, Reason) and reason.entities is not None):
        _TAKES_ENTITIES.add(name)
    else:
        _TAKES_ENTITIES.discard(name)


def entity_selector(value: Any, field: str = "entities") -> tuple:
    """A selector in its static form: a list of names -> ``("names", names)``,
    ``{"type": T}`` -> ``("type", T)``."""
    if isinstance(value, tuple) and len(value) == 2 and value[0] in ("names", "type"):
        return value
    if isinstance(value, Mapping):
        if set(value) != {"type"}:
            raise InputError(
                field,
                'a list of entity names or {"type": TYPE}',
                f"keys {', '.join(sorted(map(str, value)))}",
            )
        kind = value["type"]
        if kind not in ENTITY_TYPES:
            raise InputError(f"{field}.type", f"one of {', '.join(ENTITY_TYPES)}", repr(kind))
        return ("type", kind)
    if isinstance(value, Sequence) and not isinstance(value, str | bytes) and value:
        for i, name in enumerate(value):
            if not isinstance(name, str):
                raise InputError(f"{field}[{i}]", "an entity name", repr(name))
        if len(set(value)) != len(value):
            raise InputError(field, "distinct entity names", "a repeated name")
        return ("names", tuple(value))
    raise InputError(field, 'a non-empty list of entity names or {"type": TYPE}', repr(value))


def with_entities(reason: Reason, entities: Any) -> Reason:
    """``reason`` looking at the entities ``entities`` (names or ``{"type": T}``)."""
    return reason._replace(entities=entity_selector(entities))


def make_reason(
    name: str,
    *,
    entities: Any = None,
    parameters: Mapping[str, Any] | None = None,
    field: str = "reason",
    **options: Any,
) -> Reason:
    """The library (or registered) reason ``name`` with an entity selector, parameter
    overrides for this reason only and the builder's options (``combine``, ``distance``)."""
    from jaxreasons._checks import check_parameters

    if name not in _REGISTRY:
        raise InputError(field, f"a reason name ({', '.join(_REGISTRY)})", repr(name))
    try:
        reason = _REGISTRY[name](**options)
    except TypeError:
        key = sorted(options)[0] if options else "options"
        raise InputError(
            f"{field}.{key}" if options else field,
            f"only the options reason {name!r} takes",
            "an unknown option",
        ) from None
    except InputError as err:
        raise InputError(f"{field}.{err.field}", err.expected, err.got) from None
    if entities is not None:
        if name not in _TAKES_ENTITIES:
            raise InputError(
                f"{field}.entities", f"nothing: {name!r} looks at no road user", "a selector"
            )
        reason = reason._replace(entities=entity_selector(entities, f"{field}.entities"))
    if parameters:
        values = check_parameters(parameters, f"{field}.parameters")
        reason = reason._replace(parameters=tuple(sorted(values.items())))
    return reason


def resolve_entities(
    reason: Reason, names: tuple[str, ...], types: tuple[str, ...], field: str
) -> tuple[int, ...] | None:
    """The entity indices a reason's selector picks (``None``: all of them)."""
    sel = reason.entities
    if sel is None:
        return None
    if sel[0] == "type":
        return tuple(q for q, t in enumerate(types) if t == sel[1])
    out = []
    for name in sel[1]:
        if name not in names:
            raise InputError(f"{field}.entities", f"entity names ({', '.join(names)})", repr(name))
        out.append(names.index(name))
    return tuple(out)
