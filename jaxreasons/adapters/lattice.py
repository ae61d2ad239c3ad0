r"""The project's own candidate lattice from a recorded state, along a route's centre line.

Each candidate is a Frenet-frame manoeuvre on the centre line of the own lane (arc length $s$,
lateral offset $d$, positive to the left), from the recorded state at the decision time:

- *lateral*: a quintic from the start offset $d_0$ and lateral rate $\dot d_0 = v_0\sin\Delta\psi$
  ($\Delta\psi$ the heading against the lane) to the target offset $d_1$ with zero rate and
  acceleration after the duration $\tau$, then held; or, for a manoeuvre that returns (an
  overtake), held for $h$ s and moved back to $d_0$ along $\sigma_5$ over another $\tau$;
- *longitudinal*: the speed moves from $v_0$ to the target $v_1$ along the quintic smooth step
  $\sigma_5(t/\tau) = 10u^3 - 15u^4 + 6u^5$ (zero acceleration and jerk at both ends), then
  held;
- the plane path is $c(s) + d\,n(s)$ (centre line $c$, left normal $n$); the heading is
  $\theta(s) + \operatorname{atan2}(\dot d, \dot s(1 - \kappa d))$, defined also when stopped
  (the lane's direction).

The grid is every target offset (across the road, inside its edges) x target speed x duration
x hold.
Each is checked on a grid four times finer than $\Delta t$ against
:class:`jaxreasons.scenarios.ComfortLimits`: speed at most the limit, longitudinal acceleration
$\ddot s$ within the bounds, lateral acceleration $v\dot\psi$ and yaw rate $\dot\psi$ (finite
differences), jerk $\sqrt{\dddot s^2 + \dddot d^2}$, and the footprint's lateral extent
$d \pm w/2$ inside the road edges. Infeasible candidates are dropped; of the feasible, ``n``
evenly spaced in grid order are kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jaxreasons import _checks as check
from jaxreasons.adapters._polyline import Path

_FINE = 4
DEFAULT_SPEED_STEPS = (-6.0, -4.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0)
DEFAULT_DURATIONS = (2.0, 3.0, 4.0, 5.0, 6.0)
DEFAULT_HOLDS = (None, 0.0, 1.0, 2.0, 3.0)
RETURN_MIN_OFFSET = 0.5  # m: smaller lateral moves are not worth a return


@dataclass(frozen=True)
class LatticeStart:
    r"""The recorded state a lattice starts from: footprint centre ``x``, ``y`` (m), ``heading``
    (rad), ``speed`` (m/s)."""

    x: float
    y: float
    heading: float
    speed: float


def _smooth5(u):
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def _smooth5_integral(u):
    uc = np.clip(u, 0.0, 1.0)
    inside = uc**4 * (2.5 - 3.0 * uc + uc**2)
    return np.where(u < 1.0, inside, 0.5 + (u - 1.0))


def _quintic(d0: float, v0: float, d1: float, tau: float) -> np.ndarray:
    """Coefficients c0..c5 of d(t) with d(0)=d0, d'(0)=v0, d''(0)=0 and d(tau)=d1,
    d'(tau)=d''(tau)=0."""
    m = np.array(
        [
            [tau**3, tau**4, tau**5],
            [3 * tau**2, 4 * tau**3, 5 * tau**4],
            [6 * tau, 12 * tau**2, 20 * tau**3],
        ]
    )
    rhs = np.array([d1 - d0 - v0 * tau, -v0, 0.0])
    c3, c4, c5 = np.linalg.solve(m, rhs)
    return np.array([d0, v0, 0.0, c3, c4, c5])


def _sigma5_derivatives(u):
    """sigma_5 and its first three derivatives in u (zero outside (0, 1), sigma_5 clipped)."""
    inside = (u > 0.0) & (u < 1.0)
    uc = np.clip(u, 0.0, 1.0)
    d1 = np.where(inside, 30.0 * uc**2 * (1.0 - uc) ** 2, 0.0)
    d2 = np.where(inside, 60.0 * uc - 180.0 * uc**2 + 120.0 * uc**3, 0.0)
    d3 = np.where(inside, 60.0 - 360.0 * uc + 360.0 * uc**2, 0.0)
    return _smooth5(u), d1, d2, d3


