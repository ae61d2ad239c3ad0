"""Scenario files (JSON, format 1): reading with clear errors, writing atomically.

The format is documented in ``docs/scenario-format.md``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._evaluate import make_scenario
from jaxreasons.engine._types import PARAMETER_NAMES, Scenario
from jaxreasons.io import _atomic as _files
from jaxreasons.io._json import read_json

FORMAT_VERSION = 1
_TOP_LEVEL = {"format", "description", "metadata", "dt", "road", "ego", "candidates",
              "entities", "initial", "parameters", "weights"}


def _section(data: Mapping[str, Any], key: str, allowed: set[str], required: set[str],
             source: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise InputError(f"{source}{key}", "a JSON object", type(value).__name__)
    unknown = set(value) - allowed
    if unknown:
        raise InputError(f"{source}{key}.{sorted(unknown)[0]}",
                         f"one of {', '.join(sorted(allowed))}", "an unknown key")
    missing = required - set(value)
    if missing:
        raise InputError(f"{source}{key}.{sorted(missing)[0]}", "a value", "nothing")
    return dict(value)


def scenario_from_dict(data: Any, source: str = "", dtype: Any = None) -> Scenario:
    """Build a :class:`Scenario` from a parsed format-1 JSON object.

    ``source`` prefixes every field name in error messages (e.g. a file name and a colon).
    """
    prefix = f"{source}: " if source else ""
    if not isinstance(data, Mapping):
        raise InputError(f"{prefix}scenario", "a JSON object", type(data).__name__)
    unknown = set(data) - _TOP_LEVEL
    if unknown:
        raise InputError(f"{prefix}{sorted(unknown)[0]}",
                         f"a known key ({', '.join(sorted(_TOP_LEVEL))})", "an unknown key")
    fmt = data.get("format", FORMAT_VERSION)
    if isinstance(fmt, bool) or fmt != FORMAT_VERSION:
        raise InputError(f"{prefix}format", f"{FORMAT_VERSION}", check.plain(fmt))
    if "description" in data:
        check.string(data["description"], f"{prefix}description", nonempty=False)
    if "metadata" in data:
        check.mapping(data["metadata"], f"{prefix}metadata")
    for key in ("dt", "road", "candidates", "entities"):
        if key not in data:
            raise InputError(f"{prefix}{key}", "a value", "nothing")
    road = _section(data, "road", {"divider", "lane_width"}, {"divider", "lane_width"}, prefix)
    ego = _section(data, "ego", {"length", "width"}, set(), prefix)
    initial = _section(data, "initial", {"t_elapsed", "t_follow"}, set(), prefix)
    parameters = _section(data, "parameters", set(PARAMETER_NAMES), set(), prefix)
    kwargs: dict[str, Any] = {}
    if "length" in ego:
        kwargs["ego_length"] = ego["length"]
    if "width" in ego:
        kwargs["ego_width"] = ego["width"]
    try:
        return make_scenario(
            dt=data["dt"], divider=road["divider"], lane_width=road["lane_width"],
            candidates=data["candidates"], entities=data["entities"], initial=initial,
            parameters=parameters, weights=data.get("weights"), dtype=dtype, **kwargs,
        )
    except InputError as err:
        if not prefix:
            raise
        raise InputError(prefix + err.field, err.expected, err.got) from None


def load_scenario(path: str | os.PathLike, dtype: Any = None) -> Scenario:
    """Read a scenario JSON file; errors name the file and the field.

    Raises ``FileNotFoundError`` for a missing file and :class:`InputError` for malformed JSON
    or invalid content.
    """
    path = Path(path)
    data = read_json(path)
    return scenario_from_dict(data, source=str(path), dtype=dtype)


def _floats(a: Any) -> list:
    return np.asarray(a, dtype=float).tolist()


def scenario_to_dict(scenario: Scenario, metadata: Mapping[str, Any] | None = None,
                     description: str | None = None) -> dict[str, Any]:
    """The format-1 JSON object of ``scenario`` (the paper's agents only)."""
    agent_names = scenario.agent_names
    if agent_names != ("policymaker", "driver", "cyclist"):
        raise InputError("scenario.agents",
                         "the paper's agents (policymaker, driver, cyclist) to save in format 1")
    c, e = scenario.candidates, scenario.entities
    out: dict[str, Any] = {"format": FORMAT_VERSION}
    if description:
        out["description"] = description
    if metadata:
        out["metadata"] = dict(metadata)
    out.update({
        "dt": float(scenario.dt),
        "road": {"divider": _floats(scenario.road.divider),
                 "lane_width": float(scenario.road.lane_width)},
        "ego": {"length": float(c.length), "width": float(c.width)},
        "candidates": {name: {"x": _floats(c.x[k]), "y": _floats(c.y[k]),
                              "heading": _floats(c.heading[k])}
                       for k, name in enumerate(c.names)},
        "entities": {name: {"x": _floats(e.x[q]), "y": _floats(e.y[q])}
                     for q, name in enumerate(e.names)},
        "initial": {"t_elapsed": float(scenario.initial.t_elapsed),
                    "t_follow": float(scenario.initial.t_follow)},
        "parameters": scenario.params.as_dict(),
        "weights": {a: float(w) for a, w in zip(agent_names, np.asarray(scenario.weights),
                                                 strict=True)},
    })
    return out


def save_scenario(scenario: Scenario, path: str | os.PathLike,
                  metadata: Mapping[str, Any] | None = None,
                  description: str | None = None) -> Path:
    """Write ``scenario`` as format-1 JSON, atomically."""
    text = json.dumps(scenario_to_dict(scenario, metadata, description), indent=1)
    return _files.write_text(path, text + "\n")
