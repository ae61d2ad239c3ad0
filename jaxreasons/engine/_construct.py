"""Scenario construction: :func:`make_scenario` checks plain Python / NumPy values and builds
the frozen :class:`Scenario` pytree; every failure names the field."""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._columns import candidate_columns
from jaxreasons.engine._kernels import entity_selection
from jaxreasons.engine._library import ENTITY_TYPES
from jaxreasons.engine._paths import (
    heading_from_path,
    masked_heading,
    masked_series,
    masked_speed,
    polyline,
    search_window,
    validity,
)
from jaxreasons.engine._reasons import PAPER_AGENTS, Agent, flat_reasons
from jaxreasons.engine._types import (
    LINE_KINDS,
    CandidateMetadata,
    Candidates,
    Entities,
    Initial,
    Params,
    Road,
    Scenario,
)

_HOST_BUILD = contextvars.ContextVar("host_build", default=False)


@contextlib.contextmanager
def host_build() -> Iterator[None]:
    """Within it, :func:`make_scenario` gives NumPy leaves (what the batch pads and stacks:
    the values it would put on the device otherwise) and leaves the road's search window 0
    (exhaustive) for its caller, which sizes it on all of a scene's candidates, to set."""
    token = _HOST_BUILD.set(True)
    try:
        yield
    finally:
        _HOST_BUILD.reset(token)


DEFAULT_EGO_LENGTH = 4.5
DEFAULT_EGO_WIDTH = 2.0
DEFAULT_LANE_WIDTH = 3.5
REFERENCES = ("centre", "rear_axle")
ORIGIN_GRID = 1024.0
"""Re-centring origins are multiples of this (m): the first road vertex rounded to it."""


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
            alpha = check.array(
                agent.alpha, f"agents.{agent.name}.alpha", ndim=1, length=len(agent.reasons)
            )
            check.simplex_array(alpha, f"agents.{agent.name}.alpha", len(alpha), ndim=(1,))
    return tuple(agents)


def _lines(lines: Any) -> tuple[list[np.ndarray], list[str], list[str]]:
    if not isinstance(lines, list | tuple):
        raise InputError("road.lines", "a list of {kind, points} objects", type(lines).__name__)
    points, kinds, sides = [], [], []
    for i, line in enumerate(lines):
        field = f"road.lines[{i}]"
        if not isinstance(line, Mapping):
            raise InputError(field, "an object with kind and points", type(line).__name__)
        check.keys(line, field, {"kind", "points", "road_on"})
        for key in ("kind", "points"):
            if key not in line:
                raise InputError(f"{field}.{key}", "a value", "nothing")
        kind = check.string(line["kind"], f"{field}.kind", choices=LINE_KINDS)
        side = line.get("road_on", "left")
        if "road_on" in line and kind != "road_edge":
            raise InputError(
                f"{field}.road_on", "nothing (only a road_edge has a road side)", check.plain(side)
            )
        side = check.string(side, f"{field}.road_on", choices=("left", "right"))
        points.append(polyline(line["points"], f"{field}.points"))
        kinds.append(kind)
        sides.append(side)
    return points, kinds, sides


_MOTION_FIELDS = {"v": "a speed v (m/s)", "a": "an acceleration a (m/s^2)"}


