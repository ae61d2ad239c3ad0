r"""A kinematically feasible generator of overtaking and following trajectories.

Everything is written in the road frame of a straight road: $x$ along the road (m), $y$
lateral (m, positive to the left, the dividing line at $y = 0$, the own lane at $y < 0$).
Axis order: candidates ``N`` (or ``K``), time steps ``T = p + 1``.

**The overtake** with lateral clearance $c$ (m), peak longitudinal acceleration $a$ (m/s²)
and lateral manoeuvre duration $\tau$ (s), starting behind a cyclist:

- *Longitudinal:* the speed rises from the start speed $v_0$ to the cruise speed $v_1$ along
  a quintic smooth step, $v(t) = v_0 + (v_1 - v_0)\,\sigma_5(t / t_a)$ with
  $\sigma_5(u) = 10u^3 - 15u^4 + 6u^5$ and $t_a = 1.875\,(v_1 - v_0)/a$, so the peak
  acceleration is exactly $a$ and acceleration and jerk start and end at zero.
  The cruise speed is $v_1 = \sqrt{v_{lim}^2 - \dot y_{max}^2}$, the largest longitudinal
  speed for which the speed $\sqrt{\dot x^2 + \dot y^2}$ stays at or below the limit
  $v_{lim}$ even at the peak lateral rate $\dot y_{max} = 1.875\,|\Delta y| / \tau$.
- *Lateral:* a quintic move $\Delta y\,\sigma_5$ of duration $\tau$ from the lane position
  $y_0$ out to $y_{pass} = y_{cyc} + w_{cyc}/2 + c + w_{ego}/2$ (the ego's right side $c$ metres
  left of the cyclist's left side), timed to end when the ego's front reaches the cyclist's
  rear less ``front_margin``; the move back (also $\tau$) starts when the ego's rear has passed
  the cyclist's front by ``return_gap``. Both instants come from a bisection on the relative
  position, so each candidate is a closed-form function of time.
- *Heading* is the direction of the velocity, $\psi = \operatorname{atan2}(\dot y, \dot x)$.

**Following** (the conservative candidate): the ego keeps its lane position and moves at the
cyclist's speed, so the gap stays what it was at the start.

**Feasibility** is measured on a grid four times finer than $\Delta t$, with exact derivatives
(closed-form time derivatives): speed $\le v_{lim}$; longitudinal acceleration
$a_{lon} = (\dot x\ddot x + \dot y\ddot y)/v$ within [``-decel_max``, ``accel_max``];
lateral acceleration $|a_{lat}| = |\dot x\ddot y - \dot y\ddot x|/v$ $\le$ ``lateral_accel_max``;
jerk $\lVert\dddot{\mathbf r}\rVert$ $\le$ ``jerk_max``; yaw rate $|\dot\psi| \le$
``yaw_rate_max``; the footprint stays on the two-lane road; the achieved clearance to the
cyclist while alongside is at least $c$; the ego is back in its lane, straight, by the end of
the horizon. The default limits are the comfort bounds of a widely used planning benchmark's
comfort metric: $a_{lon} \in [-4.05, 2.40]$ m/s², $|a_{lat}| \le 4.89$ m/s²,
jerk $\le 8.37$ m/s³, yaw rate $\le 0.95$ rad/s.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons._checks import number
from jaxreasons._errors import InputError
from jaxreasons.scenarios._candidate_types import (
    ComfortLimits,
    Geometry,
    Kinematics,
    ManoeuvreStart,
    Trajectories,
)

_BISECTION_STEPS = 60
_FINE = 4  # feasibility grid: this many sub-steps per dt


def _smooth5(u: Array) -> Array:
    u = jnp.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def _smooth5_integral(u: Array) -> Array:
    """$\\int_0^u \\sigma_5$, continued linearly (slope 1) beyond u = 1."""
    uc = jnp.clip(u, 0.0, 1.0)
    inside = uc**4 * (2.5 - 3.0 * uc + uc**2)
    return jnp.where(u < 1.0, inside, 0.5 + (u - 1.0))


class _Plan(NamedTuple):
    x0: Array
    v0: Array
    dv: Array
    t_acc: Array
    y0: Array
    dy: Array
    tau: Array
    t_out: Array
    t_back: Array


def _derivatives(u: Array, order: int) -> Array:
    """The ``order``-th derivative of the clipped smooth step $\\sigma_5$ at ``u`` (0 outside)."""
    inside = (u > 0.0) & (u < 1.0)
    uc = jnp.clip(u, 0.0, 1.0)
    if order == 1:
        d = 30.0 * uc**2 * (1.0 - uc) ** 2
    elif order == 2:
        d = 60.0 * uc - 180.0 * uc**2 + 120.0 * uc**3
    else:
        d = 60.0 - 360.0 * uc + 360.0 * uc**2
    return jnp.where(inside, d, 0.0)


def _state(t: Array, plan: _Plan) -> tuple[Array, ...]:
    """Position and its first three time derivatives, exact: (x, y, vx, vy, ax, ay, jx, jy)."""
    u = t / plan.t_acc
    x = plan.x0 + plan.v0 * t + plan.dv * plan.t_acc * _smooth5_integral(u)
    vx = plan.v0 + plan.dv * _smooth5(u)
    ax = plan.dv / plan.t_acc * _derivatives(u, 1)
    jx = plan.dv / plan.t_acc**2 * _derivatives(u, 2)
    u1 = (t - plan.t_out) / plan.tau
    u2 = (t - plan.t_back) / plan.tau
    y = plan.y0 + plan.dy * (_smooth5(u1) - _smooth5(u2))
    vy = plan.dy / plan.tau * (_derivatives(u1, 1) - _derivatives(u2, 1))
    ay = plan.dy / plan.tau**2 * (_derivatives(u1, 2) - _derivatives(u2, 2))
    jy = plan.dy / plan.tau**3 * (_derivatives(u1, 3) - _derivatives(u2, 3))
    return x, y, vx, vy, ax, ay, jx, jy


def _longitudinal(t: Array, plan: _Plan) -> Array:
    return plan.x0 + plan.v0 * t + plan.dv * plan.t_acc * _smooth5_integral(t / plan.t_acc)


def _first_time(relative, target, t_hi):
    """Smallest t in [0, t_hi] with relative(t) >= target (relative is non-decreasing)."""

    def body(_, bounds):
        lo, hi = bounds
        mid = 0.5 * (lo + hi)
        above = relative(mid) >= target
        return jnp.where(above, lo, mid), jnp.where(above, mid, hi)

    lo0 = jnp.zeros_like(t_hi)
    lo, hi = jax.lax.fori_loop(0, _BISECTION_STEPS, body, (lo0, t_hi))
    return jnp.where(relative(lo0) >= target, lo0, hi)


def _plan_overtake(
    clearance,
    acceleration,
    duration,
    start: ManoeuvreStart,
    geom: Geometry,
    speed_limit,
    front_margin,
    return_gap,
) -> tuple[_Plan, Array]:
    dtype = clearance.dtype
    f = functools.partial(jnp.asarray, dtype=dtype)
    y_pass = f(start.cyclist_y) + 0.5 * f(geom.cyclist_width) + clearance + 0.5 * f(geom.ego_width)
    dy = y_pass - f(start.ego_y)
    lateral_peak = 1.875 * jnp.abs(dy) / duration
    v1 = jnp.sqrt(jnp.maximum(f(speed_limit) ** 2 - lateral_peak**2, 0.0))
    v0 = f(start.ego_speed)
    dv = jnp.maximum(v1 - v0, 0.0)
    t_acc = jnp.maximum(1.875 * dv / acceleration, 1e-6)
    x0 = f(start.ego_x)
    plan = _Plan(x0, v0, dv, t_acc, f(start.ego_y), dy, duration, f(0.0), f(0.0))
    vc = f(start.cyclist_speed)
    xc0 = f(start.cyclist_x)

    def relative(t):
        return _longitudinal(t, plan) - (xc0 + vc * t)

    half = 0.5 * (f(geom.ego_length) + f(geom.cyclist_length))
    # horizon of the search: long enough to pass at the smallest relative speed considered.
    gain = jnp.maximum(v1 - vc, 1e-3)
    t_hi = t_acc + (jnp.abs(relative(f(0.0))) + 2 * half + return_gap + front_margin + 1.0) / gain
    t_front = _first_time(relative, -half - front_margin, t_hi)
    t_out = jnp.maximum(t_front - duration, 0.0)
    t_back = _first_time(relative, half + return_gap, t_hi)
    cruise_ok = v1 > vc
    return plan._replace(t_out=t_out, t_back=t_back), cruise_ok


def _kinematics(plan: _Plan, t_fine: Array, start: ManoeuvreStart, geom: Geometry):
    x, y, vx, vy, ax, ay, jx, jy = _state(t_fine, plan)
    speed = jnp.sqrt(vx * vx + vy * vy)
    safe = jnp.maximum(speed, 1e-9)
    a_lon = (vx * ax + vy * ay) / safe
    cross = vx * ay - vy * ax
    a_lat = cross / safe
    yaw_rate = cross / safe**2
    jerk = jnp.sqrt(jx * jx + jy * jy)
    heading = jnp.arctan2(vy, vx)
    corners = _corners(x, y, heading, geom.ego_length, geom.ego_width)
    cy = corners[..., 1]
    road_margin = jnp.min(jnp.minimum(geom.lane_width - cy, cy + geom.lane_width))
    # alongside: the footprint's x-extent overlaps the cyclist's
    cxs = start.cyclist_x + start.cyclist_speed * t_fine
    cx_min, cx_max = cxs - 0.5 * geom.cyclist_length, cxs + 0.5 * geom.cyclist_length
    overlap = (jnp.max(corners[..., 0], axis=-1) > cx_min) & (
        jnp.min(corners[..., 0], axis=-1) < cx_max
    )
    gap = jnp.min(cy, axis=-1) - (start.cyclist_y + 0.5 * geom.cyclist_width)
    clearance = jnp.min(jnp.where(overlap, gap, jnp.inf))
    end_lane_margin = jnp.min(-cy[-1])
    return Kinematics(
        jnp.max(speed),
        jnp.max(jnp.maximum(a_lon, 0.0)),
        jnp.max(jnp.maximum(-a_lon, 0.0)),
        jnp.max(jnp.abs(a_lat)),
        jnp.max(jerk),
        jnp.max(jnp.abs(yaw_rate)),
        clearance,
        road_margin,
        end_lane_margin,
        heading[-1],
    )


def _corners(x, y, heading, length, width):
    hl, hw = 0.5 * length, 0.5 * width
    lx = jnp.array([hl, hl, -hl, -hl], dtype=jnp.result_type(x))
    ly = jnp.array([hw, -hw, -hw, hw], dtype=jnp.result_type(x))
    c, s = jnp.cos(heading)[..., None], jnp.sin(heading)[..., None]
    lx, ly = jnp.broadcast_to(lx, (*c.shape[:-1], 4)), jnp.broadcast_to(ly, (*c.shape[:-1], 4))
    return jnp.stack([x[..., None] + c * lx - s * ly, y[..., None] + s * lx + c * ly], axis=-1)


@functools.partial(jax.jit, static_argnames=("num_steps",))
def _overtake_batch(
    clearance,
    acceleration,
    duration,
    start,
    geom,
    speed_limit,
    front_margin,
    return_gap,
    dt,
    num_steps: int,
):
    t = jnp.arange(num_steps, dtype=clearance.dtype) * dt
    t_fine = jnp.arange((num_steps - 1) * _FINE + 1, dtype=clearance.dtype) * (dt / _FINE)

    def one(c, a, d):
        plan, cruise_ok = _plan_overtake(
            c, a, d, start, geom, speed_limit, front_margin, return_gap
        )
        x, y, vx, vy = _state(t, plan)[:4]
        heading = jnp.arctan2(vy, vx)
        kin = _kinematics(plan, t_fine, start, geom)
        back_in_time = plan.t_back + plan.tau <= t[-1] + 1e-9
        ordered = plan.t_out + plan.tau <= plan.t_back + 1e-9
        return x, y, heading, kin, cruise_ok & back_in_time & ordered

    return jax.vmap(one)(clearance, acceleration, duration)


def _feasible(
    kin: Kinematics, limits: ComfortLimits, clearance: np.ndarray, ok: np.ndarray
) -> np.ndarray:
    tol = 1e-6
    k = {f: np.asarray(getattr(kin, f), dtype=float) for f in Kinematics._fields}
    finite_c = np.where(np.isfinite(clearance), clearance, -np.inf)
    return (
        ok
        & (k["max_speed"] <= limits.speed_limit + tol)
        & (k["max_accel"] <= limits.accel_max + tol)
        & (k["max_decel"] <= limits.decel_max + tol)
        & (k["max_lateral_accel"] <= limits.lateral_accel_max + tol)
        & (k["max_jerk"] <= limits.jerk_max + tol)
        & (k["max_yaw_rate"] <= limits.yaw_rate_max + tol)
        & (k["road_margin"] >= -tol)
        & (k["clearance"] >= finite_c - 1e-3)
        & (k["end_lane_margin"] > 0)
        & (np.abs(k["end_heading"]) <= 1e-3)
    )


def _check_start(start: ManoeuvreStart, geom: Geometry) -> None:
    for name in ("ego_x", "ego_y", "cyclist_x", "cyclist_y"):
        number(getattr(start, name), f"start.{name}")
    for name in ("ego_speed", "cyclist_speed"):
        number(getattr(start, name), f"start.{name}", nonnegative=True)
    for name in Geometry._fields:
        number(getattr(geom, name), f"geometry.{name}", positive=True)
    if start.cyclist_x <= start.ego_x:
        raise InputError(
            "start.cyclist_x",
            "a cyclist ahead of the ego (cyclist_x > ego_x)",
            f"{start.cyclist_x:g} <= {start.ego_x:g}",
        )


def overtakes(
    start: ManoeuvreStart,
    geometry: Geometry,
    *,
    clearance,
    acceleration,
    duration,
    horizon: float,
    dt: float,
    limits: ComfortLimits | None = None,
    front_margin: float = 0.0,
    return_gap: float = 2.0,
    names: Sequence[str] | None = None,
    dtype=None,
) -> Trajectories:
    r"""Overtakes for the given arrays of clearance (m), peak acceleration (m/s²) and lateral
    manoeuvre duration (s), broadcast against each other, one ``jax.vmap``-ed call.

    **Arguments:**

    - ``start``: :class:`ManoeuvreStart`; ``geometry``: :class:`Geometry`.
    - ``clearance``: $c$, lateral gap between the ego's right side and the cyclist's left
      side while alongside, m, > 0.
    - ``acceleration``: peak longitudinal acceleration $a$, m/s², > 0.
    - ``duration``: $\tau$, duration of the move out and of the move back, s, > 0.
    - ``horizon``: $p\,\Delta t$, s; ``dt``: $\Delta t$, s.
    - ``limits``: :class:`ComfortLimits` (default: 30 km/h and the benchmark comfort bounds).
    - ``front_margin``: the move out ends when the ego's front is this far behind the
      cyclist's rear, m (0: out by the time the front reaches the cyclist).
    - ``return_gap``: the move back starts when the ego's rear is this far ahead of the
      cyclist's front, m.

    **Returns:** :class:`Trajectories`; infeasible ones are flagged in ``feasible``, not dropped.
    """
    limits = limits or ComfortLimits()
    _check_start(start, geometry)
    dt = number(dt, "dt", positive=True)
    horizon = number(horizon, "horizon", positive=True)
    front_margin = number(front_margin, "front_margin", nonnegative=True)
    return_gap = number(return_gap, "return_gap", nonnegative=True)
    arrays = []
    for name, value in (
        ("clearance", clearance),
        ("acceleration", acceleration),
        ("duration", duration),
    ):
        a = np.asarray(value, dtype=float)
        if a.size == 0 or not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise InputError(name, "positive finite numbers", repr(value)[:40])
        arrays.append(a)
    c, a, d = (x.ravel() for x in np.broadcast_arrays(*arrays))
    num_steps = int(round(horizon / dt)) + 1
    if num_steps < 2:
        raise InputError("horizon", f"at least one time step of {dt:g} s", f"{horizon:g} s")
    dtype = dtype or jnp.result_type(float)
    f = functools.partial(jnp.asarray, dtype=dtype)
    start_j = ManoeuvreStart._make(f(v) for v in start)
    geom_j = Geometry._make(f(v) for v in geometry)
    x, y, h, kin, ok = _overtake_batch(
        f(c),
        f(a),
        f(d),
        start_j,
        geom_j,
        f(limits.speed_limit),
        f(front_margin),
        f(return_gap),
        f(dt),
        num_steps,
    )
    kin = Kinematics._make(np.asarray(v, dtype=float) for v in kin)
    feasible = _feasible(kin, limits, c, np.asarray(ok))
    if names is None:
        names = tuple(f"c{ci:.2f}_a{ai:.2f}_d{di:.2f}" for ci, ai, di in zip(c, a, d, strict=True))
    names = tuple(names)
    if len(names) != c.size:
        raise InputError("names", f"{c.size} names", f"{len(names)}")
    return Trajectories(
        np.asarray(x, float),
        np.asarray(y, float),
        np.asarray(h, float),
        names,
        c,
        a,
        d,
        kin,
        feasible,
        dt,
    )


def following(
    start: ManoeuvreStart,
    geometry: Geometry,
    *,
    horizon: float,
    dt: float,
    limits: ComfortLimits | None = None,
    name: str = "T4",
) -> Trajectories:
    r"""Conservative following: the ego stays at its lane position at the cyclist's speed,
    keeping the start gap, for ``horizon`` s. Checked against the same bounds."""
    limits = limits or ComfortLimits()
    _check_start(start, geometry)
    dt = number(dt, "dt", positive=True)
    horizon = number(horizon, "horizon", positive=True)
    num_steps = int(round(horizon / dt)) + 1
    t = np.arange(num_steps) * dt
    x = start.ego_x + start.cyclist_speed * t
    y = np.full(num_steps, float(start.ego_y))
    heading = np.zeros(num_steps)
    corners_y = y[0] + np.array([0.5, -0.5]) * geometry.ego_width
    road_margin = float(
        np.min(np.minimum(geometry.lane_width - corners_y, corners_y + geometry.lane_width))
    )
    one = lambda v: np.array([float(v)])  # noqa: E731
    kin = Kinematics(
        one(start.cyclist_speed),
        one(0.0),
        one(0.0),
        one(0.0),
        one(0.0),
        one(0.0),
        one(np.inf),
        one(road_margin),
        one(-np.max(corners_y)),
        one(0.0),
    )
    nan = np.array([np.nan])
    feasible = _feasible(kin, limits, nan, np.array([True]))
    return Trajectories(x[None], y[None], heading[None], (name,), nan, nan, nan, kin, feasible, dt)


def concatenate(parts: Sequence[Trajectories]) -> Trajectories:
    """Several :class:`Trajectories` with the same ``dt`` and length as one."""
    if not parts:
        raise InputError("parts", "at least one set of trajectories")
    cat = lambda attr: np.concatenate([getattr(p, attr) for p in parts])  # noqa: E731
    kin = Kinematics._make(
        np.concatenate([np.asarray(getattr(p.kinematics, k)) for p in parts])
        for k in Kinematics._fields
    )
    names = tuple(itertools.chain.from_iterable(p.names for p in parts))
    return Trajectories(
        cat("x"),
        cat("y"),
        cat("heading"),
        names,
        cat("clearance"),
        cat("acceleration"),
        cat("duration"),
        kin,
        cat("feasible"),
        parts[0].dt,
    )


def lattice(
    start: ManoeuvreStart,
    geometry: Geometry,
    *,
    clearances,
    accelerations,
    durations,
    horizon: float,
    dt: float,
    limits: ComfortLimits | None = None,
    front_margin: float = 0.0,
    return_gap: float = 2.0,
    dtype=None,
) -> Trajectories:
    r"""A planner-scale lattice: every combination of ``clearances`` (m) x ``accelerations``
    (m/s²) x ``durations`` (s), generated in one vmapped call (``len(c) * len(a) * len(d)``
    candidates, clearance varying slowest). Use ``.feasible`` to keep the feasible ones.
    """
    c, a, d = (np.asarray(v, dtype=float).ravel() for v in (clearances, accelerations, durations))
    grid = np.meshgrid(c, a, d, indexing="ij")
    return overtakes(
        start,
        geometry,
        clearance=grid[0].ravel(),
        acceleration=grid[1].ravel(),
        duration=grid[2].ravel(),
        horizon=horizon,
        dt=dt,
        limits=limits,
        front_margin=front_margin,
        return_gap=return_gap,
        dtype=dtype,
    )
