import numpy as np
import pytest

from jaxreasons._errors import InputError
from jaxreasons.weights._hull import prune, winnable


def mc_winners(S, num, seed):
    """Candidates that are the clear arg max at some of ``num`` uniform weights (NumPy)."""
    W = np.random.default_rng(seed).dirichlet(np.ones(S.shape[1]), size=num)
    sw = W @ S.T
    top = np.sort(sw, axis=1)
    clear = top[:, -1] - top[:, -2] > 1e-9
    return set(np.argmax(sw, axis=1)[clear].tolist())


def max_margin_lp_free(S, a, num=4000, seed=0):
    """Largest margin of ``a`` over random weights (a lower bound of its true best margin)."""
    W = np.random.default_rng(seed).dirichlet(np.ones(S.shape[1]), size=num)
    d = S[a] - np.delete(S, a, axis=0)
    return np.max(np.min(W @ d.T, axis=1))


@pytest.mark.parametrize("K,n", [(30, 3), (200, 3), (60, 5), (40, 8)])
def test_every_sampled_winner_is_winnable_and_kept(K, n):
    rng = np.random.default_rng(K + n)
    S = rng.random((K, n))
    win = winnable(S)
    kept, reduced = prune(S)
    seen = mc_winners(S, 50000, K)
    assert seen <= set(np.nonzero(win)[0].tolist())
    assert set(np.nonzero(win)[0].tolist()) <= set(kept.tolist())
    np.testing.assert_array_equal(reduced, S[kept])
    # a winnable candidate has a weight with a positive margin; the others have none
    for a in range(K):
        if not win[a]:
            assert max_margin_lp_free(S, a) <= 1e-9


@pytest.mark.parametrize("delta", [1e-3, 1e-6, 1e-9])
def test_planted_sliver_winners_and_near_ties(delta):
    rng = np.random.default_rng(int(-np.log10(delta)))
    n = 4
    S = rng.random((80, n))
    w0 = rng.dirichlet(np.ones(n))
    best = np.max(S @ w0)
    # a candidate that beats everyone at w0 by delta only: a tiny region around w0
    planted = S[np.argmax(S @ w0)] + delta * w0 / (w0 @ w0)
    assert planted @ w0 == pytest.approx(best + delta, rel=1e-12)
    # a near-tie that is just under the hull at w0: never wins
    under = S[np.argmax(S @ w0)] - delta * np.ones(n)
    S2 = np.vstack([S, planted, under])
    win = winnable(S2)
    kept, _ = prune(S2)
    assert win[80] and 80 in kept
    assert not win[81]
    # the planted candidate wins at w0 against all the others
    assert np.min((S2[80] - np.delete(S2, 80, axis=0)) @ w0) > 0


def test_dominated_hull_interior_and_duplicates():
    S = np.array(
        [
            [0.9, 0.1, 0.2],
            [0.1, 0.9, 0.3],
            [0.2, 0.2, 0.9],
            [0.1, 0.1, 0.1],  # dominated
            [0.4, 0.4, 0.46],  # inside the hull of the first three (from below)
            [0.1, 0.9, 0.3],
        ]
    )  # identical to row 1
    win = winnable(S)
    np.testing.assert_array_equal(win, [True, False, True, False, False, False])
    kept, reduced = prune(S)
    # one representative (the lowest index) of the identical pair is kept
    assert 0 in kept and 1 in kept and 2 in kept and 5 not in kept and 3 not in kept
    np.testing.assert_array_equal(reduced, S[kept])


def test_independent_of_candidate_order():
    rng = np.random.default_rng(7)
    S = rng.random((120, 4))
    perm = rng.permutation(120)
    np.testing.assert_array_equal(winnable(S)[perm], winnable(S[perm]))


def test_single_candidate_and_bad_input():
    assert winnable(np.array([[0.2, 0.3]])).tolist() == [True]
    with pytest.raises(InputError, match="agent_scores"):
        winnable(np.array([[np.nan, 0.1], [0.2, 0.3]]))
    with pytest.raises(InputError, match="tol"):
        winnable(np.eye(3), tol=-1.0)


def lp_oracle(S, a):
    """Slow oracle: the largest margin of ``a`` against every other row (one linprog, float64)."""
    from scipy.optimize import linprog

    S = np.asarray(S, np.float64)
    K, n = S.shape
    rivals = np.delete(S, a, axis=0)
    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=np.hstack([rivals - S[a], np.ones((K - 1, 1))]),
        b_ub=np.zeros(K - 1),
        A_eq=np.r_[np.ones(n), 0.0][None],
        b_eq=[1.0],
        bounds=[(0, None)] * n + [(None, None)],
        method="highs-ipm",
    )
    assert res.status == 0
    return -res.fun