def _candidates(candidates: Any, reference: str, offset: float):
    if not isinstance(candidates, Mapping) or not candidates:
        raise InputError("candidates", "at least one named candidate trajectory")
    columns = candidate_columns(candidates, reference, offset)
    if columns is not None:  # ordinary candidates, read as (K, T) arrays at once
        columns["metadata"] = CandidateMetadata({})
        return columns, columns["x"].shape[1]
    length = None
    out: dict[str, Any] = {"x": [], "y": [], "heading": [], "v": [], "a": []}
    allowed = {"x", "y", "heading", "v", "a", "metadata"}
    metadata: dict[str, Mapping[str, Any]] = {}
    for name, traj in candidates.items():
        field = f"candidates.{name}"
        if not isinstance(traj, Mapping):
            raise InputError(field, "an object with x, y and optional heading, v, a")
        check.keys(traj, field, allowed)
        if traj.get("metadata") is not None:
            metadata[name] = check.mapping(traj["metadata"], f"{field}.metadata")
        for key in ("x", "y"):
            if key not in traj:
                raise InputError(f"{field}.{key}", "an array of positions (m)", "nothing")
        x = check.array(traj["x"], f"{field}.x", ndim=1, length=length)
        length = x.shape[0]
        y = check.array(traj["y"], f"{field}.y", ndim=1, length=length)
        if traj.get("heading") is None:
            h = heading_from_path(x, y, f"{field}.heading")
        else:
            h = check.array(traj["heading"], f"{field}.heading", ndim=1, length=length)
        if reference == "rear_axle":
            x, y = x + offset * np.cos(h), y + offset * np.sin(h)
        for key, value in (("x", x), ("y", y), ("heading", h)):
            out[key].append(value)
        for key in ("v", "a"):
            given = traj.get(key)
            out[key].append(
                None
                if given is None
                else check.array(given, f"{field}.{key}", ndim=1, length=length)
            )
    for key in ("v", "a"):
        given = [v is not None for v in out[key]]
        if any(given) and not all(given):
            missing = list(candidates)[given.index(False)]
            raise InputError(
                f"candidates.{missing}.{key}",
                f"{_MOTION_FIELDS[key]} for every candidate (or for none)",
                "nothing",
            )
        out[key] = np.stack(out[key]) if all(given) else None
    out = {k: (np.stack(v) if isinstance(v, list) else v) for k, v in out.items()}
    out["metadata"] = CandidateMetadata(metadata)
    return out, length


def _entities(entities: Any, length: int, dt: float, required: bool):
    if not isinstance(entities, Mapping) or (required and not entities):
        raise InputError("entities", "at least one named entity (the cyclist)")
    cols: dict[str, list] = {
        k: [] for k in ("x", "y", "heading", "length", "width", "valid", "v", "type")
    }
    detailed = False
    for name, ent in entities.items():
        field = f"entities.{name}"
        if not isinstance(ent, Mapping):
            raise InputError(field, "an object with x and y")
        allowed = {"x", "y", "type", "length", "width", "heading", "valid"}
        check.keys(ent, field, allowed)
        for key in ("x", "y"):
            if key not in ent:
                raise InputError(f"{field}.{key}", "an array of positions (m)", "nothing")
        valid = validity(ent.get("valid"), f"{field}.valid", length)
        x = masked_series(ent["x"], f"{field}.x", length, valid)
        y = masked_series(ent["y"], f"{field}.y", length, valid)
        kind = ent.get("type", "cyclist")
        check.string(kind, f"{field}.type", choices=tuple(ENTITY_TYPES))
        detailed = detailed or len(set(ent) - {"x", "y"}) > 0
        if ent.get("heading") is None:
            h = (
                masked_heading(x, y, valid, f"{field}.heading")
                if "length" in ent
                else np.zeros(length)
            )
        else:
            h = masked_series(ent["heading"], f"{field}.heading", length, valid)
        size = [
            check.number(ent.get(k, 0.0), f"{field}.{k}", nonnegative=True)
            for k in ("length", "width")
        ]
        if "length" in ent or "width" in ent:
            for k, v in zip(("length", "width"), size, strict=True):
                if k not in ent or v <= 0:
                    raise InputError(
                        f"{field}.{k}",
                        "a number > 0 (m)",
                        check.plain(ent.get(k)) if k in ent else "nothing",
                    )
        for key, value in (
            ("x", x),
            ("y", y),
            ("heading", h),
            ("length", size[0]),
            ("width", size[1]),
            ("valid", valid.astype(float)),
            ("v", masked_speed(x, y, valid, dt)),
            ("type", kind),
        ):
            cols[key].append(value)
    return cols, detailed


def _initial(initial: Any, entity_names: tuple[str, ...]):
    initial = dict(initial or {})
    check.keys(initial, "initial", {"t_elapsed", "t_follow"})
    t_elapsed = check.number(initial.get("t_elapsed", 0.0), "initial.t_elapsed", nonnegative=True)
    follow = initial.get("t_follow", 0.0)
    if isinstance(follow, Mapping):
        t_follow = np.zeros(len(entity_names))
        for name, value in follow.items():
            if name not in entity_names:
                raise InputError(
                    f"initial.t_follow.{name}",
                    f"an entity name ({', '.join(entity_names)})",
                    "an unknown entity",
                )
            t_follow[entity_names.index(name)] = check.number(
                value, f"initial.t_follow.{name}", nonnegative=True
            )
        return t_elapsed, t_follow
    return t_elapsed, check.number(follow, "initial.t_follow", nonnegative=True)