def _lateral(coef: np.ndarray, tau: float, t: np.ndarray, back: tuple | None = None):
    """d and its first three time derivatives: the quintic until tau, then held; with
    ``back = (t_back, dd)`` a second move by ``dd`` along sigma_5 from t_back over tau."""
    tc = np.minimum(t, tau)
    powers = [tc**k for k in range(6)]
    d = sum(coef[k] * powers[k] for k in range(6))
    dd = sum(k * coef[k] * tc ** (k - 1) for k in range(1, 6))
    ddd = sum(k * (k - 1) * coef[k] * tc ** (k - 2) for k in range(2, 6))
    dddd = sum(k * (k - 1) * (k - 2) * coef[k] * tc ** (k - 3) for k in range(3, 6))
    after = t > tau
    out = [d, np.where(after, 0.0, dd), np.where(after, 0.0, ddd), np.where(after, 0.0, dddd)]
    if back is not None:
        t_back, delta = back
        terms = _sigma5_derivatives((t - t_back) / tau)
        out = [
            o + delta * term / tau**i for i, (o, term) in enumerate(zip(out, terms, strict=True))
        ]
    return tuple(out)


def _longitudinal(s0: float, v0: float, v1: float, tau: float, t: np.ndarray):
    u = t / tau
    dv = v1 - v0
    s = s0 + v0 * t + dv * tau * _smooth5_integral(u)
    v = v0 + dv * _smooth5(u)
    inside = (u > 0) & (u < 1)
    uc = np.clip(u, 0.0, 1.0)
    a = np.where(inside, dv / tau * 30.0 * uc**2 * (1.0 - uc) ** 2, 0.0)
    j = np.where(inside, dv / tau**2 * (60.0 * uc - 180.0 * uc**2 + 120.0 * uc**3), 0.0)
    return s, v, a, j


def grid(
    d0: float,
    v0: float,
    road: tuple[float, float],
    width: float,
    speed_limit: float,
    horizon: float,
    offsets=None,
    speeds=None,
    durations=None,
):
    """The target offsets (m), speeds (m/s) and durations (s) of a lattice; ``None`` takes the
    defaults described in :func:`lattice_candidates`."""
    lo, hi = road[0] + 0.5 * width + 0.1, road[1] - 0.5 * width - 0.1
    if offsets is None:
        offsets = sorted({round(v, 2) for v in [*np.linspace(lo, hi, 9), d0]})
    if speeds is None:
        speeds = sorted(
            {round(min(max(v0 + dv, 0.0), speed_limit), 2) for dv in DEFAULT_SPEED_STEPS}
            | {round(speed_limit, 2)}
        )
    if durations is None:
        durations = sorted({min(tau, horizon) for tau in DEFAULT_DURATIONS})
    return list(offsets), list(speeds), list(durations)


def subsample(named: list, n: int) -> list:
    """``n`` entries evenly spaced in order (all when there are at most ``n``)."""
    if len(named) <= n:
        return named
    keep = np.unique(np.linspace(0, len(named) - 1, n).round().astype(int))
    return [named[i] for i in keep]


