r"""The most balanced consistent weight: the largest $B(\mathbf w, \mathbf w^*)$ over the set."""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np

from jaxreasons.inverse._optim import (
    balanced_lagrangian,
    dual_projection,
    dual_step,
    edge_rows,
    with_rows,
)
from jaxreasons.inverse._points import (
    PointAnswer,
    Query,
    QueryOptions,
    answer,
    finished,
    margin_arrays,
    nonlinear_pool,
    prepare,
    repair,
    seeds_from,
    solve_with_margin,
)
from jaxreasons.inverse._problem import TARGET, ProblemArrays
from jaxreasons.weights._polytopes import simplex_polytope


def _balance_levels(
    q: Query, arrays: ProblemArrays, rows: np.ndarray, levels: np.ndarray
) -> np.ndarray:
    r"""For each level $t$: the projection of $\mathbf w^*$ onto the linear set intersected with
    $\{w_i \ge t\,w^*_i\}$, all levels in one vmapped dual-ascent call."""
    problem = q.problem
    n, star = problem.n, problem.w_star
    A_level, _ = edge_rows(n, 0.0)
    norm = np.linalg.norm(np.eye(n) - 1.0 / n, axis=1)
    # w_i >= t w*_i  <=>  (e_i - 1/n) . w >= t w*_i - 1/n  on the simplex
    c_level = (levels[:, None] * star[None, :] - 1.0 / n) / norm[None, :]
    ext = with_rows(arrays, A_level, np.zeros(n))
    offsets = np.concatenate(
        [np.broadcast_to(np.asarray(arrays.c), (len(levels),) + arrays.c.shape), c_level], axis=1
    )
    step = dual_step(np.concatenate([rows, A_level]))
    starts = np.broadcast_to(star, (len(levels), n))
    found, _ = dual_projection(starts, offsets, ext, step, q.steps, TARGET)
    return np.asarray(found)


def _max_balance_on_polygon(
    q: Query, vertices: np.ndarray, G: np.ndarray, h: np.ndarray, divisions: int = 400
) -> tuple[np.ndarray, float]:
    """Reference maximum of B over an exact polygon: a fine barycentric lattice over it (a
    triangle fan), refined once around the best point. Accurate to about 1e-5 in B."""
    problem = q.problem
    centre = vertices.mean(axis=0)
    u = np.linspace(0.0, 1.0, divisions // 4 + 1)
    uu, vv = np.meshgrid(u, u)
    sel = uu + vv <= 1.0
    uu, vv = uu[sel], vv[sel]
    pts = np.concatenate(
        [
            centre + uu[:, None] * (a - centre) + vv[:, None] * (b - centre)
            for a, b in zip(vertices, np.roll(vertices, -1, axis=0))
        ]
    )
    values = problem.balance_at(pts).astype(np.float64)
    best = pts[int(np.argmax(values))]
    scale = 2.0 / divisions
    local = best[None] + scale * np.stack([uu - 0.5, vv - 0.5, -(uu - 0.5) - (vv - 0.5)], 1)
    local = local[np.all(local @ G.T - h >= 0, axis=1) & np.all(local >= 0, axis=1)]
    if len(local):
        lv = problem.balance_at(local).astype(np.float64)
        if lv.max() > values.max():
            return local[int(np.argmax(lv))], float(lv.max())
    return best, float(values.max())


def _exact_balanced(q: Query, margin: float):
    problem = q.problem
    if not problem.linear or problem.n != 3:
        return None, None, None
    G, h = problem.facet_rows()
    G = np.concatenate([G, np.eye(3)])
    h = np.concatenate([h, np.full(3, margin)])
    poly = simplex_polytope(G, h)
    if poly.empty or len(poly.vertices) == 0:
        return None, None, None
    weight, value = _max_balance_on_polygon(q, np.asarray(poly.vertices, np.float64), G, h)
    return weight, None, value


def _solve(q: Query, margin: float) -> PointAnswer:
    problem = q.problem
    star = problem.w_star
    arrays, A_edge, _ = margin_arrays(problem, margin)

    def negative_balance(points):
        return -problem.balance_at(points).astype(np.float64)

    if problem.linear:
        # max B = max over levels t of (1 - c dist(t)) t, with dist(t) the distance from w*
        # to the set intersected with {w >= t w*}: a 1-D search over vmapped projections.
        rows = np.concatenate([problem.A, A_edge])
        lo, hi, parts = 0.0, 1.0, []
        for _ in range(3):
            levels = np.linspace(lo, hi, 65)[1:]
            pts = _balance_levels(q, arrays, rows, levels)
            good = problem.consistent(pts)
            parts.append(pts[good])
            if not good.any():
                break
            values = np.where(good, -negative_balance(pts), -np.inf)
            # B(w_t) is flat for levels below the unconstrained optimum's min(w/w*): break
            # ties toward the larger level so the refinement zooms in on the peak.
            best = levels[len(levels) - 1 - int(np.argmax(values[::-1]))]
            width = (hi - lo) / 64.0
            lo, hi = max(best - 2 * width, 0.0), min(best + 2 * width, 1.0)
        parts.append(star[None])
        found = np.concatenate(parts, axis=0)
    else:
        pool = nonlinear_pool(q, arrays, margin, star)
        seeds, best = seeds_from(q, pool, negative_balance)
        polished = np.asarray(
            balanced_lagrangian(
                jnp.asarray(seeds, problem.search_dtype),
                arrays,
                problem.variant,
                jnp.asarray(TARGET, problem.search_dtype),
            )
        )
        found = np.concatenate([polished, repair(q, polished, arrays), best], axis=0)
    found = finished(q, found, negative_balance, "balanced", margin)
    return answer(
        q, "balanced", found, negative_balance, margin, _exact_balanced(q, margin), arrays
    )


def most_balanced(
    agent_scores: Any = None,
    observed: Any = None,
    *,
    scenes: Any = None,
    options: QueryOptions | None = None,
    **keywords: Any,
) -> PointAnswer:
    r"""The consistent weight with the largest balance $B(\mathbf w, \mathbf w^*)$.

    **Main arguments:** ``agent_scores`` and ``observed`` (one scene) or ``scenes``,
    ``threshold``, ``bounds``, ``orderings``, as for :func:`consistent_region`.

    **Other arguments (keyword-only):** ``options`` (an
    :class:`~jaxreasons.inverse.QueryOptions`) or its fields as keywords: ``reference`` (only
    the point ``distance`` is measured to, default $1/n$), ``names``, ``agent_names``,
    ``balance_variant``, ``w_star``, ``phi``, ``dtype``, ``edge_margin``, ``num_starts``,
    ``steps``, ``seed`` as for :func:`minimal_shift`.

    $B$ is the product of two non-negative concave functions of $\mathbf w$, so it is
    quasi-concave. Linear problems: for a level $t$ the best weight with
    $\min_i w_i/w^*_i \ge t$ is the projection of $\mathbf w^*$ onto the set intersected with
    $\{w_i \ge t\,w^*_i\}$; 64 levels are projected in one vmapped dual-ascent call and the
    best level is refined twice. For $n = 3$, ``exact_weight``/``exact_balance`` give a
    dense-lattice reference maximum over the exact polygon. With a threshold: augmented
    Lagrangian refinement of the best verified raster cells and feasibility-search points.
    Run it once per ``balance_variant`` to compare both variants.
    """
    q = prepare("most_balanced", agent_scores, observed, scenes, options, keywords)
    return solve_with_margin(q, lambda margin: _solve(q, margin))
