"""Scenario files, format 2 (real scenes): reading into :func:`jaxreasons.make_scenario`
arguments and writing a :class:`Scenario` back. The format is documented in
``docs/scenario-format.md`` and in the JSON Schema ``scenario.schema.json`` beside this module.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._library import (
    _REGISTRY,
    COMBINE_RULES,
    DISTANCE_MODES,
    FORMAT2_AGENTS,
    _safety_comfort,
    make_reason,
)
from jaxreasons.engine._reasons import Agent
from jaxreasons.engine._types import Scenario

TOP_LEVEL = {
    "format",
    "description",
    "metadata",
    "dt",
    "road",
    "ego",
    "candidates",
    "entities",
    "initial",
    "parameters",
    "agents",
    "weights",
    "observed",
}
_ENTITY_REQUIRED = ("type", "length", "width", "x", "y")


def _object(
    data: Mapping[str, Any], key: str, allowed: set[str], required: frozenset[str] = frozenset()
) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise InputError(key, "a JSON object", type(value).__name__)
    return dict(check.keys(value, key, allowed, sorted(required)))


def _agents(value: Any) -> tuple[Agent, ...]:
    if not isinstance(value, list) or not value:
        raise InputError(
            "agents", "a non-empty list of {name, reasons, alpha?}", type(value).__name__
        )
    agents = []
    seen: dict[str, int] = {}
    for i, spec in enumerate(value):
        field = f"agents[{i}]"
        if not isinstance(spec, Mapping):
            raise InputError(field, "an object with name and reasons", type(spec).__name__)
        check.keys(spec, field, {"name", "reasons", "alpha"}, ("name", "reasons"))
        name = check.string(spec["name"], f"{field}.name")
        if name in seen:
            raise InputError(
                f"{field}.name",
                "a unique agent name",
                f"{name!r} again (first at agents[{seen[name]}])",
            )
        seen[name] = i
        reasons = spec["reasons"]
        if not isinstance(reasons, list) or not reasons:
            raise InputError(
                f"{field}.reasons", "a non-empty list of {reason, ...}", type(reasons).__name__
            )
        built = []
        for j, r in enumerate(reasons):
            rfield = f"{field}.reasons[{j}]"
            if not isinstance(r, Mapping) or "reason" not in r:
                raise InputError(rfield, "an object with a reason name", type(r).__name__)
            options = {k: v for k, v in r.items() if k not in ("reason", "entities", "parameters")}
            rname = check.string(r["reason"], f"{rfield}.reason")
            parameters = r.get("parameters")
            if parameters is not None:
                check.mapping(parameters, f"{rfield}.parameters")
            built.append(
                make_reason(
                    rname,
                    entities=r.get("entities"),
                    parameters=parameters,
                    field=rfield,
                    **options,
                )
            )
        alpha = spec.get("alpha")
        if alpha is not None:
            alpha = tuple(check.array(alpha, f"{field}.alpha", ndim=1, length=len(built)))
        agents.append(Agent(name, tuple(built), alpha))
    return tuple(agents)


def _explicit_selectors(agents_value: Any, names: tuple[str, ...], types: list[Any]) -> None:
    """A selector written in the file must pick at least one entity."""
    for i, spec in enumerate(agents_value):
        for j, r in enumerate(spec["reasons"]):
            sel = r.get("entities")
            if isinstance(sel, Mapping) and sel.get("type") not in types:
                raise InputError(
                    f"agents[{i}].reasons[{j}].entities",
                    "a selector that picks at least one entity",
                    f"no entity of type {sel.get('type')!r}",
                )


def make_scenario_kwargs(data: Mapping[str, Any]) -> dict[str, Any]:
    """The :func:`jaxreasons.make_scenario` arguments of a format-2 object (checked keys)."""
    for key in ("dt", "candidates"):
        if key not in data:
            raise InputError(key, "a value", "nothing")
    road = _object(data, "road", {"lines", "speed_limit", "lane_width"})
    ego = _object(data, "ego", {"length", "width", "reference", "rear_axle_offset"})
    initial = _object(data, "initial", {"t_elapsed", "t_follow"})
    parameters = _object(data, "parameters", set(check_parameter_names()))
    # candidates.NAME.metadata goes through make_scenario to Scenario.candidate_metadata
    plain = dict(check.mapping(data["candidates"], "candidates"))
    entities = check.mapping(data.get("entities", {}), "entities")
    for name, ent in entities.items():
        if isinstance(ent, Mapping):
            for key in _ENTITY_REQUIRED:
                if key not in ent:
                    raise InputError(f"entities.{name}.{key}", "a value", "nothing")
    kwargs: dict[str, Any] = {
        "dt": data["dt"],
        "lines": road.get("lines", []),
        "candidates": plain,
        "entities": entities,
        "initial": initial,
        "parameters": parameters,
        "weights": data.get("weights"),
        "observed": data.get("observed"),
    }
    if "observed" in data:
        check.string(data["observed"], "observed")
    for key, target in (("speed_limit", "speed_limit"), ("lane_width", "lane_width")):
        if key in road:
            kwargs[target] = road[key]
    for key, target in (
        ("length", "ego_length"),
        ("width", "ego_width"),
        ("reference", "ego_reference"),
        ("rear_axle_offset", "rear_axle_offset"),
    ):
        if key in ego:
            kwargs[target] = ego[key]
    if "agents" in data:
        kwargs["agents"] = _agents(data["agents"])
        types = [e.get("type") for e in entities.values() if isinstance(e, Mapping)]
        _explicit_selectors(data["agents"], tuple(entities), types)
    else:
        kwargs["agents"] = FORMAT2_AGENTS
    return kwargs


def check_parameter_names() -> tuple[str, ...]:
    from jaxreasons.engine._types import PARAMETER_NAMES

    return PARAMETER_NAMES


def _floats(a: Any) -> list:
    return np.asarray(a, dtype=float).tolist()


def _reason_spec(reason, field: str) -> dict[str, Any]:
    """The file form of a reason: its library name and options."""
    for name, builder in _REGISTRY.items():
        if name == "safety_comfort":
            for combine in COMBINE_RULES:
                for mode in DISTANCE_MODES:
                    if _safety_comfort(combine, mode).step is reason.step:
                        spec: dict[str, Any] = {"reason": name}
                        if combine != "min":
                            spec["combine"] = combine
                        if mode != "centre":
                            spec["distance"] = mode
                        break
                else:
                    continue
                break
            else:
                continue
        else:
            try:
                built = builder()
            except TypeError:
                continue
            if built.step is not reason.step or built.init is not reason.init:
                continue
            spec = {"reason": name}
        if reason.entities is not None:
            kind, value = reason.entities
            spec["entities"] = {"type": value} if kind == "type" else list(value)
        if reason.parameters:
            spec["parameters"] = dict(reason.parameters)
        return spec
    raise InputError(
        field, "a library or registered reason (to save it by name)", repr(reason.name)
    )


def scenario_to_dict_v2(
    scenario: Scenario, metadata: Mapping[str, Any] | None = None, description: str | None = None
) -> dict[str, Any]:
    """The format-2 JSON object of ``scenario`` (coordinates with the origin added back)."""
    ox, oy = scenario.origin
    c, e, road = scenario.candidates, scenario.entities, scenario.road
    out: dict[str, Any] = {"format": 2}
    if description:
        out["description"] = description
    if metadata:
        out["metadata"] = dict(metadata)
    lines = []
    if road.divider is not None:
        lines.append(
            {"kind": "no_passing", "points": _floats(np.asarray(road.divider, float) + [ox, oy])}
        )
    for line, kind, side in zip(road.lines, road.kinds, road.road_on, strict=True):
        entry: dict[str, Any] = {
            "kind": kind,
            "points": _floats(np.asarray(line, float) + [ox, oy]),
        }
        if kind == "road_edge":
            entry["road_on"] = side
        lines.append(entry)
    road_out: dict[str, Any] = {"lines": lines, "lane_width": float(road.lane_width)}
    if road.speed_limit is not None:
        road_out["speed_limit"] = float(road.speed_limit)
    candidates = {}
    for k, name in enumerate(c.names):
        entry = {
            "x": _floats(np.asarray(c.x[k], float) + ox),
            "y": _floats(np.asarray(c.y[k], float) + oy),
            "heading": _floats(c.heading[k]),
        }
        if c.v is not None:
            entry["v"] = _floats(c.v[k])
        if c.a is not None:
            entry["a"] = _floats(c.a[k])
        if name in c.metadata:
            entry["metadata"] = c.metadata.to_json()[name]
        candidates[name] = entry
    entities = {}
    types = e.types or ("cyclist",) * len(e.names)
    for q, name in enumerate(e.names):
        valid = np.ones(c.x.shape[1], bool) if e.valid is None else np.asarray(e.valid[q]) > 0
        ex = np.asarray(e.x[q], float) + ox
        ey = np.asarray(e.y[q], float) + oy
        heading = np.zeros_like(ex) if e.heading is None else np.asarray(e.heading[q], float)
        size = [float(s[q]) if s is not None else 0.0 for s in (e.length, e.width)]
        if min(size) <= 0:
            raise InputError(
                f"entities.{name}", "a footprint (length, width > 0) for format 2", "a point"
            )
        entities[name] = {
            "type": types[q],
            "length": size[0],
            "width": size[1],
            "x": [float(v) if ok else None for v, ok in zip(ex, valid, strict=True)],
            "y": [float(v) if ok else None for v, ok in zip(ey, valid, strict=True)],
            "heading": [float(v) if ok else None for v, ok in zip(heading, valid, strict=True)],
        }
        if not valid.all():
            entities[name]["valid"] = valid.tolist()
    t_follow = np.asarray(scenario.initial.t_follow, float)
    follow = (
        {n: float(t_follow[q]) for q, n in enumerate(e.names)} if t_follow.ndim else float(t_follow)
    )
    agents = []
    for agent in scenario.agents:
        spec: dict[str, Any] = {
            "name": agent.name,
            "reasons": [_reason_spec(r, f"scenario.agents.{agent.name}") for r in agent.reasons],
        }
        if agent.alpha is not None:
            spec["alpha"] = [float(a) for a in agent.alpha]
        agents.append(spec)
    out.update(
        {
            "dt": float(scenario.dt),
            "road": road_out,
            "ego": {"length": float(c.length), "width": float(c.width)},
            "candidates": candidates,
            "entities": entities,
            "initial": {"t_elapsed": float(scenario.initial.t_elapsed), "t_follow": follow},
            "parameters": scenario.params.as_dict(),
            "agents": agents,
            "weights": {
                a: float(w)
                for a, w in zip(scenario.agent_names, np.asarray(scenario.weights), strict=True)
            },
        }
    )
    if scenario.observed is not None:
        out["observed"] = scenario.observed
    return out
