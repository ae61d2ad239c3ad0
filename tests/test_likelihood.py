"""The noisy-choice (logit) inverse: the Newton fit against independent fitters, its region
against an exact raster posterior, coverage on planted data, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons import inverse
from jaxreasons.inverse import Scene


def planted(seed, s, k, w, beta, *, low=0.0):
    """``s`` scenes of ``k`` uniform candidates, choices drawn from the logit at ``beta w``."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(low, 1.0, (s, k, len(w)))
    z = beta * x @ np.asarray(w)
    p = np.exp(z - z.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    c = p.cumsum(axis=1)
    obs = np.minimum((rng.uniform(size=(s, 1)) > c).sum(axis=1), k - 1)
    return x, obs


def numpy_newton(x, obs, iters=60):
    """A plain unconstrained Newton on u (written for the tests; interior optima only)."""
    s, k, n = x.shape
    u = np.zeros(n)
    for _ in range(iters):
        z = x @ u
        p = np.exp(z - z.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        mean = np.einsum("sk,skn->sn", p, x)
        g = (x[np.arange(s), obs] - mean).sum(axis=0)
        h = np.einsum("sk,skn,skm->nm", p, x, x) - mean.T @ mean
        step = np.linalg.solve(h, g)
        u = u + step
        if np.abs(step).max() < 1e-13:
            break
    return u, h


def loglik(x, obs, u):
    z = x @ u
    m = z.max(axis=1, keepdims=True)
    lse = m[:, 0] + np.log(np.exp(z - m).sum(axis=1))
    return float((z[np.arange(len(obs)), obs] - lse).sum())


def scenes_of(x, obs):
    return [Scene(a, int(o)) for a, o in zip(x, obs)]


@pytest.fixture(scope="module")
def data4():
    return planted(1, 120, 8, [0.4, 0.3, 0.2, 0.1], 12.0)


def test_fit_equals_numpy_newton_and_its_covariance(data4):
    x, obs = data4
    u_ref, h_ref = numpy_newton(x, obs)
    fit = inverse.max_likelihood(scenes=scenes_of(x, obs), include_balance=False)
    assert fit.method == "newton" and fit.converged and fit.beta_fitted
    np.testing.assert_allclose(fit.u, u_ref, rtol=0, atol=1e-4 * np.abs(u_ref).max())
    np.testing.assert_allclose(fit.weight, u_ref / u_ref.sum(), atol=1e-4)
    assert abs(fit.beta - u_ref.sum()) < 1e-4 * u_ref.sum()
    assert abs(fit.log_likelihood - loglik(x, obs, u_ref)) < 1e-8
    np.testing.assert_allclose(fit.information, h_ref, rtol=1e-6)
    # delta method by hand: J H^-1 J^T with J = (I - w 1^T) / sum(u)
    w = u_ref / u_ref.sum()
    jac = (np.eye(4) - np.outer(w, np.ones(4))) / u_ref.sum()
    np.testing.assert_allclose(fit.covariance, jac @ np.linalg.inv(h_ref) @ jac.T, atol=1e-8)
    np.testing.assert_allclose(fit.beta_se, np.sqrt(np.linalg.inv(h_ref).sum()), rtol=1e-6)
    np.testing.assert_allclose(np.exp(fit.log_likelihood), np.prod(fit.probabilities))


def test_fit_equals_statsmodels_conditional_logit(data4):
    cl = pytest.importorskip("statsmodels.discrete.conditional_models")
    x, obs = data4
    s, k, n = x.shape
    y = np.zeros((s, k))
    y[np.arange(s), obs] = 1.0
    model = cl.ConditionalLogit(y.ravel(), x.reshape(-1, n), groups=np.repeat(np.arange(s), k))
    ref = model.fit(method="newton", maxiter=100, disp=0, tol=1e-12)
    fit = inverse.max_likelihood(scenes=scenes_of(x, obs), include_balance=False)
    np.testing.assert_allclose(fit.u, ref.params, atol=1e-4)
    np.testing.assert_allclose(np.sqrt(np.diag(fit.covariance_u)), ref.bse, rtol=1e-4)
    assert abs(fit.log_likelihood - ref.llf) < 1e-6


def test_balance_model_has_the_convex_optimum_where_interior(data4):
    from jaxreasons.weights._ties import balance_np

    x, obs = data4
    plain = inverse.max_likelihood(scenes=scenes_of(x, obs), include_balance=False)
    paper = inverse.max_likelihood(scenes=scenes_of(x, obs))
    assert paper.method == "newton" and paper.include_balance
    np.testing.assert_allclose(paper.weight, plain.weight, atol=1e-12)
    b = float(balance_np(plain.weight))
    assert abs(paper.beta * b - plain.beta) < 1e-9 * plain.beta
    assert abs(paper.log_likelihood - plain.log_likelihood) < 1e-9
    # and no nearby (w, beta) of the paper's model does better
    rng = np.random.default_rng(3)
    for _ in range(20):
        w = np.abs(paper.weight + rng.normal(0, 0.01, 4))
        w /= w.sum()
        for beta in (paper.beta * 0.97, paper.beta * 1.03):
            assert loglik(x, obs, beta * float(balance_np(w)) * w) <= paper.log_likelihood


def test_weight_at_zero_is_exact_against_bounded_quasi_newton():
    from scipy.optimize import minimize

    # the third reason pulls the wrong way: its unconstrained coefficient is negative
    x, obs = planted(2, 150, 6, [0.6, 0.5, -0.1], 10.0)
    fit = inverse.max_likelihood(scenes=scenes_of(x, obs), include_balance=False)
    assert fit.u[2] == 0.0 and fit.weight[2] == 0.0

    def f(u):
        return -loglik(x, obs, u)

    ref = minimize(f, np.ones(3), method="L-BFGS-B", bounds=[(0, None)] * 3, tol=1e-14)
    np.testing.assert_allclose(fit.u, ref.x, atol=1e-4)
    assert fit.log_likelihood >= -ref.fun - 1e-9


def test_given_beta_is_a_fit_on_the_scaled_simplex(data4):
    from scipy.optimize import minimize

    x, obs = data4
    fit = inverse.max_likelihood(scenes=scenes_of(x, obs), include_balance=False, beta=5.0)
    assert not fit.beta_fitted and fit.beta == 5.0 and fit.num_parameters == 3
    cons = {"type": "eq", "fun": lambda w: w.sum() - 1.0}
    ref = minimize(
        lambda w: -loglik(x, obs, 5.0 * w),
        np.full(4, 0.25),
        method="SLSQP",
        bounds=[(0, 1)] * 4,
        constraints=[cons],
        options={"ftol": 1e-14, "maxiter": 500},
    )
    np.testing.assert_allclose(fit.weight, ref.x, atol=1e-4)
    assert abs(fit.weight.sum() - 1.0) < 1e-12


def raster_posterior(x, obs, fit, half=5.0, m=45, ms=21):
    """The exact posterior of w under a flat prior on u (u = s w, du = s^2 ds dA), on a
    raster of the simplex's tangent plane around the estimate, beta integrated out."""
    basis = np.linalg.svd(np.eye(3) - 1.0 / 3.0)[0][:, :2]
    c2 = basis.T @ fit.covariance @ basis
    sd = np.sqrt(np.diag(c2))
    a = np.linspace(-half * sd[0], half * sd[0], m)
    b = np.linspace(-half * sd[1], half * sd[1], m)
    grid = fit.weight + (np.stack(np.meshgrid(a, b, indexing="ij"), -1) @ basis.T).reshape(-1, 3)
    grid = grid[(grid > 0).all(axis=1)]
    s_sd = fit.beta_se
    svals = np.linspace(max(fit.beta - half * s_sd, 1e-6), fit.beta + half * s_sd, ms)
    z = np.einsum("skn,gn->gsk", x, grid)  # (G, S, K) at s = 1
    post = np.zeros(len(grid))
    logs = []
    for s in svals:
        zz = s * z
        mx = zz.max(axis=2, keepdims=True)
        lse = mx[..., 0] + np.log(np.exp(zz - mx).sum(axis=2))
        logs.append((zz[:, np.arange(len(obs)), obs] - lse).sum(axis=1) + 2 * np.log(s))
    logs = np.asarray(logs)  # (ms, G)
    post = np.exp(logs - logs.max()).sum(axis=0)
    return grid, post / post.sum()


def test_region_matches_exact_raster_posterior():
    x, obs = planted(4, 250, 4, [0.5, 0.3, 0.2], 9.0)
    fit = inverse.max_likelihood(scenes=scenes_of(x, obs), include_balance=False)
    region = fit.region(0.95)
    grid, post = raster_posterior(x, obs, fit)
    mean = post @ grid
    cov = (grid - mean).T @ ((grid - mean) * post[:, None])
    sd = np.sqrt(np.diag(fit.covariance))
    assert np.all(np.abs(mean - fit.weight) < 0.15 * sd)
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), sd, rtol=0.1)
    mass = post[region.contains(grid)].sum()
    assert 0.93 <= mass <= 0.97
    # the polygon traces the boundary: its points sit at the region's quantile
    assert region.polygon.shape[1] == 3 and len(region.polygon) >= 90
    np.testing.assert_allclose(region.distance(region.polygon), region.quantile, rtol=1e-6)
    np.testing.assert_allclose(region.polygon.sum(axis=1), 1.0)


