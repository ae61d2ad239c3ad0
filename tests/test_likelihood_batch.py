"""``batch inverse --likelihood``: the map-reduce Newton fit over blocks equals the one-call
fit, in this process and on a 2-worker Dask cluster, and resumes."""

from __future__ import annotations

import json

import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons import batch, inverse
from jaxreasons.batch._cluster import InProcess
from jaxreasons.batch._likelihood import designs_of, fit_blocks
from jaxreasons.cli import main
from tests.test_batch import collection  # noqa: F401
from tests.test_likelihood import numpy_newton, planted

pq = pytest.importorskip("pyarrow.parquet")


@pytest.fixture(scope="module")
def blocks():
    x, obs = planted(11, 60, 7, [0.5, 0.3, 0.2], 9.0)
    rows = [
        {
            "index": i,
            "scene": f"s{i}",
            "agent_names": ["a", "b", "c"],
            "scores": s.tolist(),
            "observed_index": int(o),
        }
        for i, (s, o) in enumerate(zip(x, obs))
    ]
    return x, obs, rows


def test_block_sums_equal_the_one_call_fit(blocks):
    x, obs, rows = blocks
    u_ref, _ = numpy_newton(x, obs)
    fits = []
    for size in (7, 60):  # 9 blocks, or one
        designs, agents, names = designs_of(list(reversed(rows)), size)
        assert names == tuple(f"s{i}" for i in range(60))
        cf, sums = fit_blocks(designs, agents, InProcess())
        fits.append(cf)
        np.testing.assert_allclose(cf.u, u_ref, atol=1e-6)
    np.testing.assert_allclose(fits[0].u, fits[1].u, rtol=1e-9)
    np.testing.assert_allclose(fits[0].covariance_w, fits[1].covariance_w, rtol=1e-9, atol=1e-15)
    one = inverse.max_likelihood(
        scenes=[inverse.Scene(s, int(o)) for s, o in zip(x, obs)], include_balance=False
    )
    np.testing.assert_allclose(fits[0].weight, one.weight, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_cluster_equals_in_process(blocks):
    pytest.importorskip("distributed")
    from jaxreasons.batch._cluster import runner

    x, obs, rows = blocks
    designs, agents, _ = designs_of(rows, 7)
    here, _ = fit_blocks(designs, agents, InProcess())
    pool = runner(workers=2)
    try:
        there, sums = fit_blocks(designs, agents, pool)
    finally:
        pool.close()
    assert sums.cluster and sums.calls >= 2
    np.testing.assert_allclose(there.u, here.u, rtol=1e-9, atol=0)
    assert abs(there.result.log_likelihood - here.result.log_likelihood) < 1e-9


def test_batch_likelihood_collection_and_resume(collection, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "fit"
    args = ["batch", "inverse", str(collection), "--likelihood", "--out", str(out)]
    assert main(args + ["--block-size", "3"]) == 1  # the broken scene is skipped
    text = capsys.readouterr().out
    assert "max likelihood:" in text and "95% intervals" in text
    data = json.loads((out / "likelihood.json").read_text())
    table = pq.read_table(out / "scores.parquet").to_pylist()
    assert data["scenes"] == len(table) == 10
    # the pooled fit is the block fit of the stored score matrices; these scenes are nearly
    # separable (beta ~ 1e3, the weight barely determined), so the one-call fit, which adds
    # in another order, agrees in log-likelihood
    designs, agents, _ = designs_of(table, 3)
    cf, _ = fit_blocks(designs, agents, InProcess())
    np.testing.assert_allclose(data["weight"], cf.weight, rtol=1e-12)
    scenes = [inverse.Scene(np.asarray(r["scores"]), r["observed_index"]) for r in table]
    one = inverse.max_likelihood(scenes=scenes, include_balance=False)
    assert abs(data["log_likelihood"] - one.log_likelihood) < 1e-9
    assert main(args + ["--block-size", "3"]) == 1  # resumed: nothing scored again
    assert "10 already done" in capsys.readouterr().out
    assert json.loads((out / "likelihood.json").read_text())["weight"] == data["weight"]
    res = batch.likelihood_collection(collection, out)
    assert isinstance(res, batch.PooledLikelihood) and res.summary.already == 10
    with pytest.raises(jr.InputError, match="level"):
        batch.likelihood_collection(collection, out, level=2.0)
