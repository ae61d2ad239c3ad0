"""The hard inverse at the precision the scores came in (x64 off, as a user runs it).

Planted weights explain every scene; in some scenes the chosen candidate leads its runner-up
by a relative 1e-6, inside float32's tie band (64 eps = 7.6e-6) but far outside float64's.
The scores are given as float32. The references are a plain SciPy linear program written
here on every rival row of every scene, and NumPy argmax at the planted weight.
"""

import numpy as np
import pytest
from scipy.optimize import linprog

from jaxreasons import inverse
from jaxreasons.inverse import Scene

# float32 scores at the edge of float32's tie band: CI reruns these with XLA limited to AVX2
pytestmark = pytest.mark.numerics

TOL32 = 64 * float(np.finfo(np.float32).eps)
TOL64 = 64 * float(np.finfo(np.float64).eps)
NEAR = (1, 3)  # the scenes with a near-tie at the planted weight
SMALL = dict(num_starts=64, lattice=6, steps=200, resolution=40, num_samples=2000)


def front(rng, k, n):
    """Rows near a concave front, like a sampling planner's candidates."""
    d = np.abs(rng.normal(size=(k, n))) + 0.05
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.clip(d * (0.95 - np.abs(rng.normal(0.0, 0.02, (k, 1)))), 0.0, 1.0)


def planted(n, lead, seed=0, count=5, k=120):
    """Float32 scenes whose winners at ``w_true`` are observed; in the NEAR scenes a rival is
    added that trails the winner by the relative ``lead`` at ``w_true`` (negative: leads it)."""
    rng = np.random.default_rng(seed + 10 * n)
    w_true = rng.dirichlet(np.full(n, 6.0))
    out = []
    for s in range(count):
        S = front(rng, k, n)
        o = int(np.argmax(S @ w_true))
        if s in NEAR:
            # a small tilt (p . w_true = 0) so that the rival is no dominated row
            p = rng.normal(size=n) * (3e-7 if lead > 0 else 0.0)
            p -= (p @ w_true) / w_true.sum()
            rival = S[o] + p - lead * (S[o] @ w_true) * w_true / (w_true @ w_true)
            S = np.vstack([S, rival])
        S32 = S.astype(np.float32)
        sw = S32.astype(np.float64) @ w_true
        if lead < 0 and s in NEAR:
            o = int(np.argsort(sw)[-2])  # the observed candidate is the one just behind
        else:
            o = int(np.argmax(sw))
        out.append((S32, o))
    return w_true, out


def reference_margin(scenes, bands, edge=0.0):
    """SciPy LP: the largest t with ((1 - band_s) S_o - S_b) . w >= t |P(...)| for every rival
    b of every scene s, w_i >= max(t, edge), sum w = 1 (float64 on the float32 values)."""
    n = scenes[0][0].shape[1]
    rows = []
    for (S32, o), band in zip(scenes, bands):
        S = S32.astype(np.float64)
        G = (1.0 - band) * S[o] - np.delete(S, o, axis=0)
        P = G - G.mean(axis=1, keepdims=True)
        rows.append(G / np.linalg.norm(P, axis=1, keepdims=True))
    G = np.concatenate(rows + [np.eye(n)])
    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=np.hstack([-G, np.ones((len(G), 1))]),
        b_ub=np.zeros(len(G)),
        A_eq=np.r_[np.ones(n), 0.0][None],
        b_eq=[1.0],
        bounds=[(edge, 1.0)] * n + [(None, 1.0)],
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    return -res.fun if res.status == 0 else -np.inf


def explained_at(scenes, w, band):
    """NumPy: each scene's observed candidate leads every rival by more than band * its score."""
    out = []
    for S32, o in scenes:
        sw = S32.astype(np.float64) @ w
        out.append(bool(np.all(np.delete(sw, o) < sw[o] * (1.0 - band))))
    return np.array(out)


@pytest.fixture(scope="module", params=[3, 4])
def near_ties(request):
    return planted(request.param, lead=1e-6)


