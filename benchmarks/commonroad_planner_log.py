"""``python -m benchmarks.commonroad_planner_log SCENARIO.xml --ego ID``: a planner log of several
hundred candidates per step, converted into one scene per step, and the time each part takes.

Needs the ``commonroad`` and ``frenetix`` extras. The log is written in the Frenetix motion
planner's CSV layout (``trajectories.csv``, ``logs.csv``; see docs/commonroad.md) from
frenetix's own sampler, run at each step on the recorded state of obstacle ``ID`` along its
route (every sample of a Frenetix-sized grid, feasible or not, as the planner logs them). The
"executed" trajectory of a step is the feasible sample nearest the recording over the horizon,
a stand-in for the planner's choice: this measures the conversion, not a planner.

Prints, per part: the log size (rows and feasible rows per step), the time to read the log and
build every scene (``read_planner_log`` + ``planner_scenes``), to write them, and to load and
evaluate one step (first call, with compilation, and a second call).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np


def _grid(v0: float, limit: float):
    offsets = np.linspace(-1.5, 5.0, 14)
    speeds = np.unique(np.clip(v0 + np.linspace(-6.0, 6.0, 13), 0.0, limit))
    durations = (1.0, 1.5, 2.0, 2.5, 3.0)
    return offsets, speeds, durations


def _log(scenario, ego_id: int, first: int, steps: int, horizon: float, folder: Path):
    import frenetix
    from frenetix import trajectory_functions as tf
    from frenetix.trajectory_functions import feasability_functions as ff

    from jaxreasons.adapters import _frenetix as fx
    from jaxreasons.adapters import _road, _tracks

    tr = _tracks.tracks(scenario)[ego_id]
    dt = float(scenario.dt)
    net = scenario.lanelet_network
    start = _road.start_lanelet(net, np.array([tr.x[first], tr.y[first]]), tr.heading[first], "ego")
    ids = _road.route(net, start, np.column_stack([tr.x, tr.y]), np.zeros((0, 2)))
    ref = fx._reference(_road.centre_line(net, ids))
    system = frenetix.CoordinateSystemWrapper(ref)
    limit = _road.speed_limit(net, ids) or 15.0
    b = fx.REAR_AXLE_OFFSET
    n_samples = int(round(horizon / dt)) + 1
    header = [
        "time_step",
        "trajectory_number",
        "unique_id",
        "feasible",
        "horizon",
        "dt",
        "x_positions_m",
        "y_positions_m",
        "theta_orientations_rad",
        "velocities_mps",
        "accelerations_mps2",
        "costs_cumulative_weighted",
    ]
    rows, logs = [], []
    fmt = lambda a: ",".join(f"{v:.6e}" for v in a)  # noqa: E731
    for k in range(first, first + steps):
        j = k - int(tr.steps[0])
        h, v = float(tr.heading[j]), float(tr.speed[j])
        rear = np.array([tr.x[j] - b * math.cos(h), tr.y[j] - b * math.sin(h)])
        state = frenetix.CartesianPlannerState(rear, h, v, 0.0, 0.0)
        cl = frenetix.compute_initial_state(system, state, fx._WHEELBASE, False)
        offsets, speeds, durations = _grid(v, limit)
        matrix = np.array(
            [
                [0.0, t1, *cl.x0_lon, v1, 0.0, *cl.x0_lat, d1, 0.0, 0.0]
                for d1 in offsets
                for v1 in speeds
                for t1 in durations
            ]
        )
        handler = frenetix.TrajectoryHandler(dt)
        handler.add_function(tf.FillCoordinates(False, h, system, horizon))
        handler.add_feasability_function(
            ff.CheckYawRateConstraint(fx._DELTA_MAX, fx._WHEELBASE, True)
        )
        handler.add_feasability_function(
            ff.CheckAccelerationConstraint(fx._V_SWITCH, fx._A_MAX, True)
        )
        handler.add_feasability_function(
            ff.CheckCurvatureConstraint(fx._DELTA_MAX, fx._WHEELBASE, True)
        )
        handler.add_feasability_function(
            ff.CheckCurvatureRateConstraint(fx._WHEELBASE, fx._DELTA_RATE_MAX, True)
        )
        handler.generate_trajectories(matrix, False)
        handler.evaluate_all_current_functions(True)
        future = np.column_stack([tr.x[j : j + n_samples], tr.y[j : j + n_samples]])
        best, best_d = None, math.inf
        for number, traj in enumerate(handler.get_sorted_trajectories()):
            c = traj.cartesian
            x, y, th = (np.array(a, dtype=float)[:n_samples] for a in (c.x, c.y, c.theta))
            vv, aa = (np.array(a, dtype=float)[:n_samples] for a in (c.v, c.a))
            centre = np.column_stack([x + b * np.cos(th), y + b * np.sin(th)])
            m = min(len(future), len(centre))
            dist = float(np.max(np.hypot(*(centre[:m] - future[:m]).T)))
            if traj.feasible and dist < best_d:
                best, best_d = (x, y, th, vv, aa), dist
            rows.append(
                [
                    k,
                    number,
                    traj.uniqueId or number,
                    str(bool(traj.feasible)),
                    horizon,
                    dt,
                    fmt(x),
                    fmt(y),
                    fmt(th),
                    fmt(vv),
                    fmt(aa),
                    f"{dist:.6f}",
                ]
            )
        x, y, th, vv, aa = best
        logs.append([k, repr(float(tr.x[j])), repr(float(tr.y[j])), fmt(x), fmt(y), fmt(th)])
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "trajectories.csv", "w", newline="") as f:
        w = csv.writer(f, delimiter=";")
        w.writerow(header)
        w.writerows(rows)
    with open(folder / "logs.csv", "w", newline="") as f:
        w = csv.writer(f, delimiter=";")
        w.writerow(
            [
                "trajectory_number",
                "x_position_vehicle_m",
                "y_position_vehicle_m",
                "x_positions_m",
                "y_positions_m",
                "theta_orientations_rad",
            ]
        )
        w.writerows(logs)
    return len(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.commonroad_planner_log", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("scenario")
    p.add_argument("--ego", type=int, required=True)
    p.add_argument("--at", type=float, default=3.0, help="first planner step, s")
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--horizon", type=float, default=3.0)
    args = p.parse_args(argv)

    import jaxreasons
    from jaxreasons.adapters.commonroad import read_scenario
    from jaxreasons.adapters.planner_log import planner_scenes, read_planner_log
    from jaxreasons.io import _atomic, scenario_from_dict

    scenario, problems = read_scenario(args.scenario)
    first = round(args.at / float(scenario.dt))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        n_rows = _log(scenario, args.ego, first, args.steps, args.horizon, folder / "log")
        t_log = time.perf_counter() - t0
        t0 = time.perf_counter()
        log = read_planner_log(folder / "log" / "trajectories.csv")
        scenes = planner_scenes(scenario, problems, log, exclude=(args.ego,))
        t_convert = time.perf_counter() - t0
        t0 = time.perf_counter()
        for k, scene in scenes.items():
            _atomic.write_text(folder / "steps" / f"step_{k:04d}.json", json.dumps(scene) + "\n")
        t_write = time.perf_counter() - t0
        feasible = [len(s["candidates"]) for s in scenes.values()]
        step = scenes[first]
        t0 = time.perf_counter()
        sc = scenario_from_dict(step)
        jaxreasons.evaluate(sc).to_dict()
        t_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        jaxreasons.evaluate(scenario_from_dict(step)).to_dict()
        t_second = time.perf_counter() - t0
    samples = len(next(iter(step["candidates"].values()))["x"])
    print(
        f"log: {args.steps} steps, {n_rows // args.steps} candidates per step "
        f"({min(feasible)}-{max(feasible)} feasible), {samples} samples each; written by "
        f"frenetix in {t_log:.2f} s"
    )
    print(
        f"read + convert every step: {t_convert:.2f} s ({t_convert / args.steps * 1e3:.0f} ms "
        f"per step); write the scene files: {t_write:.2f} s"
    )
    print(
        f"load + evaluate step {first} ({feasible[0]} candidates, {len(step['entities'])} "
        f"entities): {t_first:.2f} s first call (compiling), {t_second:.3f} s second call"
    )
    print(f"observed choice at step {first}: {step['observed']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
