"""Inverse at planner scale: the consistent region of five planner steps of about 750
candidates each (n = 3), against a NumPy lattice classification of the same scenes."""

from __future__ import annotations

import time

import numpy as np

from .._harness import Ceilings, Timing, fmt_time, repeat_timer, time_python
from ._common import Config, Row, Section, Target

#: The plan's target for the multi-scene consistent region (s).
TARGET_S = 2.0
#: Target for the hard inverse on five inconsistent planner steps (s), each n in 3..6.
INCONSISTENT_TARGET_S = 1.0
#: Targets for ``prune`` of one planner step (s): n = 3, and n up to 10.
PRUNE_TARGET_S = 0.2
PRUNE_TARGET_S_HIGH = 1.0


def planner_step(seed: int, k: int, n: int = 3) -> np.ndarray:
    """A realistic (K, n) score matrix of one planner step: rows near a concave front
    (directions in the positive orthant at radius 0.95, pulled inward by |N(0, 0.02)|)."""
    rng = np.random.default_rng(seed)
    d = np.abs(rng.normal(size=(k, n))) + 0.05
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.clip(d * (0.95 - np.abs(rng.normal(0.0, 0.02, (k, 1)))), 0.0, 1.0)


def _lattice_area(mats: list[np.ndarray], observed: list[int], cells: np.ndarray) -> float:
    """NumPy baseline: the share of raster cells where every scene's observed row is the
    strict arg max (what a user would write instead)."""
    ok = np.ones(len(cells), bool)
    for S, o in zip(mats, observed):
        sw = cells @ S.T
        best = np.max(np.delete(sw, o, axis=1), axis=1)
        ok &= sw[:, o] > best
    return float(ok.mean())


def _lp_winnable(S: np.ndarray, candidates) -> list[bool]:
    """SciPy baseline: one margin LP (HiGHS) per candidate against every other row, what a
    user would write to find the candidates that can win."""
    from scipy.optimize import linprog

    k, n = S.shape
    out = []
    for a in candidates:
        rivals = np.delete(S, a, axis=0)
        res = linprog(
            np.r_[np.zeros(n), -1.0],
            A_ub=np.hstack([rivals - S[a], np.ones((k - 1, 1))]),
            b_ub=np.zeros(k - 1),
            A_eq=np.r_[np.ones(n), 0.0][None],
            b_eq=[1.0],
            bounds=[(0, None)] * n + [(None, None)],
            method="highs",
        )
        out.append(bool(res.status == 0 and -res.fun > 1e-12 * np.max(np.abs(S))))
    return out


def _prune_rows(config: Config, steps: int, k: int) -> list[Row]:
    """``prune`` on ``steps`` planner steps of ``k`` candidates at n = 3, 6 and 10, beside the
    per-candidate LP (timed on a subset, extrapolated)."""
    from jaxreasons.weights import prune, winnable

    rows = []
    repeat = min(config.repeat, 3)
    for n in (3, 6, 10):
        mats = [planner_step(100 + s, k, n) for s in range(steps)]
        kept = [prune(S)[0] for S in mats]
        engine = time_python(
            lambda mats=mats: [prune(S) for S in mats],
            repeat=repeat,
            warmup=0,
            budget_s=config.budget_s,
        )
        subset = min(k, 60)
        lp = time_python(
            lambda S=mats[0]: _lp_winnable(S, range(subset)),
            repeat=1,
            warmup=0,
            scale=steps * k / subset,
        )
        win = winnable(mats[0])
        if _lp_winnable(mats[0], range(subset)) != win[:subset].tolist():
            raise AssertionError(f"prune n = {n}: winnable disagrees with the per-candidate LP")
        rows.append(
            Row(
                f"prune {steps} x {k}, n = {n}",
                steps * k,
                engine,
                lp,
                extra={"rows kept": f"{sum(len(x) for x in kept)} of {steps * k}"},
            )
        )
    return rows


def inconsistent_steps(steps: int, k: int, n: int, seed: int = 5):
    """``steps`` planner steps whose observed candidates are the winners at independent random
    weights: an inconsistent set of observations, as real choices are (the first draw that
    the SciPy baseline finds inconsistent)."""
    mats = [planner_step(200 + s, k, n) for s in range(steps)]
    for attempt in range(100):
        rng = np.random.default_rng([seed, n, attempt])
        observed = [int(np.argmax(S @ rng.dirichlet(np.ones(n)))) for S in mats]
        if _lp_most_explained(mats, observed) < steps:
            return mats, observed
    raise AssertionError(f"no inconsistent draw of {steps} planner steps at n = {n}")


