"""jaxreasons.inverse against plain NumPy brute force (independent references)."""

from importlib import resources

import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons import inverse
from jaxreasons.inverse import Scene

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64

EXAMPLE = str(resources.files("jaxreasons") / "data" / "example.json")  # the installed copy

FAST = dict(num_starts=128, lattice=12, steps=250, resolution=60)


# ---- independent NumPy references -----------------------------------------------------------


def np_balance(w, variant="formula"):
    w = np.asarray(w, np.float64)
    n = w.shape[-1]
    star = np.full(n, 1.0 / n)
    rms = np.sqrt(np.mean((w - star) ** 2, axis=-1))
    dev = rms / np.linalg.norm(star) if variant == "formula" else rms
    return (1.0 - dev) * np.min(w / star, axis=-1)


def np_explained(S, o, W, threshold=None, variant="formula"):
    """Observed candidate o wins at each row of W (B > 0, argmax lowest index on ties)."""
    b = np_balance(W, variant)
    scores = b[:, None] * (W @ np.asarray(S, np.float64).T)
    ok = (np.argmax(scores, axis=1) == o) & (b > 0)
    if threshold is not None:
        ok &= scores[:, o] >= threshold
    return ok


def cell_centroids(d):
    """Centroids of the d^2 equal triangles tiling the 2-simplex."""
    i, j = np.meshgrid(np.arange(d), np.arange(d), indexing="ij")
    up = np.stack([i, j, d - 1 - i - j], -1).reshape(-1, 3)
    up = up[up[:, 2] >= 0]
    down = np.stack([i, j, d - 2 - i - j], -1).reshape(-1, 3)
    down = down[down[:, 2] >= 0]
    return np.concatenate([(up + 1 / 3) / d, (down + 2 / 3) / d])


def in_convex_polygon(poly, pts):
    """Points (W, 3) inside the convex polygon poly (V, 3) (barycentric, chart (w1, w2))."""
    xy, p = np.asarray(poly)[:, :2], np.asarray(pts)[:, :2]
    centre = xy.mean(axis=0)
    inside = np.ones(len(p), bool)
    for a, b in zip(xy, np.roll(xy, -1, axis=0)):
        normal = np.array([-(b - a)[1], (b - a)[0]])
        if normal @ (centre - a) < 0:
            normal = -normal
        inside &= (p - a) @ normal >= -1e-12
    return inside


def iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


FINE = cell_centroids(400)


def random_scores(seed, k=4):
    return np.random.default_rng(seed).uniform(0.0, 1.0, (k, 3))


# ---- consistent region ------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1])
def test_region_matches_brute_force_polytope(seed):
    S = random_scores(seed)
    checked = 0
    for o in range(4):
        truth = np_explained(S, o, FINE)
        if truth.mean() < 0.003:
            continue
        r = inverse.consistent_region(S, o, **FAST)
        assert r.consistent and r.linear and len(r.points) > 10
        assert np_explained(S, o, r.points).all()  # every returned point verifiably consistent
        hull = in_convex_polygon(r.boundary, FINE)
        assert iou(hull, truth) >= 0.98
        assert iou(in_convex_polygon(r.exact_vertices, FINE), truth) >= 0.995
        assert abs(r.exact_area - truth.mean()) < 0.004
        assert abs(r.area - truth.mean()) < 0.02
        assert r.iou >= 0.98
        checked += 1
    assert checked >= 2


def test_paper_scenario_regions():
    scen = jr.load_scenario(EXAMPLE)
    S = np.asarray(jr.agent_scores(scen), np.float64)
    winners = 0
    for o, name in enumerate(scen.candidate_names):
        truth = np_explained(S, o, FINE)
        r = inverse.consistent_region(scen, name, **FAST)
        if truth.mean() < 0.003:
            continue
        winners += 1
        assert np_explained(S, o, r.points).all()
        assert iou(in_convex_polygon(r.boundary, FINE), truth) >= 0.98
    assert winners >= 2


