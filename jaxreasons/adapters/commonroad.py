r"""CommonRoad scenarios as format-2 scenes (needs the ``commonroad`` extra for reading files).

``pip install "jaxreasons[commonroad]"`` installs commonroad-io (>= 2024.3); importing this
module does not import it, only :func:`read_scenario` and :func:`convert` do.

- :func:`read_scenario`: a CommonRoad file (XML or protobuf) -> commonroad-io scenario and
  planning-problem set.
- :func:`scene_from_recording`: the scene around a recorded obstacle (``--ego ID``) at a
  decision time (``--at SECONDS``); its recorded trajectory from then on is the observed
  candidate ``recorded``.
- :func:`scene_from_planning_problem`: the scene at a planning problem's initial state, with
  generated candidates only (no observed choice).
- :func:`convert`: file in, scene dict (or one per planner step) out; what
  ``jaxreasons convert commonroad`` runs.

What the scene holds is described in docs/commonroad.md: the route and its road lines, the
speed limit, every obstacle as a typed entity with a validity mask, the follow-time counters
from the ego's history, coordinates re-centred on the ego.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import os
import re
import warnings
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.adapters import _tracks
from jaxreasons.adapters._extras import require
from jaxreasons.adapters._scene import Ego, Options, assemble
from jaxreasons.adapters._tracks import DT_TOLERANCE, ENTITY_TYPES, TimeStepWarning

__all__ = [
    "DT_TOLERANCE",
    "ENTITY_TYPES",
    "LibraryNoteWarning",
    "TimeStepWarning",
    "convert",
    "read_scenario",
    "scene_from_planning_problem",
    "scene_from_recording",
]


def read_scenario(path: str | os.PathLike, *, notes: list[str] | None = None):
    """``(scenario, planning_problem_set)`` of a CommonRoad file, through commonroad-io.

    Raises ``FileNotFoundError`` for a missing file and :class:`jaxreasons.InputError` for one
    commonroad-io cannot read, or when the ``commonroad`` extra is not installed.

    What commonroad-io logs, warns or prints while reading (such as one line per lanelet link
    of a deprecated format) is collected, not shown: appended to ``notes`` when given (one
    string per message), else summed up in one :class:`LibraryNoteWarning`.
    """
    require("commonroad")
    from commonroad.common.file_reader import CommonRoadFileReader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "No such file", str(path))
    captured: list[str] = []
    try:
        with _library_output(captured):
            scenario, problems = CommonRoadFileReader(str(path)).open()
    except Exception as err:  # the reader raises many types for a malformed file
        text = f"{type(err).__name__}: {err}".splitlines()[0]
        raise InputError(
            str(path), "a CommonRoad scenario file (XML or protobuf)", text[:100]
        ) from None
    _check_lanelets(scenario.lanelet_network)
    if notes is not None:
        notes.extend(captured)
    elif captured:
        warnings.warn(summarize_notes(captured, path.name), LibraryNoteWarning, stacklevel=2)
    return scenario, problems


class LibraryNoteWarning(UserWarning):
    """commonroad-io reported something (logged, warned or printed) while reading a file."""


class _Collect(logging.Handler):
    def __init__(self, into: list[str]):
        super().__init__(logging.INFO)
        self.into = into

    def emit(self, record: logging.LogRecord) -> None:
        self.into.append(" ".join(record.getMessage().split()))


@contextlib.contextmanager
def _library_output(into: list[str]) -> Iterator[None]:
    """Collect into ``into`` what commonroad-io logs (its ``commonroad`` loggers, INFO and
    above), warns and prints (Python's stdout and stderr) meanwhile, instead of letting it
    reach the terminal between our own lines."""
    logger = logging.getLogger("commonroad")
    handler = _Collect(into)
    propagate, level = logger.propagate, logger.level
    logger.addHandler(handler)
    logger.propagate = False
    if logger.getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.INFO)
    out, err = io.StringIO(), io.StringIO()
    try:
        with (
            warnings.catch_warnings(record=True) as caught,
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
        ):
            warnings.simplefilter("always")
            yield
    finally:
        logger.removeHandler(handler)
        logger.propagate, logger.level = propagate, level
        into.extend(" ".join(str(w.message).split()) for w in caught)
        for text in (out.getvalue(), err.getvalue()):
            into.extend(line.strip() for line in text.splitlines() if line.strip())


def summarize_notes(notes: list[str], name: str) -> str:
    """One line on what commonroad-io reported reading ``name``: how many messages, of how
    many kinds (messages that differ only in their numbers are one kind), the most frequent."""
    kinds = Counter(re.sub(r"\d+(\.\d+)?", "N", note) for note in notes)
    common, count = kinds.most_common(1)[0]
    example = next(n for n in notes if re.sub(r"\d+(\.\d+)?", "N", n) == common)
    if len(notes) == 1:
        return f"commonroad-io reported 1 message reading {name}: '{example[:120]}'"
    return (
        f"commonroad-io reported {len(notes)} messages reading {name}"
        + (f" ({len(kinds)} kinds)" if len(kinds) > 1 else "")
        + f", {count} like '{example[:120]}'"
    )


def _check_lanelets(network) -> None:
    """Every lanelet bound and centre a finite polyline (commonroad-io reads NaN and inf)."""
    for lanelet in network.lanelets:
        for side in ("left", "right", "center"):
            vertices = np.asarray(getattr(lanelet, f"{side}_vertices"), dtype=float)
            if vertices.ndim != 2 or vertices.shape[1] != 2 or not np.isfinite(vertices).all():
                bad = vertices[~np.isfinite(vertices)] if vertices.size else vertices
                raise InputError(
                    f"lanelet {lanelet.lanelet_id}",
                    f"finite vertices in its {side} bound"
                    if side != "center"
                    else "finite vertices in its centre line",
                    f"{bad.flat[0]:g}" if bad.size else f"shape {vertices.shape}",
                )


def _step_of(at: float, dt: float, field: str) -> int:
    if not (isinstance(at, int | float) and math.isfinite(at)):
        raise InputError(field, "a time in seconds", repr(at))
    k = round(at / dt)
    if abs(k * dt - at) > 1e-6 + 1e-3 * dt:
        raise InputError(field, f"a multiple of the time step {dt:g} s", f"{at:g} s")
    return int(k)


def scene_from_recording(
    scenario,
    *,
    ego: int,
    at: float,
    horizon: float | None = None,
    dt: float | None = None,
    alternatives: int = 0,
    sampler: str = "lattice",
    parameters: dict[str, float] | None = None,
    description: str | None = None,
) -> dict[str, Any]:
    r"""The format-2 scene of obstacle ``ego`` deciding at ``at`` s.

    **Arguments:**

    - ``scenario``: a commonroad-io ``Scenario``.
    - ``ego``: the id of a dynamic obstacle; its recording from ``at`` on is the candidate
      ``recorded`` and the scene's observed choice; its history before ``at`` gives the
      follow-time counters.
    - ``at``: the decision time, s (a multiple of the time step, with at least one recorded
      step after it).
    - ``horizon``: s of recording to keep after ``at`` (default: all of it).
    - ``dt``: replaces the declared time step (a :class:`TimeStepWarning` says so); without it
      a declared step the positions and velocities contradict by more than
      ``DT_TOLERANCE`` is refused.
    - ``alternatives``: add this many generated candidates from the recorded state;
      ``sampler``: ``"lattice"`` (the project's,
      :func:`jaxreasons.adapters.lattice.lattice_candidates`) or ``"frenetix"`` (frenetix's
      sampler, the ``frenetix`` extra).
    - ``parameters``: reason parameters written to the scene (``d_th`` and ``d_driver`` also
      set the counters' distance thresholds).

    **Returns:** the scene dict, for :func:`jaxreasons.io.scenario_from_dict` or a JSON file.
    """
    all_tracks = _tracks.tracks(scenario)
    step_dt = _tracks.time_step(float(scenario.dt), all_tracks.values(), dt)
    if ego not in all_tracks or all_tracks[ego].static:
        dynamic = sorted(i for i, t in all_tracks.items() if not t.static)
        sample = ", ".join(str(i) for i in dynamic[:8]) + (", ..." if len(dynamic) > 8 else "")
        raise InputError(
            "--ego", f"the id of a dynamic obstacle of the scenario ({sample})", str(ego)
        )
    me = all_tracks[ego]
    k0 = _step_of(at, step_dt, "--at")
    first, last = int(me.steps[0]), int(me.steps[-1])
    if not first <= k0 < last:
        raise InputError(
            "--at",
            f"a time within obstacle {ego}'s recording with a step after "
            f"it ({first * step_dt:g} to {(last - 1) * step_dt:g} s)",
            f"{at:g} s",
        )
    end = last
    if horizon is not None:
        if not (isinstance(horizon, int | float) and horizon > 0):
            raise InputError("--horizon", "a duration > 0 in seconds", repr(horizon))
        end = min(last, k0 + max(round(horizon / step_dt), 1))
    steps = end - k0 + 1
    j0 = k0 - first
    window = slice(j0, j0 + steps)
    recorded: dict[str, Any] = {
        "x": me.x[window].tolist(),
        "y": me.y[window].tolist(),
        "heading": me.heading[window].tolist(),
    }
    if np.all(np.isfinite(me.speed[window])):
        recorded["v"] = me.speed[window].tolist()
    if np.all(np.isfinite(me.accel[window])):
        recorded["a"] = me.accel[window].tolist()
    speed0 = (
        float(me.speed[j0])
        if math.isfinite(me.speed[j0])
        else float(np.hypot(me.x[j0 + 1] - me.x[j0], me.y[j0 + 1] - me.y[j0]) / step_dt)
    )
    state = Ego(
        x=float(me.x[j0]),
        y=float(me.y[j0]),
        heading=float(me.heading[j0]),
        speed=speed0,
        length=me.length,
        width=me.width,
        history=np.column_stack([me.x[:j0], me.y[:j0]]),
        history_steps=me.steps[:j0],
        path=np.column_stack([me.x[window], me.y[window]]),
    )
    others = {i: t for i, t in all_tracks.items() if i != ego}
    options = Options(
        alternatives=alternatives,
        sampler=sampler,
        parameters=dict(parameters or {}),
        description=description,
    )
    metadata = _scene_metadata(scenario, others, k0 * step_dt, ego_id=ego)
    return assemble(
        scenario.lanelet_network,
        state,
        others,
        {"recorded": recorded},
        "recorded",
        k0=k0,
        steps=steps,
        dt=step_dt,
        options=options,
        metadata=metadata,
    )


def _goal_points(problem) -> np.ndarray:
    """Centres of the goal region's positions (any shape the library gives), ``(G, 2)``."""
    points = []
    for state in getattr(problem.goal, "state_list", None) or ():
        position = getattr(state, "position", None)
        if position is None:
            continue
        geometry = getattr(position, "shapely_object", None)
        if geometry is not None:
            c = geometry.centroid
            points.append((float(c.x), float(c.y)))
        elif hasattr(position, "center"):
            c = np.asarray(position.center, dtype=float).ravel()
            points.append((float(c[0]), float(c[1])))
    return np.array(points, dtype=float).reshape(-1, 2)


def scene_from_planning_problem(
    scenario,
    problems,
    *,
    problem: int | None = None,
    horizon: float = 5.0,
    alternatives: int = 40,
    sampler: str = "lattice",
    dt: float | None = None,
    vehicle: tuple[float, float] = (4.508, 1.61),
    parameters: dict[str, float] | None = None,
    description: str | None = None,
) -> dict[str, Any]:
    r"""The format-2 scene at a planning problem's initial state: ``alternatives`` generated
    candidates over ``horizon`` s, every obstacle as an entity, no observed choice and zero
    counters (a planning problem has no history).

    The initial position is taken as the vehicle's centre; ``vehicle`` is its length and width
    (default CommonRoad vehicle type 2, m). The route follows the successors towards the goal
    region where the goal lies in them, else the first successors, for as far as the fastest
    candidate can go.
    """
    all_tracks = _tracks.tracks(scenario)
    step_dt = _tracks.time_step(float(scenario.dt), all_tracks.values(), dt)
    found = dict(getattr(problems, "planning_problem_dict", None) or {})
    if not found:
        raise InputError("--planning-problem", "a scenario file with a planning problem", "none")
    if problem is None:
        if len(found) > 1:
            raise InputError(
                "--planning-problem",
                "one of the ids " + ", ".join(str(i) for i in sorted(found)),
                "no id",
            )
        problem = next(iter(found))
    if problem not in found:
        raise InputError(
            "--planning-problem",
            "one of the ids " + ", ".join(str(i) for i in sorted(found)),
            str(problem),
        )
    if not (isinstance(alternatives, int) and alternatives >= 1):
        raise InputError(
            "--alternatives",
            "an integer >= 1 (a planning problem has no recorded candidate)",
            repr(alternatives),
        )
    if not (isinstance(horizon, int | float) and horizon > 0):
        raise InputError("--horizon", "a duration > 0 in seconds", repr(horizon))
    init = found[problem].initial_state
    pos = getattr(init, "position", None)
    if not isinstance(pos, np.ndarray) or pos.shape != (2,):
        raise InputError(
            f"planning problem {problem} initial position", "an exact position", type(pos).__name__
        )
    speed = float(getattr(init, "velocity", 0.0) or 0.0)
    k0 = int(init.time_step)
    steps = max(round(horizon / step_dt), 1) + 1
    state = Ego(
        x=float(pos[0]),
        y=float(pos[1]),
        heading=float(getattr(init, "orientation", 0.0) or 0.0),
        speed=speed,
        length=float(vehicle[0]),
        width=float(vehicle[1]),
        history=np.zeros((0, 2)),
        history_steps=np.zeros(0, dtype=int),
        path=_goal_points(found[problem]),
        reach=horizon * (speed + 6.0) + 20.0,
    )
    options = Options(
        alternatives=alternatives,
        sampler=sampler,
        parameters=dict(parameters or {}),
        description=description,
    )
    metadata = _scene_metadata(scenario, all_tracks, k0 * step_dt, planning_problem=int(problem))
    return assemble(
        scenario.lanelet_network,
        state,
        all_tracks,
        {},
        None,
        k0=k0,
        steps=steps,
        dt=step_dt,
        options=options,
        metadata=metadata,
    )


def convert(
    path: str | os.PathLike,
    *,
    ego: int | None = None,
    at: float | None = None,
    horizon: float | None = None,
    planner_log: str | os.PathLike | None = None,
    step: int | None = None,
    alternatives: int = 0,
    sampler: str = "lattice",
    dt: float | None = None,
    parameters: dict[str, float] | None = None,
    planning_problem: int | bool | None = None,
    notes: list[str] | None = None,
) -> dict[str, Any] | dict[int, dict]:
    """Convert a CommonRoad file: with ``ego`` and ``at`` the scene of a recorded obstacle
    (:func:`scene_from_recording`); with ``planner_log`` the scene of planner step ``step``,
    or ``{step: scene}`` for every step when ``step`` is ``None``
    (:func:`jaxreasons.adapters.planner_log.planner_scenes`); with ``planning_problem`` (an id,
    or ``True`` for the file's only one) the scene at its initial state
    (:func:`scene_from_planning_problem`). ``notes``: as for :func:`read_scenario`."""
    scenario, problems = read_scenario(path, notes=notes)
    if planning_problem is not None and planning_problem is not False:
        if ego is not None or at is not None or planner_log is not None:
            raise InputError("--planning-problem", "no --ego, --at or --planner-log with it")
        pid = None if planning_problem is True else int(planning_problem)
        return scene_from_planning_problem(
            scenario,
            problems,
            problem=pid,
            horizon=5.0 if horizon is None else horizon,
            alternatives=alternatives,
            sampler=sampler,
            dt=dt,
            parameters=parameters,
            description=f"{Path(path).name}: planning problem",
        )
    if planner_log is not None:
        if ego is not None or at is not None:
            raise InputError("--planner-log", "either --planner-log or --ego/--at, not both")
        from jaxreasons.adapters.planner_log import planner_scenes, read_planner_log

        log = read_planner_log(planner_log)
        scenes = planner_scenes(
            scenario,
            problems,
            log,
            steps=None if step is None else [step],
            dt=dt,
            alternatives=alternatives,
            sampler=sampler,
            parameters=parameters,
        )
        return scenes[step] if step is not None else scenes
    if step is not None:
        raise InputError("--step", "--planner-log with it")
    if ego is None or at is None:
        raise InputError(
            "--ego", "--ego ID and --at SECONDS (or --planner-log FILE, or --planning-problem)"
        )
    return scene_from_recording(
        scenario,
        ego=ego,
        at=at,
        horizon=horizon,
        dt=dt,
        alternatives=alternatives,
        sampler=sampler,
        parameters=parameters,
        description=f"{Path(path).name}: obstacle {ego} at {at:g} s",
    )


def _scene_metadata(scenario, tracks, decision_time: float, **source: Any) -> dict[str, Any]:
    """What a converted scene records of its origin: ids, decision time (s), declared dt (s)."""
    return {
        "scenario_id": str(getattr(scenario, "scenario_id", "")),
        **source,
        "decision_time": decision_time,
        "declared_dt": float(scenario.dt),
        "entities": {
            f"{t.entity_type}_{i}": {"commonroad_id": i, "commonroad_type": t.kind}
            for i, t in tracks.items()
        },
    }