def test_polygon_is_clipped_to_the_simplex():
    x, obs = planted(5, 40, 4, [0.85, 0.1, 0.05], 6.0)
    fit = inverse.max_likelihood(scenes=scenes_of(x, obs), include_balance=False)
    poly = fit.region(0.99).polygon
    assert (poly >= 0).all() and (poly <= 1).all()
    lo, hi = fit.region(0.99).intervals.T
    assert (lo >= 0).all() and (hi <= 1).all() and np.all(lo <= fit.weight)


def test_coverage_of_the_95_region_on_planted_data():
    """200 repetitions: the 95 % region covers the planted weight at a rate inside the
    binomial band [0.90, 0.99] (a miscalibrated region, e.g. one standard error too narrow
    or the wrong degrees of freedom, falls outside it)."""
    from jaxreasons.inverse import _likelihood, _logit

    w_true = np.array([0.5, 0.3, 0.2])
    hits = 0
    for rep in range(200):
        x, obs = planted(100 + rep, 150, 4, w_true, 8.0)
        d = _logit.design(list(x), obs)
        cf = _likelihood.convex_fit(
            lambda u, d=d: _logit.derivatives(d, u),
            lambda u, d=d: _logit.log_likelihood(d, u),
            3,
            1e-2,
            1e4,
        )
        region = _likelihood.wald_region(cf.weight, cf.covariance_w, 0.95, ("a", "b", "c"))
        hits += bool(region.contains(w_true))
    assert 0.90 <= hits / 200 <= 0.99


