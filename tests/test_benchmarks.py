"""The benchmark harness cannot rot: its baselines agree with the engine, and ``--quick`` writes
every section. No timing is asserted (the machine is shared)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

# benchmarks/ beside tests/: the checkout, or the sdist's copy that .ci/run tests the wheel from
# (that copy has no jaxreasons/, so the installed package is the one imported).
ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

jax = pytest.importorskip("jax")
import jax.numpy as jnp  # noqa: E402

from benchmarks import _baselines as base  # noqa: E402
from benchmarks import _harness as harness  # noqa: E402
from benchmarks import workloads as wl  # noqa: E402
from benchmarks.workloads import _common  # noqa: E402


@pytest.fixture(scope="module")
def small_scenario():
    config = wl.Config.small("float64")
    return wl.synthetic_scenario(7, 60, config, seed=5)


@pytest.mark.x64
def test_python_and_numpy_reasons_match_engine(small_scenario):
    from jaxreasons.engine._kernels import agent_scores, per_step_values

    arrays = base.scenario_arrays(small_scenario)
    engine_steps = np.asarray(jax.jit(per_step_values)(small_scenario))
    numpy_steps = base.numpy_per_step(arrays, np.float64)
    np.testing.assert_allclose(numpy_steps, engine_steps, rtol=0, atol=1e-12)
    engine = np.asarray(agent_scores(small_scenario))
    scene = base.PythonScene(arrays)
    python = np.array([base.python_candidate_values(scene, k) for k in range(engine.shape[0])])
    np.testing.assert_allclose(python, engine, rtol=0, atol=1e-12)
    # The synthetic candidates exercise every branch: lane crossings, close following with
    # counters past their thresholds, and free driving.
    assert (numpy_steps[:, 0] < 1).any() and (numpy_steps[:, 0] == 1).any()
    assert (numpy_steps[:, 1] < 1).any() and (numpy_steps[:, 2] < 1).any()


@pytest.mark.x64
def test_python_signed_lateral_distance_on_a_bent_divider():
    from jaxreasons.engine._geometry import signed_lateral_distance

    divider = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 5.0], [30.0, 5.0]])
    rng = np.random.default_rng(0)
    points = rng.uniform([-10.0, -8.0], [40.0, 12.0], size=(300, 2))
    engine = np.asarray(signed_lateral_distance(jnp.asarray(points), jnp.asarray(divider)))
    python = [base._py_signed_lateral(px, py, [tuple(v) for v in divider]) for px, py in points]
    numpy = base.numpy_signed_lateral(points[:, 0], points[:, 1], divider)
    np.testing.assert_allclose(python, engine, rtol=0, atol=1e-10)
    np.testing.assert_allclose(numpy, engine, rtol=0, atol=1e-10)


@pytest.mark.x64
def test_numpy_and_python_sweeps_match_engine():
    from jaxreasons.weights._simplex import dirichlet_samples
    from jaxreasons.weights._sweep import sweep

    rng = np.random.default_rng(1)
    for n in (3, 5):
        S = rng.uniform(0.2, 1.0, size=(6, n))
        w = np.asarray(dirichlet_samples(2, n, 500, dtype=jnp.float64))
        engine = sweep(jnp.asarray(S), jnp.asarray(w))
        scores, winner, margin, best = base.numpy_sweep(S, w)
        np.testing.assert_allclose(scores, np.asarray(engine.scores), rtol=0, atol=1e-12)
        np.testing.assert_allclose(margin, np.asarray(engine.margin), rtol=0, atol=1e-12)
        np.testing.assert_allclose(best, np.asarray(engine.best), rtol=0, atol=1e-12)
        clear = np.asarray(engine.winner) >= 0
        np.testing.assert_array_equal(winner[clear], np.asarray(engine.winner)[clear])
        py_scores, py_winner = base.python_sweep_matrix(S.tolist(), w[:50].tolist())
        np.testing.assert_allclose(py_scores, np.asarray(engine.scores)[:50], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(py_winner, winner[:50])


@pytest.mark.x64
def test_authors_loop_matches_engine_end_to_end(small_scenario):
    from jaxreasons.engine._kernels import agent_scores
    from jaxreasons.weights._simplex import simplex_grid
    from jaxreasons.weights._sweep import sweep

    grid = simplex_grid(3, 6, dtype=jnp.float64)
    engine = sweep(agent_scores(small_scenario), grid)
    scene = base.PythonScene(base.scenario_arrays(small_scenario))
    scores, _ = base.python_sweep(scene, np.asarray(grid).tolist())
    np.testing.assert_allclose(scores, np.asarray(engine.scores), rtol=0, atol=1e-12)
    assert base.python_balance([0.2, 0.6, 0.2]) == pytest.approx(0.40404, abs=1e-5)
    assert base.python_balance([0.2, 0.6, 0.2], reported=True) == pytest.approx(0.487, abs=1e-3)


@pytest.mark.x64
def test_numba_baselines_match_numpy(small_scenario):
    pytest.importorskip("numba")
    from benchmarks import _numba_baselines as nb

    assert nb.missing() is None
    arrays = base.scenario_arrays(small_scenario)
    numpy_values = base.numpy_agent_scores(arrays, np.float64)
    inputs = nb.reason_inputs(arrays, np.float64)
    rng = np.random.default_rng(4)
    for parallel in (False, True):
        values = nb.numba_agent_scores(inputs, parallel)
        np.testing.assert_allclose(values, numpy_values, rtol=0, atol=1e-12)
        for n in (3, 5):
            S = rng.uniform(0.2, 1.0, size=(6, n))
            w = rng.dirichlet(np.ones(n), size=400)
            # A copy of the most frequent winner as the last row: an exact tie at its points.
            top = int(np.bincount(base.numpy_sweep(S, w)[1]).argmax())
            S = np.vstack([S, S[top]])
            scores, winner, margin, best, b = nb.numba_sweep(S, w, parallel)
            np_scores, np_winner, np_margin, np_best = base.numpy_sweep(S, w)
            np.testing.assert_allclose(scores, np_scores, rtol=0, atol=1e-12)
            np.testing.assert_allclose(margin, np_margin, rtol=0, atol=1e-12)
            np.testing.assert_allclose(best, np_best, rtol=0, atol=1e-12)
            np.testing.assert_allclose(b, base.numpy_balance(w), rtol=0, atol=1e-12)
            clear = np_margin > 1e-9
            np.testing.assert_array_equal(winner[clear], np_winner[clear])
            # The loop sums equal rows identically, so the lower index wins the tie.
            assert (winner == top).any() and not (winner == S.shape[0] - 1).any()


@pytest.mark.x64
def test_numpy_lattice_blocks_match_simplex_grid_blocks():
    from jaxreasons.weights._simplex import simplex_grid_blocks

    ours = np.concatenate(list(base.numpy_lattice_blocks(37, 100)))
    engine = np.concatenate(list(simplex_grid_blocks(3, 37, block_size=100)))
    np.testing.assert_array_equal(ours, engine)
    assert all(b.shape[0] == 100 for b in list(base.numpy_lattice_blocks(37, 100))[:-1])


def test_agreement_checks_fail_loudly():
    with pytest.raises(AssertionError, match="disagrees"):
        _common.assert_close("x", np.zeros(3), np.array([0.0, 1e-3, 0.0]), 1e-5)
    with pytest.raises(AssertionError, match="winners differ"):
        _common.assert_winners("x", np.array([0, 1]), np.array([0.5, 0.5]), np.array([0, 2]))
    # Ties (-1) and round-off margins are not compared.
    assert (
        _common.assert_winners("x", np.array([-1, 1]), np.array([0.0, 1e-6]), np.array([0, 2])) == 0
    )


def test_timers_and_formatting():
    calls = []
    steady, median, count = harness.repeat_timer(lambda: calls.append(1), repeat=4, warmup=2)
    assert len(calls) == 6 and count == 4 and 0 <= steady <= median
    t = harness.time_python(lambda: None, repeat=2, scale=10.0)
    assert t.extrapolated_from == pytest.approx(0.1)
    seen = []
    jt = harness.time_jax(lambda x: x * 2, jnp.arange(3.0), repeat=2, check=seen.append)
    assert jt.compile is not None and jt.compile > 0
    np.testing.assert_array_equal(np.asarray(seen[0]), [0.0, 2.0, 4.0])
    assert harness.fmt_time(0.0009996) == "1 ms"
    assert harness.fmt_time(2.5e-5) == "25 µs"
    assert harness.fmt_count(10**6) == "1e6" and harness.fmt_count(1326) == "1,326"
    info = harness.machine_info()
    assert {"CPU", "RAM", "python", "jax", "jaxlib", "numpy"} <= set(info)


@pytest.mark.slow
def test_quick_run_writes_every_section(tmp_path):
    from benchmarks.__main__ import main

    out = tmp_path / "RESULTS.md"
    assert main(["--quick", "--out", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    for title in (
        "## Machine",
        "## Ceilings measured in this run",
        "## Targets",
        "## Summary",
        "## Paper sweep",
        "## Dense weight maps",
        "## Planner scale",
        "## Number of agents",
        "## Inverse queries",
        "## Streaming W = 1e8",
        "## Cold start of the main-job command",
        "## A planner's cycle",
        "## Batch evaluation from a packed collection",
        "Sweep profile",
        "Kernel profile",
    ):
        assert title in text, title
    assert "Quick mode" in text
    for goal in (
        "1e4x faster than the authors",
        "1e6-point map",
        "within 1.5 GB",
        "< 30 s cold",
        "3x the NumPy baseline",
    ):
        assert goal in text, goal
    # Every workload reports ratios to both baselines where both exist.
    summary = text.split("## Summary", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in summary.splitlines() if line.startswith("| ")][2:]
    assert len(rows) >= 7
    with_baseline = [
        row
        for row in rows
        if "cold start" not in row and [c.strip() for c in row.split("|")][4:7:2] != ["-", "-"]
    ]
    assert all(re.search(r"\d(\.\d+)?(e\d+)?x", row) for row in with_baseline)
    assert (tmp_path / "scaling.png").stat().st_size > 1000


def test_bench_command_finds_the_checkout_or_says_where(tmp_path, monkeypatch, capsys):
    import argparse

    from jaxreasons.cli import _bench as _cli_bench

    # As from an installed wheel: nothing above the package is a checkout.
    fake = tmp_path / "site-packages" / "jaxreasons" / "cli" / "_bench.py"
    monkeypatch.setattr(_cli_bench, "__file__", str(fake))
    checkout = tmp_path / "checkout"
    (checkout / "benchmarks").mkdir(parents=True)
    (checkout / "benchmarks" / "__main__.py").write_text("", encoding="utf-8")
    (checkout / "jaxreasons").mkdir()
    (checkout / "docs").mkdir()
    assert _cli_bench.find_checkout(checkout / "docs") == checkout.resolve()
    assert _cli_bench.find_checkout(tmp_path) is None
    monkeypatch.chdir(tmp_path)
    args = argparse.Namespace(quick=True, out=None, dtype=None, only=None)
    assert _cli_bench.run(args) == 2
    err = capsys.readouterr().err
    assert "no source checkout found" in err and "python -m benchmarks" in err
