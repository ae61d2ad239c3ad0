"""The batch end to end across processes: resume after a kill, a 2-worker local Dask cluster.

Marked slow (each run starts fresh processes that compile their kernels); CI runs them with
the cluster extra installed. Cluster traffic stays on 127.0.0.1.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons import batch
from jaxreasons.batch._evaluate import Settings
from jaxreasons.batch._tasks import reduce_block
from jaxreasons.cli import main
from tests._helpers import assert_close
from tests.test_batch import (  # noqa: F401
    SEARCH,
    WEIGHTS,
    _scenarios,
    collection,
    table_uninterrupted,
)

pytestmark = pytest.mark.slow
pq = pytest.importorskip("pyarrow.parquet")


@pytest.fixture(scope="module")
def cache_env(tmp_path_factory):
    """Subprocesses share a persistent compilation cache (kernels compile once)."""
    env = dict(os.environ)
    env["JAX_COMPILATION_CACHE_DIR"] = str(tmp_path_factory.mktemp("jax-cache"))
    env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    env["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"] = "0"
    return env


def test_resume_after_a_kill_gives_the_same_table(
    collection,  # noqa: F811
    table_uninterrupted,  # noqa: F811
    tmp_path,
    cache_env,
    capsys,
):
    out = tmp_path / "results.parquet"
    args = [
        "batch",
        "evaluate",
        str(collection),
        "--out",
        str(out),
        "--weights",
        ",".join(map(str, WEIGHTS)),
        "--dtype",
        "float32",
        "--block-size",
        "1",
    ]
    parts = out.with_name(out.name + ".parts")
    proc = subprocess.Popen(
        [sys.executable, "-m", "jaxreasons.cli", *args],
        env=cache_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if parts.is_dir() and len(list(parts.glob("part-*.parquet"))) >= 2:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not out.exists()
    written = len(list(parts.glob("part-*.parquet")))
    assert 2 <= written < 10
    # the reruns in this process: its kernels are compiled already
    assert main(args) == 1
    rerun = capsys.readouterr()
    assert f"{written} already done" in rerun.out
    assert "skipped scene s99_broken" in rerun.err
    assert pq.read_table(out).equals(pq.read_table(table_uninterrupted[0]))
    main(args)
    assert "10 already done" in capsys.readouterr().out
    assert pq.read_table(out).equals(pq.read_table(table_uninterrupted[0]))


@pytest.fixture(scope="module")
def cluster(cache_env):
    """One 2-worker local Dask cluster (started as ``--workers 2`` starts it) for the module;
    the tests reach it by its scheduler address. Its workers share the compile cache."""
    pytest.importorskip(
        "distributed", reason="the cluster extra (jaxreasons[cluster]) is not installed"
    )
    from jaxreasons.batch._cluster import runner

    keys = (
        "JAX_COMPILATION_CACHE_DIR",
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
        "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES",
    )
    with pytest.MonkeyPatch.context() as patch:
        for key in keys:  # the worker processes inherit the environment
            patch.setenv(key, cache_env[key])
        local = runner(workers=2)
    try:
        assert local.workers == 2
        yield local.cluster.scheduler_address
    finally:
        local.close()


def test_local_cluster_gives_the_same_tables(
    collection,  # noqa: F811
    table_uninterrupted,  # noqa: F811
    in_process_inverse,
    tmp_path,
    cluster,
):
    out = tmp_path / "cluster.parquet"
    summary = batch.evaluate_collection(
        collection,
        out,
        settings=batch.Settings(WEIGHTS),
        dtype="float32",
        block_size=2,
        scheduler=cluster,
    )
    assert summary.rows == 10 and [n for n, _ in summary.failed] == ["s99_broken"]
    assert pq.read_table(out).equals(pq.read_table(table_uninterrupted[0]))
    # the map step of the pooled inverse: the same hull constraints as in this process
    here = reduce_block(list(batch.Collection(collection)), Settings(), "float32").rows
    result = batch.inverse_collection(
        collection,
        tmp_path / "inverse",
        dtype="float32",
        scheduler=cluster,
        block_size=3,
        search=SEARCH,
    )
    rows = pq.read_table(tmp_path / "inverse" / "constraints.parquet").to_pylist()
    assert rows == here
    assert result.conflicts == in_process_inverse[1].conflicts
    assert pq.read_table(tmp_path / "inverse" / "constraints.parquet").equals(
        pq.read_table(in_process_inverse[0] / "constraints.parquet")
    )


@pytest.fixture(scope="module")
def in_process_inverse(collection, tmp_path_factory):  # noqa: F811
    folder = tmp_path_factory.mktemp("inverse")
    result = batch.inverse_collection(collection, folder, dtype="float32", search=SEARCH)
    return folder, result


def test_pooled_inverse_names_the_conflicting_scenes(collection, in_process_inverse):  # noqa: F811
    folder, result = in_process_inverse
    assert [n for n, _ in result.summary.failed] == ["s99_broken"]
    assert not result.region.consistent
    # s08 and s09 are one scene with two choices: only a weight on the tie of the two explains
    # both, and float32 scores cannot tell a tie from a win there, so the pool is unresolvable
    # (never "inconsistent") and names both scenes.
    assert result.region.status == "unresolvable" and result.conflicts == ()
    unresolved = {label.split(":")[0] for label in result.region.unresolved}
    assert {"s08", "s09"} <= unresolved
    saved = json.loads((folder / "inverse.json").read_text())
    assert saved["consistent"] is False and saved["conflicts"] == []
    scenes = _scenarios(collection, np.float32)
    full = [np.asarray(jr.evaluate(s).agent_scores, np.float64) for s in scenes]
    observed = [r.observed for r in list(batch.Collection(collection))[:10]]
    single = jr.inverse.consistent_region(
        scenes=[
            jr.inverse.Scene(S, o, s.candidate_names, f"s{i:02d}")
            for i, (S, o, s) in enumerate(zip(full, observed, scenes, strict=True))
        ],
        dtype="float32",
        **SEARCH,
    )
    assert not single.consistent
    assert (single.status, single.unresolved) == (result.region.status, result.region.unresolved)


def test_format2_scenes_pad_candidates_but_not_steps(example_path):
    """The packaged real scene (format 2: 4 agents, the non-causal ``comfort`` reason) and a
    copy with two candidates fewer: one bucket, K padded, T exact; equal to ``evaluate``.

    Per-candidate scores do not depend on the other candidates, so the copy's rows are the
    full scene's rows of its candidates (one reference kernel instead of two)."""
    from jaxreasons.batch._buckets import bucket_of

    data = json.loads((example_path.parent / "real_scene.json").read_text())
    smaller = json.loads(json.dumps(data))
    for name in [n for n in smaller["candidates"] if n != smaller.get("observed")][-2:]:
        del smaller["candidates"][name]
    scenes = [jr.io.scenario_from_dict(d) for d in (data, smaller)]
    buckets = [bucket_of(s)[0] for s in scenes]
    assert buckets[0] == buckets[1]
    assert buckets[0].num_steps == scenes[0].num_steps
    assert buckets[0].num_candidates == 8
    settings = batch.Settings(radius=False)
    ref = jr.evaluate(scenes[0])
    rows = [scenes[0].candidate_names.index(n) for n in scenes[1].candidate_names]
    results = batch.evaluate_scenarios(scenes, settings)
    for r, keep in zip(results, [list(range(len(ref.scores))), rows], strict=True):
        scores = np.asarray(ref.scores)[keep]
        assert_close(r.agent_scores, np.asarray(ref.agent_scores)[keep])
        assert_close(r.weighted, np.asarray(ref.weighted)[keep])
        assert_close(r.scores, scores)
        assert r.selected == int(np.argmax(scores))
    assert results[0].selected == ref.selected