def test_bad_input_gets_one_line():
    x, obs = planted(6, 10, 4, [0.4, 0.4, 0.2], 5.0)
    const = x.copy()
    const[:, :, 1] = 0.5
    with pytest.raises(jr.InputError, match=r"agent_scores\[:, 1\] \(driver\).*constant"):
        inverse.max_likelihood(scenes=scenes_of(const, obs))
    with pytest.raises(jr.InputError, match="non-empty list of scenes"):
        inverse.max_likelihood(scenes=[])
    with pytest.raises(jr.InputError, match=r"observed: expected one of the candidates"):
        inverse.max_likelihood(x[0], "T9")
    dup = x.copy()
    dup[:, :, 2] = 0.5 * dup[:, :, 0] + 0.5 * dup[:, :, 1]
    with pytest.raises(jr.InputError, match="linearly dependent"):
        inverse.max_likelihood(scenes=scenes_of(dup, obs))
    with pytest.raises(jr.InputError, match="level"):
        inverse.max_likelihood(scenes=scenes_of(x, obs), level=1.5)


# ---- held-out checks and model comparison ------------------------------------------------------


def test_folds_partition_the_scenes_without_leaking(data4):
    x, obs = data4
    folds = inverse.kfold(len(obs), 5)
    every = np.concatenate(folds)
    assert sorted(every.tolist()) == list(range(len(obs)))
    assert all(np.all(np.diff(f) == 1) for f in folds)  # contiguous: one time block each
    rand = inverse.kfold(len(obs), 4, contiguous=False, seed=1)
    assert sorted(np.concatenate(rand).tolist()) == list(range(len(obs)))
    ho = inverse.held_out(scenes=scenes_of(x, obs), folds=5)
    lp, top1 = [], []
    for test, w in zip(ho.folds, ho.fold_weights):
        train = np.setdiff1d(np.arange(len(obs)), test)
        # each fold's weight is the fit of exactly its training scenes
        u, _ = numpy_newton(x[train], obs[train])
        np.testing.assert_allclose(w, u / u.sum(), atol=1e-6)
        z = x[test] @ u
        lse = np.log(np.exp(z - z.max(1, keepdims=True)).sum(1)) + z.max(1)
        lp.extend(z[np.arange(len(test)), obs[test]] - lse)
        top1.extend(np.argmax(z, axis=1) == obs[test])
    assert abs(ho.model.log_loss + np.mean(lp)) < 1e-8
    assert abs(ho.model.top1 - np.mean(top1)) < 1e-12
    uniform = ho.baselines[0]
    assert uniform.name == "uniform" and abs(uniform.log_loss - np.log(8)) < 1e-12
    assert ho.model.log_loss < ho.baselines[1].log_loss < uniform.log_loss
    assert abs(ho.pseudo_r2 - (1 - np.sum(lp) / (-len(obs) * np.log(8)))) < 1e-9
    assert "McFadden" in ho.summary()


