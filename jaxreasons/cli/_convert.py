"""``jaxreasons convert``: real scenes (CommonRoad files, planner logs) to format-2 scene files."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

from jaxreasons._errors import InputError


def _pair(text: str, field: str, count: int) -> tuple[float, ...]:
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(v > 0 for v in values):
        raise InputError(field, f"{count} comma-separated numbers > 0", repr(text))
    return values


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise InputError("--planning-problem", "a planning-problem id", repr(text)) from None


def _summary(name: str, scene: dict) -> str:
    steps = len(next(iter(scene["candidates"].values()))["x"])
    observed = scene.get("observed")
    return (
        f"{name}: {len(scene['candidates'])} candidates"
        + (f" (observed: {observed})" if observed else "")
        + f", {len(scene['entities'])} entities, {len(scene['road']['lines'])} road lines, "
        f"{steps} steps of {scene['dt']:g} s"
    )


def _check(scene: dict, name: str) -> None:
    """The scene must load as a scenario, as `evaluate` and `inverse` will load it."""
    from jaxreasons.io import scenario_from_dict

    scenario_from_dict(scene, source=name)


def run(args: argparse.Namespace) -> int:
    from jaxreasons.adapters import commonroad
    from jaxreasons.adapters.planner_log import VEHICLE_TYPE_2
    from jaxreasons.io import _atomic
    from jaxreasons.io._json import dumps_json

    vehicle: tuple[float, ...] = VEHICLE_TYPE_2
    if args.ego_size is not None or args.rear_axle_offset is not None:
        size = _pair(args.ego_size, "--ego-size", 2) if args.ego_size else vehicle[:2]
        offset = vehicle[2] if args.rear_axle_offset is None else args.rear_axle_offset
        if not offset >= 0:
            raise InputError("--rear-axle-offset", "a distance >= 0 in m", repr(offset))
        if args.planner_log is None and (
            args.planning_problem is None or args.rear_axle_offset is not None
        ):
            raise InputError(
                "--ego-size",
                "--planner-log or --planning-problem with it (a recorded ego has its size)",
            )
        vehicle = (*size, offset)
    if args.alternatives < 0:
        raise InputError("--alternatives", "an integer >= 0", str(args.alternatives))
    scenes: dict[Any, dict]
    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", commonroad.TimeStepWarning)
        if args.planner_log is not None:
            from jaxreasons.adapters.planner_log import planner_scenes, read_planner_log

            if args.ego is not None or args.at is not None:
                raise InputError("--planner-log", "either --planner-log or --ego/--at")
            scenario, problems = commonroad.read_scenario(args.scenario, notes=notes)
            log = read_planner_log(args.planner_log, executed=args.executed)
            scenes = planner_scenes(
                scenario,
                problems,
                log,
                steps=None if args.step is None else [args.step],
                dt=args.dt,
                alternatives=args.alternatives,
                sampler=args.sampler,
                vehicle=(vehicle[0], vehicle[1], vehicle[2]),
            )
        elif args.planning_problem is not None:
            if args.ego is not None or args.at is not None or args.step is not None:
                raise InputError("--planning-problem", "no --ego, --at or --step with it")
            scenario, problems = commonroad.read_scenario(args.scenario, notes=notes)
            pid = None if args.planning_problem == "only" else _integer(args.planning_problem)
            size = _pair(args.ego_size, "--ego-size", 2) if args.ego_size else VEHICLE_TYPE_2[:2]
            scenes = {
                None: commonroad.scene_from_planning_problem(
                    scenario,
                    problems,
                    problem=pid,
                    horizon=5.0 if args.horizon is None else args.horizon,
                    alternatives=args.alternatives,
                    sampler=args.sampler,
                    dt=args.dt,
                    vehicle=(size[0], size[1]),
                    description=f"{Path(args.scenario).name}: planning problem",
                )
            }
        else:
            scenes = {
                None: commonroad.convert(
                    args.scenario,
                    ego=args.ego,
                    at=args.at,
                    horizon=args.horizon,
                    step=args.step,
                    alternatives=args.alternatives,
                    sampler=args.sampler,
                    dt=args.dt,
                    notes=notes,
                )
            }
    if notes and args.verbose:
        for note in notes:
            print(f"jaxreasons convert: commonroad-io: {note}", file=sys.stderr)
    elif notes:
        summary = commonroad.summarize_notes(notes, Path(args.scenario).name)
        print(f"jaxreasons convert: note: {summary} (--verbose lists them)", file=sys.stderr)
    for w in caught:
        if issubclass(w.category, commonroad.TimeStepWarning):
            print(f"jaxreasons convert: warning: {w.message}", file=sys.stderr)
    out = Path(args.out)
    if len(scenes) == 1 and (args.step is not None or args.planner_log is None):
        scene = next(iter(scenes.values()))
        _check(scene, out.name)
        _atomic.write_json(out, scene, indent=None)
        print(_summary(str(out), scene))
        return 0
    if out.suffix.lower() == ".parquet":
        return _packed(out, scenes)
    if out.exists() and not out.is_dir():
        raise InputError("--out", "a folder for one scene per planner step", f"the file {out}")
    texts = {}
    for k, scene in scenes.items():
        name = f"step_{k:04d}.json"
        _check(scene, name)
        texts[name] = dumps_json(scene, indent=None) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    for name, text in texts.items():
        _atomic.write_text(out / name, text)
    first = next(iter(scenes.values()))
    print(
        f"{out}: {len(texts)} scenes (steps {min(scenes)} to {max(scenes)}); "
        + _summary(f"step_{min(scenes):04d}.json", first)
    )
    return 0


def _packed(out: Path, scenes: dict) -> int:
    """Every planner step's scene into one packed collection (jaxreasons batch pack's)."""
    from jaxreasons.batch._collection import _record
    from jaxreasons.batch._columnar import pack
    from jaxreasons.io import _atomic

    _atomic.check_output_file(out, "--out")
    records = []
    for i, (k, scene) in enumerate(scenes.items()):
        name = f"step_{k:04d}"
        _check(scene, name)
        # named, timed and observed as the folder's step_NNNN.json files would be
        records.append(_record(i, name, f"{out}[{name}]", scene))
    count = pack(records, out)
    first = next(iter(scenes.values()))
    print(
        f"{out}: {count} scenes packed (steps {min(scenes)} to {max(scenes)}); "
        + _summary(f"step_{min(scenes):04d}", first)
    )
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "convert",
        help="convert a real scene (CommonRoad, planner log) to a scene file",
        description="Convert a CommonRoad scenario into a format-2 scene file: the scene around "
        "a recorded obstacle at a decision time (--ego, --at), one scene per step of a "
        "sampling planner's candidate log (--planner-log), or the scene at a planning "
        "problem's initial state (--planning-problem). Needs the commonroad extra: "
        'pip install "jaxreasons[commonroad]". See docs/commonroad.md.',
        epilog="examples: jaxreasons convert commonroad road.xml --ego 100 --at 3 "
        "--alternatives 40 --out scene.json; jaxreasons convert commonroad road.xml "
        "--planner-log logs/trajectories.csv --out steps/",
    )
    p.add_argument("source", choices=["commonroad"], help="the input's kind")
    p.add_argument("scenario", help="CommonRoad scenario file (.xml or .pb)")
    p.add_argument("--ego", type=int, metavar="ID", help="id of the recorded obstacle that decides")
    p.add_argument("--at", type=float, metavar="SECONDS", help="decision time, s")
    p.add_argument(
        "--horizon",
        type=float,
        metavar="SECONDS",
        help="seconds to keep after --at (default: the rest of the recording; 5 s "
        "for --planning-problem)",
    )
    p.add_argument(
        "--planner-log", metavar="FILE", help="the planner's trajectories.csv (Frenetix layout)"
    )
    p.add_argument(
        "--executed",
        metavar="FILE",
        help="the planner's logs.csv (default: logs.csv beside --planner-log)",
    )
    p.add_argument(
        "--step",
        type=int,
        metavar="N",
        help="planner time step to convert (default: every step, into the --out folder)",
    )
    p.add_argument(
        "--planning-problem",
        nargs="?",
        const="only",
        metavar="ID",
        help="the scene at this planning problem's initial state (default: the "
        "file's only one), generated candidates only",
    )
    p.add_argument(
        "--alternatives",
        type=int,
        default=0,
        metavar="N",
        help="add N generated candidates from the ego's state (see --sampler)",
    )
    p.add_argument(
        "--sampler",
        choices=["lattice", "frenetix"],
        default="lattice",
        help="generator of --alternatives: the project's lattice (default) or "
        'frenetix\'s sampler (pip install "jaxreasons[frenetix]")',
    )
    p.add_argument(
        "--dt",
        type=float,
        metavar="S",
        help="time step, s, replacing the declared one (a warning says so)",
    )
    p.add_argument(
        "--ego-size",
        metavar="L,W",
        help="planner ego's length and width, m (default: vehicle type 2, 4.508,1.61)",
    )
    p.add_argument(
        "--rear-axle-offset",
        type=float,
        metavar="B",
        help="planner ego's rear axle to centre, m (default 1.4227)",
    )
    p.add_argument(
        "--verbose",
        action="store_true",
        help="list every message commonroad-io reports while reading the file (default: "
        "one line that sums them up)",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="PATH",
        help="scene JSON file, or a folder (or a packed .parquet collection) for every "
        "planner step",
    )
    p.set_defaults(func=run)
