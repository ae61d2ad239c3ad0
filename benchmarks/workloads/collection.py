"""Packed scene collections: `batch evaluate` of planner steps from a packed collection and from
a folder of their JSON files, in this process and on a local Dask cluster of 1 and 2 workers,
beside `agent_scores` alone on the same scenes.

The scenes are :func:`benchmarks.workloads._planner_step.planner_step_dict` steps (755 x 31,
five road users, two 201-vertex lines, five reasons; ``--quick``: 40 x 12), eight distinct
ones repeated under their own names; the count is ``JAXREASONS_BENCH_COLLECTION_SCENES``
(default 256; 4 with ``--quick``, which also skips the cluster). Each run is end to end
(reading, building, evaluating, writing the table; the cluster's start-up included); every
run but the first finds its programs compiled (in this process, or in the persistent
compilation cache for the workers, a fresh temporary folder for this workload)."""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

from .._harness import Timing, fmt_time
from ._common import Config, Row, Section, Target

DISTINCT = 8


def _timing(seconds: float) -> Timing:
    return Timing(steady=seconds, median=seconds, compile=None, repeat=1)


def run(config: Config, ceilings) -> Section:
    import jaxreasons as jr
    from jaxreasons import _compile_cache
    from jaxreasons.batch import Settings, evaluate_collection, pack_collection

    from ._planner_step import planner_step_dict

    quick = config.quick
    count = int(os.environ.get("JAXREASONS_BENCH_COLLECTION_SCENES", 4 if quick else 256))
    K, T, V = (40, 12, 41) if quick else (755, 31, 201)
    section = Section(
        "collection",
        "packed collection",
        "Batch evaluation from a packed collection",
        f"`jaxreasons.batch.evaluate_collection` on {count:,} planner steps of {K} x {T} "
        f"(x, y, heading, v, a; five road users; two {V}-vertex lines; five reasons; "
        f"{DISTINCT} distinct steps repeated under their own names; stability radius off), "
        "end to end, from a packed collection (`jaxreasons batch pack`) and from the folder of "
        "their JSON files, in this process and on a local Dask cluster (`--workers 1`, "
        "`--workers 2`, start-up included, the workers sharing a persistent compilation "
        "cache warmed by an earlier run). *reference*: `agent_scores` alone, per scene.",
    )
    settings = Settings(radius=False)
    with tempfile.TemporaryDirectory(prefix="jaxreasons-bench-collection-") as tmp:
        root = Path(tmp)
        folder = root / "steps"
        folder.mkdir()
        texts = [
            json.dumps(planner_step_dict(seed=s, K=K, T=T, vertices=V)) for s in range(DISTINCT)
        ]
        for i in range(count):
            (folder / f"step_{i:06d}.json").write_text(texts[i % DISTINCT])
        t0 = time.perf_counter()
        pack_collection(folder, root / "steps.parquet")
        packing = time.perf_counter() - t0
        # the workers' cache: this workload's own folder, warmed by the first run below
        previous = os.environ.get(_compile_cache.ENV_DIR)
        os.environ[_compile_cache.ENV_DIR] = str(root / "cache")
        _compile_cache.enable(root / "cache")  # as the CLI does (a no-op where already on)
        evaluate_collection(root / "steps.parquet", root / "warm.parquet", settings=settings)
        scene = jr.io.scenario_from_dict(json.loads(texts[0]))
        jr.agent_scores(scene).block_until_ready()
        t0 = time.perf_counter()
        for _ in range(5):
            jr.agent_scores(scene).block_until_ready()
        alone = (time.perf_counter() - t0) / 5
        runs = [
            ("packed, in-process", "steps.parquet", None),
            ("JSON folder, in-process", "steps", None),
        ]
        try:
            import distributed  # noqa: F401

            has_cluster = True
        except ImportError:
            has_cluster = False
        if has_cluster and not quick:
            runs += [(f"packed, {n}-worker cluster", "steps.parquet", n) for n in (1, 2)]
        else:
            section.notes.append(
                "Cluster rows: not measured (" + ("--quick" if quick else "no distributed") + ")."
            )
        rates = {}
        for label, source, workers in runs:
            out = root / f"out-{len(rates)}.parquet"
            t0 = time.perf_counter()
            summary = evaluate_collection(root / source, out, settings=settings, workers=workers)
            wall = time.perf_counter() - t0
            if summary.rows != count or summary.failed:
                raise AssertionError(f"collection: {summary.rows} rows, {summary.failed[:1]}")
            rates[label] = count / wall
            section.rows.append(
                Row(
                    f"{label}, {count:,} scenes",
                    count,
                    _timing(wall),
                    extra={
                        "scenes/s": f"{count / wall:,.1f}",
                        "per scene": fmt_time(wall / count),
                        "reference": f"`agent_scores` {fmt_time(alone)}",
                    },
                    group="collection",
                )
            )
        if previous is None:
            os.environ.pop(_compile_cache.ENV_DIR, None)
        else:
            os.environ[_compile_cache.ENV_DIR] = previous
    section.notes.append(f"Packing the folder took {fmt_time(packing)}.")
    section.extra_columns = ("scenes/s", "per scene", "reference")
    packed = rates["packed, in-process"]
    section.targets.append(
        Target(
            "batch evaluate from a packed collection >= 200 planner-sized scenes/s (2 cores)",
            f"{packed:,.1f} scenes/s",
            packed >= 200 if not quick else None,
            "" if packed >= 200 else "building each scene (search window, checks) dominates",
        )
    )
    folder_rate = rates["JSON folder, in-process"]
    section.targets.append(
        Target(
            "batch evaluate from JSON >= 50 planner-sized scenes/s",
            f"{folder_rate:,.1f} scenes/s",
            folder_rate >= 50 if not quick else None,
        )
    )
    return section
