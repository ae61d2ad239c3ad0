r"""Assembling a format-2 scene dict from a CommonRoad scenario, an ego and its candidates.

Shared by the recorded-obstacle path (:mod:`jaxreasons.adapters.commonroad`) and the
planner-log path (:mod:`jaxreasons.adapters.planner_log`). Everything here is plain NumPy on
float64; the dict is re-centred on the ego's position at the decision time, so its numbers stay
small whatever the scenario's coordinates (the origin is kept in ``metadata.origin``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.adapters import _road
from jaxreasons.adapters._tracks import Track


@dataclass
class Ego:
    r"""The deciding vehicle at the decision step ``k0``.

    - ``x``, ``y``, ``heading``, ``speed``: its state at ``k0`` (footprint centre, m, rad,
      m/s); ``length``, ``width``: m.
    - ``history``: ``(H, 2)`` footprint centres at the steps ``history_steps`` before ``k0``.
    - ``path``: ``(P, 2)`` positions it is recorded or planned to take after ``k0`` (the
      route follows them); ``reach``: m of road the route covers beyond them.
    """

    x: float
    y: float
    heading: float
    speed: float
    length: float
    width: float
    history: np.ndarray
    history_steps: np.ndarray
    path: np.ndarray
    reach: float = 0.0


@dataclass
class Options:
    """Conversion options shared by the recorded and the planner-log paths."""

    alternatives: int = 0
    sampler: str = "lattice"
    parameters: dict[str, float] = field(default_factory=dict)
    description: str | None = None


def follow_counters(
    ego: Ego,
    others: dict[int, Track],
    names: dict[int, str],
    dt: float,
    d_th: float,
    d_driver: float,
) -> dict[str, Any]:
    r"""The counters at the decision time from the ego's history (centre-to-centre distances,
    over the history steps where the road user has a state; an absent one does not move its
    counter):

    - ``t_follow[e]`` $= \Delta t\,\#\{j < k_0 : d_{e,j} \le d_{th}\}$ for every entity $e$;
    - ``t_elapsed`` $= \Delta t\,\#\{j < k_0 : \min_{c} d_{c,j} \le d_{driver}\}$ over the
      cyclists $c$ (the driver's reason looks at every cyclist).
    """
    t_follow: dict[str, float] = {}
    near_cyclist = np.zeros(len(ego.history_steps), dtype=bool)
    for oid, tr in others.items():
        count = 0
        for i, ((px, py), step) in enumerate(zip(ego.history, ego.history_steps, strict=True)):
            j = tr.index(int(step))
            if j is None:
                continue
            dist = float(np.hypot(px - tr.x[j], py - tr.y[j]))
            count += dist <= d_th
            if tr.entity_type == "cyclist" and dist <= d_driver:
                near_cyclist[i] = True
        t_follow[names[oid]] = dt * count
    return {"t_elapsed": dt * int(near_cyclist.sum()), "t_follow": t_follow}


def entity_name(tr: Track) -> str:
    return f"{tr.entity_type}_{tr.obstacle_id}"


def entities_in_window(others: dict[int, Track], k0: int, steps: int):
    """``{name: entity dict}`` of every obstacle with a state in the window (positions ``None``
    where it has none) and ``{id: name}``."""
    out: dict[str, dict[str, Any]] = {}
    names: dict[int, str] = {}
    for oid, tr in others.items():
        idx = [tr.index(k0 + i) for i in range(steps)]
        if all(j is None for j in idx):
            continue
        name = entity_name(tr)
        names[oid] = name
        pick = lambda arr: [None if j is None else float(arr[j]) for j in idx]  # noqa: E731
        out[name] = {
            "type": tr.entity_type,
            "length": tr.length,
            "width": tr.width,
            "x": pick(tr.x),
            "y": pick(tr.y),
            "heading": pick(tr.heading),
            "valid": [j is not None for j in idx],
        }
    return out, names


def _shift(values, origin: float):
    return [None if v is None else float(v) - origin for v in values]


def assemble(
    network,
    ego: Ego,
    others: dict[int, Track],
    candidates: dict[str, dict],
    observed: str | None,
    *,
    k0: int,
    steps: int,
    dt: float,
    options: Options,
    metadata: dict[str, Any],
) -> dict[str, Any]:
    """The format-2 scene dict; see docs/commonroad.md for what each key comes from."""
    from jaxreasons.engine._types import PARAMETER_DEFAULTS

    start = _road.start_lanelet(network, np.array([ego.x, ego.y]), ego.heading, "ego")
    route_ids = _road.route(network, start, ego.path, ego.history, ego.reach)
    lines = _road.road_lines(network, route_ids)
    limit = _road.speed_limit(network, route_ids)
    width = _road.lane_width(network, start)
    entities, names = entities_in_window(others, k0, steps)
    params = {**PARAMETER_DEFAULTS, **options.parameters}
    initial = follow_counters(
        ego,
        {o: others[o] for o in names},
        names,
        dt,
        float(params["d_th"]),
        float(params["d_driver"]),
    )
    candidates = dict(candidates)
    if options.alternatives:
        candidates.update(alternatives(network, route_ids, start, ego, steps, dt, limit, options))
    ox, oy = ego.x, ego.y
    road: dict[str, Any] = {
        "lines": [{**ln, "points": (ln["points"] - [ox, oy]).tolist()} for ln in lines],
        "lane_width": width,
    }
    if limit is not None:
        road["speed_limit"] = limit
    candidates, derived = complete_motion(candidates, dt)
    out_candidates = {}
    for name, c in candidates.items():
        entry = {
            "x": _shift(c["x"], ox),
            "y": _shift(c["y"], oy),
            "heading": [float(h) for h in c["heading"]],
        }
        for key in ("v", "a", "metadata"):
            if key in c:
                entry[key] = c[key]
        out_candidates[name] = entry
    for ent in entities.values():
        ent["x"], ent["y"] = _shift(ent["x"], ox), _shift(ent["y"], oy)
    meta = {
        "source": "commonroad",
        **metadata,
        "origin": [ox, oy],
        "route_lanelets": [int(i) for i in route_ids],
    }
    if derived:
        meta["derived"] = derived
    scene: dict[str, Any] = {"format": 2}
    if options.description:
        scene["description"] = options.description
    scene.update(
        {
            "metadata": meta,
            "dt": dt,
            "road": road,
            "ego": {"length": ego.length, "width": ego.width, "reference": "centre"},
            "candidates": out_candidates,
            "entities": entities,
            "initial": initial,
        }
    )
    if options.parameters:
        scene["parameters"] = dict(options.parameters)
    if observed is not None:
        scene["observed"] = observed
    return scene


MOTION_FIELDS = ("v", "a")
"""The candidate fields a format-2 scene takes for every candidate or for none."""


def complete_motion(
    candidates: dict[str, dict], dt: float
) -> tuple[dict[str, dict], dict[str, list[str]]]:
    r"""Candidates that all have ``v`` and ``a`` where any of them has it (or none has), and
    ``{name: [derived fields]}``.

    A missing field is derived by the rule the engine applies to a scene without it, so a
    candidate scores the same whether the field is written or left out: $v$ the path speed
    $|(\dot x, \dot y)|$, $a = \dot v$ (of its own or the derived $v$), each
    derivative by central differences, one-sided at the ends (``numpy.gradient``). Without
    this a recorded trajectory that has no acceleration beside generated candidates that have
    one would give a scene that the loader refuses.
    """
    given = {key: [key in c for c in candidates.values()] for key in MOTION_FIELDS}
    wanted = [key for key in MOTION_FIELDS if any(given[key]) and not all(given[key])]
    out: dict[str, dict] = {}
    derived: dict[str, list[str]] = {}
    for name, c in candidates.items():
        c = dict(c)
        for key in wanted:
            if key in c:
                continue
            if key == "v":
                x, y = np.asarray(c["x"], float), np.asarray(c["y"], float)
                value = np.hypot(_derivative(x, dt), _derivative(y, dt))
            else:
                v = c.get("v")
                if v is None:  # no candidate has v: the engine's path speed
                    x, y = np.asarray(c["x"], float), np.asarray(c["y"], float)
                    v = np.hypot(_derivative(x, dt), _derivative(y, dt))
                value = _derivative(np.asarray(v, float), dt)
            c[key] = value.tolist()
            derived.setdefault(name, []).append(key)
        out[name] = c
    return out, derived


def _derivative(f: np.ndarray, dt: float) -> np.ndarray:
    """Central differences, one-sided at the ends (the engine's rule); 0 for one sample."""
    return np.gradient(f, dt) if f.shape[0] > 1 else np.zeros_like(f)


def alternatives(
    network,
    route_ids,
    start: int,
    ego: Ego,
    steps: int,
    dt: float,
    limit: float | None,
    options: Options,
) -> dict[str, dict]:
    """Generated candidates from the ego's state: the project's lattice or frenetix's sampler."""
    from jaxreasons.adapters.lattice import LatticeStart, lattice_candidates
    from jaxreasons.scenarios import ComfortLimits

    centre = _road.centre_line(network, route_ids)
    extent = _road.lateral_extent(network, start)
    vmax = limit if limit is not None else max(1.25 * ego.speed, 1.0)
    limits = ComfortLimits(speed_limit=vmax)
    state = LatticeStart(ego.x, ego.y, ego.heading, ego.speed)
    if options.sampler == "frenetix":
        from jaxreasons.adapters._frenetix import frenetix_candidates

        return frenetix_candidates(
            centre,
            state,
            steps=steps,
            dt=dt,
            n=options.alternatives,
            road=extent,
            ego_width=ego.width,
            speed_limit=vmax,
        )
    if options.sampler != "lattice":
        raise InputError("--sampler", "lattice or frenetix", repr(options.sampler))
    return lattice_candidates(
        centre,
        state,
        steps=steps,
        dt=dt,
        n=options.alternatives,
        road=extent,
        ego_width=ego.width,
        limits=limits,
    )
