"""Inverse queries: time for `consistent_region` to reach IoU >= 0.98 against the exact
polytope, against a NumPy lattice hull and the authors' grid."""

from __future__ import annotations

import math
import time

import numpy as np

from .. import _baselines as base
from .._harness import Ceilings, Timing, fmt_time, markdown_table, repeat_timer, time_python
from ._common import Config, Row, Section, assert_winners, numpy_target
from ._scenarios import paper_scenario


def _lattice64(divisions: int) -> np.ndarray:
    """The 3-agent simplex lattice in float64 NumPy (exact k / N), whatever JAX's x64 setting."""
    from jaxreasons import simplex_grid_blocks

    size = math.comb(divisions + 2, 2)
    return next(simplex_grid_blocks(3, divisions, block_size=size, dtype=np.float64))


def inverse_queries(config: Config, ceilings: Ceilings) -> Section:
    section = Section(
        "inverse",
        "inverse",
        "Inverse queries: time to a region at IoU >= 0.98",
        "`consistent_region(S, observed)` for each candidate of the paper scenario that wins "
        "somewhere (n = 3, no threshold, so the exact region is a convex polytope): the "
        "gradient search's region (convex hull of its verified points) against the exact "
        "polytope, by IoU. The ladder raises (Dirichlet starts, Adam steps; the default "
        "30-division lattice of extra starts is kept) until IoU >= 0.98; the time is that of "
        "the first rung reaching it. NumPy baseline: classify a simplex lattice with the "
        "vectorised sweep and take the convex hull of the winning points, on finer lattices "
        "until IoU >= 0.98. Authors' loop: their 0.02-grid per-point sweep and its winning "
        "points' hull. *exact* is the engine's own exact polytope (`Problem.exact_polytope`), "
        "the oracle.",
    )

    from jaxreasons import agent_scores
    from jaxreasons.inverse import _geometry as geo
    from jaxreasons.inverse import consistent_region

    scenario, _ = paper_scenario(config)
    S = np.asarray(agent_scores(scenario), dtype=np.float64)
    K = S.shape[0]
    scene = base.PythonScene(base.scenario_arrays(scenario))
    inverse_dtype = config.dtype
    # The authors' loop, once: its time on a subset of the 0.02 grid, scaled to the grid.
    grid = _lattice64(50)
    points = min(config.paper_python_points, len(grid))
    start = time.perf_counter()
    _, py_winner = base.python_sweep(scene, grid[:points].tolist())
    py_time = (time.perf_counter() - start) * len(grid) / points
    _, grid_winner, grid_margin, _ = base.numpy_sweep(S, grid)
    assert_winners(
        "inverse, loop vs NumPy winners on the 0.02 grid",
        grid_winner[:points],
        grid_margin[:points],
        py_winner,
    )
    py_t = Timing(py_time, py_time, None, 1, None if points == len(grid) else points / len(grid))
    rows_table = []
    repeat = min(config.repeat, 3)
    for observed in range(K):
        name = scenario.candidate_names[observed]
        first_starts, first_steps = config.inverse_ladder[0]
        probe = consistent_region(
            S,
            observed,
            num_starts=first_starts,
            steps=first_steps,
            resolution=20,
            dtype=inverse_dtype,
        )
        exact = probe.exact_vertices
        if exact is None or not probe.exact_area:
            rows_table.append([name, "never wins (empty exact region)", "-", "-", "-", "-"])
            continue
        exact_t = time_python(
            lambda p=probe.problem: p.exact_polytope(), repeat=repeat, budget_s=config.budget_s
        )
        # Engine ladder.
        reached = None
        ladder: list[tuple[int, int, float, Timing]] = []
        for starts, steps in config.inverse_ladder:

            def call(starts=starts, steps=steps, observed=observed):
                return consistent_region(
                    S, observed, num_starts=starts, steps=steps, resolution=20, dtype=inverse_dtype
                )

            t0 = time.perf_counter()
            out = call()
            first = time.perf_counter() - t0
            steady, median, count = repeat_timer(
                call, repeat=repeat, warmup=0, budget_s=config.budget_s
            )
            iou = out.iou if out.iou is not None else 0.0
            ladder.append(
                (starts, steps, iou, Timing(steady, median, max(first - steady, 0.0), count))
            )
            if iou >= 0.98:
                reached = ladder[-1]
                break
        engine = reached or ladder[-1]
        # NumPy lattice baseline.
        np_result = None
        for divisions in config.inverse_numpy_divisions:
            lattice = _lattice64(divisions)

            def numpy_region(lattice=lattice, observed=observed):
                _, winner, margin, _ = base.numpy_sweep(S, lattice)
                inside = lattice[(winner == observed) & (margin > 0)]
                return geo.convex_hull3(inside) if len(inside) >= 3 else np.zeros((0, 3))

            hull = numpy_region()
            iou = geo.polygon_iou3(hull, exact) if len(hull) else 0.0
            t = time_python(numpy_region, repeat=repeat, budget_s=config.budget_s)
            np_result = (divisions, iou, t)
            if iou >= 0.98:
                break
        inside = grid[(grid_winner == observed) & (grid_margin > 0)]
        py_iou = geo.polygon_iou3(geo.convex_hull3(inside), exact) if len(inside) >= 3 else 0.0
        rows_table.append(
            [
                name,
                f"{probe.exact_area:.4f}",
                f"{engine[2]:.4f} ({engine[0]} starts x {engine[1]} steps): "
                + fmt_time(engine[3].steady)
                + ("" if reached else ", IoU 0.98 not reached"),
                f"{np_result[1]:.4f} (lattice {np_result[0]}): {fmt_time(np_result[2].steady)}"
                + ("" if np_result[1] >= 0.98 else ", IoU 0.98 not reached"),
                f"{py_iou:.4f}: {fmt_time(py_time)}",
                fmt_time(exact_t.steady),
            ]
        )
        numpy_reached = np_result[1] >= 0.98
        section.rows.append(
            Row(
                f"{name} region",
                observed,
                engine[3],
                np_result[2] if numpy_reached else None,
                py_t,
                None,
                exact_t,
                {
                    "engine IoU": f"{engine[2]:.4f}" + ("" if reached else " (< 0.98)"),
                    "NumPy IoU": f"{np_result[1]:.4f} at lattice {np_result[0]}"
                    + ("" if numpy_reached else f" (< 0.98; {fmt_time(np_result[2].steady)})"),
                    "loop IoU": f"{py_iou:.4f}",
                },
            )
        )
    section.extra_columns = ("engine IoU", "NumPy IoU", "loop IoU")
    section.tables.append(
        markdown_table(
            [
                "observed",
                "exact area (fraction of simplex)",
                "engine IoU (settings): time",
                "NumPy lattice IoU: time",
                "authors' 0.02 grid IoU: time",
                "exact polytope",
            ],
            rows_table,
        )
    )
    section.notes += [
        "The engine's `consistent_region` also classifies a raster (resolution 20 here, the "
        "smallest useful; the default is 200) and computes the exact polytope; both are in "
        "its time. For n = 3 and scores linear in w the lattice hull and the exact polytope "
        "are the strongest competitors; the gradient search is built for thresholds, several "
        "scenes and n > 3, where neither shortcut exists. "
        + (
            f"The authors' loop time is for {points:,} of the 1,326 grid points, scaled linearly; "
            if points < len(grid)
            else "The authors' loop ran on all 1,326 grid points; "
        )
        + "its winners are checked against the NumPy sweep's.",
        "Here the *bare kernel* column is the exact polytope's time (the oracle, possible "
        "only for n = 3 without thresholds), and *NumPy* is left empty where its lattice "
        "ladder never reached IoU 0.98 (its best IoU and time are in the NumPy IoU column).",
    ]
    compared = [r for r in section.rows if r.numpy is not None]
    target = numpy_target(
        "inverse queries (time to IoU >= 0.98)",
        compared,
        why="for a large region a coarse NumPy lattice hull reaches IoU 0.98 in tens of "
        "milliseconds, while `consistent_region` pays a fixed cost per query (the compiled "
        "Adam search over its starts, host-side verification, a raster classification and "
        "the exact polytope); for the small regions the lattice needs 1600+ divisions and "
        "still misses 0.98. Without a threshold the exact polytope alone answers the "
        "query in under a millisecond here (the bare-kernel column); routing such queries "
        "to it and keeping the search for thresholds and several scenes would beat both",
    )
    if len(compared) < len(section.rows):
        target.measured += (
            f"; NumPy's lattice never reached IoU 0.98 for "
            f"{len(section.rows) - len(compared)} of {len(section.rows)} regions"
        )
    section.targets.append(target)
    return section


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = inverse_queries
