"""Inverse at planner scale: the consistent region of five planner steps of about 750
candidates each (n = 3), against a NumPy lattice classification of the same scenes."""

from __future__ import annotations

import time

import numpy as np

from .._harness import Ceilings, Timing, fmt_time, repeat_timer, time_python
from ._common import Config, Row, Section, Target

#: The plan's target for the multi-scene consistent region (s).
TARGET_S = 2.0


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
        "of the already pruned rows alone.",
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
    section.extra_columns = ("rows kept", "exact area", "IoU")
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
