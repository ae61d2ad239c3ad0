"""Batch evaluation at planner scale: scenes per second of `jaxreasons batch evaluate` in this
process and on a 2-worker local Dask cluster, against a plain Python loop over `evaluate`.

The scene count is ``JAXREASONS_BENCH_BATCH_SCENES`` (default 10^4; 4 with ``--quick``, which
also skips the cluster); the loop runs on the first ``JAXREASONS_BENCH_BATCH_LOOP`` of them
(default 50) and its rate is reported as measured on those, not extrapolated.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from .._harness import Timing
from ._common import Config, Row, Section


def planner_scene(rng: np.random.Generator, k: int, t: int, dt: float = 0.1) -> dict:
    """A format-1 scene: ``k`` overtaking-like candidates of ``t`` steps behind a cyclist
    (the synthetic planner candidates of :func:`synthetic_scenario`, as a scene file), at
    1 cm resolution; the heading is derived from the path."""
    time_s = np.arange(t) * dt
    speed = rng.uniform(4.0, 9.0, (k, 1))
    swerve = rng.uniform(0.0, 4.0, (k, 1))
    onset = rng.uniform(0.2, 0.5 * t * dt, (k, 1))
    duration = rng.uniform(1.0, 2.5, (k, 1))
    rise = 1.0 / (1.0 + np.exp(-(time_s - onset) * 6.0 / duration))
    fall = 1.0 / (1.0 + np.exp((time_s - onset - duration) * 6.0 / duration))
    x, y = speed * time_s, -1.75 + swerve * rise * fall
    r = lambda a: np.round(a, 2).tolist()  # noqa: E731
    return {
        "format": 1,
        "dt": dt,
        "road": {"divider": [[-50.0, 0.0], [500.0, 0.0]], "lane_width": 3.5},
        "candidates": {f"c{j}": {"x": r(x[j]), "y": r(y[j])} for j in range(k)},
        "entities": {"cyclist": {"x": r(8.0 + 1.39 * time_s), "y": [-2.5] * t}},
        "initial": {"t_elapsed": float(rng.uniform(0, 8)), "t_follow": float(rng.uniform(0, 5))},
    }


#: Distinct scenes generated; the collection cycles through them (writing 10^4 scenes of
#: hundreds of candidates would take longer than evaluating them).
DISTINCT = 64


def _write_collection(path: Path, count: int, sizes: tuple[int, int], steps: int) -> None:
    rng = np.random.default_rng(0)
    texts = [
        json.dumps(planner_scene(rng, int(rng.integers(sizes[0], sizes[1] + 1)), steps))
        for _ in range(min(count, DISTINCT))
    ]
    with open(path, "w", encoding="utf-8") as handle:
        for i in range(count):
            head = json.dumps({"name": f"step{i:06d}", "time": round(0.1 * i, 1)})
            handle.write(f'{head[:-1]}, "scene": {texts[i % len(texts)]}}}\n')


def _timing(seconds: float) -> Timing:
    return Timing(steady=seconds, median=seconds, compile=None, repeat=1)


def run(config: Config, ceilings) -> Section:
    import pyarrow.parquet as pq

    from jaxreasons import evaluate
    from jaxreasons.batch import Settings, evaluate_collection
    from jaxreasons.io import scenario_from_dict

    quick = config.quick
    count = int(os.environ.get("JAXREASONS_BENCH_BATCH_SCENES", 4 if quick else 10**4))
    loop_count = min(count, int(os.environ.get("JAXREASONS_BENCH_BATCH_LOOP", 2 if quick else 50)))
    sizes, steps = ((9, 12), 11) if quick else ((200, 800), 31)
    section = Section(
        "batch",
        "batch evaluate",
        "Batch evaluation of planner-sized scenes",
        f"`jaxreasons.batch.evaluate_collection` on {count:,} scenes of K = {sizes[0]}-"
        f"{sizes[1]} synthetic overtaking candidates (uniform), T = {steps} steps, 3 agents, "
        "from one JSON-lines file (reading and parsing included; stability radius off, "
        "weights of each scene), in this process and on a 2-worker local Dask cluster "
        "(`--workers 2`, 127.0.0.1; cluster start-up included). *Python*: a plain loop of "
        "`scenario_from_dict` + `evaluate` per scene, on the first "
        f"{loop_count:,} scenes only (its rate is per scene as measured there, not "
        "extrapolated; each new K compiles a kernel, which is what the buckets avoid). "
        "Every run includes its compiles.",
    )
    settings = Settings(radius=False)
    with tempfile.TemporaryDirectory(prefix="jaxreasons-bench-batch-") as tmp:
        folder = Path(tmp)
        scenes = folder / "scenes.jsonl"
        _write_collection(scenes, count, sizes, steps)
        t0 = time.perf_counter()
        summary = evaluate_collection(scenes, folder / "here.parquet", settings=settings)
        here = time.perf_counter() - t0
        if summary.rows != count:
            raise AssertionError(f"batch: {summary.rows} rows of {count} scenes")
        table = pq.read_table(folder / "here.parquet", columns=["agent_scores", "selected"])
        got = table.to_pylist()
        t0 = time.perf_counter()
        with open(scenes, encoding="utf-8") as handle:
            for i in range(loop_count):
                data = json.loads(handle.readline())
                result = evaluate(scenario_from_dict(data["scene"]))
                np.testing.assert_allclose(
                    np.asarray(got[i]["agent_scores"]),
                    np.asarray(result.agent_scores, np.float64),
                    rtol=2e-5,
                    atol=2e-6,
                )
                if got[i]["selected"] != result.selected:
                    raise AssertionError(f"batch: scene {i} selects another candidate")
        loop = time.perf_counter() - t0
        rows = [("in-process", here, "")]
        try:
            import distributed  # noqa: F401
        except ImportError:
            distributed = None
        if quick or distributed is None:
            section.notes.append(
                "2-worker cluster: not measured ("
                + ("--quick" if quick else "install jaxreasons[cluster]")
                + ")."
            )
        else:
            t0 = time.perf_counter()
            evaluate_collection(scenes, folder / "cluster.parquet", settings=settings, workers=2)
            cluster = time.perf_counter() - t0
            if not pq.read_table(folder / "cluster.parquet").equals(
                pq.read_table(folder / "here.parquet")
            ):
                raise AssertionError("batch: the cluster's table differs from this process's")
            rows.append(("2-worker local cluster", cluster, ""))
    loop_rate = loop_count / loop
    # The loop's time for the whole collection at its measured per-scene rate, marked as
    # extrapolated from the fraction of scenes it ran on.
    loop_timing = Timing(
        steady=count / loop_rate,
        median=count / loop_rate,
        compile=None,
        repeat=1,
        extrapolated_from=None if loop_count == count else loop_count / count,
    )
    for label, seconds, _ in rows:
        section.rows.append(
            Row(
                label,
                count,
                _timing(seconds),
                python=loop_timing,
                extra={
                    "scenes/s": f"{count / seconds:,.1f}",
                    "loop scenes/s": f"{loop_rate:,.2f} (on {loop_count})",
                },
            )
        )
    section.extra_columns = ("scenes/s", "loop scenes/s")
    section.notes.append(
        f"The loop ran on {loop_count:,} scenes in {loop:.1f} s; its column scales that "
        "per-scene rate to the whole collection (marked as extrapolated)."
    )
    return section
