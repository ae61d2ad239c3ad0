"""The search for the claims-fitted setting (jaxreasons.paper._search), its stored result, the
fragility table, and the claims-fitted preset.

The stored setting is re-checked here without the search code: the scenario is built with
``overtaking`` from the JSON values, scored with ``evaluate``, and the claims are tested on a
weight lattice in plain NumPy (the balance function written out from the paper's eq. 6).
"""

import json

import numpy as np
import pytest

from jaxreasons.paper.search import FITTED_PATH

DOC = json.loads(FITTED_PATH.read_text())
VALUES = DOC["search"]["values"]
NAMES = [r["name"] for r in DOC["space"]]
SPAN = {r["name"]: r["high"] - r["low"] for r in DOC["space"]}


def build(values):
    from jaxreasons.scenarios import overtaking

    reasons = ("k1", "k2", "k3", "k4", "d_th", "t_th", "d_driver", "t_driver")
    return overtaking(
        "paper",
        parameters={k: values[k] for k in reasons},
        threshold=values["threshold"],
        clearances=(values["c1"], values["c2"], values["c3"]),
        acceleration=values["acceleration"],
        manoeuvre_duration=values["manoeuvre_duration"],
    )


def scores_of(values):
    from jaxreasons import agent_scores

    scores = agent_scores(build(values).scenario)
    return np.asarray(scores, dtype=float)


def lattice(n):
    pts = [(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)]
    return np.asarray(pts, float) / n


def balance_np(w):
    w_star = np.full(3, 1 / 3)
    rms = np.sqrt(np.mean((w - w_star) ** 2, axis=-1))
    return (1 - rms / np.linalg.norm(w_star)) * np.min(w / w_star, axis=-1)


def winner(S, w):
    s = S @ np.asarray(w, float)
    order = np.argsort(-s)
    return int(order[0]) if s[order[0]] - s[order[1]] > 1e-9 else -1


def exact_areas(values):
    from jaxreasons import winner_regions

    return np.array([r.area for r in winner_regions(scores_of(values))])


def test_the_stored_setting_is_in_its_ranges_and_at_the_stated_distance():
    assert DOC["search"]["found"]
    u = [(VALUES[r["name"]] - r["default"]) / (r["high"] - r["low"]) for r in DOC["space"]]
    assert np.sqrt(np.sum(np.square(u))) == pytest.approx(DOC["search"]["distance"], abs=1e-9)
    for r in DOC["space"]:
        assert r["low"] <= VALUES[r["name"]] <= r["high"], r["name"]


@pytest.mark.slow
def test_every_parameter_claim_holds_at_the_stored_setting_on_a_dense_lattice(dtype):
    S = scores_of(VALUES)  # (4, 3): T1..T4 x policymaker, driver, cyclist, in `dtype`
    w = lattice(90)
    b = balance_np(w)
    balanced = b[:, None] * (w @ S.T)
    edge = np.any(w == 0, axis=1)
    assert np.all(balanced[edge] == 0)  # edges: every score 0, no preference
    eq = S @ np.full(3, 1 / 3)
    assert np.argmax(eq) == 0 and np.argmin(eq) == 3
    assert winner(S, (0.1, 0.8, 0.1)) == 0  # strong driver: T1
    assert winner(S, (0.1, 0.1, 0.8)) == 2  # strong cyclist: T3
    assert winner(S, (0.8, 0.1, 0.1)) == 3  # strong policymaker: T4
    inner = balanced[~edge]
    best = np.argmax(inner, axis=1)
    t2_lead = inner[:, 1] - np.max(np.delete(inner, 1, axis=1), axis=1)
    assert not np.any((best == 1) & (t2_lead > 0))  # T2 wins at no interior lattice point
    assert exact_areas(VALUES)[1] == 0.0
    assert {0, 2, 3} <= set(best.tolist())
    assert str(build(VALUES).scenario.params.k1.dtype) == str(dtype)  # x64 as asked


def test_t2_margin_is_the_largest_lead_over_the_triangle():
    import jax.numpy as jnp

    from jaxreasons.paper._space import claim_margins

    rng = np.random.default_rng(3)
    w = lattice(200)
    for _ in range(20):
        S = rng.uniform(0.3, 1.0, (4, 3))
        lead = np.min(S[1] @ w.T - S[[0, 2, 3]] @ w.T, axis=0)
        got = -float(claim_margins(jnp.asarray(S, jnp.float32))[5])
        assert got >= lead.max() - 1e-5
        assert got <= lead.max() + 0.02  # the lattice's spacing bounds the gap
        eq = S @ np.full(3, 1 / 3)
        m = np.asarray(claim_margins(jnp.asarray(S, jnp.float32)))
        assert (m[0] > 0) == (np.argmax(eq) == 0)
        assert m[4] == pytest.approx(
            S[3] @ [0.8, 0.1, 0.1] - max(S[:3] @ [0.8, 0.1, 0.1]), abs=1e-5
        )


def test_claim_subsets_and_conflicts_from_margins():
    from jaxreasons.paper import _search
    from jaxreasons.paper import _space as sp

    good = 1.0
    m = np.array(
        [
            [good, good, good, -good, good, 0.0],  # all but strong-cyclist
            [good, good, -good, good, -good, -good],  # driver, policymaker, t2 fail
        ]
    )
    theta = np.repeat(sp.DEFAULT[None], 2, axis=0)
    b = sp.Batch(theta, np.array([True, True]), np.zeros((2, 4, 3)), m, np.zeros(2), np.zeros(2))
    subsets, conflicts = _search.claim_subsets(b)
    assert [s["claims"] for s in subsets] == [
        ["equal-best", "equal-worst", "strong-driver", "strong-policymaker", "t2-nowhere"]
    ]
    assert ["strong-driver", "strong-cyclist"] in conflicts
    assert ["strong-cyclist", "strong-policymaker"] in conflicts
    assert ["equal-best", "equal-worst"] not in conflicts


