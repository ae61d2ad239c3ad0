r"""A sampling planner's per-step candidate log as format-2 scenes, one per planner step.

The log is the CSV layout of the Frenetix motion planner (semicolon-separated; array cells are
quoted comma-separated lists, one value per sample of the planning horizon):

- ``trajectories.csv``, one row per sampled candidate of every step; the columns read are
  ``time_step`` (the scenario time step the planner ran at), ``trajectory_number`` (index in
  the step), ``unique_id``, ``feasible`` (``True``/``False``), ``dt`` (s),
  ``x_positions_m``, ``y_positions_m`` (rear axle, m), ``theta_orientations_rad`` (rad),
  ``velocities_mps`` (m/s), ``accelerations_mps2`` (m/s²), ``costs_cumulative_weighted`` and
  every ``*_cost`` column (the planner's weighted cost terms), ``ego_risk`` and ``obst_risk``
  where filled. Other columns are ignored.
- ``logs.csv`` beside it (optional), one row per executed step: ``trajectory_number`` (the
  step), ``x_position_vehicle_m``, ``y_position_vehicle_m`` (the vehicle's centre, m) and the
  executed trajectory's ``x_positions_m``, ``y_positions_m`` (rear axle). Its rows before a
  step are the ego's history (the follow-time counters); the executed trajectory of the step,
  matched to a candidate, names the observed choice.

Feasible candidates are kept; their rear-axle positions are moved to the footprint centre,
$p + b\,(\cos\theta, \sin\theta)$ with $b$ the rear axle to centre distance (1.4227 m for
CommonRoad vehicle type 2, the planner's default vehicle).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons._errors import InputError

__all__ = [
    "MATCH_TOLERANCE",
    "VEHICLE_TYPE_2",
    "PlannerLog",
    "PlannerStep",
    "planner_scenes",
    "read_planner_log",
]

#: Length, width and rear-axle-to-centre distance (m) of CommonRoad vehicle type 2.
VEHICLE_TYPE_2 = (4.508, 1.61, 1.4227170936)
#: Largest distance (m) between the executed trajectory and the candidate it is matched to.
MATCH_TOLERANCE = 0.05
_ARRAYS = {
    "x": "x_positions_m",
    "y": "y_positions_m",
    "heading": "theta_orientations_rad",
    "v": "velocities_mps",
    "a": "accelerations_mps2",
}
_REQUIRED = ("time_step", "trajectory_number", "feasible", "dt", *_ARRAYS.values())


@dataclass
class PlannerStep:
    r"""One planner step: ``time_step``, ``dt`` (s), the feasible candidates
    ``{name: {"x", "y", "heading", "v", "a", "metadata"}}`` (rear axle, as logged), how many
    rows the step had, and the executed trajectory ``(x, y)`` (rear axle) when logged."""

    time_step: int
    dt: float
    candidates: dict[str, dict[str, Any]]
    rows: int
    executed: tuple[np.ndarray, np.ndarray] | None = None


@dataclass
class PlannerLog:
    """A read log: ``steps`` by time step; ``history`` ``{time_step: (x, y)}`` of the vehicle's
    centre from ``logs.csv``."""

    steps: dict[int, PlannerStep]
    history: dict[int, tuple[float, float]] = field(default_factory=dict)
    source: str = ""


_SHORT_ROW = "nothing (the row has fewer cells than the header)"


def _array(text: str | None, field_name: str) -> np.ndarray:
    if text is None:
        raise InputError(field_name, "comma-separated numbers", _SHORT_ROW)
    try:
        values = np.array(text.split(","), dtype=float)
    except ValueError:
        raise InputError(field_name, "comma-separated numbers", repr(text[:30])) from None
    bad = ~np.isfinite(values)
    if bad.any():
        raise InputError(
            field_name,
            "finite comma-separated numbers",
            f"{values[bad][0]} at position {int(np.argmax(bad))}",
        )
    return values


def _number(text: str | None, field_name: str, *, finite: bool = True) -> float:
    if text is None:
        raise InputError(field_name, "a number", _SHORT_ROW)
    try:
        value = float(text)
    except ValueError:
        raise InputError(field_name, "a number", repr(text[:30])) from None
    if finite and not math.isfinite(value):
        raise InputError(field_name, "a finite number", repr(text[:30]))
    return value


def _integer(text: str | None, field_name: str) -> int:
    value = _number(text, field_name)
    if value != round(value) or abs(value) > 2**53:
        raise InputError(field_name, "an integer", repr(str(text)[:30]))
    return int(value)


def _rows(path: Path, required: tuple[str, ...]) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle, delimiter=";")
        header = reader.fieldnames or []
        missing = [c for c in required if c not in header]
        if missing:
            raise InputError(
                f"{path.name}: {missing[0]}",
                "a column of the Frenetix log layout (semicolon-separated)",
                "no such column",
            )
        return list(reader)


def read_planner_log(
    path: str | os.PathLike, executed: str | os.PathLike | None = None
) -> PlannerLog:
    """Read ``trajectories.csv`` (and ``logs.csv``: ``executed``, or the file of that name beside
    it when present). Infeasible rows are dropped; arrays of one row must have equal lengths."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "No such file", str(path))
    steps: dict[int, PlannerStep] = {}
    for i, row in enumerate(_rows(path, _REQUIRED), start=2):
        where = f"{path.name} line {i}"
        k = _integer(row["time_step"], f"{where}: time_step")
        dt = _number(row["dt"], f"{where}: dt")
        if dt <= 0:
            raise InputError(f"{where}: dt", "a time step > 0 in seconds", f"{dt:g}")
        step = steps.setdefault(k, PlannerStep(k, dt, {}, 0))
        step.rows += 1
        if abs(step.dt - dt) > 1e-9:
            raise InputError(f"{where}: dt", f"the step's dt {step.dt:g} s", f"{dt:g} s")
        if (row["feasible"] or "").strip() != "True":
            continue
        cand: dict[str, Any] = {
            key: _array(row[col], f"{where}: {col}") for key, col in _ARRAYS.items()
        }
        lengths = {len(v) for v in cand.values()}
        if len(lengths) != 1 or min(lengths) < 2:
            raise InputError(
                f"{where}",
                "x, y, theta, v and a arrays of one length >= 2",
                f"lengths {sorted(lengths)}",
            )
        number = _integer(row["trajectory_number"], f"{where}: trajectory_number")
        cost = {}
        for col, text in row.items():
            if col and (col.endswith("_cost") or col == "costs_cumulative_weighted") and text:
                name = "cumulative_weighted" if col.startswith("costs_") else col[:-5]
                cost[name] = _number(text, f"{where}: {col}", finite=False)
        meta: dict[str, Any] = {"trajectory_number": number, "cost": cost}
        if row.get("unique_id"):
            meta["unique_id"] = _integer(row["unique_id"], f"{where}: unique_id")
        for col in ("ego_risk", "obst_risk"):
            if row.get(col):
                meta[col] = _number(row[col], f"{where}: {col}", finite=False)
        cand["metadata"] = meta
        step.candidates[f"traj{number}"] = cand
    if not steps:
        raise InputError(path.name, "at least one candidate row", "none")
    log = PlannerLog(steps, source=str(path))
    logs = Path(executed) if executed is not None else path.with_name("logs.csv")
    if executed is not None or logs.is_file():
        _read_executed(logs, log)
    return log


