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


def _run_cli(args, env=None, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", "jaxreasons.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        **kwargs,
    )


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
    rerun = _run_cli(args, env=cache_env, timeout=300)
    assert rerun.returncode == 1, rerun.stderr
    assert f"{written} already done" in rerun.stdout
    assert "skipped scene s99_broken" in rerun.stderr
    assert pq.read_table(out).equals(pq.read_table(table_uninterrupted[0]))
    again = _run_cli(args, env=cache_env, timeout=300)
    assert "10 already done" in again.stdout
    assert pq.read_table(out).equals(pq.read_table(table_uninterrupted[0]))


def test_local_cluster_gives_the_same_tables(
    collection,  # noqa: F811
    table_uninterrupted,  # noqa: F811
    in_process_inverse,
    tmp_path,
    cache_env,
    monkeypatch,
):
    pytest.importorskip(
        "distributed", reason="the cluster extra (jaxreasons[cluster]) is not installed"
    )
    # the workers inherit the environment: one compile cache for both clusters
    for key in (
        "JAX_COMPILATION_CACHE_DIR",
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
        "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES",
    ):
        monkeypatch.setenv(key, cache_env[key])
    out = tmp_path / "cluster.parquet"
    summary = batch.evaluate_collection(
        collection, out, settings=batch.Settings(WEIGHTS), dtype="float32", block_size=2, workers=2
    )
    assert summary.rows == 10 and [n for n, _ in summary.failed] == ["s99_broken"]
    assert pq.read_table(out).equals(pq.read_table(table_uninterrupted[0]))
    # the map step of the pooled inverse: the same hull constraints as in this process
    here = reduce_block(list(batch.Collection(collection)), Settings(), "float32").rows
    result = batch.inverse_collection(
        collection, tmp_path / "inverse", dtype="float32", workers=2, block_size=3, search=SEARCH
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
    assert "s09" in result.conflicts and len(result.conflicts) >= 2
    saved = json.loads((folder / "inverse.json").read_text())
    assert saved["consistent"] is False and saved["conflicts"] == list(result.conflicts)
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
    assert single.inconsistency.conflicts == result.region.inconsistency.conflicts


def test_format2_scenes_pad_candidates_but_not_steps(example_path):
    """The packaged real scene (format 2: 4 agents, the non-causal ``comfort`` reason) and a
    copy with two candidates fewer: one bucket, K padded, T exact; equal to ``evaluate``."""
    from jaxreasons.batch._buckets import bucket_of

    data = json.loads((example_path.parent / "real_scene.json").read_text())
    smaller = json.loads(json.dumps(data))
    for name in list(smaller["candidates"])[-2:]:
        if name != smaller.get("observed"):
            del smaller["candidates"][name]
    scenes = [jr.io.scenario_from_dict(d) for d in (data, smaller)]
    buckets = [bucket_of(s)[0] for s in scenes]
    assert buckets[0] == buckets[1]
    assert buckets[0].num_steps == scenes[0].num_steps
    assert buckets[0].num_candidates == 8
    settings = batch.Settings(radius=False)
    for s, r in zip(scenes, batch.evaluate_scenarios(scenes, settings), strict=True):
        ref = jr.evaluate(s)
        assert_close(r.agent_scores, ref.agent_scores)
        assert_close(r.scores, ref.scores)
        assert r.selected == ref.selected