def lattice_winners(S, divisions):
    """Candidates that are the clear arg max (gap above 1e-9) at some point of a dense interior
    lattice of the simplex (NumPy, n = 3)."""
    i, j = np.meshgrid(np.arange(1, divisions), np.arange(1, divisions), indexing="ij")
    keep = i + j < divisions
    W = np.stack([i[keep], j[keep], divisions - i[keep] - j[keep]], axis=1) / divisions
    sw = W @ np.asarray(S, np.float64).T
    top = np.sort(sw, axis=1)
    clear = top[:, -1] - top[:, -2] > 1e-9
    return set(np.argmax(sw, axis=1)[clear].tolist())


def front(rng, k, n):
    """Rows near a concave front (the shape of a planner's candidates)."""
    d = np.abs(rng.normal(size=(k, n))) + 0.05
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * (0.95 - np.abs(rng.normal(0.0, 0.02, (k, 1))))


def planted(rng, k, n, delta):
    """A front with a sliver winner (beats all by ``delta`` at one weight), a row just under the
    hull there (by ``delta``), and a near-copy of a winner lowered by ``delta`` in one agent."""
    S = front(rng, k, n)
    w0 = rng.dirichlet(np.ones(n))
    top = S[np.argmax(S @ w0)]
    sliver = top + delta * w0 / (w0 @ w0)
    # under the hull: a convex combination of two rows, lowered a little
    a, b = rng.choice(k, 2, replace=False)
    under = 0.5 * (S[a] + S[b]) - delta
    copy = top.copy()
    copy[0] -= delta
    return np.vstack([S, sliver, under, copy])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("n,delta", [(3, 1e-4), (3, 1e-7), (5, 1e-4), (8, 1e-6)])
def test_prune_and_winnable_against_the_lp_oracle(n, delta, dtype):
    rng = np.random.default_rng(100 * n + int(-np.log10(delta)))
    S = planted(rng, 60, n, delta).astype(dtype)
    oracle = np.array([lp_oracle(S, a) for a in range(len(S))])
    scale = float(np.max(np.abs(S.astype(np.float64))))
    for order in (np.arange(len(S)), np.arange(len(S))[::-1]):
        win = winnable(S[order])
        kept, _ = prune(S[order])
        kept_user = set(order[kept].tolist())
        m = oracle[order] / scale
        # never drops a candidate that wins somewhere
        assert set(order[m > 1e-9].tolist()) <= kept_user
        # winnable is the oracle's answer, a margin above the dtype's tie band (the one
        # decision: a smaller margin is a tie at every weight), wherever the LP's accuracy
        # decides it
        band = 64 * float(np.finfo(dtype).eps)
        clear = (np.abs(m) > 1e-8) & (np.abs(m - band) > 1e-8)
        np.testing.assert_array_equal(win[clear], m[clear] > band)
        # the planted sliver wins unless its margin is inside float32's band; the row under
        # the hull never does
        sliver = win[np.flatnonzero(order == 60)[0]]
        assert sliver == (delta > band)
        assert not win[np.flatnonzero(order == 61)[0]]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_n3_planner_step_against_dense_lattice(dtype):
    rng = np.random.default_rng(3)
    S = front(rng, 300, 3).astype(dtype)
    seen = lattice_winners(S, 600)
    win = winnable(S)
    kept, _ = prune(S)
    assert seen <= set(np.flatnonzero(win).tolist())
    assert set(np.flatnonzero(win).tolist()) <= set(kept.tolist())
    perm = rng.permutation(len(S))
    np.testing.assert_array_equal(winnable(S[perm]), win[perm])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_dominated_edge_tie_is_never_winnable_in_either_order(dtype):
    # A ties B only at the vertex w = (0, 1, 0), where B = 0 and every score is 0
    A, B = [0.84, 1.0, 0.83], [1.0, 1.0, 1.0]
    for rows, a in (([A, B], 0), ([B, A], 1)):
        S = np.array(rows, dtype)
        assert not winnable(S)[a]
        kept, _ = prune(S)
        assert a not in kept
    # the same pair among more candidates, on the hull's side
    S = np.array([A, B, [1.2, 0.1, 0.1], [0.1, 0.1, 1.3]], dtype)
    np.testing.assert_array_equal(winnable(S), [False, True, True, True])


def test_candidate_margin_against_the_oracle():
    from jaxreasons.weights._hull import candidate_margin

    rng = np.random.default_rng(11)
    for n in (3, 4, 7):
        S = planted(rng, 40, n, 1e-5)
        scale = float(np.max(np.abs(S)))
        for a in (0, 5, 40, 41, 42):
            assert candidate_margin(S, a) == pytest.approx(lp_oracle(S, a) / scale, abs=1e-9)
    # an identical row ties everywhere: margin 0
    S = np.array([[0.2, 0.5, 0.3], [0.2, 0.5, 0.3], [0.1, 0.1, 0.9]])
    assert candidate_margin(S, 0) == pytest.approx(0.0, abs=1e-12)