def _read_executed(path: Path, log: PlannerLog) -> None:
    cols = (
        "trajectory_number",
        "x_position_vehicle_m",
        "y_position_vehicle_m",
        "x_positions_m",
        "y_positions_m",
    )
    for i, row in enumerate(_rows(path, cols), start=2):
        where = f"{path.name} line {i}"
        k = _integer(row["trajectory_number"], f"{where}: trajectory_number")
        log.history[k] = (
            _number(row["x_position_vehicle_m"], f"{where}: x_position_vehicle_m"),
            _number(row["y_position_vehicle_m"], f"{where}: y_position_vehicle_m"),
        )
        if k in log.steps:
            ex = _array(row["x_positions_m"], f"{where}: x_positions_m")
            ey = _array(row["y_positions_m"], f"{where}: y_positions_m")
            if len(ex) != len(ey):
                raise InputError(
                    f"{where}: y_positions_m",
                    f"{len(ex)} numbers, like x_positions_m",
                    f"{len(ey)}",
                )
            log.steps[k].executed = (ex, ey)


def to_centre(cand: dict[str, Any], offset: float) -> dict[str, Any]:
    """A candidate with rear-axle positions moved ``offset`` m forward along its heading."""
    h = np.asarray(cand["heading"], dtype=float)
    out = dict(cand)
    out["x"] = np.asarray(cand["x"], dtype=float) + offset * np.cos(h)
    out["y"] = np.asarray(cand["y"], dtype=float) + offset * np.sin(h)
    return out


