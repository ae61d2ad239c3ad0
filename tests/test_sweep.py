import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from _helpers import assert_close, count_compiles

from jaxreasons._errors import InputError
from jaxreasons.weights import _sweep_kernels
from jaxreasons.weights._simplex import simplex_grid, simplex_grid_blocks
from jaxreasons.weights._sweep import sweep, sweep_summary
from jaxreasons.weights._ties import winner_margin

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64


def uniform_samples(seed, n, num):
    """Uniform weights on the simplex from NumPy (the JAX sampler is tested in test_simplex)."""
    return np.random.default_rng(seed).dirichlet(np.ones(n), size=num)


def reference_balance(w, w_star, variant):
    """Eq. (6), written out independently in NumPy."""
    n = w.shape[-1]
    rms = np.sqrt(np.sum((w - w_star) ** 2, axis=-1) / n)
    dev = rms / np.sqrt(np.sum(w_star**2)) if variant == "formula" else rms
    return (1 - dev) * np.min(w / w_star, axis=-1)


def reference_sweep(S, W, tie_tol, variant="formula", w_star=None):
    n = S.shape[1]
    w_star = np.full(n, 1 / n) if w_star is None else np.asarray(w_star)
    scores = reference_balance(W, w_star, variant)[:, None] * (W @ S.T)
    winner = []
    for row in scores:
        order = sorted(range(len(row)), key=lambda a: (-row[a], a))
        best, second = row[order[0]], row[order[1]]
        winner.append(-1 if best - second <= tie_tol * abs(best) else order[0])
    top = np.sort(scores, axis=1)
    return scores, np.array(winner), top[:, -1] - top[:, -2], top[:, -1]


def test_sweep_matches_numpy(dtype):
    variant = "formula" if dtype == np.float32 else "reported"
    rng = np.random.default_rng(1)
    S = rng.random((5, 3)).astype(dtype)
    W = np.asarray(simplex_grid(3, 12, dtype=dtype))
    w_star = np.array([0.2, 0.5, 0.3])
    res = sweep(S, W, balance_variant=variant, w_star=w_star, tie_tol=1e-4)
    scores, winner, margin, best = reference_sweep(
        S.astype(np.float64), W.astype(np.float64), 1e-4, variant, w_star
    )
    assert res.scores.shape == (W.shape[0], 5) and res.scores.dtype == dtype
    assert_close(res.scores, scores, dtype)
    assert_close(res.margin, margin, dtype)
    assert_close(res.best, best, dtype)
    clear = np.abs(margin - 1e-4 * best) > 1e-6  # away from the tolerance itself
    np.testing.assert_array_equal(np.asarray(res.winner)[clear], winner[clear])
    assert_close(res.balance, reference_balance(W, w_star, variant), dtype)


def test_edges_are_ties():
    S = np.random.default_rng(2).random((4, 3))
    W = np.asarray(simplex_grid(3, 10))
    res = sweep(S, W, tie_tol=0.0)
    on_edge = np.any(W == 0, axis=1)
    assert np.all(np.asarray(res.winner)[on_edge] == -1)
    assert np.all(np.asarray(res.best)[on_edge] == 0)
    assert np.all(np.asarray(res.winner)[~on_edge] >= 0)


def test_single_candidate():
    res = sweep(np.array([[0.3, 0.6, 0.9]]), np.array([[0.2, 0.3, 0.5]]))
    assert int(res.winner[0]) == 0 and np.isinf(float(res.margin[0]))