def test_multi_scene_is_intersection():
    S1, S2 = random_scores(3), random_scores(4)
    W = cell_centroids(60)
    # pick observations with a non-empty joint region
    pairs = [
        (a, b)
        for a in range(4)
        for b in range(4)
        if (np_explained(S1, a, FINE) & np_explained(S2, b, FINE)).mean() > 0.01
    ]
    a, b = pairs[0]
    multi = inverse.consistent_region(scenes=[Scene(S1, a), Scene(S2, b)], **FAST)
    one = inverse.consistent_region(S1, a, **FAST)
    two = inverse.consistent_region(S2, b, **FAST)
    np.testing.assert_array_equal(multi.mask, one.mask & two.mask)
    np.testing.assert_array_equal(multi.mask, np_explained(S1, a, W) & np_explained(S2, b, W))
    truth = np_explained(S1, a, FINE) & np_explained(S2, b, FINE)
    assert iou(in_convex_polygon(multi.boundary, FINE), truth) >= 0.98
    assert (np_explained(S1, a, multi.points) & np_explained(S2, b, multi.points)).all()
    assert multi.observations == (f"scene 0: T{a + 1}", f"scene 1: T{b + 1}")


def test_threshold_region_nonconvex():
    scen = jr.load_scenario(EXAMPLE)
    S = np.asarray(jr.agent_scores(scen), np.float64)
    W = cell_centroids(60)
    r = inverse.consistent_region(S, 0, threshold=0.6, **FAST)
    truth = np_explained(S, 0, W, threshold=0.6)
    assert not r.linear and r.exact_vertices is None
    np.testing.assert_array_equal(r.mask, truth)
    assert len(r.points) > 0
    assert np_explained(S, 0, r.points, threshold=0.6).all()
    assert r.outline.shape[1:] == (2, 3) and len(r.outline) > 0


def test_priors_bounds_and_orderings():
    S = random_scores(5)
    o = int(np.argmax(np.bincount(np.argmax(FINE @ S.T, axis=1), minlength=4)))
    r = inverse.consistent_region(
        S, o, orderings=[("cyclist", "driver")], bounds={"policymaker": (0.1, 0.8)}, **FAST
    )
    keep = (FINE[:, 2] >= FINE[:, 1]) & (FINE[:, 0] >= 0.1) & (FINE[:, 0] <= 0.8)
    truth = np_explained(S, o, FINE) & keep
    assert truth.mean() > 0.003
    assert iou(in_convex_polygon(r.boundary, FINE), truth) >= 0.98
    P = r.points
    assert (P[:, 2] >= P[:, 1]).all() and (P[:, 0] >= 0.1).all() and (P[:, 0] <= 0.8).all()


def test_four_agents_monte_carlo_area():
    rng = np.random.default_rng(7)
    S = rng.uniform(0, 1, (3, 4))
    W = rng.dirichlet(np.ones(4), 200_000)
    o = int(np.argmax(np.bincount(np.argmax(W @ S.T, axis=1), minlength=3)))
    r = inverse.consistent_region(S, o, num_starts=128, steps=250, num_samples=20_000)
    truth = np_explained(S, o, W).mean()
    assert r.area_method == "monte-carlo" and r.area_se > 0
    assert abs(r.area - truth) < 4 * r.area_se + 1e-3
    assert abs(r.exact_area - truth) < 0.01
    assert np_explained(S, o, r.points).all()


def test_deterministic_for_a_seed():
    S = random_scores(0)
    a = inverse.consistent_region(S, 1, seed=3, **FAST)
    b = inverse.consistent_region(S, 1, seed=3, **FAST)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.area == b.area


@pytest.mark.numerics
def test_float32():
    dtype = np.dtype("float32")
    S = random_scores(1)
    o = int(np.argmax(np.bincount(np.argmax(FINE @ S.T, axis=1), minlength=4)))
    r = inverse.consistent_region(S, o, dtype=dtype, **FAST)
    assert r.points.dtype == dtype
    assert np_explained(S, o, r.points.astype(np.float64)).all()
    assert r.iou >= 0.98