def match_executed(step: PlannerStep) -> tuple[str, float]:
    """The candidate nearest the executed trajectory (largest sample distance, m, rear axle)."""
    if step.executed is None:
        raise InputError(f"logs.csv step {step.time_step}", "an executed trajectory", "none")
    ex, ey = step.executed
    best, dist = "", math.inf
    for name, c in step.candidates.items():
        n = min(len(ex), len(c["x"]))
        d = float(np.max(np.hypot(c["x"][:n] - ex[:n], c["y"][:n] - ey[:n])))
        if d < dist:
            best, dist = name, d
    return best, dist


def planner_scenes(
    scenario,
    problems,
    log: PlannerLog,
    *,
    steps=None,
    dt: float | None = None,
    alternatives: int = 0,
    sampler: str = "lattice",
    parameters: dict[str, float] | None = None,
    vehicle: tuple[float, float, float] = VEHICLE_TYPE_2,
    exclude: tuple[int, ...] = (),
) -> dict[int, dict]:
    r"""``{time_step: scene}`` for the planner steps ``steps`` (default: all).

    **Arguments:**

    - ``scenario``: the commonroad-io scenario the planner ran on (its obstacles are the
      entities); ``problems``: its planning-problem set (not needed beyond the log).
    - ``log``: :func:`read_planner_log`.
    - ``dt``: overrides the scenario's declared time step (as in
      :func:`jaxreasons.adapters.commonroad.scene_from_recording`); the log's ``dt`` must equal
      the one used.
    - ``vehicle``: the ego's length, width and rear-axle-to-centre offset, m.
    - ``exclude``: obstacle ids that are not entities (e.g. a recorded vehicle the planner
      replaces).
    """
    from jaxreasons.adapters import _tracks
    from jaxreasons.adapters._scene import Ego, Options, assemble

    del problems
    all_tracks = _tracks.tracks(scenario)
    step_dt = _tracks.time_step(float(scenario.dt), all_tracks.values(), dt)
    others = {i: t for i, t in all_tracks.items() if i not in set(exclude)}
    wanted = sorted(log.steps) if steps is None else list(steps)
    length, width, offset = vehicle
    out = {}
    for k in wanted:
        if k not in log.steps:
            ks = sorted(log.steps)
            raise InputError(
                "--step", f"a time step of the planner log ({ks[0]} to {ks[-1]})", str(k)
            )
        step = log.steps[k]
        if abs(step.dt - step_dt) > 1e-9:
            raise InputError(
                "--planner-log dt",
                f"the scenario's time step {step_dt:g} s",
                f"{step.dt:g} s in the log",
            )
        if not step.candidates:
            raise InputError(
                f"--planner-log step {k}", "at least one feasible candidate", f"none of {step.rows}"
            )
        observed = None
        if step.executed is not None:
            observed, dist = match_executed(step)
            if dist > MATCH_TOLERANCE:
                raise InputError(
                    f"logs.csv step {k}",
                    f"an executed trajectory within {MATCH_TOLERANCE} m of a feasible candidate",
                    f"{dist:.3f} m from the nearest",
                )
        cands = {n: _listed(to_centre(c, offset)) for n, c in step.candidates.items()}
        first = next(iter(cands.values()))
        if len({len(c["x"]) for c in cands.values()}) != 1:
            raise InputError(
                f"--planner-log step {k}", "candidates of one horizon", "arrays of several lengths"
            )
        hist = sorted(j for j in log.history if j < k)
        path = cands[observed] if observed else first
        ego = Ego(
            x=first["x"][0],
            y=first["y"][0],
            heading=first["heading"][0],
            speed=float(first["v"][0]),
            length=length,
            width=width,
            history=np.array([log.history[j] for j in hist], dtype=float).reshape(-1, 2),
            history_steps=np.array(hist, dtype=int),
            path=np.column_stack([path["x"], path["y"]]),
        )
        steps_n = len(first["x"])
        options = Options(
            alternatives=alternatives,
            sampler=sampler,
            parameters=dict(parameters or {}),
            description=f"{Path(log.source).name}: planner step {k}",
        )
        metadata = {
            "scenario_id": str(getattr(scenario, "scenario_id", "")),
            "planner_step": k,
            "decision_time": k * step_dt,
            "declared_dt": float(scenario.dt),
            "planner_rows": step.rows,
            "rear_axle_offset": offset,
        }
        out[k] = informative_agents(
            assemble(
                scenario.lanelet_network,
                ego,
                others,
                cands,
                observed,
                k0=k,
                steps=steps_n,
                dt=step_dt,
                options=options,
                metadata=metadata,
            )
        )
    return out


