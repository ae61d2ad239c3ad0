"""A planner's cycle: loading one planner step from JSON, the online scoring call on it, and a
fresh `jaxreasons evaluate` process with the persistent compilation cache warm and off.

The step is :func:`benchmarks.workloads._planner_step.planner_step_dict` at the size of one
real Frenetix step (755 candidates x 31 steps, five road users, a 201-vertex no-passing line
and a road edge, five reasons in four agents; ``--quick``: 40 x 12)."""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import numpy as np

from .._harness import Ceilings, Timing, fmt_time, repeat_timer, run_command
from ._common import REPO_ROOT, Config, Row, Section, Target, timed_rounds


def _best(call, config: Config, repeat: int = 10) -> Timing:
    call()
    steady, median, count = repeat_timer(call, repeat=repeat, warmup=0, budget_s=config.budget_s)
    return Timing(steady, median, None, count)


def _cold_rows(section: Section, config: Config) -> None:
    real = resources.files("jaxreasons") / "data" / "real_scene.json"
    tmp = tempfile.mkdtemp(prefix="jaxreasons-bench-online-")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env["JAXREASONS_CACHE_DIR"] = os.path.join(tmp, "cache")
    env.pop("JAXREASONS_CACHE", None)
    argv = [sys.executable, "-m", "jaxreasons.cli"]
    try:
        with resources.as_file(real) as path:
            off, _ = run_command([*argv, "--no-cache", "evaluate", str(path)], cwd=tmp, env=env)
            run_command([*argv, "evaluate", str(path)], cwd=tmp, env=env)  # fills the cache
            warm = min(
                run_command([*argv, "evaluate", str(path)], cwd=tmp, env=env)[0] for _ in range(3)
            )
        imports, _ = run_command([sys.executable, "-c", "import jaxreasons"], cwd=tmp, env=env)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    shown = "`jaxreasons evaluate jaxreasons/data/real_scene.json`, fresh process"
    section.rows.append(
        Row(
            f"{shown}, cache warm (best of 3)",
            1,
            Timing(warm, warm, None, 3),
            extra={
                "reference": f"--no-cache {fmt_time(off)}; `import jaxreasons` {fmt_time(imports)}"
            },
            group="cold",
        )
    )
    section.targets.append(
        Target(
            "cold `jaxreasons evaluate` of the real scene, cache warm < 1.5 s",
            fmt_time(warm),
            warm < 1.5,
            "" if warm < 1.5 else "what is left: the imports and loading the compiled programs",
        )
    )


def _window_proof(scenario) -> int:
    """The host proof that sizes the line-search window, on the loaded scene's arrays (what
    `load_scenario` runs for its long road lines)."""
    from jaxreasons.engine._paths import search_window

    road, c = scenario.road, scenario.candidates
    return search_window(
        [np.asarray(p, np.float64) for p in road.lines],
        np.asarray(c.x, np.float64),
        np.asarray(c.y, np.float64),
        np.asarray(c.heading, np.float64),
        float(np.asarray(c.length).reshape(-1)[0]),
        float(np.asarray(c.width).reshape(-1)[0]),
        divider=None if road.divider is None else np.asarray(road.divider, np.float64),
    )