@pytest.mark.numerics
def test_float32_scores_with_x64_match_exact_polytope():
    """Regression: float32 scores and dtype float32 while jax_enable_x64 is on (conftest), where
    a float64 optimiser state would break the fori_loop carry of every search (the dual
    projection, the Adam penalty search, the augmented Lagrangian)."""
    import jax

    assert jax.config.jax_enable_x64
    f32 = np.dtype("float32")
    scen = jr.load_scenario(EXAMPLE)
    S32 = np.asarray(jr.agent_scores(scen), f32)
    S = S32.astype(np.float64)  # the matrix the searches see, for the exact references
    regions = jr.winner_regions(S)
    o = 3  # T4: the smallest region of the example
    exact = jr.simplex_polytope(S[o][None] - np.delete(S, o, axis=0), np.zeros(3))
    assert not exact.empty and abs(exact.area - regions[o].area) < 1e-12
    truth = np_explained(S, o, FINE)
    r = inverse.consistent_region(S32, o, dtype="float32", **FAST)
    assert r.points.dtype == f32 and len(r.points) > 10
    assert np_explained(S, o, r.points.astype(np.float64)).all()
    assert abs(r.exact_area - exact.area) < 1e-12
    exact_mask = in_convex_polygon(exact.vertices, FINE)
    assert iou(in_convex_polygon(r.boundary, FINE), exact_mask) >= 0.98
    assert abs(r.area - truth.mean()) < 0.02
    # the Adam (threshold) search in float32: its points lie in the exact polytope too
    # (steps=400: the same compiled penalty search as the feasibility probes of minimal_shift)
    t = inverse.consistent_region(S32, o, dtype="float32", threshold=0.05, **{**FAST, "steps": 400})
    assert t.points.dtype == f32 and len(t.points)
    assert np_explained(S, o, t.points.astype(np.float64), threshold=0.05).all()
    assert in_convex_polygon(exact.vertices, t.points).all()
    # minimal shift: the exact projection onto the polytope, by brute force and by face
    # enumeration, in the linear (dual ascent) and threshold (augmented Lagrangian) paths
    ref = np.array([0.2, 0.6, 0.2])
    m = inverse.minimal_shift(S32, o, reference=ref, dtype="float32")
    assert m.verified and np_explained(S, o, m.weight[None]).all()
    expected = brute_nearest(S, o, ref)
    assert abs(m.distance - expected) < 1e-3 and abs(m.exact_distance - expected) < 1e-3
    assert np.abs(m.weight - m.exact_weight).max() < 1e-3
    mt = inverse.minimal_shift(S32, o, reference=ref, dtype="float32", threshold=0.05)
    assert mt.verified and np_explained(S, o, mt.weight[None], threshold=0.05).all()
    assert mt.distance <= brute_nearest(S, o, ref, threshold=0.05) + 1e-3


@pytest.mark.numerics
def test_optimiser_loop_keeps_float32_carry_under_x64():
    """The shared optax loop: a float32 start whose loss promotes to float64 (a float64
    constant, as x64 allows) must still trace, and keep params and Adam state float32."""
    import jax
    import jax.numpy as jnp
    import optax

    from jaxreasons.inverse import _optim

    target = jnp.asarray([0.5, 0.3, 0.2], jnp.float64)  # strong float64: promotes the grad

    def loss(w):
        return 0.5 * jnp.sum((w - target) ** 2)

    w0 = jnp.full(3, 1.0 / 3.0, jnp.float32)
    sched = optax.exponential_decay(0.1, transition_steps=200, decay_rate=0.01)
    opt = optax.adam(_optim.learning_rate(sched, jnp.float32))
    run = jax.jit(lambda w: _optim.optimise(opt, jax.grad(loss), w, 200, _optim.project))
    with jax.numpy_dtype_promotion("standard"):  # the promotion under test is implicit
        w = run(w0)
    assert w.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(w), [0.5, 0.3, 0.2], atol=2e-3)
    state = jax.eval_shape(opt.init, w0)
    leaves = jax.tree_util.tree_leaves(state)
    assert all(leaf.dtype in (jnp.float32, jnp.int32) for leaf in leaves)


# ---- point answers ----------------------------------------------------------------------------


def brute_nearest(S, o, ref, threshold=None):
    """Distance from ref to the consistent set: coarse lattice, then a fine local grid."""
    coarse = cell_centroids(200)
    ok = np_explained(S, o, coarse, threshold)
    d = np.linalg.norm(coarse - ref, axis=1)
    best = coarse[ok][np.argmin(d[ok])]
    u = np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
    v = np.array([1.0, 1.0, -2.0]) / np.sqrt(6)
    t = np.linspace(-0.01, 0.01, 401)
    a, b = np.meshgrid(t, t)
    local = best + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v
    local = local[(local >= 0).all(axis=1)]
    ok = np_explained(S, o, local, threshold)
    return np.min(np.linalg.norm(local[ok] - ref, axis=1))


