"""Batch evaluation at planner scale: scenes per second of `jaxreasons batch evaluate` in this
process and on a 2-worker local Dask cluster, against a plain Python loop over `evaluate`.

The scene count is ``JAXREASONS_BENCH_BATCH_SCENES`` (default 10^4; 4 with ``--quick``, which
also skips the cluster). The cluster runs on the first ``JAXREASONS_BENCH_BATCH_CLUSTER`` of
them (default all of them) and the loop on the first ``JAXREASONS_BENCH_BATCH_LOOP`` (default 5:
it compiles a kernel per scene); the loop's per-scene rate is scaled to the collection and marked
extrapolated. With the defaults the workload takes about twenty minutes on two cores.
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
    loop_count = min(count, int(os.environ.get("JAXREASONS_BENCH_BATCH_LOOP", 2 if quick else 5)))
    cluster_count = min(count, int(os.environ.get("JAXREASONS_BENCH_BATCH_CLUSTER", count)))
    sizes, steps = ((9, 12), 11) if quick else ((200, 800), 31)
    section = Section(
        "batch",
        "batch evaluate",
        "Batch evaluation of planner-sized scenes",
        f"`jaxreasons.batch.evaluate_collection` on {count:,} scenes of K = {sizes[0]}-"
        f"{sizes[1]} synthetic overtaking candidates (uniform; x, y at 1 cm, heading derived), "
        f"T = {steps} steps, 3 agents, from one JSON-lines file ({min(count, DISTINCT)} "
        "distinct scenes repeated under their own names; reading and parsing included; "
        "stability radius off, weights of each scene), in this process and on a 2-worker "
        "local Dask cluster "
        f"(`--workers 2`, 127.0.0.1; cluster start-up included; on the first {cluster_count:,} "
        "scenes). *Python*: a plain loop of `scenario_from_dict` + `evaluate` per scene on the "
        f"first {loop_count:,} scenes, its per-scene rate scaled to the row's scene count "
        "(extrapolated; each new K compiles a kernel, which is what the buckets avoid). "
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
        rows = [("in-process", count, here)]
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
            part = folder / "cluster"
            part.mkdir()
            _write_collection(part / "scenes.jsonl", cluster_count, sizes, steps)
            t0 = time.perf_counter()
            evaluate_collection(
                part / "scenes.jsonl", part / "cluster.parquet", settings=settings, workers=2
            )
            cluster = time.perf_counter() - t0
            # the same rows as this process's (the source column names the other file)
            columns = [c for c in pq.read_schema(folder / "here.parquet").names if c != "source"]
            mine = pq.read_table(folder / "here.parquet", columns=columns).slice(0, cluster_count)
            if not pq.read_table(part / "cluster.parquet", columns=columns).equals(mine):
                raise AssertionError("batch: the cluster's table differs from this process's")
            rows.append(("2-worker local cluster", cluster_count, cluster))
    loop_rate = loop_count / loop
    for label, scenes_run, seconds in rows:
        # the loop's time for this row's scenes at its measured per-scene rate, marked as
        # extrapolated from the fraction of scenes it ran on
        loop_timing = Timing(
            steady=scenes_run / loop_rate,
            median=scenes_run / loop_rate,
            compile=None,
            repeat=1,
            extrapolated_from=None if loop_count == scenes_run else loop_count / scenes_run,
        )
        section.rows.append(
            Row(
                label,
                scenes_run,
                _timing(seconds),
                python=loop_timing,
                extra={
                    "scenes/s": f"{scenes_run / seconds:,.1f}",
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