def informative_agents(scene: dict[str, Any]) -> dict[str, Any]:
    r"""A planner step's scene with default agents that can tell its candidates apart.

    The paper's driver reason, ``time_efficiency``, only moves once the ego has followed a
    cyclist for ``t_driver`` (8 s): on a planner's horizon (3 s) that is shorter than
    ``t_driver`` it is 1 for every candidate. Such a scene gets the agents
    ``policymaker`` (``lane_compliance``), ``driver`` (``progress``: distance made good
    against the speed limit; where the road has no speed limit the driver keeps
    ``time_efficiency``) and ``cyclist`` (``safety_comfort`` by footprint gap, so that a
    lateral margin counts). ``metadata.default_agents`` says which and why. A horizon of at
    least ``t_driver`` keeps the paper's three.
    """
    from jaxreasons.engine._types import PARAMETER_DEFAULTS

    params = {**PARAMETER_DEFAULTS, **scene.get("parameters", {})}
    t_driver = float(params["t_driver"])
    horizon = (len(next(iter(scene["candidates"].values()))["x"]) - 1) * float(scene["dt"])
    if horizon >= t_driver:
        return scene
    has_limit = "speed_limit" in scene["road"]
    driver = {"reason": "progress"} if has_limit else {"reason": "time_efficiency"}
    scene["agents"] = [
        {"name": "policymaker", "reasons": [{"reason": "lane_compliance"}]},
        {"name": "driver", "reasons": [driver]},
        {
            "name": "cyclist",
            "reasons": [
                {"reason": "safety_comfort", "entities": {"type": "cyclist"}, "distance": "gap"}
            ],
        },
    ]
    why = f"the horizon {horizon:g} s is shorter than t_driver {t_driver:g} s"
    scene["metadata"]["default_agents"] = (
        f"{why}: driver by progress (time_efficiency would be 1 for every candidate), "
        "cyclist by safety_comfort on the footprint gap"
        if has_limit
        else f"{why}, but the road has no speed limit for progress: driver by time_efficiency "
        "(1 for every candidate), cyclist by safety_comfort on the footprint gap"
    )
    return scene


def _listed(c: dict[str, Any]) -> dict[str, Any]:
    return {
        key: (np.asarray(v, dtype=float).tolist() if key != "metadata" else v)
        for key, v in c.items()
    }