def test_float32_near_ties_are_consistent_and_named_unresolvable(near_ties):
    w_true, scenes = near_ties
    labels = [f"scene {s}: T{o + 1}" for s, (_, o) in enumerate(scenes)]
    # the independent reference: w_true explains every scene in float64, the NEAR scenes
    # by less than float32's band; the LP agrees on the whole simplex
    assert explained_at(scenes, w_true, TOL64).all()
    assert not explained_at(scenes, w_true, TOL32)[list(NEAR)].any()
    assert reference_margin(scenes, [TOL64] * 5) > 0
    assert reference_margin(scenes, [TOL32] * 5) <= 0
    for s in NEAR:  # each NEAR scene alone cannot be resolved, the others can
        bands = [TOL32 if i == s else TOL64 for i in range(5)]
        assert reference_margin(scenes, bands) <= 0
    assert reference_margin(scenes, [TOL64 if i in NEAR else TOL32 for i in range(5)]) > 0

    r = inverse.consistent_region(scenes=[Scene(S, o) for S, o in scenes], **SMALL)
    assert r.consistent and r.status == "consistent" and r.inconsistency is None
    assert r.dtype == "float64" and r.resolution == "float32"
    assert r.unresolved == tuple(labels[s] for s in NEAR)
    assert "unresolvable in float32" in r.note and labels[NEAR[0]] in r.note
    assert r.to_dict()["unresolved"] == list(r.unresolved)
    # the planted weight is inside the answer: its exact polytope holds it (all its rows)
    problem = r.problem
    assert np.all(problem.G @ w_true >= problem.h)
    if w_true.size == 3:
        from scipy.spatial import Delaunay

        assert Delaunay(r.exact_vertices[:, :2]).find_simplex(w_true[:2]) >= 0
    # every verified point explains every scene by NumPy argmax in float64
    assert len(r.points) and all(explained_at(scenes, w, TOL64).all() for w in r.points)


def test_float32_band_answers_unresolvable_never_inconsistent(near_ties):
    w_true, scenes = near_ties
    labels = [f"scene {s}: T{o + 1}" for s, (_, o) in enumerate(scenes)]
    r = inverse.consistent_region(scenes=[Scene(S, o) for S, o in scenes], dtype="float32", **SMALL)
    assert not r.consistent and r.status == "unresolvable" and r.inconsistency is None
    assert r.unresolved == tuple(labels[s] for s in NEAR)
    assert "unresolvable in float32" in r.note and "not an inconsistency" in r.note
    # the weight it gives: every scene explained or within float32's band (NumPy)
    w = r.unresolved_weight
    assert w.min() >= 1e-4 - 1e-12 and abs(w.sum() - 1.0) < 1e-12
    assert explained_at(scenes, w, -TOL32).all()
    assert explained_at(scenes, w, TOL32)[[i for i in range(5) if i not in NEAR]].all()


def test_rounded_past_the_rival_is_unresolvable_and_a_real_conflict_is_not():
    # the observed candidate trails its rival by a relative 1e-6 at the planted weight: in
    # float64 nothing explains it, within float32's band something does
    w_true, scenes = planted(3, lead=-1e-6)
    assert reference_margin(scenes, [TOL64] * 5) <= 0
    assert reference_margin(scenes, [-TOL32] * 5, edge=1e-4) > 0
    r = inverse.consistent_region(scenes=[Scene(S, o) for S, o in scenes], **SMALL)
    assert r.status == "unresolvable" and not r.consistent and r.inconsistency is None
    assert set(r.unresolved) <= {f"scene {s}: T{scenes[s][1] + 1}" for s in NEAR}
    assert r.unresolved
    # a rival ahead by 1e-3 is a conflict at any precision
    w_true, scenes = planted(3, lead=-1e-3)
    assert reference_margin(scenes, [-TOL32] * 5, edge=1e-4) <= 0
    r = inverse.consistent_region(scenes=[Scene(S, o) for S, o in scenes], **SMALL)
    assert r.status == "inconsistent" and r.inconsistency is not None
    assert r.unresolved == () and r.note is None
    # near-ties that float64 resolves, but a threshold no weight clears: a conflict, no tie
    w_true, scenes = planted(3, lead=1e-6)
    r = inverse.consistent_region(scenes=[Scene(S, o) for S, o in scenes], threshold=0.99, **SMALL)
    assert r.status == "inconsistent" and r.inconsistency is not None and r.unresolved == ()


def test_float64_scores_are_resolved_at_float64():
    w_true, scenes = planted(3, lead=1e-6)
    scenes64 = [(S.astype(np.float64), o) for S, o in scenes]
    r = inverse.consistent_region(scenes=[Scene(S, o) for S, o in scenes64], **SMALL)
    assert r.consistent and r.resolution == "float64" and r.unresolved == ()
    m = inverse.minimal_shift(scenes=[Scene(S, o) for S, o in scenes64])
    assert m.consistent and explained_at(scenes, m.weight, TOL64).all()


def test_report_says_unresolvable_in_float32():
    w_true, scenes = planted(3, lead=-1e-6)
    report = inverse.inverse_report(
        scenes=[Scene(S, o) for S, o in scenes],
        figure=False,
        resolution=40,
        num_starts=64,
        lattice=6,
        steps=200,
    )
    assert report.data["region"]["status"] == "unresolvable"
    assert "Unresolvable in float32" in report.markdown
    assert "No weight explains every observation" not in report.markdown
