r"""The minimal shift: the consistent weight nearest a reference weight."""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np

from jaxreasons.inverse import _geometry as geo
from jaxreasons.inverse._optim import dual_projection, dual_step, nearest_lagrangian
from jaxreasons.inverse._points import (
    PointAnswer,
    Query,
    QueryOptions,
    answer,
    finished,
    keeps_margin,
    margin_arrays,
    nonlinear_pool,
    prepare,
    repair,
    seeds_from,
    solve_with_margin,
)
from jaxreasons.inverse._problem import TARGET


def _exact_nearest(q: Query, margin: float):
    """The exact projection of the reference onto the polytope intersected with
    $\\{w_i \\ge m\\}$ (face enumeration over its bounding rows), with its distance."""
    problem = q.problem
    if not problem.linear:
        return None, None, None
    G, h = problem.facet_rows()
    n = problem.n
    G = np.concatenate([G, np.eye(n)])
    h = np.concatenate([h, np.full(n, margin)])
    weight = geo.nearest_in_polytope(G, h, q.reference)
    if weight is None:
        return None, None, None
    return weight, float(np.linalg.norm(weight - q.reference)), None


def _solve(q: Query, margin: float) -> PointAnswer:
    problem = q.problem
    ref = q.reference
    arrays, A_edge, _ = margin_arrays(problem, margin)

    def distance(points):
        return np.linalg.norm(np.asarray(points, np.float64) - ref[None], axis=1)

    if problem.consistent(ref[None])[0] and keeps_margin(ref[None], margin)[0]:
        found = ref[None].copy()
    elif problem.linear:
        # Convex: the projection of the reference is unique; the dual ascent finds it.
        rows = np.concatenate([problem.A, A_edge])
        found, _ = dual_projection(ref[None], None, arrays, dual_step(rows), q.steps, TARGET)
    else:
        pool = nonlinear_pool(q, arrays, margin, ref)
        seeds, best = seeds_from(q, pool, distance)
        polished = np.asarray(
            nearest_lagrangian(
                jnp.asarray(seeds, problem.search_dtype),
                arrays,
                problem.variant,
                jnp.asarray(ref, problem.search_dtype),
                jnp.asarray(TARGET, problem.search_dtype),
            )
        )
        found = np.concatenate([polished, repair(q, polished, arrays), best], axis=0)
    found = finished(q, found, distance, "nearest", margin)
    return answer(q, "nearest", found, distance, margin, _exact_nearest(q, margin), arrays)


def minimal_shift(
    agent_scores: Any = None,
    observed: Any = None,
    reference: Any = None,
    *,
    scenes: Any = None,
    options: QueryOptions | None = None,
    **keywords: Any,
) -> PointAnswer:
    r"""The consistent weight nearest ``reference`` (default equal weights $1/n$).

    $\min_{\mathbf w} \lVert \mathbf w - \mathbf r\rVert_2$ over the consistent set, kept
    ``edge_margin`` inside the simplex (see :class:`PointAnswer`, ``on_edge``).

    **Main arguments:** ``agent_scores`` and ``observed`` (one scene) or ``scenes``,
    ``reference`` $\mathbf r$ (``n`` weights summing to 1), ``threshold``, ``bounds``,
    ``orderings``, as for :func:`consistent_region`.

    **Other arguments (keyword-only):** ``options``, an
    :class:`~jaxreasons.inverse.QueryOptions`, or its fields as keywords: ``names``,
    ``agent_names``, ``balance_variant``, ``w_star``, ``phi``, ``dtype`` as for
    :func:`consistent_region`; ``edge_margin`` $m$ (weight units, default $10^{-4}$);
    ``num_starts`` (seeds of the non-convex case, default 64), ``steps`` (dual-ascent
    iterations, default 1,500), ``seed``. The best verified points are finished in float64
    by SciPy's SLSQP on the same set (so the answer does not depend on the float32 bits of
    the searches).

    Linear problems (no threshold): the projection of $\mathbf r$ by projected gradient
    ascent on the dual (optax SGD with Nesterov momentum), checked against the exact
    projection onto the polytope (face enumeration over its bounding rows: ``exact_weight``,
    ``exact_distance``). With a threshold the set is not convex: seeds are the nearest
    verified raster cells and the verified ends of a vmapped feasibility search, each refined
    by an augmented Lagrangian with projected Adam; the nearest verified point wins (no exact
    counterpart). The returned point lies a margin $\delta = 10^{-5}$ inside the set, so
    ``distance`` exceeds the exact infimum by at most about $\delta$.
    """
    q = prepare("minimal_shift", agent_scores, observed, scenes, options, keywords, reference)
    return solve_with_margin(q, lambda margin: _solve(q, margin))