def _trace_rows(section: Section, scenario, K: int, T: int, rounds: int, clear: bool) -> None:
    """The trace of `evaluate`'s program on a scene, then of `agent_scores`' on the same scene
    in the same process (best of ``rounds``, JAX's in-memory caches cleared before each): what
    a warm compile cache leaves of each program's start. ``clear=False`` (``--quick``, whose
    timings mean nothing) keeps the caches, so the process that runs the harness (the test
    suite's) does not trace every program again afterwards."""
    import jax

    from jaxreasons.engine._evaluate import _evaluate_arrays
    from jaxreasons.engine._kernels import agent_scores_jit, prepare

    anon, selection, overrides = prepare(scenario)
    w = np.asarray(scenario.weights, scenario.candidates.x.dtype)
    first, second = [], []
    for _ in range(rounds):
        if clear:
            jax.clear_caches()
        t0 = time.perf_counter()
        _evaluate_arrays.trace(
            anon, selection, overrides, w, None, "mean", 0.95, "formula", None, None
        )
        t1 = time.perf_counter()
        agent_scores_jit.trace(anon, selection, overrides, None, "mean", 0.95, None, None)
        first.append(t1 - t0)
        second.append(time.perf_counter() - t1)
    if clear:
        jax.clear_caches()
    for label, times in (
        ("trace of `evaluate`'s program", first),
        ("trace of `agent_scores`' program after it, same scene", second),
    ):
        section.rows.append(
            Row(
                f"{label}, {K} x {T} step",
                K * T,
                Timing(min(times), sorted(times)[len(times) // 2], None, len(times)),
                group="trace",
            )
        )


def online(config: Config, ceilings: Ceilings) -> Section:
    import jaxreasons as jr

    from ._planner_step import planner_step_dict

    K, T = (40, 12) if config.quick else (755, 31)
    section = Section(
        "online",
        "planner cycle",
        "A planner's cycle: loading a step, the online call, a cached start",
        f"One seeded planner step of {K} candidates x {T} steps (x, y, heading, v, a), five "
        "road users, a no-passing line and a road edge, five reasons in four agents. Loading: "
        "`load_scenario` of its format-2 JSON file against `json.load` of the same file. "
        "Online: `online_scorer(template)` called with the step's arrays (candidates and road "
        "users as NumPy arrays, world coordinates; scores, selection and margin back on the "
        "host), against `evaluate` and `agent_scores` on the loaded scene (equal bit for bit "
        "to `evaluate`, checked here). Trace: JAX's trace of `evaluate`'s program on the "
        "step, then of `agent_scores`' on the same step in the same process (what a warm "
        "compile cache leaves of a program's start besides lowering).",
    )
    data = planner_step_dict(seed=0, K=K, T=T, vertices=41 if config.quick else 201)
    tmp = Path(tempfile.mkdtemp(prefix="jaxreasons-bench-step-"))
    try:
        path = tmp / "step.json"
        path.write_text(json.dumps(data))
        size = path.stat().st_size

        def read_only() -> None:
            # nothing returned: the timer's block_until_ready would walk the 117k floats
            with open(path, encoding="utf-8") as handle:
                json.load(handle)

        scenario = jr.load_scenario(path)
        timings = timed_rounds(
            {
                "load": lambda: jr.load_scenario(path),
                "json": read_only,
                "proof": lambda: _window_proof(scenario),
            },
            config,
            5,
            3,
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    load, plain = timings["load"], timings["json"]
    section.rows.append(
        Row(
            f"`load_scenario`, {K} x {T} step ({size / 2**20:.2f} MB JSON)",
            K * T,
            load,
            extra={
                "reference": f"`json.load` {fmt_time(plain.steady)}; the window proof "
                f"(`search_window`) {fmt_time(timings['proof'].steady)}"
            },
            group="load",
        )
    )
    section.targets.append(
        Target(
            f"`load_scenario` of one {K}-candidate step < 30 ms",
            f"{fmt_time(load.steady)} (`json.load` alone {fmt_time(plain.steady)})",
            load.steady < 0.030 if not config.quick else None,
        )
    )
    c = list(data["candidates"].values())
    x, y, h, v, a = (np.array([t[k] for t in c]) for k in ("x", "y", "heading", "v", "a"))
    ents = {
        key: np.array(
            [[0.0 if q is None else q for q in e[key]] for e in data["entities"].values()]
        )
        for key in ("x", "y", "heading")
    }
    ents["valid"] = np.array([e["valid"] for e in data["entities"].values()])
    scorer = jr.online_scorer(scenario)
    expected = jr.evaluate(scenario)
    result = scorer(x, y, h, v, a, entities=ents)
    if not np.array_equal(result.scores, np.asarray(expected.scores)):
        raise AssertionError("online call differs from evaluate")
    calls = {
        "online": lambda: scorer(x, y, h, v, a, entities=ents),
        "evaluate": lambda: jr.evaluate(scenario).scores,
        "agent_scores": lambda: jr.agent_scores(scenario),
    }
    timed = timed_rounds(calls, config, 10, 3)
    section.rows.append(
        Row(
            f"online call, {K} x {T}, 5 road users, 5 reasons",
            K * T,
            timed["online"],
            extra={
                "reference": f"`evaluate` {fmt_time(timed['evaluate'].steady)}, "
                f"`agent_scores` {fmt_time(timed['agent_scores'].steady)}"
            },
            group="online",
        )
    )
    section.targets.append(
        Target(
            f"online call on {K} x {T}, five road users, five reasons <= 2 ms",
            fmt_time(timed["online"].steady),
            timed["online"].steady <= 0.002 if not config.quick else None,
            "the call adds little to `agent_scores`: the reason kernels set the figure",
        )
    )
    _trace_rows(section, scenario, K, T, 1 if config.quick else 3, clear=not config.quick)
    if not config.quick:
        _cold_rows(section, config)
    section.extra_columns = ("reference",)
    return section


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = online
