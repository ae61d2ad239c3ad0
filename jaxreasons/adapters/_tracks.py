r"""Obstacles of a CommonRoad scenario as tracks on the scenario's time grid, and the time check.

Works on commonroad-io objects through their attributes (``initial_state``, ``prediction``,
``history``, ``occupancy_at_time``), the same for commonroad-io 2024.3 and 2026.x.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from jaxreasons._errors import InputError

#: commonroad-io ``ObstacleType`` names by the format-2 entity type they become.
ENTITY_TYPES: dict[str, str] = {
    "BICYCLE": "cyclist",
    "PEDESTRIAN": "pedestrian",
    **{
        name: "vehicle"
        for name in (
            "CAR",
            "TRUCK",
            "BUS",
            "PRIORITY_VEHICLE",
            "PARKED_VEHICLE",
            "TAXI",
            "MOTORCYCLE",
            "TRAIN",
            "UNKNOWN",
            "CONSTRUCTION_ZONE",
            "PILLAR",
            "BUILDING",
            "MEDIAN_STRIP",
        )
    },
}
#: Obstacle types that describe the road itself; they are not entities.
SKIPPED_TYPES = frozenset({"ROAD_BOUNDARY"})
#: Largest relative disagreement between the declared time step and the one implied by the
#: obstacles' positions and velocities.
DT_TOLERANCE = 0.25
_MIN_SPEED = 1.0  # m/s: slower steps say too little about the time step


class TimeStepWarning(UserWarning):
    """``--dt`` replaced the time step a scenario declares."""


@dataclass(frozen=True)
class Track:
    r"""One obstacle's recorded states, footprint centre, on consecutive steps.

    ``steps`` ``(N,)`` int time steps; ``x``, ``y`` m; ``heading`` rad; ``speed`` m/s and
    ``accel`` m/s² (NaN where the file gives none); ``length``, ``width`` m; ``kind`` the
    commonroad-io type name; ``static`` for a static obstacle (valid at every step).
    """

    obstacle_id: int
    kind: str
    static: bool
    steps: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    length: float
    width: float

    @property
    def entity_type(self) -> str:
        return ENTITY_TYPES.get(self.kind, "vehicle")

    def index(self, step: int) -> int | None:
        """Position of ``step`` in ``steps``, or ``None`` when the obstacle has no state then."""
        if self.static:
            return 0
        j = int(step - self.steps[0])
        return j if 0 <= j < len(self.steps) else None


def _states(obstacle) -> dict[int, object]:
    states: dict[int, object] = {}
    for state in getattr(obstacle, "history", None) or ():
        states[int(state.time_step)] = state
    trajectory = getattr(getattr(obstacle, "prediction", None), "trajectory", None)
    for state in getattr(trajectory, "state_list", None) or ():
        states[int(state.time_step)] = state
    states[int(obstacle.initial_state.time_step)] = obstacle.initial_state
    return states


def _value(state, name: str) -> float:
    v = getattr(state, name, None)
    if v is None:
        return math.nan
    try:
        return float(v)
    except TypeError:  # an interval (an uncertain state): its midpoint
        return float(0.5 * (v.start + v.end))


def _speed(state) -> float:
    v = _value(state, "velocity")
    if math.isnan(_value(state, "orientation")):
        # a point-mass state: velocity and velocity_y are the x and y components
        vy = _value(state, "velocity_y")
        return math.hypot(v, vy) if not math.isnan(vy) else abs(v)
    return abs(v)


def _body_box(obstacle, step: int, position: np.ndarray, heading: float):
    """Length, width and the footprint centre's offset in the body frame, from the library's
    occupancy polygon at ``step``."""
    occupancy = obstacle.occupancy_at_time(step)
    geometry = getattr(occupancy, "shapely_object", None)
    if geometry is None:
        geometry = occupancy.shape.shapely_object
    hull = geometry.convex_hull
    pts = (
        np.asarray(hull.exterior.coords if hasattr(hull, "exterior") else hull.coords, dtype=float)
        - position
    )
    c, s = math.cos(heading), math.sin(heading)
    body = pts @ np.array([[c, -s], [s, c]])
    lo, hi = body.min(axis=0), body.max(axis=0)
    # the polygon's float noise is not part of the size
    return round(float(hi[0] - lo[0]), 6), round(float(hi[1] - lo[1]), 6), 0.5 * (lo + hi)


def track(obstacle) -> Track:
    """The :class:`Track` of one commonroad-io obstacle."""
    oid = int(obstacle.obstacle_id)
    kind = getattr(obstacle.obstacle_type, "name", str(obstacle.obstacle_type))
    static = type(obstacle).__name__ == "StaticObstacle"
    prediction = getattr(obstacle, "prediction", None)
    if prediction is not None and getattr(prediction, "trajectory", None) is None:
        raise InputError(
            f"obstacle {oid} prediction", "a recorded trajectory", f"a {type(prediction).__name__}"
        )
    states = _states(obstacle)
    steps = np.array(sorted(states), dtype=int)
    if len(steps) > 1 and np.any(np.diff(steps) != 1):
        gap = int(steps[np.argmax(np.diff(steps) != 1)])
        raise InputError(
            f"obstacle {oid}", "states on consecutive time steps", f"a gap after step {gap}"
        )
    pos = []
    for k in steps:
        p = getattr(states[k], "position", None)
        if not isinstance(p, np.ndarray) or p.shape != (2,):
            raise InputError(
                f"obstacle {oid} step {k} position", "an exact position [x, y]", type(p).__name__
            )
        pos.append(p.astype(float))
    xy = np.array(pos)
    heading = np.array([_value(states[k], "orientation") for k in steps])
    if np.any(np.isnan(heading)):
        heading = _fill_heading(xy, heading)
    speed = np.array([_speed(states[k]) for k in steps])
    accel = np.array([_value(states[k], "acceleration") for k in steps])
    length, width, offset = _body_box(obstacle, int(steps[0]), xy[0], float(heading[0]))
    c, s = np.cos(heading), np.sin(heading)
    x = xy[:, 0] + c * offset[0] - s * offset[1]
    y = xy[:, 1] + s * offset[0] + c * offset[1]
    return Track(oid, kind, static, steps, x, y, heading, speed, accel, length, width)


def _fill_heading(xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Missing orientations from the direction of motion, carrying the last defined one."""
    out = heading.copy()
    d = np.diff(xy, axis=0)
    moving = np.hypot(d[:, 0], d[:, 1]) > 1e-3
    last = next((float(h) for h in heading if not math.isnan(h)), 0.0)
    if math.isnan(out[0]) and moving.any():
        first = d[int(np.argmax(moving))]
        last = math.atan2(first[1], first[0])
    for i in range(len(out)):
        if math.isnan(out[i]):
            if i < len(d) and moving[i]:
                last = math.atan2(d[i, 1], d[i, 0])
            out[i] = last
        else:
            last = float(out[i])
    return out


