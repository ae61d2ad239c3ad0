"""One winner decision: every public function, the same boundary points, one answer.

The points lie on T_a|T_b-type boundaries of random 3-agent matrices (where S_w(a) = S_w(b)),
at offsets from them that are ties in one dtype and clear winners in the other, at region
vertices and on the simplex edges. Each input kind is decided in the dtype it was given in
(docs/sensitivity.md): a NumPy float64 matrix in float64 (x64 on or off), a JAX array in its
own dtype. The answers are compared with a decision written out here in plain Python.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons.batch import Settings, evaluate_scenarios
from jaxreasons.weights import (
    rank_acceptability,
    stability_radius,
    sweep,
    sweep_summary,
    winnable,
    winner_regions,
    winners_at,
)

OFFSETS = (0.0, 1e-9, -1e-7, 1e-5, -1e-5, 1e-3)


def python_decision(S, w, dtype):
    """The rule in plain Python: S_w in exact-enough float arithmetic, the relative band of
    ``dtype`` (64 eps), a tie on the simplex edges; with the ratio margin / band (how far the
    point is from the band's edge, where round-off of the dtype could decide)."""
    band = 64 * float(np.finfo(dtype).eps)
    rows = [[float(x) for x in row] for row in np.asarray(S, dtype)]
    ws = [float(x) for x in np.asarray(w, dtype)]
    sw = [sum(a * b for a, b in zip(row, ws, strict=True)) for row in rows]
    order = sorted(range(len(sw)), key=lambda k: -sw[k])
    best, second = sw[order[0]], sw[order[1]]
    ratio = (best - second) / (band * abs(best)) if best != 0 else 0.0
    if min(ws) <= 0 or best - second <= band * abs(best):
        return -1, ratio
    return order[0], ratio


def boundary_points(S, rng):
    """Points on and beside the tie lines of every pair, the region vertices, edge points."""
    K, n = S.shape
    pts = []
    for a in range(K):
        for b in range(a + 1, K):
            d = S[a] - S[b]
            g = d - d.mean()  # moves along the simplex plane, across the tie line
            if np.linalg.norm(g) < 1e-6:
                continue
            g = g / np.linalg.norm(g)
            for _ in range(8):
                w0 = rng.dirichlet(np.ones(n))
                w = w0 - (d @ w0) / (d @ g) * g  # on the tie line d . w = 0
                if np.min(w) <= 0.01:
                    continue
                pts.extend(w + t * g for t in OFFSETS)
    for r in winner_regions(S):
        pts.extend(r.vertices)
    pts.append(np.array([0.0, 0.5, 0.5]))
    pts.append(np.array([0.0, 0.0, 1.0]))
    W = np.clip(np.array(pts), 0.0, None)
    return W / W.sum(axis=1, keepdims=True)


def matrices():
    rng = np.random.default_rng(27)
    return [(0.3 + 0.7 * rng.random((4, 3)), rng) for _ in range(2)]


def answers(S_in, W):
    """The winner named by every public function at each point of ``W``."""
    got = {
        "sweep": np.asarray(sweep(S_in, W).winner),
        "sweep light": np.asarray(sweep(S_in, W, keep_scores=False).winner),
        "sweep blocks": np.asarray(sweep(S_in, iter([W[:7], W[7:]]), chunk_size=4).winner),
        "stability_radius": np.asarray(stability_radius(S_in, W).winner),
        "winners_at": winners_at(S_in, W),
    }
    ranked = []
    for w in W[:24]:
        acc = rank_acceptability(S_in, w[None])
        first = acc.rank[:, 0]
        ranked.append(int(np.argmax(first)) if first.max() > 0 else -1)
    got["rank_acceptability"] = np.array(ranked)
    counts = [sweep_summary(S_in, w[None]).counts for w in W[:6]]
    got["sweep_summary"] = np.array([int(np.argmax(c)) if c.max() > 0 else -1 for c in counts])
    return got


def check_one_answer(S_in, dtype):
    S = np.asarray(S_in, np.float64)
    W = np.asarray(boundary_points(S, np.random.default_rng(1)))
    ref = [python_decision(S, w, dtype) for w in W]
    want = np.array([r[0] for r in ref])
    clear = np.array([r[1] < 0.25 or r[1] > 4 for r in ref])  # away from the band's edge
    assert np.sum(want[clear] == -1) > 8 and np.sum(want[clear] >= 0) > 8
    able = winnable(S_in)
    for name, got in answers(S_in, W).items():
        m = clear[: got.shape[0]]
        np.testing.assert_array_equal(got[m], want[: got.shape[0]][m], err_msg=name)
        # at the band's edge the functions still agree with each other (one decision)
        np.testing.assert_array_equal(got, winners_at(S_in, W)[: got.shape[0]], err_msg=name)
    assert np.all(able[want[want >= 0]])
    return want


def test_one_answer_x64_off():
    """x64 off: a NumPy float64 matrix is decided in float64, a JAX array in float32."""
    split = 0
    for S, _ in matrices():
        a = check_one_answer(S, np.float64)
        b = check_one_answer(jnp.asarray(S), np.float32)
        c = check_one_answer(S.astype(np.float32), np.float32)
        np.testing.assert_array_equal(b, c)
        split += int(np.sum((a >= 0) & (b == -1)))
    assert split > 5  # ties in float32's band, clear winners in float64's


@pytest.mark.x64
def test_one_answer_x64_on():
    for S, _ in matrices():
        a = check_one_answer(S, np.float64)
        b = check_one_answer(jnp.asarray(S), np.float64)
        np.testing.assert_array_equal(a, b)
        check_one_answer(jnp.asarray(S, jnp.float32), np.float32)


@pytest.fixture(scope="module")
def scene(example_path):
    return jr.load_scenario(example_path)


def test_scene_functions_give_one_answer(scene):
    """evaluate (its tie flag and selection), batch and sweep_scenario on the example scene's
    boundaries, against the decision in plain Python on its agent scores."""
    S = jr.agent_scores(scene)
    S64 = np.asarray(S, np.float64)
    dtype = np.asarray(S).dtype
    rng = np.random.default_rng(2)
    W = np.vstack([boundary_points(S64, rng)[:18], rng.dirichlet(np.ones(3), 6)])
    ref = [python_decision(np.asarray(S), w, dtype) for w in W]
    want = np.array([r[0] for r in ref])
    clear = np.array([r[1] < 0.25 or r[1] > 4 for r in ref])
    swept = np.asarray(jr.sweep_scenario(scene, W.astype(dtype)).winner)
    np.testing.assert_array_equal(swept, np.asarray(sweep(S, W.astype(dtype)).winner))
    np.testing.assert_array_equal(swept[clear], want[clear])
    results = evaluate_scenarios(
        [scene] * len(W), Settings(weights=None, radius=False)
    )  # the scene's own weights: one row
    assert results[0].tie == jr.evaluate(scene).tie
    for w, got, ok in zip(W, swept, clear, strict=True):
        ev = jr.evaluate(scene, w.astype(dtype))
        (row,) = evaluate_scenarios([scene], Settings(weights=tuple(map(float, w)), radius=False))
        assert ev.tie == (got == -1) and row.tie == ev.tie
        if got >= 0:
            assert ev.selected == got and row.selected == got
    assert np.sum(want[clear] == -1) > 3 and np.sum(want[clear] >= 0) > 3


def test_numpy_twin_matches_the_decision(dtype):
    """decide_np (the NumPy twin) and decide (JAX, through decide_at) name the same winners,
    and both match the plain-Python rule away from the band's edge."""
    from jaxreasons.weights._ties import decide_at, decide_np

    (S, _), *_ = matrices()
    S = S.astype(dtype)
    W = boundary_points(S.astype(np.float64), np.random.default_rng(3)).astype(dtype)
    ref = [python_decision(S, w, dtype) for w in W]
    clear = np.array([r[1] < 0.25 or r[1] > 4 for r in ref])
    want = np.array([r[0] for r in ref])
    np.testing.assert_array_equal(decide_np(S, W)[clear], want[clear])
    np.testing.assert_array_equal(decide_at(S, W)[clear], want[clear])