def reach(dtype: Any) -> float:
    """The largest magnitude a scene's coordinates (m, after re-centring) and its candidates'
    speeds, accelerations and jerks (m/s, m/s^2, m/s^3) may have in ``dtype``: a quarter of
    the square root of its largest value (4.6e18 in float32, 3.4e153 in float64), so that the
    kernels' squares and products of differences stay finite."""
    return float(np.sqrt(np.finfo(dtype).max) / 4.0)


def _gradient_np(f: np.ndarray, dt: float) -> np.ndarray:
    """The kernels' ``_gradient`` (central differences, one-sided at the ends) in NumPy."""
    if f.shape[-1] == 1:
        return np.zeros_like(f)
    g = np.empty_like(f)
    g[..., 0] = (f[..., 1] - f[..., 0]) / dt
    g[..., -1] = (f[..., -1] - f[..., -2]) / dt
    g[..., 1:-1] = (f[..., 2:] - f[..., :-2]) / (2.0 * dt)
    return g


def _element_field(field: str, labels, idx) -> str:
    """The field of one element as the user wrote it: ``candidates.x`` with the candidates'
    names and index ``(k, t)`` gives ``candidates.NAME.x[t]``; without names, ``field[i][j]``."""
    if not labels:
        return field + "".join(f"[{i}]" for i in idx)
    group, key = field.split(".")
    return f"{group}.{labels[idx[0]]}.{key}" + "".join(f"[{i}]" for i in idx[1:])


def _check_reach(dtype, dt, groups, cand, names) -> None:
    """Refuse coordinates, and candidate kinematics (as the kernels derive them), beyond
    :func:`reach`: values that fit ``dtype`` but whose squares would not (a jump of 1e21 m
    in one step gives an infinite speed, then NaN accelerations and scores)."""
    limit = reach(dtype)
    where = f"in the {np.dtype(dtype)} compute dtype"
    for field, values, labels in groups:
        with np.errstate(invalid="ignore"):
            far = np.abs(values) > limit
        if far.any():
            idx = np.argwhere(far)[0]
            raise InputError(
                _element_field(field, labels, idx),
                f"a coordinate within {limit:.3g} m of the scene's origin {where}",
                check.plain(values[tuple(idx)]),
            )
    with np.errstate(over="ignore", invalid="ignore"):
        v = np.hypot(_gradient_np(groups[0][1], dt), _gradient_np(groups[1][1], dt))
        v = v if cand["v"] is None else cand["v"]
        a = _gradient_np(v, dt) if cand["a"] is None else cand["a"]
        a_lat = v * _gradient_np(np.unwrap(cand["heading"], axis=-1), dt)
        channels = (
            ("a speed", "m/s", v),
            ("an acceleration", "m/s^2", a),
            ("a lateral acceleration", "m/s^2", a_lat),
            ("a jerk", "m/s^3", _gradient_np(a, dt)),
            ("a lateral jerk", "m/s^3", _gradient_np(a_lat, dt)),
        )
        for what, unit, values in channels:
            bad = ~(np.abs(values) <= limit)
            if bad.any():
                k, t = np.argwhere(bad)[0]
                raise InputError(
                    f"candidates.{names[k]}",
                    f"a path whose speed, acceleration and jerk stay within {limit:.3g} {where}",
                    f"{what} of {float(values[k, t]):.3g} {unit} at step {t}",
                )