def tracks(scenario) -> dict[int, Track]:
    """Every dynamic and static obstacle of ``scenario`` except road boundaries, by id."""
    out = {}
    for obstacle in [*scenario.dynamic_obstacles, *scenario.static_obstacles]:
        kind = getattr(obstacle.obstacle_type, "name", "")
        if kind in SKIPPED_TYPES:
            continue
        out[int(obstacle.obstacle_id)] = track(obstacle)
    return out


def implied_time_step(all_tracks) -> float | None:
    r"""The median over moving steps of distance / mean speed, s: the time step the positions
    and velocities imply (``None`` with fewer than three usable steps)."""
    ratios = []
    for tr in all_tracks:
        if tr.static or len(tr.steps) < 2:
            continue
        dist = np.hypot(np.diff(tr.x), np.diff(tr.y))
        vbar = 0.5 * (tr.speed[1:] + tr.speed[:-1])
        ok = np.isfinite(vbar) & (vbar > _MIN_SPEED)
        ratios.extend((dist[ok] / vbar[ok]).tolist())
    return float(np.median(ratios)) if len(ratios) >= 3 else None


def time_step(declared: float, all_tracks, override: float | None) -> float:
    """The time step to use: the declared one, checked against the obstacles' motion, or
    ``override`` (with a :class:`TimeStepWarning`)."""
    implied = implied_time_step(all_tracks)
    if override is None and not (math.isfinite(declared) and declared > 0):
        raise InputError(
            "dt", "a declared time step (timeStepSize) > 0 in seconds, or --dt", f"{declared:g}"
        )
    if override is not None:
        if not (isinstance(override, int | float) and math.isfinite(override) and override > 0):
            raise InputError("--dt", "a time step > 0 in seconds", repr(override))
        note = f"; its positions and velocities imply {implied:.3g} s" if implied else ""
        warnings.warn(
            f"using --dt {override:g} s instead of the declared time step {declared:g} s{note}",
            TimeStepWarning,
            stacklevel=3,
        )
        return float(override)
    if implied is not None and abs(implied / declared - 1.0) > DT_TOLERANCE:
        raise InputError(
            "dt",
            f"a declared time step that the obstacles' positions and "
            f"velocities agree with (within {DT_TOLERANCE:.0%}; --dt overrides)",
            f"{declared:g} s declared, {implied:.3g} s implied",
        )
    return float(declared)
