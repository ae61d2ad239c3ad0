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