@pytest.mark.slow
def test_sensitivity_table_agrees_with_finite_differences_of_exact_areas():
    step = DOC["sensitivity"]["step"]
    table = DOC["sensitivity"]["d_area_du"]
    np.testing.assert_allclose(
        exact_areas(VALUES),
        [DOC["sensitivity"]["areas"][k] for k in ("T1", "T2", "T3", "T4")],
        atol=1e-4,
    )
    for name in ("k1", "k3", "acceleration"):
        h = step * SPAN[name]
        up, down = dict(VALUES), dict(VALUES)
        up[name] += h
        down[name] -= h
        fd = (exact_areas(up) - exact_areas(down)) / (2 * step)
        np.testing.assert_allclose(
            fd, [table[name][k] for k in ("T1", "T2", "T3", "T4")], atol=5e-3, err_msg=name
        )


def claims_hold(values):
    S = scores_of(values)
    eq = S @ np.full(3, 1 / 3)
    return (
        np.argmax(eq) == 0
        and np.argmin(eq) == 3
        and winner(S, (0.1, 0.8, 0.1)) == 0
        and winner(S, (0.1, 0.1, 0.8)) == 2
        and winner(S, (0.8, 0.1, 0.1)) == 3
        and exact_areas(values)[1] == 0.0
    )


@pytest.mark.slow
def test_fragility_moves_keep_and_then_flip_the_verdicts():
    rows = [r for r in DOC["fragility"] if r["down"] is not None and r["down"] > 0]
    assert rows
    for r in rows[:3]:
        name, move = r["name"], r["down"]
        inside, outside = dict(VALUES), dict(VALUES)
        inside[name] -= 0.5 * move
        outside[name] -= min(1.2 * move, move + 0.02 * SPAN[name])
        if outside[name] < r["low"]:
            continue
        assert claims_hold(inside), name
        assert not claims_hold(outside), name


@pytest.mark.slow
def test_search_is_deterministic_for_a_seed_and_its_margins_match_the_builder():
    from jaxreasons.paper import _search
    from jaxreasons.paper import _space as sp

    ev = sp.Evaluator(batch=_search.TINY.batch)
    first = _search.search(_search.TINY, seed=5, ev=ev).to_dict()
    second = _search.search(_search.TINY, seed=5, ev=ev).to_dict()
    for d in (first, second):
        d.pop("elapsed_s")
        for stage in d["stages"].values():
            stage.pop("elapsed_s", None)
    assert first == second
    theta = np.array([VALUES[k] for k in sp.NAMES])
    b = ev.evaluate(theta[None])
    np.testing.assert_allclose(b.scores[0], scores_of(VALUES), atol=1e-5)
    assert b.valid[0]
    # robustness to 1 % moves agrees with the fragility table: some value flips a claim
    # within 1 % of its range at the fitted setting, none at the stored robust one
    short = [
        r
        for r in DOC["fragility"]
        for move in (r["down"], r["up"])
        if move is not None and move < 0.01 * SPAN[r["name"]]
    ]
    assert bool(_search.robust(ev, theta)[0]) is (not short) is False
    sturdy = DOC["search"]["robust"]["values"]
    assert _search.robust(ev, np.array([sturdy[k] for k in sp.NAMES]))[0]


@pytest.mark.slow
def test_cli_reproduce_claims_fitted(tmp_path, capsys):
    from jaxreasons.cli import main

    assert (
        main(
            [
                "reproduce",
                "--preset",
                "claims-fitted",
                "--out",
                str(tmp_path / "r"),
                "--divisions",
                "12",
                "--no-figures",
            ]
        )
        == 0
    )
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    verdicts = {c["key"]: c["holds"] for c in report["claims"]}
    for key in (
        "equal-weights",
        "strong-driver",
        "strong-cyclist",
        "strong-policymaker",
        "edges-zero",
        "t2-region",
    ):
        assert verdicts[key], key
    assert not verdicts["balance-point"]  # B = 0.487 does not depend on reason parameters
    assert report["fitted"]["values"] == VALUES
    assert report["config"]["parameters"]["k4"] == pytest.approx(VALUES["k4"])
    assert "fitted values" in capsys.readouterr().out


def test_search_command_refuses_a_negative_seed(capsys):
    from jaxreasons.paper.search import main

    assert main(["--seed", "-1", "--out", "unused.json"]) == 2
    assert "--seed" in capsys.readouterr().err
    # a tiny budget never replaces the stored preset by default
    assert main(["--budget", "tiny"]) == 2
    assert "--out" in capsys.readouterr().err


def test_claims_fitted_overrides_merge_the_reason_parameters(monkeypatch):
    import jaxreasons.paper._reproduce as rp

    seen = {}

    def fake(preset, **kw):
        seen.update(kw, preset=preset)
        raise RuntimeError("stop")

    monkeypatch.setattr("jaxreasons.scenarios.overtaking", fake)
    with pytest.raises(RuntimeError):
        rp.reproduce("claims-fitted", parameters={"k1": 0.5})
    assert seen["preset"] == "paper"
    assert seen["parameters"]["k1"] == 0.5
    assert seen["parameters"]["k4"] == pytest.approx(VALUES["k4"])
    assert seen["acceleration"] == pytest.approx(VALUES["acceleration"])
