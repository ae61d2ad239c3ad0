"""Cold start of the main-job command in a fresh process, against a bare JAX start."""

from __future__ import annotations

import importlib.resources
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path

from .._harness import Ceilings, Timing, fmt_time, run_command
from ._common import REPO_ROOT, Config, Row, Section, Target


def _cli_argv() -> list[str]:
    script = Path(sys.executable).parent / "jaxreasons"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "jaxreasons.cli"]


def cold_start(config: Config, ceilings: Ceilings) -> Section:
    has_reproduce = importlib.util.find_spec("jaxreasons.cli._reproduce") is not None
    use_reproduce = has_reproduce and config.cold_reproduce
    tmp = tempfile.mkdtemp(prefix="jaxreasons-bench-")
    # The installed package's copy: a test run from an sdist has no jaxreasons/ beside it.
    example = importlib.resources.files("jaxreasons") / "data" / "example.json"
    if use_reproduce:
        args = ["reproduce", "--out", os.path.join(tmp, "reproduce")]
        shown = "jaxreasons reproduce --out TMP"
    else:
        args = ["evaluate", str(example)]
        shown = "jaxreasons evaluate jaxreasons/data/example.json"
    section = Section(
        "cold",
        "cold start",
        "Cold start of the main-job command",
        f"`{shown}` in a fresh process, end to end (interpreter start, imports, JAX "
        "compilation, work, output). Limit: a fresh process that only imports JAX and runs one "
        "trivial jitted op.",
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env["JAXREASONS_CACHE"] = "0"  # every compile paid (the `online` workload times the cache)
    try:
        wall, _ = run_command(_cli_argv() + args, cwd=tmp, env=env, timeout=600)
        floor = None
        if config.cold_floor:
            floor, _ = run_command(
                [
                    sys.executable,
                    "-c",
                    "import jax, jax.numpy as jnp; jax.jit(lambda x: x + 1)(jnp.zeros(3))"
                    ".block_until_ready()",
                ],
                cwd=tmp,
                env=env,
            )
        bare_python, _ = run_command([sys.executable, "-c", "pass"], cwd=tmp, env=env)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    section.rows.append(
        Row(
            shown,
            1,
            Timing(wall, wall, None, 1),
            None,
            None,
            None,
            None if floor is None else Timing(floor, floor, None, 1),
            {"python -c pass": fmt_time(bare_python)},
        )
    )
    section.extra_columns = ("python -c pass",)
    if not has_reproduce:
        section.notes.append(
            "`jaxreasons reproduce` does not exist in this checkout; the "
            "evaluate command was timed instead."
        )
    elif not use_reproduce:
        section.notes.append(
            "--quick times `jaxreasons evaluate` instead of the full `jaxreasons reproduce`."
        )
    section.notes.append(
        "No persistent JAX compilation cache is used (JAX_COMPILATION_CACHE_DIR "
        "is removed from the environment, JAXREASONS_CACHE=0), so every compile is paid; "
        "the `online` workload times a start with the cache."
    )
    goal = "main-job command (`jaxreasons reproduce`) < 30 s cold"
    if use_reproduce:
        section.targets.append(
            Target(
                goal,
                fmt_time(wall),
                wall < 30.0,
                "" if wall < 30.0 else "profile the reproduce steps",
            )
        )
    else:
        section.targets.append(
            Target(goal, f"{fmt_time(wall)} for `{shown}` (not reproduce)", None)
        )
    return section


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = cold_start
