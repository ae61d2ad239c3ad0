"""The inverse under the one tie rule: dominated and edge-tie candidates, the edge margin of the
point answers, planner-scale pruning, size preflights and ranges (independent NumPy references)."""

import dataclasses
from importlib import resources

import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons import inverse
from jaxreasons.inverse import Scene

EXAMPLE = str(resources.files("jaxreasons") / "data" / "example.json")  # the installed copy
FAST = dict(num_starts=64, lattice=8, steps=200, resolution=40)


def np_winner(S, W):
    """Winner per row of W by plain NumPy: argmax of S w, -1 where B = 0 (some w_i = 0) or where
    the best two are exactly equal."""
    sw = np.asarray(W, np.float64) @ np.asarray(S, np.float64).T
    top = np.sort(sw, axis=1)
    winner = np.argmax(sw, axis=1)
    tie = (np.min(W, axis=1) <= 0) | (top[:, -1] == top[:, -2] if S.shape[0] > 1 else False)
    return np.where(tie, -1, winner)


def lattice(d):
    i, j = np.meshgrid(np.arange(d + 1), np.arange(d + 1), indexing="ij")
    keep = i + j <= d
    return np.stack([i[keep], j[keep], d - i[keep] - j[keep]], axis=1) / d


DOMINATED = [
    np.array([[0.84, 1.0, 0.83], [1.0, 1.0, 1.0]]),  # A before B
    np.array([[1.0, 1.0, 1.0], [0.84, 1.0, 0.83]]),
]  # B before A
EDGE_TIE = [
    np.array([[1.0, 1.0, 0.2], [1.0, 1.0, 1.0]]),  # ties B on the edge w3 = 0
    np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 0.2]]),
]


@pytest.mark.numerics
@pytest.mark.parametrize("case", range(4))
def test_dominated_and_edge_tie_candidates_are_never_consistent(case, dtype):
    S = (DOMINATED + EDGE_TIE)[case]
    a = 0 if case in (0, 2) else 1  # the dominated (edge-tie) row
    # independent reference: a never wins on a fine lattice, inside or on the boundary
    assert not np.any(np_winner(S, lattice(300)) == a)
    r = inverse.consistent_region(S.astype(dtype), a, dtype=dtype, **FAST)
    assert not r.consistent and len(r.points) == 0 and r.area == 0.0
    assert r.exact_area == 0.0
    assert r.inconsistency.conflicts == (f"scene: T{a + 1}",)
    m = inverse.minimal_shift(S.astype(dtype), a, dtype=dtype)
    assert not m.consistent and not m.verified
    b = inverse.most_balanced(S.astype(dtype), a, dtype=dtype)
    assert not b.consistent
    # the dominating row is consistent everywhere inside the simplex
    other = inverse.consistent_region(S.astype(dtype), 1 - a, dtype=dtype, **FAST)
    assert other.consistent and other.exact_area == pytest.approx(1.0, abs=1e-9)


@pytest.mark.numerics
def test_cli_float32_dominated_candidate_inconsistent_in_both_orders(tmp_path, capsys):
    from jaxreasons.cli import main

    for order, rows in (("AB", ["A,0.84,1,0.83", "B,1,1,1"]), ("BA", ["B,1,1,1", "A,0.84,1,0.83"])):
        path = tmp_path / f"{order}.csv"
        path.write_text("candidate,policymaker,driver,cyclist\n" + "\n".join(rows) + "\n")
        assert (
            main(
                [
                    "inverse",
                    "--scores",
                    str(path),
                    "--observed",
                    "A",
                    "--resolution",
                    "30",
                    "--no-figure",
                ]
            )
            == 0
        )
        out = capsys.readouterr().out
        assert "inconsistent: no weight explains every observation" in out
        assert "consistent region" not in out


def test_point_answers_keep_the_edge_margin():
    # A wins on a region touching the edge w_driver = 0; the reference lies on that edge
    S = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.3, 0.3, 0.3]])
    ref = np.array([0.5, 0.0, 0.5])
    m = inverse.minimal_shift(S, 0, ref)
    assert m.verified and not m.on_edge and m.note is None
    assert m.weight.min() >= inverse.EDGE_MARGIN * (1 - 1e-6)
    assert np.argmax(S @ m.weight) == 0
    # brute force: the nearest lattice point with every w_i >= the margin where A wins
    W = lattice(2000)
    W = W[(W.min(axis=1) >= inverse.EDGE_MARGIN) & (np_winner(S, W) == 0)]
    best = np.min(np.linalg.norm(W - ref, axis=1))
    assert m.distance <= best + 1e-6 and m.distance >= best - 2e-3
    assert m.exact_weight.min() >= inverse.EDGE_MARGIN - 1e-12
    assert abs(m.exact_distance - m.distance) < 1e-3
    b = inverse.most_balanced(S, 0)
    assert b.verified and b.weight.min() >= inverse.EDGE_MARGIN * (1 - 1e-6)


def test_answer_only_at_the_edge_says_so():
    # A wins only where w_cyclist < 1/11: no consistent weight keeps a margin of 0.1
    S = np.array([[1.0, 1.0, 0.0], [0.9, 0.9, 1.0]])
    W = lattice(1100)
    assert np.all(W[np_winner(S, W) == 0][:, 2] < 1 / 11 + 1e-12)
    m = inverse.minimal_shift(S, 0, edge_margin=0.1)
    assert m.consistent and m.verified and m.on_edge
    assert "B = 0" in m.note and "every score is 0" in m.note
    assert m.to_dict()["on_edge"] is True
    default = inverse.minimal_shift(S, 0)
    assert default.verified and not default.on_edge


