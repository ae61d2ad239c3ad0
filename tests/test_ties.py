"""The one tie rule: one answer from every public function at every weight point."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxreasons.weights import (
    rank_acceptability,
    stability_radius,
    sweep,
    tie_tolerance,
    winner_margin,
    winner_margin_np,
    winner_regions,
    winners_at,
)


def loop_rule(row, tol):
    """The rule written out for one row: NaN is -inf, a relative band, exact ties are -1."""
    vals = [(-np.inf if np.isnan(x) else float(x)) for x in row]
    if len(vals) == 1:
        return 0
    order = sorted(range(len(vals)), key=lambda a: -vals[a])
    best, second = vals[order[0]], vals[order[1]]
    if best == -np.inf or best - second <= tol * abs(best):
        return -1
    return order[0]


def test_tolerance_values():
    assert tie_tolerance(np.float32) == 64 * float(np.finfo(np.float32).eps)
    assert tie_tolerance(np.float64) == 64 * float(np.finfo(np.float64).eps)


def test_winner_margin_jax_and_numpy_follow_the_rule(dtype):
    rng = np.random.default_rng(0)
    scores = (rng.integers(0, 5, size=(600, 4)) / 4).astype(dtype)  # many exact ties
    scores[:100] = rng.random((100, 4))
    scores[100:150, 2] = np.nan
    scores[150:160] = np.nan  # all NaN
    scores[160:200] = 0.0  # B = 0: every score 0
    near = rng.random((50, 4)).astype(dtype)
    near[:, 1] = near[:, 0] * (1 - 8 * np.finfo(dtype).eps)  # within the band of each other
    near[:, 2:] = near[:, :1] * 0.5
    scores[200:250] = near
    tol = tie_tolerance(dtype)
    want = np.array([loop_rule(r, tol) for r in scores.astype(np.float64)])
    got = jax.jit(winner_margin)(jnp.asarray(scores))
    got_np = winner_margin_np(scores)
    assert got[0].dtype == jnp.int32 and got[1].dtype == dtype
    np.testing.assert_array_equal(np.asarray(got[0]), want)
    np.testing.assert_array_equal(got_np[0], want)
    assert np.all(want[150:250] == -1)
    assert np.all(np.asarray(got[1])[150:160] == 0) and np.all(got_np[1][150:160] == 0)
    one = winner_margin_np(scores[:, :1])
    assert np.all(one[0][:150] == 0) and np.all(np.isinf(one[1][:150]))


def test_winners_at_against_a_loop():
    rng = np.random.default_rng(1)
    S = rng.random((5, 3))
    W = rng.dirichlet(np.ones(3), size=400)
    W[:20, 1] = 0.0
    W[:20] /= W[:20].sum(axis=1, keepdims=True)
    w_star = np.array([0.2, 0.5, 0.3])
    got = winners_at(S, W, w_star=w_star, variant="reported")
    for w, g in zip(W, got, strict=True):
        rms = np.sqrt(np.mean((w - w_star) ** 2))
        b = (1 - rms) * np.min(w / w_star)
        assert g == loop_rule(b * (S @ w), tie_tolerance(np.float64))
    assert np.all(got[:20] == -1)


def boundary_points(S, dtype, rng):
    """Weight points on, and within round-off of, region boundaries (ties under the rule),
    and points well inside regions (clear winners): ``(points, expect_tie)``."""
    regions = winner_regions(S)
    eps = float(np.finfo(dtype).eps)
    pts, tie = [], []
    for r in regions:
        if not r.can_win:
            continue
        poly = r.polytope
        for label, idx in poly.facets():
            p = poly.vertices[idx].mean(axis=0)
            if label < 0:  # a facet on the simplex boundary: B = 0 there
                pts.append(p)
                tie.append(True)
                continue
            g = S[r.index] - S[label]
            g = g - g.mean()
            g /= np.linalg.norm(g)
            for k in (0.0, 1.0, -2.0):
                q = p + k * eps * g
                if np.all(q > 0):
                    pts.append(q / q.sum())
                    tie.append(True)
        for v in poly.vertices:  # where three regions (or a region and an edge) meet
            pts.append(v)
            tie.append(True)
        # a clear winner: the centroid, when it is far from every decision facet
        c = r.centroid
        if np.min(S[r.index] @ c - np.delete(S, r.index, axis=0) @ c) > 1e-3:
            pts.append(c)
            tie.append(False)
    W = rng.dirichlet(np.ones(S.shape[1]), size=50)
    sw = W @ S.T
    top = np.sort(sw, axis=1)
    keep = top[:, -1] - top[:, -2] > 1e-3
    pts.extend(W[keep])
    tie.extend([False] * int(keep.sum()))
    pts = np.array(pts)
    pts[pts < 1e-12] = 0.0  # on a simplex face exactly (round-off of the vertex solve)
    return pts / pts.sum(axis=1, keepdims=True), np.array(tie)


def region_winner(regions, w, band):
    """Point in region: the one region that holds ``w`` with every decision constraint above
    ``band`` (distance in weight units), or -1; -1 on the simplex boundary (B = 0)."""
    if np.min(w) <= 0:
        return -1
    inside = []
    for r in regions:
        if not r.can_win:
            continue
        poly = r.polytope
        decide = poly.labels >= 0
        slack = poly.normals[decide] @ w - poly.offsets[decide]
        if np.all(slack >= -band):
            inside.append((r.index, np.min(slack, initial=np.inf)))
    clear = [a for a, s in inside if s > band]
    return clear[0] if len(inside) == 1 and clear else -1


@pytest.mark.parametrize("n", [3, 4])
def test_every_function_names_the_same_winner(n, dtype):
    rng = np.random.default_rng(40 + n)
    S = (0.2 + 0.8 * rng.random((6, n))).astype(dtype)
    S64 = S.astype(np.float64)
    W, expect_tie = boundary_points(S64, dtype, rng)
    assert expect_tie.sum() > 10 and (~expect_tie).sum() > 5
    regions = winner_regions(S64)
    band = 1e3 * float(np.finfo(dtype).eps)
    swept = np.asarray(sweep(S, W.astype(dtype)).winner)
    ranked = []
    for w in W:
        acc = rank_acceptability(S, w[None].astype(dtype))
        first = acc.rank[:, 0]
        ranked.append(int(np.argmax(first)) if first.max() > 0 else -1)
    radius = stability_radius(S, W)
    oracle = winners_at(S, W)
    located = np.array([region_winner(regions, w, band) for w in W])
    answers = {
        "sweep": swept,
        "stability_radius": np.asarray(radius.winner),
        "rank_acceptability": np.array(ranked),
        "winners_at": oracle,
        "winner_regions": located,
    }
    for name, got in answers.items():
        np.testing.assert_array_equal(got, located, err_msg=name)
    assert np.all(located[expect_tie] == -1)
    assert np.all(located[~expect_tie] >= 0)


def test_order_does_not_decide_exact_ties():
    S = np.array([[0.6, 0.2, 0.4], [0.2, 0.6, 0.4], [0.1, 0.1, 0.1]])
    w = np.array([[0.3, 0.3, 0.4]])
    for M in (S, S[[1, 0, 2]]):
        assert int(sweep(M, w).winner[0]) == -1
        assert int(stability_radius(M, w[0]).winner) == -1
        assert rank_acceptability(M, w).rank[:, 0].sum() == 0
        assert int(winners_at(M, w)[0]) == -1


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_dominated_candidate_never_wins_and_edges_tie(order, dtype):
    """A = (0.84, 1, 0.83) is dominated by B = (1, 1, 1): it wins nowhere, in either dtype and
    either order; where it ties B (the edge w_0 = w_2 = 0, B = 0) the answer is a tie."""
    S = np.array([[0.84, 1.0, 0.83], [1.0, 1.0, 1.0]], dtype)[list(order)]
    a = order.index(0)
    from jaxreasons.weights import prune, winnable

    assert not winnable(S)[a] and winnable(S)[1 - a]
    kept, _ = prune(S)
    assert kept.tolist() == [1 - a]
    regions = winner_regions(S)
    assert not regions[a].can_win and regions[a].area == 0
    assert regions[1 - a].area == pytest.approx(1.0)
    corner = np.array([[0.0, 1.0, 0.0], [1e-3, 0.998, 1e-3]], dtype)
    np.testing.assert_array_equal(np.asarray(sweep(S, corner).winner), [-1, 1 - a])
    np.testing.assert_array_equal(winners_at(S, corner), [-1, 1 - a])
    np.testing.assert_array_equal(stability_radius(S, corner).winner, [-1, 1 - a])