@pytest.mark.parametrize("seed", [0, 2])
def test_minimal_shift_matches_exact_distance(seed):
    S = random_scores(seed)
    ref = np.array([0.2, 0.5, 0.3])
    for o in range(4):
        if np_explained(S, o, FINE).mean() < 0.003:
            continue
        m = inverse.minimal_shift(S, o, reference=ref)
        assert m.verified and np_explained(S, o, m.weight[None]).all()
        expected = brute_nearest(S, o, ref)
        assert abs(m.distance - expected) < 1e-3
        assert abs(m.exact_distance - expected) < 1e-3
        assert abs(m.distance - m.exact_distance) < 1e-3


def test_minimal_shift_zero_when_reference_consistent():
    S = random_scores(0)
    ref = np.full(3, 1 / 3)
    o = int(np.argmax(np_balance(ref[None]) * (S @ ref)))
    m = inverse.minimal_shift(S, o)
    assert m.distance == 0.0 and m.verified
    np.testing.assert_allclose(m.weight, ref)


def test_minimal_shift_with_threshold():
    scen = jr.load_scenario(EXAMPLE)
    S = np.asarray(jr.agent_scores(scen), np.float64)
    ref = np.array([0.2, 0.6, 0.2])
    m = inverse.minimal_shift(S, 0, reference=ref, threshold=0.7)
    assert m.verified and np_explained(S, 0, m.weight[None], threshold=0.7).all()
    assert m.exact_distance is None
    assert m.distance <= brute_nearest(S, 0, ref, threshold=0.7) + 1e-3


@pytest.mark.parametrize("variant", ["formula", "reported"])
def test_most_balanced_matches_brute_force(variant):
    S = random_scores(2)
    coarse = cell_centroids(300)
    for o in range(2):
        ok = np_explained(S, o, coarse, variant=variant)
        assert ok.mean() > 0.003
        mb = inverse.most_balanced(S, o, balance_variant=variant, steps=600)
        assert mb.verified and np_explained(S, o, mb.weight[None], variant=variant).all()
        expected = np_balance(coarse[ok], variant).max()
        assert mb.balance >= expected - 1e-3
        assert abs(mb.balance - np_balance(mb.weight, variant)) < 1e-9


# ---- inconsistency ----------------------------------------------------------------------------


def test_planted_inconsistency_is_detected_and_named():
    rng = np.random.default_rng(11)
    w_true = np.array([0.5, 0.2, 0.3])
    scenes = [rng.uniform(0, 1, (4, 3)) for _ in range(4)]
    observed = [int(np.argmax(S @ w_true)) for S in scenes]
    # planted: a scene whose observed candidate only wins far from w_true
    w_far = np.array([0.05, 0.05, 0.9])
    joint = np.ones(len(FINE), bool)
    for S, a in zip(scenes, observed):
        joint &= np_explained(S, a, FINE)
    assert joint.any()
    for _ in range(200):
        P = rng.uniform(0, 1, (4, 3))
        o = int(np.argmax(P @ w_far))
        if not (joint & np_explained(P, o, FINE)).any():
            break
    scenes.append(P)
    observed.append(o)
    r = inverse.consistent_region(scenes=[Scene(S, o) for S, o in zip(scenes, observed)], **FAST)
    assert not r.consistent and len(r.points) == 0
    inc = r.inconsistency
    planted = r.observations[-1]
    assert planted in inc.conflicts
    # the conflict set is infeasible, and dropping any one member makes it feasible
    idx = [r.observations.index(c) for c in inc.conflicts]

    def feasible(members):
        ok = np.ones(len(FINE), bool)
        for i in members:
            ok &= np_explained(scenes[i], observed[i], FINE)
        return ok.any()

    assert not feasible(idx)
    for drop in idx:
        assert feasible([i for i in idx if i != drop])
    # the least-violating weight explains as many observations as the best lattice point
    counts = sum(np_explained(S, a, FINE).astype(int) for S, a in zip(scenes, observed))
    lv = inc.least_violating[None]
    explained = sum(int(np_explained(S, a, lv)[0]) for S, a in zip(scenes, observed))
    assert explained >= counts.max()
    assert len(inc.violated) == len(scenes) - explained
    # the point queries say so too
    m = inverse.minimal_shift(scenes=[Scene(S, o) for S, o in zip(scenes, observed)])
    assert not m.consistent and not m.verified