def concave_front(seed, k, n=3):
    """Rows near a concave front: directions in the positive orthant at radius 0.95 - noise."""
    rng = np.random.default_rng(seed)
    d = np.abs(rng.normal(size=(k, n))) + 0.05
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.clip(d * (0.95 - np.abs(rng.normal(0, 0.02, (k, 1)))), 0, 1)


def test_planner_scale_scenes_reduce_to_their_facets_and_match_brute_force():
    w_true = np.array([0.3, 0.45, 0.25])
    mats = [concave_front(s, 200) for s in range(3)]
    obs = [int(np.argmax(S @ w_true)) for S in mats]
    scenes = [Scene(S, o) for S, o in zip(mats, obs)]
    r = inverse.consistent_region(scenes=scenes, **FAST)
    assert r.consistent
    # far fewer rows than candidates, and the region is the brute-force intersection
    assert len(r.problem.G) < 0.2 * sum(len(S) for S in mats)
    W = lattice(600)
    truth = np.ones(len(W), bool)
    for S, o in zip(mats, obs):
        truth &= np_winner(S, W) == o
    inside = np.ones(len(W), bool)
    for g, h in zip(r.problem.G, r.problem.h):
        inside &= W @ g >= h - 1e-12
    assert np.all(inside[truth])  # pruning never drops a constraint that matters
    assert (inside & ~truth & (W.min(axis=1) > 0)).sum() <= 0.01 * max(truth.sum(), 1) + 5
    assert abs(r.exact_area - truth.mean()) < 0.01
    # independent of candidate order
    perm = [np.random.default_rng(9).permutation(len(S)) for S in mats]
    shuffled = [Scene(S[p], int(np.flatnonzero(p == o)[0])) for S, o, p in zip(mats, obs, perm)]
    again = inverse.consistent_region(scenes=shuffled, **FAST)
    assert again.exact_area == pytest.approx(r.exact_area, abs=1e-12)


def test_observed_defaults_to_the_scenarios_choice():
    scen = jr.load_scenario(EXAMPLE)
    chosen = dataclasses.replace(scen, observed="T4")
    r = inverse.consistent_region(chosen, **FAST)
    assert r.observations == ("scene: T4",)
    with pytest.raises(jr.InputError, match="observed: expected the observed candidate"):
        inverse.consistent_region(scen, **FAST)


def test_sizes_and_ranges_are_refused_up_front():
    S = np.array([[0.9, 0.2, 0.5], [0.3, 0.9, 0.4], [0.5, 0.5, 0.9]])
    with pytest.raises(jr.InputError, match=r"^resolution: expected .*memory.*, got 1000000, need"):
        inverse.consistent_region(S, 0, resolution=10**6)
    with pytest.raises(jr.InputError, match=r"^num_samples: "):
        inverse.consistent_region(np.hstack([S, S[:, :1]]), 0, num_samples=10**12)
    with pytest.raises(jr.InputError, match=r"^steps: expected a search estimated under"):
        inverse.consistent_region(S, 0, steps=10**10)
    with pytest.raises(jr.InputError, match=r"^num_starts: "):
        inverse.minimal_shift(S, 0, num_starts=10**11)
    for bad in (1.5, -0.1, float("nan")):
        with pytest.raises(jr.InputError, match=r"^threshold: "):
            inverse.consistent_region(S, 0, threshold=bad)
    with pytest.raises(jr.InputError, match=r"^bounds.cyclist: expected low <= high"):
        inverse.consistent_region(S, 0, bounds={"cyclist": (0.6, 0.2)})
    with pytest.raises(jr.InputError, match=r"^bounds.driver: "):
        inverse.minimal_shift(S, 0, bounds={"driver": (-0.1, None)})
    with pytest.raises(jr.InputError, match=r"^names\[1\]: expected distinct names"):
        inverse.consistent_region(S, 0, names=["A", "A", "B"])


def test_many_agents_exact_volume_and_oversize_choice():
    rng = np.random.default_rng(3)
    n = 5
    mats = [rng.uniform(0, 1, (40, n)) for _ in range(2)]
    w = rng.dirichlet(np.ones(n))
    scenes = [Scene(S, int(np.argmax(S @ w))) for S in mats]
    r = inverse.consistent_region(scenes=scenes, num_starts=64, steps=100, num_samples=20_000)
    W = np.random.default_rng(4).dirichlet(np.ones(n), 400_000)
    truth = np.ones(len(W), bool)
    for S, s in zip(mats, scenes):
        truth &= np_winner(S, W) == s.observed
    se = np.sqrt(truth.mean() * (1 - truth.mean()) / len(W))
    assert r.consistent and not r.exact_skipped
    assert abs(r.exact_area - truth.mean()) < 4 * se + 1e-4
    assert abs(r.area - truth.mean()) < 4 * r.area_se + 4 * se
    big = [
        Scene(S, int(np.argmax(S @ w8)))
        for S, w8 in [(rng.uniform(0, 1, (60, 8)), np.full(8, 1 / 8)) for _ in range(3)]
    ]
    with pytest.raises(jr.InputError, match=r"^oversize: expected an exact polytope of at most"):
        inverse.consistent_region(
            scenes=big, num_starts=8, steps=10, num_samples=1000, oversize="raise"
        )
    mc = inverse.consistent_region(scenes=big, num_starts=8, steps=10, num_samples=1000)
    assert mc.exact_skipped and mc.exact_area is None and mc.area_se is not None
