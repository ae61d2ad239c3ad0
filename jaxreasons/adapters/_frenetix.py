r"""Candidates from frenetix's sampler (the ``frenetix`` extra), from a recorded state.

frenetix (the C++ core of the Frenetix motion planner) samples Frenet-frame trajectories on a
reference path: a quartic longitudinal profile to a target speed and a quintic lateral one to a
target offset, both over a duration $t_1$, continued to the horizon. Here the reference path is
the route's own-lane centre line, the grid is the one of
:func:`jaxreasons.adapters.lattice.lattice_candidates` (target offsets x speeds x durations),
and frenetix's own feasibility checks decide what is kept: acceleration, curvature, curvature
rate and yaw rate of CommonRoad vehicle type 2 (the planner's default vehicle). The start
steers to the lane's curvature (zero lateral acceleration against the lane). frenetix works
on the rear axle: the start is moved back from the footprint centre by the rear-axle offset and
the samples forward again. A footprint beyond the road edges is dropped as in the lattice.
"""

from __future__ import annotations

import math

import numpy as np

from jaxreasons.adapters._extras import require
from jaxreasons.adapters._polyline import Path
from jaxreasons.adapters.lattice import LatticeStart, grid, subsample

# CommonRoad vehicle type 2: wheelbase (m), largest steering angle (rad), steering rate (rad/s),
# switching speed of the acceleration limit (m/s), largest acceleration (m/s^2), rear axle to
# centre (m)
_WHEELBASE, _DELTA_MAX, _DELTA_RATE_MAX, _V_SWITCH, _A_MAX = 2.578, 0.910, 0.4, 7.319, 11.5
REAR_AXLE_OFFSET = 1.4227170936


def _reference(centre_line: np.ndarray) -> np.ndarray:
    """The centre line resampled, extended 100 m straight at both ends (frenetix needs the
    path to reach beyond every sample)."""
    pts = Path(centre_line).points
    d0 = pts[1] - pts[0]
    d1 = pts[-1] - pts[-2]
    d0, d1 = d0 / np.hypot(*d0), d1 / np.hypot(*d1)
    ext = np.arange(1, 201)[:, None] * 0.5
    return np.vstack([pts[0] - ext[::-1] * d0, pts, pts[-1] + ext * d1])


def frenetix_candidates(
    centre_line: np.ndarray,
    start: LatticeStart,
    *,
    steps: int,
    dt: float,
    n: int,
    road: tuple[float, float],
    ego_width: float,
    speed_limit: float,
    offsets=None,
    speeds=None,
    durations=None,
    prefix: str = "fx",
) -> dict[str, dict]:
    """Up to ``n`` feasible frenetix samples of ``steps`` samples at ``dt`` s; arguments as for
    :func:`jaxreasons.adapters.lattice.lattice_candidates` (``speed_limit`` m/s caps the
    target speeds). Names ``{prefix}_d{d1}_v{v1}_t{t1}``."""
    frenetix = require("frenetix")
    from frenetix import trajectory_functions as tf
    from frenetix.trajectory_functions import feasability_functions as ff

    path = Path(centre_line)
    ref = _reference(centre_line)
    system = frenetix.CoordinateSystemWrapper(ref)
    b = REAR_AXLE_OFFSET
    rear = np.array([start.x - b * math.cos(start.heading), start.y - b * math.sin(start.heading)])
    # the start turns with the lane (steering to the lane's curvature), as the lattice assumes
    s_start = path.project(np.array([[start.x, start.y]]))[0]
    steer = math.atan(_WHEELBASE * float(path.curvature(s_start)[0]))
    state = frenetix.CartesianPlannerState(rear, start.heading, start.speed, 0.0, steer)
    cl = frenetix.compute_initial_state(system, state, _WHEELBASE, False)
    s0, d0 = (float(v[0]) for v in path.project(np.array([[start.x, start.y]])))
    horizon = (steps - 1) * dt
    offsets, speeds, durations = grid(
        d0, start.speed, road, ego_width, speed_limit, horizon, offsets, speeds, durations
    )
    lon0, lat0 = list(cl.x0_lon), list(cl.x0_lat)
    rows = [
        [0.0, float(t1), *lon0, float(v1), 0.0, *lat0, float(d1), 0.0, 0.0]
        for d1 in offsets
        for v1 in speeds
        for t1 in durations
    ]
    handler = frenetix.TrajectoryHandler(dt)
    handler.add_function(tf.FillCoordinates(False, start.heading, system, horizon))
    handler.add_feasability_function(ff.CheckYawRateConstraint(_DELTA_MAX, _WHEELBASE, True))
    handler.add_feasability_function(ff.CheckAccelerationConstraint(_V_SWITCH, _A_MAX, True))
    handler.add_feasability_function(ff.CheckCurvatureConstraint(_DELTA_MAX, _WHEELBASE, True))
    handler.add_feasability_function(
        ff.CheckCurvatureRateConstraint(_WHEELBASE, _DELTA_RATE_MAX, True)
    )
    handler.generate_trajectories(np.array(rows, dtype=float), False)
    handler.evaluate_all_current_functions(True)
    order = {(round(r[10], 6), round(r[5], 6), round(r[1], 6)): i for i, r in enumerate(rows)}
    found = []
    for traj in handler.get_sorted_trajectories():
        if not traj.feasible:
            continue
        c = traj.cartesian
        th = np.array(c.theta, dtype=float)[:steps]  # a copy: the views die with the sample
        x = np.array(c.x, dtype=float)[:steps] + b * np.cos(th)
        y = np.array(c.y, dtype=float)[:steps] + b * np.sin(th)
        if len(x) != steps:
            continue
        _, d = path.project(np.column_stack([x, y]))
        if d.min() - 0.5 * ego_width < road[0] or d.max() + 0.5 * ego_width > road[1]:
            continue
        p = np.asarray(traj.sampling_parameters, dtype=float)
        d1, v1, t1 = float(p[10]), float(p[5]), float(p[1])
        name = f"{prefix}_d{d1:+.2f}_v{v1:.2f}_t{t1:g}"
        found.append(
            (
                order[(round(d1, 6), round(v1, 6), round(t1, 6))],
                name,
                {
                    "x": x.tolist(),
                    "y": y.tolist(),
                    "heading": th.tolist(),
                    "v": np.asarray(c.v, dtype=float)[:steps].tolist(),
                    "a": np.asarray(c.a, dtype=float)[:steps].tolist(),
                    "metadata": {
                        "sampler": "frenetix",
                        "target_offset": d1,
                        "target_speed": v1,
                        "duration": t1,
                    },
                },
            )
        )
    found.sort(key=lambda item: item[0])  # grid order, as the lattice
    return {name: cand for _, name, cand in subsample(found, n)}