def test_planner_cost_baseline_ranks_by_logged_cost(data4):
    x, obs = data4
    costs = [-(s @ np.array([0.4, 0.3, 0.2, 0.1])) for s in x]  # the planted utility, as a cost
    ho = inverse.held_out(scenes=scenes_of(x, obs), folds=4, costs=costs)
    cost = ho.baselines[2]
    assert cost.name == "planner cost"
    expected = np.mean([np.argmin(c) == o for c, o in zip(costs, obs)])
    assert abs(cost.top1 - expected) < 1e-12
    with pytest.raises(jr.InputError, match=r"costs\[0\]: expected 8 costs"):
        inverse.held_out(scenes=scenes_of(x, obs), costs=[c[:3] for c in costs])


def test_compare_reasons_aic_bic_and_nested_ratio_test(data4):
    from scipy.stats import chi2

    x, obs = data4
    sets = {"ab": ["agent1", "agent2"], "abc": [0, 1, 2], "all": [0, 1, 2, 3]}
    cmp = inverse.compare_reasons(sets, scenes=scenes_of(x, obs), folds=4)
    ll = {}
    for name, cols in (("ab", [0, 1]), ("abc", [0, 1, 2]), ("all", [0, 1, 2, 3])):
        u, _ = numpy_newton(x[:, :, cols], obs)
        ll[name] = loglik(x[:, :, cols], obs, u)
    for fit in cmp.sets:
        assert abs(fit.log_likelihood - ll[fit.name]) < 1e-8
        k = fit.num_parameters
        assert abs(fit.aic - (2 * k - 2 * ll[fit.name])) < 1e-7
        assert abs(fit.bic - (k * np.log(len(obs)) - 2 * ll[fit.name])) < 1e-7
    pairs = {(t.small, t.big): t for t in cmp.tests}
    assert set(pairs) == {("ab", "abc"), ("ab", "all"), ("abc", "all")}
    t = pairs[("ab", "all")]
    assert t.df == 2 and abs(t.statistic - 2 * (ll["all"] - ll["ab"])) < 1e-7
    assert abs(t.p_value - chi2.sf(t.statistic, 2)) < 1e-12
    # the planted third reason (weight 0.2) is needed: the test rejects dropping it
    assert pairs[("ab", "abc")].p_value < 1e-3
    with pytest.raises(jr.InputError, match=r"reason_sets.bad: expected agents among"):
        inverse.compare_reasons({"bad": ["nobody"]}, scenes=scenes_of(x, obs))