def _lp_most_explained(mats: list[np.ndarray], observed: list[int]) -> int:
    """SciPy baseline: the most scenes one weight explains, by one margin LP (HiGHS) on every
    rival row of the scenes of each subset, largest subsets first (what a user would write)."""
    import itertools

    from scipy.optimize import linprog

    n = mats[0].shape[1]
    rows = []
    for S, o in zip(mats, observed):
        G = S[o] - np.delete(S, o, axis=0)
        P = G - G.mean(axis=1, keepdims=True)
        rows.append(G / np.maximum(np.linalg.norm(P, axis=1, keepdims=True), 1e-300))
    for size in range(len(mats), 0, -1):
        for members in itertools.combinations(range(len(mats)), size):
            G = np.concatenate([rows[i] for i in members] + [np.eye(n)])
            res = linprog(
                np.r_[np.zeros(n), -1.0],
                A_ub=np.hstack([-G, np.ones((len(G), 1))]),
                b_ub=np.zeros(len(G)),
                A_eq=np.r_[np.ones(n), 0.0][None],
                b_eq=[1.0],
                bounds=[(0, 1)] * n + [(None, 1)],
                method="highs",
            )
            if res.status == 0 and -res.fun > 1e-9:
                return size
    return 0


def _inconsistent_rows(config: Config, steps: int, k: int) -> list[Row]:
    """``consistent_region`` on ``steps`` inconsistent planner steps at n = 3..6: the verdict,
    the least-violating weight and a minimal conflicting set, beside the SciPy subset LPs."""
    from jaxreasons import inverse

    rows = []
    repeat = min(config.repeat, 3)
    for n in (3, 4, 5, 6):
        mats, observed = inconsistent_steps(steps, k, n)
        scenes = [inverse.Scene(S, o) for S, o in zip(mats, observed)]

        def call(scenes=scenes):
            return inverse.consistent_region(scenes=scenes)

        region = call()
        engine = time_python(call, repeat=repeat, warmup=0, budget_s=config.budget_s)
        best = _lp_most_explained(mats, observed)
        lp = time_python(
            lambda mats=mats, observed=observed: _lp_most_explained(mats, observed),
            repeat=1,
            warmup=0,
        )
        inc = region.inconsistency
        if region.consistent or inc is None:
            raise AssertionError(f"inconsistent steps n = {n}: the engine says consistent")
        if round(inc.explained_fraction * steps) != best:
            raise AssertionError(
                f"inconsistent steps n = {n}: least-violating weight explains "
                f"{inc.explained_fraction * steps:g} scenes, the SciPy LPs {best}"
            )
        rows.append(
            Row(
                f"inconsistent {steps} x {k}, n = {n}",
                steps * k,
                engine,
                lp,
                extra={
                    "rows kept": f"{len(region.problem.G)} of {steps * (k - 1)}",
                    "explained": f"{best} of {steps}",
                    "conflicts": str(len(inc.conflicts)),
                },
            )
        )
    return rows