def test_chunked_equals_unchunked():
    chunk, blocks = 50, 3
    S = np.random.default_rng(3).random((6, 4))
    W = uniform_samples(0, 4, 3001)
    whole = sweep(S, W, chunk_size=8192, block_chunks=1)
    parts = sweep(S, W, chunk_size=chunk, block_chunks=blocks)
    for a, b in zip(whole, parts, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    light = sweep(S, W, chunk_size=chunk, block_chunks=blocks, keep_scores=False)
    assert light.scores is None and light.balance is None
    np.testing.assert_array_equal(np.asarray(light.winner), np.asarray(whole.winner))
    np.testing.assert_array_equal(np.asarray(light.margin), np.asarray(whole.margin))


def test_summary_streams_and_counts():
    S = np.random.default_rng(4).random((4, 3))
    res = sweep(S, simplex_grid(3, 40))
    seen = []
    summary = sweep_summary(
        S,
        simplex_grid_blocks(3, 40, block_size=97),
        chunk_size=32,
        block_chunks=2,
        progress=lambda done, total: seen.append(done),
    )
    winner = np.asarray(res.winner)
    np.testing.assert_array_equal(summary.counts, np.bincount(winner[winner >= 0], minlength=4))
    assert summary.ties == int(np.sum(winner < 0)) and summary.total == winner.size
    assert seen[-1] == winner.size and seen == sorted(seen)
    np.testing.assert_allclose(summary.fraction, summary.counts / summary.total)


def test_no_retrace_for_new_weights():
    S = np.random.default_rng(5).random((3, 3))
    W1 = uniform_samples(1, 3, 500)
    W2 = uniform_samples(2, 3, 500)
    sweep(S, W1, chunk_size=128)
    sweep_summary(S, iter([W1]), chunk_size=128)
    with count_compiles() as seen:
        r2 = sweep(S, W2, chunk_size=128)
        sweep(S * 0.5, W1, chunk_size=128)
        sweep_summary(S * 0.25, iter([W2]), chunk_size=128)
    assert seen.compiles == 0 and seen.traces == 0, seen.names
    ref = reference_sweep(S, W2, 64 * np.finfo(np.float64).eps)
    np.testing.assert_allclose(np.asarray(r2.best), ref[3], rtol=1e-12)


def test_bad_inputs():
    S = np.random.default_rng(6).random((3, 3))
    W = np.asarray(simplex_grid(3, 4))
    with pytest.raises(InputError, match="agent_scores.*finite"):
        sweep(np.where(S > 0.5, np.nan, S), W)
    with pytest.raises(InputError, match="weights.*n = 3"):
        sweep(S, np.asarray(simplex_grid(4, 3)))
    with pytest.raises(InputError, match="weights.*simplex"):
        sweep(S, W * 2)
    with pytest.raises(InputError, match="balance_variant"):
        sweep(S, W, balance_variant="other")
    with pytest.raises(InputError, match="w_star"):
        sweep(S, W, w_star=[0.5, 0.5, 0.0])
    with pytest.raises(InputError, match="tie_tol"):
        sweep(S, W, tie_tol=-1.0)
    with pytest.raises(InputError, match="chunk_size"):
        sweep(S, W, chunk_size=0)
    with pytest.raises(InputError, match="agent_scores"):
        sweep(np.ones(3), W)


SHARDED = textwrap.dedent("""
    import os, sys
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4"
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    from jaxreasons.weights._sweep import sweep, sweep_summary
    assert len(jax.devices()) == 4, jax.devices()
    S = np.random.default_rng(7).random((5, 3))
    W = np.random.default_rng(0).dirichlet(np.ones(3), size=2049)
    many = sweep(S, W, chunk_size=64, block_chunks=4)
    assert len(many.winner.sharding.device_set) == 4, many.winner.sharding
    one = sweep(S, W, chunk_size=64, block_chunks=4, devices=jax.devices()[:1])
    for a, b in zip(many, one):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    S32, W32 = S.astype(np.float32), W.astype(np.float32)
    many = sweep(S32, W32, chunk_size=64, block_chunks=4)
    one = sweep(S32, W32, devices=jax.devices()[:1])
    for a, b in zip(many, one):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    summary = sweep_summary(S32, W32, chunk_size=64, block_chunks=4)
    winner = np.asarray(one.winner)
    assert np.array_equal(summary.counts, np.bincount(winner[winner >= 0], minlength=5))
    assert summary.ties == int(np.sum(winner < 0))
    print("SHARDED-OK")
""")


def test_sharded_equals_one_device():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("XLA_FLAGS", None)
    out = subprocess.run(
        [sys.executable, "-c", SHARDED],
        capture_output=True,
        text=True,
        env=env,
        cwd=root,
        timeout=240,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert "SHARDED-OK" in out.stdout


# --- the column-wise kernel (small n and K) against the vectorised forms it replaces ---------


@pytest.mark.parametrize("variant", ["formula", "reported"])
def test_columnwise_balance_matches_aggregate(dtype, variant):
    import jax

    from jaxreasons.engine._aggregate import balance

    w_star = np.array([0.2, 0.5, 0.3])
    W = np.concatenate(
        [np.asarray(simplex_grid(3, 30, dtype=dtype)), uniform_samples(8, 3, 500).astype(dtype)]
    )
    consts = _sweep_kernels._balance_constants(w_star, variant, dtype)
    cols = jax.jit(lambda w, c: _sweep_kernels._balance_columns([w[:, i] for i in range(3)], c))
    got = np.asarray(cols(W, consts))
    want = np.asarray(balance(W, w_star.astype(dtype)[None], variant))
    eps = np.finfo(dtype).eps
    np.testing.assert_allclose(got, want, rtol=16 * eps, atol=16 * eps)
    on_edge = np.any(W == 0, axis=1)
    assert np.all(got[on_edge] == 0) and np.all(got[~on_edge] != 0)
    assert_close(got, reference_balance(W.astype(np.float64), w_star, variant), dtype)


@pytest.mark.parametrize("K", [1, 2, 5])
def test_running_comparison_matches_winner_margin(K):
    import jax.numpy as jnp

    rng = np.random.default_rng(9)
    scores = rng.integers(0, 4, size=(400, K)).astype(np.float64) / 4  # many exact ties
    scores[:50] = rng.random((50, K))
    tol = jnp.asarray(1e-12)
    want = winner_margin(jnp.asarray(scores), tol)
    got = _sweep_kernels._winner_margin_columns([jnp.asarray(scores[:, k]) for k in range(K)], tol)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    if K >= 2:
        top = np.sort(scores, axis=1)
        exact_tie = top[:, -1] == top[:, -2]
        assert np.all(np.asarray(got[0])[exact_tie] == -1)  # never "the lowest index"
        clear = ~exact_tie
        np.testing.assert_array_equal(np.asarray(got[0])[clear], np.argmax(scores, axis=1)[clear])


@pytest.mark.parametrize("num", [3001, 64, 5])
def test_single_array_path_equals_block_path(num):
    """One array on one device takes the unpadded whole-array kernel; a stream of blocks the
    padded block kernel: the same numbers, bit for bit, at aligned and unaligned lengths."""
    S = np.random.default_rng(10).random((6, 4))
    W = uniform_samples(3, 4, num)
    whole = sweep(S, W)
    streamed = sweep(S, iter([W[: num // 2], W[num // 2 :]]), chunk_size=64, block_chunks=3)
    for a, b in zip(whole, streamed, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    summary = sweep_summary(S, W)
    winner = np.asarray(whole.winner)
    np.testing.assert_array_equal(summary.counts, np.bincount(winner[winner >= 0], minlength=6))
    assert summary.ties == int(np.sum(winner < 0)) and summary.total == num


def test_vectorised_fallback_for_many_candidates(monkeypatch):
    K = _sweep_kernels.COLUMN_MAX_CANDIDATES + 1
    S = np.random.default_rng(11).random((K, 3))
    W = np.asarray(simplex_grid(3, 20))
    res = sweep(S, W, tie_tol=1e-9)
    scores, winner, margin, best = reference_sweep(S, W, 1e-9)
    assert_close(res.scores, scores)
    assert_close(res.margin, margin)
    assert_close(res.best, best)
    np.testing.assert_array_equal(np.asarray(res.winner), winner)
    monkeypatch.setattr(_sweep_kernels, "COLUMN_MAX_CANDIDATES", K)  # same sweep, column-wise
    before = _sweep_kernels._array_kernel._cache_size()
    cols = sweep(S, W, tie_tol=1e-9)
    assert _sweep_kernels._array_kernel._cache_size() == before + 1  # the column-wise kernel ran
    np.testing.assert_array_equal(np.asarray(cols.winner), np.asarray(res.winner))
    assert_close(cols.scores, res.scores)


@pytest.mark.parametrize("row", [0, 130])
def test_invalid_row_in_head_or_tail(row):
    S = np.random.default_rng(12).random((3, 3))
    W = uniform_samples(4, 3, 131)  # 128 aligned points + a 3-point tail
    W[row] = [np.nan, 0.5, 0.5]
    with pytest.raises(InputError, match="1 invalid row"):
        sweep(S, W)
    with pytest.raises(InputError, match="1 invalid row"):
        sweep_summary(S, W)


@pytest.mark.parametrize("num_points", [1326, 1327, 16384, 16385, 16386])
def test_light_sweep_equals_full_on_both_sides_of_the_kernel_switch(num_points):
    # Up to _LIGHT_AS_FULL_MAX points keep_scores=False runs the full kernel and drops the
    # scores; above it, its own kernel; an odd length adds the split. All give the same bits.
    assert 1327 <= _sweep_kernels._LIGHT_AS_FULL_MAX < 16385  # the sizes straddle the switch
    S = np.random.default_rng(11).random((5, 3))
    W = uniform_samples(1, 3, num_points)
    full = sweep(S, W)
    light = sweep(S, W, keep_scores=False)
    assert light.scores is None and light.balance is None
    for field in ("winner", "margin", "best"):
        np.testing.assert_array_equal(
            np.asarray(getattr(light, field)), np.asarray(getattr(full, field)), err_msg=field
        )
    # The winner against plain NumPy, away from near-ties.
    b = reference_balance(W, np.full(3, 1 / 3), "formula")
    scores = b[:, None] * (W.astype(np.float64) @ S.T)
    top2 = np.sort(scores, axis=1)[:, -2:]
    clear = top2[:, 1] - top2[:, 0] > 1e-5
    np.testing.assert_array_equal(np.asarray(light.winner)[clear], np.argmax(scores, axis=1)[clear])


@pytest.mark.parametrize("K", [4, 40])
def test_sweep_inside_jit_and_vmap_equals_the_host_sweep_and_masks_what_it_cannot_check(K):
    import jax
    import jax.numpy as jnp

    rng = np.random.default_rng(K)
    S = jnp.asarray(rng.uniform(size=(K, 3)))
    W = np.asarray(simplex_grid(3, 20))
    host = sweep(S, W)
    traced = jax.jit(lambda s, w: sweep(s, w))(S, jnp.asarray(W))
    assert np.array_equal(np.asarray(host.winner), np.asarray(traced.winner))
    for name in ("scores", "margin", "best", "balance"):
        want, got = np.asarray(getattr(host, name)), np.asarray(getattr(traced, name))
        if K <= _sweep_kernels.COLUMN_MAX_CANDIDATES:
            assert np.array_equal(want, got), name  # the column-wise kernel: the same bits
        else:  # XLA may compile B's division differently inside the larger program: ulps
            ulp = np.finfo(want.dtype).eps * max(1.0, float(np.max(np.asarray(host.best))))
            np.testing.assert_allclose(got, want, rtol=0, atol=4 * ulp)
    light = jax.jit(lambda s, w: sweep(s, w, keep_scores=False))(S, jnp.asarray(W))
    assert light.scores is None and light.balance is None
    assert np.array_equal(np.asarray(light.winner), np.asarray(host.winner))
    # rows off the simplex and non-finite scores cannot be refused under jit: NaN and -1
    off = W.copy()
    off[5] = [0.5, 0.6, 0.1]
    masked = jax.jit(lambda s, w: sweep(s, w))(S, jnp.asarray(off))
    assert int(masked.winner[5]) == -1 and np.isnan(float(masked.margin[5]))
    assert np.isnan(np.asarray(masked.scores[5])).all()
    keep = np.arange(len(W)) != 5
    assert np.array_equal(np.asarray(masked.winner)[keep], np.asarray(host.winner)[keep])
    nan_scores = jax.jit(lambda s, w: sweep(s, w).winner)(S.at[0, 0].set(jnp.nan), jnp.asarray(W))
    assert np.all(np.asarray(nan_scores) == -1)
    per_matrix = jax.vmap(lambda s: sweep(s, jnp.asarray(W)).winner)(jnp.stack([S, S[::-1]]))
    assert np.array_equal(np.asarray(per_matrix[0]), np.asarray(host.winner))
    assert np.array_equal(np.asarray(per_matrix[1]), np.asarray(sweep(S[::-1], W).winner))
    with pytest.raises(InputError, match="weights"):
        jax.jit(lambda s: sweep(s, W[:, :2]))(S)


def test_evaluate_under_jit_says_what_to_use_instead():
    import jax

    from jaxreasons.engine._evaluate import evaluate
    from jaxreasons.scenarios import overtaking

    scenario = overtaking("paper").scenario
    with pytest.raises(InputError, match=r"^scenario: .*cannot run inside jax\.jit"):
        jax.jit(lambda s: evaluate(s).scores)(scenario)