def make_scenario(
    *,
    dt: float,
    candidates: Mapping[str, Mapping[str, Any]],
    entities: Mapping[str, Mapping[str, Any]] | None = None,
    divider: Any = None,
    lines: Sequence[Mapping[str, Any]] | None = None,
    lane_width: float = DEFAULT_LANE_WIDTH,
    speed_limit: float | None = None,
    ego_length: float = DEFAULT_EGO_LENGTH,
    ego_width: float = DEFAULT_EGO_WIDTH,
    ego_reference: str = "centre",
    rear_axle_offset: float | None = None,
    initial: Mapping[str, Any] | None = None,
    parameters: Mapping[str, float] | None = None,
    weights: Any = None,
    agents: Sequence[Agent] | None = None,
    cyclist: str | None = None,
    observed: str | None = None,
    dtype: Any = None,
) -> Scenario:
    r"""Build a checked :class:`Scenario` from plain Python / NumPy values.

    **Main arguments:**

    - ``dt``: $\Delta t$, s, > 0.
    - ``candidates``: ``{name: {"x", "y", "heading"?, "v"?, "a"?}}``, m, rad, m/s, m/s^2;
      heading derived from the path when absent (docs/scenario-format.md), v and a derived in
      the kernels when absent.
    - ``entities``: ``{name: {"x", "y"}}`` (points, format 1) or ``{name: {"type", "length",
      "width", "x", "y", "heading"?, "valid"?}}`` (road users; ``None`` positions allowed at
      invalid steps).
    - ``divider``: ``[[x, y], ...]`` format 1's dividing line (own lane on its right, ends
      extended), or ``lines``: ``[{"kind", "points", "road_on"?}, ...]`` (format 2's).

    **Other arguments:** ``lane_width`` (m), ``speed_limit`` (m/s), ``ego_length``,
    ``ego_width`` (m), ``ego_reference`` (``"centre"`` or ``"rear_axle"``) with
    ``rear_axle_offset`` (m, rear axle to centre), ``initial`` (``{"t_elapsed": s,
    "t_follow": s or {entity: s}}``), ``parameters`` (docs/reasons.md), ``weights``
    ($\mathbf w$ by agent name or in agent order), ``agents`` (default :data:`PAPER_AGENTS`),
    ``cyclist`` (the entity $d_{vc}$ is measured to: default ``"cyclist"``, the only entity
    or the first of type cyclist), ``observed`` (the chosen candidate's name), ``dtype``.

    Coordinates are re-centred in float64 (``Scenario.origin``) before the cast to ``dtype``;
    every value must be finite in ``dtype``. Raises :class:`InputError` naming the field.
    """
    # The dtype the arrays will have: float64 is float32 while JAX's x64 mode is off.
    dtype = np.dtype(jax.dtypes.canonicalize_dtype(dtype or jnp.result_type(float)))
    dt = check.number(dt, "dt", positive=True)
    lane_width = check.number(lane_width, "road.lane_width", positive=True)
    if divider is None and lines is None:
        raise InputError("road", "a divider (format 1) or lines (format 2)", "neither")
    div = None if divider is None else polyline(divider, "road.divider")
    points, kinds, sides = _lines(lines) if lines is not None else ([], [], [])
    if speed_limit is not None:
        speed_limit = check.number(speed_limit, "road.speed_limit", positive=True)
    ego_length = check.number(ego_length, "ego.length", positive=True)
    ego_width = check.number(ego_width, "ego.width", positive=True)
    ego_reference = check.string(ego_reference, "ego.reference", choices=REFERENCES)
    offset = 0.0
    if ego_reference == "rear_axle":
        if rear_axle_offset is None:
            raise InputError("ego.rear_axle_offset", "a number >= 0 (m) with rear_axle", "nothing")
        offset = check.number(rear_axle_offset, "ego.rear_axle_offset", nonnegative=True)
    elif rear_axle_offset is not None:
        raise InputError(
            "ego.rear_axle_offset",
            'nothing (only with "reference": "rear_axle")',
            check.plain(rear_axle_offset),
        )
    agents = _check_agents(PAPER_AGENTS if agents is None else agents)
    agent_names = tuple(a.name for a in agents)
    cand, length = _candidates(candidates, ego_reference, offset)
    ents, _ = _entities({} if entities is None else entities, length, dt, divider is not None)
    entity_names = tuple(entities or {})
    types = tuple(ents["type"])
    cyclist_index = _cyclist(cyclist, entity_names, types, divider is not None)
    t_elapsed, t_follow = _initial(initial, entity_names)
    params = check.parameters_or_default(parameters)
    w = (
        np.full(len(agents), 1.0 / len(agents))
        if weights is None
        else check.simplex_weights(weights, agent_names, "weights")
    )
    entity_selection(agents, entity_names, types)
    for reason in flat_reasons(agents)[0]:
        if "speed_limit" in reason.requires and speed_limit is None:
            raise InputError(
                "road.speed_limit",
                f"a speed limit (m/s): reason {reason.name!r} needs one",
                "nothing",
            )
    if observed is not None and observed not in candidates:
        raise InputError(
            "observed", f"a candidate name ({', '.join(candidates)})", check.plain(observed)
        )

    firsts = [div] if div is not None else points[:1]
    origin = firsts[0][0] if firsts else np.array([cand["x"][0, 0], cand["y"][0, 0]])
    # A coarse grid keeps the shift exact in float64 and leaves scenes near the origin as given.
    ox, oy = (float(ORIGIN_GRID * round(float(v) / ORIGIN_GRID)) for v in origin)
    shift = np.array([ox, oy])

    host = _HOST_BUILD.get()
    leaf = np.asarray if host else jnp.asarray

    def arr(value, field, names=None):
        value = np.asarray(value, np.float64)
        try:
            check.fits_dtype(value, dtype, field)
        except InputError as err:
            if names is None:
                raise
            # name the candidate or entity and the step, as the user wrote them
            where = np.argwhere(np.abs(value) > np.finfo(dtype).max)[0]
            raise InputError(_element_field(field, names, where), err.expected, err.got) from None
        return leaf(value, dtype=dtype)

    cx, cy = cand["x"] - ox, cand["y"] - oy
    names = tuple(candidates)
    q = len(entity_names)
    ex = np.stack(ents["x"]) - ox if q else np.zeros((0, length))
    ey = np.stack(ents["y"]) - oy if q else np.zeros((0, length))
    entity_xy = [("entities.x", ex, entity_names), ("entities.y", ey, entity_names)]
    road_xy = [(f"road.lines[{i}].points", p - shift, None) for i, p in enumerate(points)]
    if div is not None:
        road_xy.append(("road.divider", div - shift, None))
    _check_reach(
        dtype,
        dt,
        [("candidates.x", cx, names), ("candidates.y", cy, names), *entity_xy, *road_xy],
        cand,
        names,
    )
    window = 0
    if not host:
        window = search_window(
            [p - shift for p in points],
            cx,
            cy,
            cand["heading"],
            ego_length,
            ego_width,
            divider=None if div is None else div - shift,
        )
    road = Road(
        None if div is None else arr(div - shift, "road.divider"),
        arr(lane_width, "road.lane_width"),
        tuple(arr(p - shift, f"road.lines[{i}].points") for i, p in enumerate(points)),
        None if speed_limit is None else arr(speed_limit, "road.speed_limit"),
        tuple(kinds),
        tuple(sides),
        window,
    )

    def stacked(key):
        return np.stack(ents[key]) if q else np.zeros((0, length))

    return Scenario(
        dt=arr(dt, "dt"),
        road=road,
        candidates=Candidates(
            arr(cx, "candidates.x", names),
            arr(cy, "candidates.y", names),
            arr(cand["heading"], "candidates.heading", names),
            arr(ego_length, "ego.length"),
            arr(ego_width, "ego.width"),
            names,
            None if cand["v"] is None else arr(cand["v"], "candidates.v", names),
            None if cand["a"] is None else arr(cand["a"], "candidates.a", names),
            cand["metadata"],
        ),
        entities=Entities(
            arr(ex, "entities.x", entity_names),
            arr(ey, "entities.y", entity_names),
            entity_names,
            arr(stacked("heading"), "entities.heading", entity_names),
            arr(np.asarray(ents["length"], float), "entities.length"),
            arr(np.asarray(ents["width"], float), "entities.width"),
            arr(stacked("valid"), "entities.valid"),
            types,
            arr(stacked("v"), "entities.v", entity_names),
        ),
        initial=Initial(arr(t_elapsed, "initial.t_elapsed"), arr(t_follow, "initial.t_follow")),
        params=_params(params, dtype, leaf),
        weights=arr(w, "weights"),
        cyclist=cyclist_index,
        agents=agents,
        observed=observed,
        origin=(ox, oy),
    )


def _params(params: dict[str, float], dtype, leaf) -> Params:
    for name, value in params.items():
        check.fits_dtype(value, dtype, f"parameters.{name}")
    return Params.checked(params, dtype, leaf)


def _cyclist(cyclist, names, types, required: bool) -> int:
    if cyclist is None:
        if "cyclist" in names:
            return names.index("cyclist")
        if len(names) == 1 and required:
            return 0
        if "cyclist" in types and not required:
            return types.index("cyclist")
        if required:
            raise InputError("entities", "an entity named 'cyclist' (or exactly one entity)")
        return -1
    if cyclist not in names:
        raise InputError("cyclist", f"an entity name ({', '.join(names)})", repr(cyclist))
    return names.index(cyclist)


def scenario_with_dtype(scenario: Scenario, dtype: Any) -> Scenario:
    """The same scenario with every float array cast to ``dtype``."""
    return jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), scenario)