def test_dominated_candidate_conflicts_with_itself():
    S = np.array([[0.9, 0.9, 0.9], [0.1, 0.1, 0.1], [0.5, 0.2, 0.8]])
    r = inverse.consistent_region(S, "T2", **FAST)
    assert not r.consistent
    assert r.inconsistency.conflicts == ("scene: T2",)
    assert r.area == 0.0


# ---- maximum likelihood -----------------------------------------------------------------------


def test_max_likelihood_recovers_planted_weights():
    rng = np.random.default_rng(0)
    w_true, beta = np.array([0.5, 0.3, 0.2]), 30.0
    Ss = rng.uniform(0, 1, (200, 4, 3))
    u = beta * np_balance(w_true) * (Ss @ w_true)
    p = np.exp(u - u.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    obs = [int(rng.choice(4, p=pi)) for pi in p]
    fit = inverse.max_likelihood(
        scenes=[Scene(S, o) for S, o in zip(Ss, obs)], steps=600, num_starts=4
    )
    assert fit.beta_fitted and 15.0 < fit.beta < 60.0
    assert np.abs(fit.weight - w_true).max() < 0.06
    # no lattice weight has a higher likelihood at the fitted beta (brute force)
    W = cell_centroids(60)
    logits = fit.beta * np_balance(W)[:, None, None] * np.einsum("skn,wn->wsk", Ss, W)
    logits -= logits.max(axis=2, keepdims=True)
    ll = (logits[:, np.arange(200), obs] - np.log(np.exp(logits).sum(axis=2))).sum(axis=1)
    assert fit.log_likelihood >= ll.max() - 1e-6
    np.testing.assert_allclose(np.exp(fit.log_likelihood), np.prod(fit.probabilities))


def test_max_likelihood_separable_hits_beta_bound():
    S = random_scores(0)
    o = int(np.argmax(S @ np.full(3, 1 / 3)))  # wins somewhere, so the data are separable
    fit = inverse.max_likelihood(
        scenes=[Scene(S, o), Scene(S, o)], beta_bounds=(0.1, 50.0), include_balance=False
    )
    assert fit.beta_at_bound and fit.explained.all()


# ---- bad queries ------------------------------------------------------------------------------


def test_bad_queries_get_clear_errors():
    S = random_scores(0)
    with pytest.raises(jr.InputError, match=r"observed: expected one of the candidates T1, T2"):
        inverse.consistent_region(S, "T9")
    with pytest.raises(jr.InputError, match="non-empty list of scenes"):
        inverse.consistent_region(scenes=[])
    with pytest.raises(jr.InputError, match="candidate index in 0..3"):
        inverse.minimal_shift(S, 7)
    with pytest.raises(jr.InputError, match=r"observed: .*scenes=\[inverse.Scene"):
        inverse.consistent_region(S, [0, 1])
    with pytest.raises(jr.InputError, match=r"agent_scores: .*scenes=\[inverse.Scene"):
        inverse.consistent_region(np.stack([S, S]), 0)
    with pytest.raises(jr.InputError, match="either agent_scores and observed"):
        inverse.consistent_region(S, 0, scenes=[Scene(S, 0)])
    with pytest.raises(jr.InputError, match="agent columns"):
        inverse.consistent_region(scenes=[Scene(S, 0), Scene(S[:, :2], 0)])
    with pytest.raises(jr.InputError, match="orderings"):
        inverse.consistent_region(S, 0, orderings=[("cyclist", "nobody")])
    with pytest.raises(jr.InputError, match="reference"):
        inverse.minimal_shift(S, 0, reference=[0.5, 0.5, 0.5])


@pytest.mark.parametrize("n", [3, 4])
def test_search_projections_are_the_exact_projections(n):
    """The linear search's end points are the Euclidean projections of its starts onto the
    search set, against SciPy's SLSQP on every row of the pooled scenes."""
    from scipy.optimize import minimize

    from jaxreasons.inverse._problem import FLOOR, TARGET
    from jaxreasons.inverse._search import search

    rng = np.random.default_rng(40 + n)
    w_true = rng.dirichlet(np.full(n, 4.0))
    scenes = []
    for _ in range(3):
        S = rng.random((12, n))
        scenes.append(Scene(S, int(np.argmax(S @ w_true))))
    region = inverse.consistent_region(scenes=scenes, num_starts=16, lattice=0, dtype="float64")
    problem = region.problem
    starts = rng.dirichlet(np.ones(n), size=12)
    points, _, ok = search(problem, starts, 400)
    assert ok.all()
    A, c = problem.A, problem.strict + TARGET
    for w0, w in zip(starts, points):
        ref = minimize(
            lambda x, w0=w0: 0.5 * np.sum((x - w0) ** 2),
            w0,
            jac=lambda x, w0=w0: x - w0,
            method="SLSQP",
            bounds=[(FLOOR, 1.0)] * n,
            constraints=[
                {"type": "eq", "fun": lambda x: np.sum(x) - 1.0},
                {"type": "ineq", "fun": lambda x: A @ x - c},
            ],
            options={"ftol": 1e-14, "maxiter": 500},
        )
        # SLSQP may stop at its precision limit (status 8) with a feasible optimum
        assert ref.success or ref.status == 8
        assert np.all(A @ ref.x - c >= -1e-9)
        assert np.all(A @ w - c >= -1e-9)
        assert np.linalg.norm(w - w0) <= np.linalg.norm(ref.x - w0) + 1e-9
        np.testing.assert_allclose(w, ref.x, atol=1e-6)


def test_query_options_object_equals_keywords():
    S = random_scores(0)
    opts = inverse.QueryOptions(seed=3, orderings=[("cyclist", "driver")], **FAST)
    a = inverse.consistent_region(S, 1, options=opts)
    b = inverse.consistent_region(S, 1, seed=3, orderings=[("cyclist", "driver")], **FAST)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.area == b.area and a.exact_area == b.exact_area
    # a keyword overrides the field of the options object
    c = inverse.consistent_region(S, 1, options=opts, orderings=None)
    d = inverse.consistent_region(S, 1, seed=3, **FAST)
    np.testing.assert_array_equal(c.points, d.points)
    # one options object serves every query; a keyword a query does not read is refused
    ref = np.array([0.2, 0.5, 0.3])
    shifted = inverse.minimal_shift(S, 1, ref, options=opts)
    assert shifted.distance == inverse.minimal_shift(S, 1, options=opts, reference=ref).distance
    assert inverse.most_balanced(S, 1, options=opts).verified
    with pytest.raises(TypeError, match="unexpected keyword argument 'lattice'"):
        inverse.minimal_shift(S, 1, lattice=4)
    with pytest.raises(TypeError, match="unexpected keyword argument 'edge_margin'"):
        inverse.consistent_region(S, 1, edge_margin=0.1)
    with pytest.raises(jr.InputError, match="options: expected an inverse.QueryOptions"):
        inverse.consistent_region(S, 1, options={"seed": 3})


def test_least_violating_weight_is_the_most_explained_by_both_exact_paths(monkeypatch):
    """Eight random scenes, observed at scattered weights: the least-violating weight explains
    as many scenes as the best point of a fine lattice (NumPy argmax), by the subset margin
    programs and by the mixed-integer program alike."""
    from jaxreasons.inverse import _search

    rng = np.random.default_rng(3)  # a draw where at most 6 of the 8 fit together
    mats = [rng.uniform(0, 1, (12, 3)) for _ in range(8)]
    observed = [int(np.argmax(S @ rng.dirichlet(np.ones(3)))) for S in mats]
    counts = sum(np_explained(S, o, FINE).astype(int) for S, o in zip(mats, observed))
    r = inverse.consistent_region(scenes=[Scene(S, o) for S, o in zip(mats, observed)], **FAST)
    assert not r.consistent and r.status == "inconsistent"
    inc = r.inconsistency
    explained = sum(
        int(np_explained(S, o, inc.least_violating[None])[0]) for S, o in zip(mats, observed)
    )
    assert explained >= counts.max() and explained == round(inc.explained_fraction * 8)
    monkeypatch.setattr(_search, "MAX_ENUMERATED_ITEMS", 8)  # 8 items: the MILP ran above
    subsets = _search.most_explained(r.problem)
    by_subsets = sum(int(np_explained(S, o, subsets[None])[0]) for S, o in zip(mats, observed))
    assert by_subsets == explained
    assert len(inc.violated) == 8 - explained