# ---- the command line --------------------------------------------------------------------------


def _write_scores(folder, x):
    paths = []
    for i, s in enumerate(x):
        p = folder / f"s{i:02d}.csv"
        rows = ["candidate,policymaker,driver,cyclist"]
        rows += [f"T{k + 1}," + ",".join(repr(float(v)) for v in r) for k, r in enumerate(s)]
        p.write_text("\n".join(rows) + "\n")
        paths.append(str(p))
    return paths


def test_cli_likelihood_report(tmp_path, capsys):
    import json

    from jaxreasons.cli import main

    x, obs = planted(7, 24, 5, [0.5, 0.3, 0.2], 10.0)
    args = ["inverse"]
    for p, o in zip(_write_scores(tmp_path, x), obs):
        args += ["--scores", p, "--observed", f"T{o + 1}"]
    out = tmp_path / "out"
    rc = main(
        args
        + ["--likelihood-only", "--folds", "4", "--compare", "two=policymaker,driver"]
        + ["--out", str(out), "--level", "0.9"]
    )
    text = capsys.readouterr().out
    assert rc == 0 and "max likelihood:" in text and "90% intervals" in text
    assert "McFadden" in text and "likelihood ratio two inside" not in text  # one set only
    data = json.loads((out / "inverse.json").read_text())
    u_ref, _ = numpy_newton(x, obs)
    np.testing.assert_allclose(data["max_likelihood"]["weight"], u_ref / u_ref.sum(), atol=1e-4)
    assert len(data["max_likelihood"]["region"]["polygon"]) >= 3
    assert len(data["held_out"]["folds"]) == 4
    assert (out / "inverse.png").exists() and "## Noisy-choice" in (out / "inverse.md").read_text()


