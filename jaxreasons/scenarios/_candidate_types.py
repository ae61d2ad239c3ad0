"""The value types of the candidate generator: start state, sizes, comfort limits, kinematics
and the generated trajectories (road frame, m, s, rad; see :mod:`._candidates`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from jax.typing import ArrayLike

from jaxreasons._checks import number


class ManoeuvreStart(NamedTuple):
    r"""The state a manoeuvre starts from (the trigger state), road frame.

    - ``ego_x``, ``ego_y``: ego footprint centre, m; ``ego_speed``: m/s, along +x.
    - ``cyclist_x``, ``cyclist_y``: cyclist centre, m; ``cyclist_speed``: m/s, along +x.
    """

    ego_x: float
    ego_y: float
    ego_speed: float
    cyclist_x: float
    cyclist_y: float
    cyclist_speed: float


class Geometry(NamedTuple):
    """Sizes (m): ego footprint, cyclist envelope, one lane (the road is two lanes wide)."""

    ego_length: float
    ego_width: float
    cyclist_length: float
    cyclist_width: float
    lane_width: float


@dataclass(frozen=True)
class ComfortLimits:
    r"""Kinematic bounds every generated candidate is checked against.

    - ``speed_limit``: $v_{lim}$, m/s (30 km/h = 8.333 m/s in the paper's scenario).
    - ``accel_max``: largest longitudinal acceleration, m/s² (2.40).
    - ``decel_max``: largest longitudinal deceleration, m/s² (4.05).
    - ``lateral_accel_max``: m/s² (4.89). ``jerk_max``: m/s³ (8.37).
    - ``yaw_rate_max``: rad/s (0.95).

    Defaults: a widely used planning benchmark's comfort metric.
    """

    speed_limit: float = 30.0 / 3.6
    accel_max: float = 2.40
    decel_max: float = 4.05
    lateral_accel_max: float = 4.89
    jerk_max: float = 8.37
    yaw_rate_max: float = 0.95

    def __post_init__(self):
        for name in (
            "speed_limit",
            "accel_max",
            "decel_max",
            "lateral_accel_max",
            "jerk_max",
            "yaw_rate_max",
        ):
            number(getattr(self, name), f"limits.{name}", positive=True)


class Kinematics(NamedTuple):
    r"""Worst-case kinematics of each candidate over its horizon (fine grid), shape ``(N,)``.

    ``max_speed`` m/s, ``max_accel`` / ``max_decel`` m/s² (longitudinal, both >= 0),
    ``max_lateral_accel`` m/s², ``max_jerk`` m/s³, ``max_yaw_rate`` rad/s,
    ``clearance``: smallest lateral gap to the cyclist while alongside, m (``inf`` if never
    alongside), ``road_margin``: smallest distance of a footprint corner inside the road
    edges, m (negative = off the road), ``end_lane_margin``: $d_{veh}$ at the last step, m
    (positive = back in the own lane), ``end_heading``: rad.
    """

    max_speed: ArrayLike
    max_accel: ArrayLike
    max_decel: ArrayLike
    max_lateral_accel: ArrayLike
    max_jerk: ArrayLike
    max_yaw_rate: ArrayLike
    clearance: ArrayLike
    road_margin: ArrayLike
    end_lane_margin: ArrayLike
    end_heading: ArrayLike


@dataclass(frozen=True)
class Trajectories:
    r"""Generated candidates in the road frame.

    - ``x``, ``y``: ``(N, T)`` footprint centre, m; ``heading``: ``(N, T)`` rad.
    - ``names``: one per candidate.
    - ``clearance``, ``acceleration``, ``duration``: ``(N,)`` generator inputs (NaN for the
      following candidate).
    - ``kinematics``: :class:`Kinematics`; ``feasible``: ``(N,)`` bool, every bound met.
    - ``dt``: s.
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    names: tuple[str, ...]
    clearance: np.ndarray
    acceleration: np.ndarray
    duration: np.ndarray
    kinematics: Kinematics
    feasible: np.ndarray
    dt: float

    def violations(self, limits: ComfortLimits, index: int) -> list[str]:
        """Which bounds candidate ``index`` breaks (empty when feasible), in words."""
        return _violations(self.kinematics, limits, index, self.clearance[index])

    def as_candidates(self) -> dict[str, dict[str, np.ndarray]]:
        """``{name: {"x", "y", "heading"}}`` for :func:`jaxreasons.make_scenario`."""
        return {
            n: {"x": self.x[k], "y": self.y[k], "heading": self.heading[k]}
            for k, n in enumerate(self.names)
        }


def _violations(
    kin: Kinematics, limits: ComfortLimits, k: int, clearance: float, extra_ok: bool = True
) -> list[str]:
    tol = 1e-6
    out = []
    g = lambda a: float(np.asarray(a)[k])  # noqa: E731
    if g(kin.max_speed) > limits.speed_limit + tol:
        out.append(f"speed {g(kin.max_speed):.3f} m/s above the limit {limits.speed_limit:.3f}")
    if g(kin.max_accel) > limits.accel_max + tol:
        out.append(f"acceleration {g(kin.max_accel):.3f} m/s^2 above {limits.accel_max}")
    if g(kin.max_decel) > limits.decel_max + tol:
        out.append(f"deceleration {g(kin.max_decel):.3f} m/s^2 above {limits.decel_max}")
    if g(kin.max_lateral_accel) > limits.lateral_accel_max + tol:
        out.append(
            f"lateral acceleration {g(kin.max_lateral_accel):.3f} m/s^2 above "
            f"{limits.lateral_accel_max}"
        )
    if g(kin.max_jerk) > limits.jerk_max + tol:
        out.append(f"jerk {g(kin.max_jerk):.3f} m/s^3 above {limits.jerk_max}")
    if g(kin.max_yaw_rate) > limits.yaw_rate_max + tol:
        out.append(f"yaw rate {g(kin.max_yaw_rate):.3f} rad/s above {limits.yaw_rate_max}")
    if g(kin.road_margin) < -tol:
        out.append(f"footprint {-g(kin.road_margin):.3f} m off the road")
    if np.isfinite(clearance) and g(kin.clearance) < clearance - 1e-3:
        out.append(f"clearance to the cyclist {g(kin.clearance):.3f} m below {clearance:g} m")
    if g(kin.end_lane_margin) <= 0 or abs(g(kin.end_heading)) > 1e-3 or not extra_ok:
        out.append("not back in its lane and straight by the end of the horizon")
    return out