def lattice_candidates(
    centre_line: np.ndarray,
    start: LatticeStart,
    *,
    steps: int,
    dt: float,
    n: int,
    road: tuple[float, float],
    ego_width: float,
    limits=None,
    offsets=None,
    speeds=None,
    durations=None,
    holds=None,
    prefix: str = "alt",
) -> dict[str, dict]:
    r"""Up to ``n`` feasible lattice candidates of ``steps`` samples at ``dt`` s.

    **Arguments:**

    - ``centre_line``: ``(M, 2)`` own-lane centre line along the route, m.
    - ``start``: :class:`LatticeStart`; ``road``: the right and left road edges as offsets
      from the centre line (m, negative and positive); ``ego_width``: m.
    - ``limits``: :class:`jaxreasons.scenarios.ComfortLimits` (its ``speed_limit`` is the
      largest target speed).
    - ``offsets`` (m), ``speeds`` (m/s), ``durations`` (s), ``holds`` (s): the grid; defaults:
      nine offsets across the road inside its edges plus the start offset; $v_0$ plus
      ``DEFAULT_SPEED_STEPS`` and the limit, in [0, limit]; ``DEFAULT_DURATIONS`` up to the
      horizon; ``DEFAULT_HOLDS`` (``None``: stay at the target offset; a number: hold it that
      long, then move back to the start offset over the same duration, when that ends within
      the horizon and the move is at least ``RETURN_MIN_OFFSET``).

    **Returns:** ``{name: {"x", "y", "heading", "v", "a", "metadata"}}`` (lists; metadata holds
    the target offset, speed, duration and hold), names ``{prefix}_d{d1}_v{v1}_t{tau}`` with
    ``_h{hold}`` for a manoeuvre that returns.
    """
    from jaxreasons.scenarios import ComfortLimits

    limits = limits or ComfortLimits()
    n = check.integer(n, "--alternatives")
    path = Path(centre_line)
    s0a, d0a = path.project(np.array([[start.x, start.y]]))
    s0, d0 = float(s0a[0]), float(d0a[0])
    dpsi = (start.heading - float(path.heading(s0a[0])) + math.pi) % (2 * math.pi) - math.pi
    v_lon0 = start.speed * math.cos(dpsi)
    v_lat0 = start.speed * math.sin(dpsi)
    horizon = (steps - 1) * dt
    offsets, speeds, durations = grid(
        d0, v_lon0, road, ego_width, limits.speed_limit, horizon, offsets, speeds, durations
    )
    t = np.arange(steps) * dt
    tf = np.arange((steps - 1) * _FINE + 1) * (dt / _FINE)
    holds = DEFAULT_HOLDS if holds is None else tuple(holds)
    out: list[tuple[str, dict]] = []
    for d1 in offsets:
        for v1 in speeds:
            for tau in durations:
                for hold in holds:
                    if hold is not None and (
                        abs(d1 - d0) < RETURN_MIN_OFFSET or 2 * tau + hold > horizon + 1e-9
                    ):
                        continue
                    back = None if hold is None else (tau + hold, d0 - d1)
                    cand = _one(
                        path,
                        s0,
                        d0,
                        v_lon0,
                        v_lat0,
                        float(d1),
                        float(v1),
                        float(tau),
                        back,
                        t,
                        tf,
                        limits,
                        road,
                        ego_width,
                    )
                    if cand is None:
                        continue
                    name = f"{prefix}_d{d1:+.2f}_v{v1:.2f}_t{tau:g}"
                    cand["metadata"] = {
                        "target_offset": float(d1),
                        "target_speed": float(v1),
                        "duration": float(tau),
                    }
                    if hold is not None:
                        name += f"_h{hold:g}"
                        cand["metadata"]["hold"] = float(hold)
                    out.append((name, cand))
    return dict(subsample(out, n))


def _kinematics(path: Path, s, d, sd, dd):
    kappa = path.curvature(s)
    along = sd * (1.0 - kappa * d)
    speed = np.hypot(along, dd)
    heading = path.heading(np.clip(s, 0.0, path.length)) + np.arctan2(dd, along)
    return speed, np.unwrap(heading)


def _one(path, s0, d0, v_lon0, v_lat0, d1, v1, tau, back, t, tf, limits, road, width):
    coef = _quintic(d0, v_lat0, d1, tau)
    s_f, sd_f, sdd_f, sddd_f = _longitudinal(s0, v_lon0, v1, tau, tf)
    d_f, dd_f, _, dddd_f = _lateral(coef, tau, tf, back)
    speed_f, psi_f = _kinematics(path, s_f, d_f, sd_f, dd_f)
    yaw_rate = np.gradient(psi_f, tf[1] - tf[0])
    tol = 1e-6
    feasible = (
        np.max(speed_f) <= limits.speed_limit + tol
        and np.max(sdd_f) <= limits.accel_max + tol
        and -np.min(sdd_f) <= limits.decel_max + tol
        and np.max(np.abs(speed_f * yaw_rate)) <= limits.lateral_accel_max + tol
        and np.max(np.abs(yaw_rate)) <= limits.yaw_rate_max + tol
        and np.max(np.hypot(sddd_f, dddd_f)) <= limits.jerk_max + tol
        and np.min(d_f) - 0.5 * width >= road[0] - tol
        and np.max(d_f) + 0.5 * width <= road[1] + tol
    )
    if not feasible:
        return None
    s, sd, _, _ = _longitudinal(s0, v_lon0, v1, tau, t)
    d, dd, _, _ = _lateral(coef, tau, t, back)
    x, y = path.frame(s, d)
    speed, heading = _kinematics(path, s, d, sd, dd)
    accel = np.gradient(speed, t) if len(t) > 1 else np.zeros_like(t)
    return {
        "x": x.tolist(),
        "y": y.tolist(),
        "heading": heading.tolist(),
        "v": speed.tolist(),
        "a": accel.tolist(),
    }