def test_cli_likelihood_bad_input_one_line(tmp_path, capsys):
    from jaxreasons.cli import main

    x, obs = planted(8, 3, 4, [0.5, 0.3, 0.2], 5.0)
    x[:, :, 2] = 0.25
    paths = _write_scores(tmp_path, x)
    args = ["inverse", "--likelihood-only"]
    for p in paths:
        args += ["--scores", p, "--observed", "T1"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cyclist" in err[0] and "constant" in err[0]
    bad = ["inverse", "--likelihood-only", "--scores", paths[0], "--observed", "T9"]
    assert main(bad) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "T9" in err[0]
    assert main(["inverse", "--likelihood-only"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


# ---- a planner's logged cost terms as criteria -------------------------------------------------


def _planner_step(rng, k, lam, ranges):
    scene, raw, o = _planner_dict(rng, k, lam, ranges)
    return jr.io.scenario_from_dict(scene), raw, o


def _planner_dict(rng, k, lam, ranges):
    raw = rng.uniform(0.0, 1.0, (k, len(lam))) * ranges
    z = -(raw @ lam)
    p = np.exp(z - z.max())
    p /= p.sum()
    o = int(rng.choice(k, p=p))
    cands = {}
    for a in range(k):
        cost = {f"t{j}": float(raw[a, j]) for j in range(len(lam))}
        cost["flat"] = 2.0  # constant everywhere: dropped
        cost["cumulative_weighted"] = float(raw[a] @ lam)
        cands[f"traj{a}"] = {
            "x": [1.75] * 4,
            "y": [0.0, 3.0 + 0.1 * a, 6.0, 9.0],
            "metadata": {"cost": cost},
        }
    scene = {
        "format": 2,
        "dt": 0.5,
        "road": {"lines": [{"kind": "no_passing", "points": [[0.0, -20.0], [0.0, 200.0]]}]},
        "candidates": cands,
        "entities": {},
        "observed": f"traj{o}",
    }
    return scene, raw, o


def test_cost_terms_as_criteria_map_back_to_planner_units():
    rng = np.random.default_rng(12)
    lam, ranges = np.array([3.0, 0.5, 0.02]), np.array([1.0, 10.0, 100.0])
    steps = [_planner_step(rng, 10, lam, ranges) for _ in range(100)]
    crit = inverse.cost_criteria([s for s, _, _ in steps])
    assert crit.terms == ("t0", "t1", "t2") and crit.dropped == ("flat",)
    fit = inverse.max_likelihood(scenes=list(crit.scenes), include_balance=False)
    # the affine map is a reparametrisation: the fit on -cost directly gives the same lambda
    raw = np.stack([r for _, r, _ in steps])
    obs = np.array([o for _, _, o in steps])
    u_ref, _ = numpy_newton(-raw, obs)
    np.testing.assert_allclose(crit.to_planner(fit.weight, fit.beta), u_ref, rtol=1e-6)
    # the planted multipliers, as a weight on the mapped scores, lie in the fit's 99 % region
    w_true = lam * (crit.high - crit.low)
    assert fit.region(0.99).contains(w_true / w_true.sum())
    np.testing.assert_allclose(crit.scores(raw[0]), crit.scenes[0].scores, atol=1e-12)
    ho = inverse.held_out(scenes=list(crit.scenes), folds=3, costs=list(crit.costs))
    cost = next(b for b in ho.baselines if b.name == "planner cost")
    # the planner's own ranking is the planted utility: as good as the fitted reasons
    assert abs(cost.log_loss - ho.model.log_loss) < 0.05
    with pytest.raises(jr.InputError, match="terms: expected cost terms logged"):
        inverse.cost_criteria([s for s, _, _ in steps[:2]], terms=["nope"])


def test_cli_planner_costs_criteria(tmp_path, capsys):
    import json

    from jaxreasons.cli import main

    rng = np.random.default_rng(13)
    lam, ranges = np.array([3.0, 0.5, 0.02]), np.array([1.0, 10.0, 100.0])
    paths = []
    for i in range(12):
        scene, _, _ = _planner_dict(rng, 8, lam, ranges)
        path = tmp_path / f"step_{i:04d}.json"
        path.write_text(json.dumps(scene))
        paths.append(str(path))
    out = tmp_path / "out"
    args = ["inverse", *paths, "--likelihood-only", "--criteria", "planner-costs"]
    assert main(args + ["--folds", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "multipliers of the logged cost terms" in text and "dropped: flat" in text
    data = json.loads((out / "inverse.json").read_text())
    assert data["criteria"]["terms"] == ["t0", "t1", "t2"]
    assert [b["name"] for b in data["held_out"]["baselines"]][-1] == "planner cost"
    assert main(["inverse", *paths[:2], "--likelihood", "--criteria", "planner-costs"]) == 2
    assert "--likelihood-only" in capsys.readouterr().err


def test_cost_criteria_of_a_real_planner_log():
    from pathlib import Path

    from jaxreasons.adapters.planner_log import read_planner_log

    log = Path(__file__).parent / "data" / "frenetix" / "trajectories.csv"
    crit = inverse.cost_criteria(read_planner_log(log))
    assert crit.terms == (
        "distance_to_reference_path",
        "lateral_jerk",
        "longitudinal_jerk",
        "prediction",
        "velocity_offset",
    )
    assert "velocity" in crit.dropped and len(crit.scenes) == 2
    # the executed candidate is the one of least logged total: the choices are separable
    for scene, cost in zip(crit.scenes, crit.costs):
        assert scene.observed == int(np.argmin(cost))
    fit = inverse.max_likelihood(
        scenes=list(crit.scenes), agent_names=crit.terms, include_balance=False
    )
    assert fit.explained.all() and fit.separable
