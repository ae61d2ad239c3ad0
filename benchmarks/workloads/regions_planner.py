"""Exact winner regions at planner scale: n = 3 with 10^3 and 10^4 candidates, and every
region's vertices and volume at n = 6, K = 100 and n = 8, K = 50, beside scipy's own calls
and a NumPy Monte Carlo estimate of the same areas."""

from __future__ import annotations

import collections
import math
import time

import numpy as np

from .._harness import Timing, fmt_ratio, fmt_time, time_python
from ._common import Config, Row, Section, Target

#: The (n, K) sizes of the full run, in order (``--quick``: ``QUICK_SIZES``).
SIZES: tuple[tuple[int, int], ...] = ((3, 10**3), (3, 10**4), (6, 100), (8, 50))
QUICK_SIZES: tuple[tuple[int, int], ...] = ((3, 200), (5, 20))

#: The plan's targets for n = 3 winner_regions (s), by K.
TARGETS_S = {10**3: 0.05, 10**4: 0.5}
#: For n >= 4: every region's vertices and volume within this factor of scipy's own calls.
LIBRARY_FACTOR = 2.0
_MC_SAMPLES = 10**6
#: Cap on samples x candidates of the NumPy Monte Carlo baseline (its time grows with both).
_MC_WORK = 10**9
#: Wall time given to scipy's own calls per row (s): at n = 8 its hull volumes take minutes
#: (0.4 to 27 s per region), so it runs on the smallest regions that fit and the rest of its
#: time is extrapolated by vertex count.
SCIPY_BUDGET_S = 60.0


def planner_step(seed: int, k: int, n: int) -> np.ndarray:
    """A (K, n) matrix with rows near a concave front (many candidates on the hull)."""
    rng = np.random.default_rng(seed)
    d = np.abs(rng.normal(size=(k, n))) + 0.05
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.clip(d * (0.95 - np.abs(rng.normal(0.0, 0.02, (k, 1)))), 0.0, 1.0)


def numpy_monte_carlo(S: np.ndarray, num: int, seed: int = 0) -> np.ndarray:
    """What a user would write instead: uniform weights, arg max, win shares (chunked)."""
    rng = np.random.default_rng(seed)
    counts = np.zeros(S.shape[0])
    done = 0
    while done < num:
        m = min(50_000, num - done)
        w = rng.dirichlet(np.ones(S.shape[1]), size=m)
        counts += np.bincount(np.argmax(w @ S.T, axis=1), minlength=S.shape[0])
        done += m
    return counts / num


def scipy_regions(S: np.ndarray, kept: np.ndarray, budget_s: float | None = None) -> dict:
    """scipy's own calls for the same regions: per kept candidate one HalfspaceIntersection
    (interior point from linprog) and one ConvexHull volume (default options); returns
    ``{candidate: area}`` for the candidates done before ``budget_s`` ran out."""
    from scipy.optimize import linprog
    from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

    n = S.shape[1]
    u, _, _ = np.linalg.svd(np.eye(n) - 1.0 / n)
    Q = u[:, : n - 1]
    w0 = np.full(n, 1.0 / n)
    simplex = ConvexHull((np.eye(n) - w0) @ Q).volume
    start = time.perf_counter()
    areas = {}
    for a in kept:
        if budget_s is not None and time.perf_counter() - start > budget_s:
            break
        others = kept[kept != a]
        G = np.vstack([(S[a] - S[others]) @ Q, Q])  # (S_a - S_b).w >= 0 and w >= 0
        h = np.concatenate([-(S[a] - S[others]) @ w0, -w0])
        norm = np.linalg.norm(G, axis=1)
        G, h = G / norm[:, None], h / norm
        res = linprog(
            np.r_[np.zeros(n - 1), -1.0],
            A_ub=np.hstack([-G, np.ones((len(G), 1))]),
            b_ub=-h,
            bounds=[(None, None)] * (n - 1) + [(None, 1.0)],
            method="highs",
        )
        if res.status != 0 or res.x[-1] <= 1e-9:
            areas[int(a)] = 0.0
            continue
        pts = HalfspaceIntersection(np.hstack([-G, h[:, None]]), res.x[:-1]).intersections
        pts = np.unique(np.round(pts, 12), axis=0)  # a degenerate vertex comes out repeatedly
        try:
            areas[int(a)] = ConvexHull(pts).volume / simplex
        except QhullError:
            areas[int(a)] = ConvexHull(pts, qhull_options="QJ").volume / simplex
    return areas