def run(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons import inverse
    from jaxreasons.inverse import _geometry as geo

    steps, k = (5, 750) if not config.quick else (2, 60)
    resolution = 200 if not config.quick else 30
    section = Section(
        "inverse_planner",
        "inverse planner",
        "Inverse at planner scale: five planner steps",
        f"`consistent_region(scenes=[Scene(S_s, o_s) for s in range({steps})])`, each $S_s$ a "
        f"({k}, 3) matrix with rows near a concave front and $o_s$ its winner at a planted "
        "weight, default settings (1,024 Dirichlet starts, 30-division lattice, 400 steps, "
        f"raster resolution {resolution}): per-scene pruning to the facets of the observed "
        "candidate's region, the exact polytope of the intersection, the gradient search and "
        "the raster, all verified by the one tie rule. NumPy baseline: classify the same "
        "raster against every candidate of every scene. *bare kernel*: the exact polytope "
        "of the already pruned rows alone. Rows *prune*: `jaxreasons.weights.prune` on each of "
        "the same number of planner steps at n = 3, 6 and 10 agents; baseline one SciPy margin "
        "LP (HiGHS) per candidate, timed on 60 candidates of the first step and extrapolated "
        "(its answers checked against `winnable` in this run). Rows *inconsistent*: the same "
        "number of planner steps at n = 3..6 whose observed candidates win at independent "
        "random weights, so that no weight explains them all: `consistent_region` gives the "
        "verdict, the least-violating weight and a minimal conflicting set; baseline one SciPy "
        "margin LP (HiGHS) on every rival row per subset of scenes, largest first (the most "
        "scenes one weight explains, checked against the engine's in this run).",
    )
    w_true = np.array([0.3, 0.45, 0.25])
    mats = [planner_step(s, k) for s in range(steps)]
    observed = [int(np.argmax(S @ w_true)) for S in mats]
    scenes = [inverse.Scene(S, o) for S, o in zip(mats, observed)]

    def call():
        return inverse.consistent_region(scenes=scenes, resolution=resolution, dtype=config.dtype)

    t0 = time.perf_counter()
    region = call()
    first = time.perf_counter() - t0
    repeat = min(config.repeat, 3)
    steady, median, count = repeat_timer(call, repeat=repeat, warmup=0, budget_s=config.budget_s)
    engine = Timing(steady, median, max(first - steady, 0.0), count)
    cells = np.asarray(geo.triangle_cells(resolution)[0], np.float64)
    baseline_area = _lattice_area(mats, observed, cells)
    numpy_t = time_python(
        lambda: _lattice_area(mats, observed, cells), repeat=repeat, budget_s=config.budget_s
    )
    problem = region.problem
    exact_t = time_python(problem.exact_polytope, repeat=repeat, budget_s=config.budget_s)
    if not region.consistent or abs(region.area - baseline_area) > 1e-9 + 2.0 / len(cells):
        raise AssertionError(
            f"inverse planner: engine area {region.area} vs NumPy raster "
            f"{baseline_area} (consistent={region.consistent})"
        )
    section.rows.append(
        Row(
            f"{steps} x {k} candidates",
            steps * k,
            engine,
            numpy_t,
            None,
            None,
            exact_t,
            {
                "rows kept": f"{len(problem.G)} of {sum(len(S) - 1 for S in mats)}",
                "exact area": f"{region.exact_area:.3g}",
                "IoU": f"{region.iou:.4f}",
            },
        )
    )
    hard = _inconsistent_rows(config, steps, k)
    section.rows.extend(hard)
    worst = max(row.jax.steady for row in hard)
    section.targets.append(
        Target(
            f"hard inverse on {steps} inconsistent planner steps of about {k} candidates "
            f"(n = 3..6): verdict, least-violating weight and minimal conflicting set under "
            f"{INCONSISTENT_TARGET_S:g} s",
            f"worst {fmt_time(worst)} (n = 3..6)",
            None if config.quick else worst < INCONSISTENT_TARGET_S,
            "" if worst < INCONSISTENT_TARGET_S else "the subset margin programs",
        )
    )
    prune_rows = _prune_rows(config, steps, k)
    section.rows.extend(prune_rows)
    for row in prune_rows:
        n = int(row.label.rsplit("= ", 1)[1])
        limit = PRUNE_TARGET_S if n == 3 else PRUNE_TARGET_S_HIGH
        per_step = row.jax.steady / steps
        section.targets.append(
            Target(
                f"`prune` of one planner step of about {k} candidates at n = {n} under {limit:g} s",
                f"{fmt_time(per_step)} per step",
                None if config.quick else per_step < limit,
                "" if per_step < limit else "the block LP of the undecided candidates",
            )
        )
    section.extra_columns = ("rows kept", "exact area", "IoU", "explained", "conflicts")
    section.notes.append(
        f"First call (with compilation) {fmt_time(first)}; steady {fmt_time(steady)}. The "
        "engine's area comes from the same raster as the baseline's and agrees with it "
        "(checked in this run); the exact area is the polytope's."
    )
    goal = f"{steps} planner steps of about {k} candidates: multi-scene consistent region"
    section.targets.append(
        Target(
            f"{goal} under {TARGET_S:g} s",
            f"{fmt_time(steady)} steady, {fmt_time(first)} first",
            None if config.quick else steady < TARGET_S,
            "" if steady < TARGET_S else "the fixed cost of the vmapped search over its starts",
        )
    )
    return section
