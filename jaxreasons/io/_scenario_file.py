"""Scenario files (JSON, formats 1 and 2): reading with clear errors, writing atomically.

The format is documented in ``docs/scenario-format.md``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._construct import make_scenario
from jaxreasons.engine._reasons import PAPER_AGENTS
from jaxreasons.engine._types import PARAMETER_NAMES, Scenario
from jaxreasons.io import _atomic as _files
from jaxreasons.io._format2 import TOP_LEVEL as _TOP_LEVEL_2
from jaxreasons.io._format2 import make_scenario_kwargs, scenario_to_dict_v2
from jaxreasons.io._json import read_json

FORMAT_VERSION = 1
FORMATS = (1, 2)
_TOP_LEVEL = {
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
    "weights",
    "observed",
}


def _section(
    data: Mapping[str, Any], key: str, allowed: set[str], required: set[str], source: str
) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise InputError(f"{source}{key}", "a JSON object", type(value).__name__)
    return dict(check.keys(value, f"{source}{key}", allowed, sorted(required)))


def _format(data: Mapping[str, Any]) -> int:
    value = data.get("format", FORMAT_VERSION)
    if type(value) is not int or value not in FORMATS:
        raise InputError("format", "1 or 2 (a JSON integer)", check.plain(value))
    return value


def _common(data: Mapping[str, Any], allowed: set[str]) -> None:
    check.keys(data, "", allowed)
    if "description" in data:
        check.string(data["description"], "description", nonempty=False)
    if "metadata" in data:
        check.mapping(data["metadata"], "metadata")
    if "observed" in data:
        check.string(data["observed"], "observed")


def _format1_kwargs(data: Mapping[str, Any]) -> dict[str, Any]:
    for key in ("dt", "road", "candidates", "entities"):
        if key not in data:
            raise InputError(key, "a value", "nothing")
    road = _section(data, "road", {"divider", "lane_width"}, {"divider", "lane_width"}, "")
    ego = _section(data, "ego", {"length", "width"}, set(), "")
    initial = _section(data, "initial", {"t_elapsed", "t_follow"}, set(), "")
    parameters = _section(data, "parameters", set(PARAMETER_NAMES), set(), "")
    if isinstance(initial.get("t_follow"), Mapping):
        raise InputError("initial.t_follow", "a number (format 1)", "an object")
    kwargs: dict[str, Any] = {
        "dt": data["dt"],
        "divider": road["divider"],
        "lane_width": road["lane_width"],
        "candidates": data["candidates"],
        "entities": data["entities"],
        "initial": initial,
        "parameters": parameters,
        "weights": data.get("weights"),
        "observed": data.get("observed"),
    }
    if "length" in ego:
        kwargs["ego_length"] = ego["length"]
    if "width" in ego:
        kwargs["ego_width"] = ego["width"]
    for name, ent in check.mapping(data["entities"], "entities").items():
        if isinstance(ent, Mapping) and set(ent) - {"x", "y"}:
            key = sorted(set(ent) - {"x", "y"})[0]
            raise InputError(f"entities.{name}.{key}", "only x and y (format 1)", "an unknown key")
    for name, traj in check.mapping(data["candidates"], "candidates").items():
        if isinstance(traj, Mapping) and set(traj) - {"x", "y", "heading"}:
            key = sorted(set(traj) - {"x", "y", "heading"})[0]
            raise InputError(
                f"candidates.{name}.{key}", "only x, y and heading (format 1)", "an unknown key"
            )
    return kwargs


def scenario_from_dict(data: Any, source: str = "", dtype: Any = None) -> Scenario:
    """Build a :class:`Scenario` from a parsed scenario JSON object (format 1 or 2).

    ``source`` prefixes every field name in error messages (e.g. a file name and a colon).
    """
    prefix = f"{source}: " if source else ""
    try:
        if not isinstance(data, Mapping):
            raise InputError("scenario", "a JSON object", type(data).__name__)
        version = _format(data)
        _common(data, _TOP_LEVEL if version == 1 else _TOP_LEVEL_2)
        kwargs = _format1_kwargs(data) if version == 1 else make_scenario_kwargs(data)
        return make_scenario(dtype=dtype, **kwargs)
    except InputError as err:
        if not prefix:
            raise
        raise InputError(prefix + err.field, err.expected, err.got) from None


def load_scenario(path: str | os.PathLike, dtype: Any = None) -> Scenario:
    """Read a scenario JSON file (format 1 or 2); errors name the file and the field.

    Raises ``FileNotFoundError`` for a missing file and :class:`InputError` for malformed JSON
    (not UTF-8, syntax, duplicate keys, NaN literals, nesting) or invalid content.
    """
    path = Path(path)
    return scenario_from_dict(read_json(path), source=str(path), dtype=dtype)


def _floats(a: Any) -> list:
    return np.asarray(a, dtype=float).tolist()


def _fits_format1(scenario: Scenario) -> bool:
    c, road = scenario.candidates, scenario.road
    return (
        scenario.agents == PAPER_AGENTS
        and road.divider is not None
        and not road.lines
        and road.speed_limit is None
        and c.v is None
        and c.a is None
        and not c.metadata
        and np.ndim(scenario.initial.t_follow) == 0
    )


def scenario_to_dict(
    scenario: Scenario,
    metadata: Mapping[str, Any] | None = None,
    description: str | None = None,
    format: int | None = None,
) -> dict[str, Any]:
    """The JSON object of ``scenario``: format 1 where it can say everything the scenario
    holds (the paper's agents, one divider, no speeds or speed limit), else format 2;
    ``format`` forces one (format 1 refuses what it cannot say)."""
    if format is None:
        format = 1 if _fits_format1(scenario) else 2
    if format not in FORMATS:
        raise InputError("format", "1 or 2", check.plain(format))
    if format == 2:
        return scenario_to_dict_v2(scenario, metadata, description)
    if not _fits_format1(scenario):
        raise InputError(
            "scenario",
            "the paper's agents, one divider, no speeds or speed limit and no candidate "
            "metadata to save in format 1 (save it in format 2)",
        )
    agent_names = scenario.agent_names
    c, e = scenario.candidates, scenario.entities
    ox, oy = scenario.origin
    out: dict[str, Any] = {"format": FORMAT_VERSION}
    if description:
        out["description"] = description
    if metadata:
        out["metadata"] = dict(metadata)
    out.update(
        {
            "dt": float(scenario.dt),
            "road": {
                "divider": _floats(np.asarray(scenario.road.divider, float) + [ox, oy]),
                "lane_width": float(scenario.road.lane_width),
            },
            "ego": {"length": float(c.length), "width": float(c.width)},
            "candidates": {
                name: {
                    "x": _floats(np.asarray(c.x[k], float) + ox),
                    "y": _floats(np.asarray(c.y[k], float) + oy),
                    "heading": _floats(c.heading[k]),
                }
                for k, name in enumerate(c.names)
            },
            "entities": {
                name: {
                    "x": _floats(np.asarray(e.x[q], float) + ox),
                    "y": _floats(np.asarray(e.y[q], float) + oy),
                }
                for q, name in enumerate(e.names)
            },
            "initial": {
                "t_elapsed": float(scenario.initial.t_elapsed),
                "t_follow": float(scenario.initial.t_follow),
            },
            "parameters": scenario.params.as_dict(),
            "weights": {
                a: float(w) for a, w in zip(agent_names, np.asarray(scenario.weights), strict=True)
            },
        }
    )
    if scenario.observed is not None:
        out["observed"] = scenario.observed
    return out


def save_scenario(
    scenario: Scenario,
    path: str | os.PathLike,
    metadata: Mapping[str, Any] | None = None,
    description: str | None = None,
    format: int | None = None,
) -> Path:
    """Write ``scenario`` as JSON (format 1 where it fits, else 2; see
    :func:`scenario_to_dict`), atomically."""
    return _files.write_json(
        path, scenario_to_dict(scenario, metadata, description, format), indent=1
    )