def run(config: Config, ceilings) -> Section:
    from jaxreasons.weights import prune, winner_regions

    section = Section(
        "regions_planner",
        "regions",
        "Exact winner regions at planner scale",
        "`winner_regions(S)` on random (K, n) matrices: hull pruning first, then for n = 3 one "
        "Qhull half-space intersection of the upper envelope (every region at once), for "
        "n >= 4 one Qhull intersection per winnable candidate with a Chebyshev-centre "
        "interior point and the region's exact volume (vectorised over the face lattice for "
        "simple regions). *NumPy*: a Monte Carlo estimate of the same "
        f"areas from min({_MC_SAMPLES:,}, 10^9 / K) uniform weights (what a user would write "
        "instead). *bare*: scipy's own calls (n = 3: the envelope's one HalfspaceIntersection; "
        "n >= 4: per region linprog + HalfspaceIntersection + ConvexHull volume with default "
        f"options, smallest regions first, on those that fit in {SCIPY_BUDGET_S:.0f} s, the "
        "rest extrapolated by vertex count: a lower bound, since the hull's cost grows faster; "
        "pruning not included).",
    )
    rng = np.random.default_rng(0)
    sizes = QUICK_SIZES if config.quick else SIZES
    repeat = min(config.repeat, 5)
    for n, k in sizes:
        S = rng.random((k, n))
        heavy = n >= 6
        out: list = []
        engine = time_python(
            lambda S=S: out.append(winner_regions(S)),
            repeat=2 if heavy else repeat,
            warmup=0 if heavy else 1,
            budget_s=None if heavy else config.budget_s,
        )
        regions = out[0]
        area = sum(r.area for r in regions)
        if abs(area - 1.0) > 1e-9:
            raise AssertionError(f"regions n = {n}, K = {k}: areas sum to {area}")
        mc_n = min(_MC_SAMPLES, _MC_WORK // k) if not config.quick else 20_000
        shares: list = []
        numpy_t = time_python(
            lambda S=S, m=mc_n: shares.append(numpy_monte_carlo(S, m)), repeat=1, warmup=0
        )
        mc = shares[0]
        exact = np.array([r.area for r in regions])
        se = np.sqrt(np.maximum(exact * (1 - exact), 1e-12) / mc_n)
        if np.any(np.abs(mc - exact) > 5 * se + 1e-12):
            raise AssertionError(f"regions n = {n}, K = {k}: Monte Carlo disagrees")
        kept, _ = prune(S)
        agreement = "-"
        if n == 3:
            bare = time_python(lambda P=S[kept]: _envelope(P), repeat=repeat, budget_s=1.0)
        else:
            # smallest regions first; the rest extrapolated by vertex count, a lower bound for
            # the hull's superlinear cost
            size = {r.index: len(r.vertices) for r in regions if r.can_win}
            order = np.array(sorted(size, key=lambda a: (size[a], a)))
            done: list[dict] = []
            budget = None if config.quick else SCIPY_BUDGET_S
            bare = time_python(
                lambda S=S, o=order, b=budget: done.append(scipy_regions(S, o, b)),
                repeat=1,
                warmup=0,
            )
            ours = done[0]
            if len(ours) < len(order):
                scale = sum(size.values()) / sum(size[a] for a in ours)
                bare = Timing(bare.steady * scale, bare.median * scale, None, 1, 1 / scale)
            worst = max(abs(v - exact[a]) / exact[a] for a, v in ours.items() if exact[a] > 0)
            agreement = f"{worst:.1e} ({len(ours)} of {len(order)} regions)"
        methods = collections.Counter(
            r.polytope.volume_method for r in regions if r.can_win and r.polytope is not None
        )
        section.rows.append(
            Row(
                f"n = {n}, K = {k}",
                k,
                engine,
                numpy_t,
                None,
                None,
                bare,
                {
                    "winnable": str(sum(r.can_win for r in regions)),
                    "vertices": str(sum(len(r.vertices) for r in regions)),
                    "volume method": ", ".join(f"{m} {c}" for m, c in sorted(methods.items())),
                    "max |MC - exact| / SE": f"{float(np.max(np.abs(mc - exact) / se)):.2f}",
                    "scipy vs engine area (max rel. diff)": agreement,
                },
                group=f"n = {n}",
            )
        )
        if config.quick:
            continue
        if n == 3 and k in TARGETS_S:
            goal = f"n = 3 winner_regions at K = {k} under {fmt_time(TARGETS_S[k])}"
            met = engine.steady < TARGETS_S[k]
            section.targets.append(Target(goal, fmt_time(engine.steady), met))
        elif n > 3:
            goal = (
                f"n = {n}, K = {k}: every region's vertices and volume within "
                f"{LIBRARY_FACTOR:g}x of scipy's own calls"
            )
            ratio = engine.steady / bare.steady
            section.targets.append(
                Target(
                    goal,
                    f"{fmt_time(engine.steady)} vs {fmt_time(bare.steady)} "
                    f"({fmt_ratio(1 / ratio)} faster)",
                    ratio < LIBRARY_FACTOR,
                    "" if ratio < LIBRARY_FACTOR else "per-region LPs and Qhull calls",
                )
            )
    section.extra_columns = (
        "winnable",
        "vertices",
        "volume method",
        "max |MC - exact| / SE",
        "scipy vs engine area (max rel. diff)",
    )
    section.notes.append(
        "Exact areas sum to 1 and the NumPy Monte Carlo shares agree with them within 5 "
        "standard errors (checked in this run). Planner-like fronts (rows near a concave "
        "front, most candidates winnable) cost more than uniform random rows: "
        f"{_front_note(winner_regions)}."
    )
    return section


def _envelope(P: np.ndarray):
    """scipy's own call for n = 3: the envelope's one HalfspaceIntersection."""
    from scipy.spatial import HalfspaceIntersection

    top = float(np.max(np.abs(P))) + 1.0
    planes = np.stack([P[:, 0] - P[:, 2], P[:, 1] - P[:, 2], -np.ones(len(P)), P[:, 2]], 1)
    box = np.array([[-1.0, 0, 0, 0], [0, -1.0, 0, 0], [1.0, 1.0, 0, -1.0], [0, 0, 1.0, -top]])
    inner = np.array([1 / 3, 1 / 3, 0.5 * (float(np.max(P.mean(axis=1))) + top)])
    return HalfspaceIntersection(np.vstack([planes, box]), inner)


def _front_note(winner_regions) -> str:
    import time

    S = planner_step(1, 757, 3)
    start = time.perf_counter()
    regions = winner_regions(S)
    took = time.perf_counter() - start
    winners = sum(r.can_win for r in regions)
    if not math.isclose(sum(r.area for r in regions), 1.0, abs_tol=1e-9):
        raise AssertionError("regions: a planner front's areas do not sum to 1")
    return f"757 such candidates at n = 3 ({winners} winnable) took {fmt_time(took)}"
