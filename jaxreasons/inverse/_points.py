r"""What the point queries (:func:`minimal_shift`, :func:`most_balanced`) share: the answer type,
the edge margin, and the choice of the best verified candidate point.

The edge margin. On the simplex boundary $B = 0$, so every score is 0 and nothing wins there;
a weight a round-off away from it explains a choice only through a vanishing $B$. So the
point queries search the consistent set intersected with $\{w_i \ge m\}$, $m$ = ``edge_margin``
(default :data:`EDGE_MARGIN`, in weight units): the answer is the best weight at least $m$
inside the simplex. Only when that set is empty (every consistent weight lies within $m$ of an
edge) is the search repeated without the margin; the answer then says ``on_edge``: it lies
where $B$, and with it every score, is (nearly) 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from jaxreasons import _checks
from jaxreasons.engine._aggregate import BalanceVariant
from jaxreasons.inverse._optim import edge_rows, penalty_search, starts, with_rows
from jaxreasons.inverse._problem import (
    TARGET,
    Problem,
    ProblemArrays,
    build,
)
from jaxreasons.inverse._region import classify_cells, preflight
from jaxreasons.inverse._scenes import reference_weight, scene_list
from jaxreasons.inverse._search import strict_point

#: Default distance of a point answer from the simplex boundary (weight units).
EDGE_MARGIN = 1e-4


@dataclass(frozen=True)
class PointAnswer:
    r"""A consistent weight answering a point query.

    - ``weight``: ``(n,)``, verified consistent (``verified``) by exact forward evaluation.
    - ``distance``: $\lVert \mathbf w - \mathbf r \rVert_2$ to ``reference`` (Euclidean in
      $\mathbb R^n$, on the simplex).
    - ``balance``: $B(\mathbf w)$ under ``balance_variant``.
    - ``exact_weight``, ``exact_distance``, ``exact_balance``: the exact counterpart where one
      exists (linear problems), under the same edge margin, else ``None``.
    - ``consistent``: ``False`` when nothing is consistent; then ``weight`` is the
      least-violating weight of a penalty search and ``verified`` is ``False``.
    - ``edge_margin``: $m$; ``on_edge``: the answer is closer than $m$ to the simplex
      boundary, where $B = 0$ and every score is 0 (only when no consistent weight keeps the
      margin).
    """

    query: str
    weight: np.ndarray
    distance: float
    balance: float
    balance_variant: BalanceVariant
    reference: np.ndarray
    verified: bool
    consistent: bool
    exact_weight: np.ndarray | None
    exact_distance: float | None
    exact_balance: float | None
    agent_names: tuple[str, ...]
    edge_margin: float = EDGE_MARGIN
    on_edge: bool = False

    @property
    def note(self) -> str | None:
        """A sentence for reports when the answer lies at the simplex boundary."""
        if not self.on_edge:
            return None
        return (
            f"lies within {self.edge_margin:g} of the simplex boundary, where B = 0 and "
            "every score is 0: no consistent weight keeps that margin"
        )

    def to_dict(self) -> dict:
        def opt(x):
            return None if x is None else np.asarray(x).tolist()

        return {
            "query": self.query,
            "weight": self.weight.tolist(),
            "distance": self.distance,
            "balance": self.balance,
            "balance_variant": self.balance_variant,
            "reference": self.reference.tolist(),
            "verified": self.verified,
            "consistent": self.consistent,
            "exact_weight": opt(self.exact_weight),
            "exact_distance": self.exact_distance,
            "exact_balance": self.exact_balance,
            "agent_names": list(self.agent_names),
            "edge_margin": self.edge_margin,
            "on_edge": self.on_edge,
            "note": self.note,
        }


@dataclass(frozen=True)
class Query:
    """The checked inputs of a point query."""

    problem: Problem
    agents: tuple[str, ...]
    reference: np.ndarray
    num_starts: int
    steps: int
    seed: int
    edge_margin: float


def prepare(
    agent_scores,
    observed,
    scenes,
    names,
    reference,
    *,
    agent_names,
    threshold,
    bounds,
    orderings,
    balance_variant,
    w_star,
    num_starts,
    steps,
    seed,
    phi,
    dtype,
    edge_margin,
) -> Query:
    """Check every input of a point query and build its problem."""
    items = scene_list(agent_scores, observed, scenes, names)
    problem, agents = build(
        items,
        agent_names=agent_names,
        threshold=threshold,
        bounds=bounds,
        orderings=orderings,
        balance_variant=balance_variant,
        w_star=w_star,
        phi=phi,
        dtype=dtype,
    )
    num_starts = _checks.integer(num_starts, "num_starts")
    steps = _checks.integer(steps, "steps")
    seed = _checks.integer(seed, "seed", minimum=0)
    margin = _checks.number(edge_margin, "edge_margin", minimum=0.0, maximum=0.5 / problem.n)
    preflight(problem, num_starts=num_starts, steps=steps, lattice=0)
    return Query(
        problem, agents, reference_weight(reference, problem.n), num_starts, steps, seed, margin
    )


def margin_arrays(problem: Problem, margin: float) -> tuple[ProblemArrays, np.ndarray, np.ndarray]:
    """The problem's arrays with the rows $w_i \\ge m$; also those rows ``(A, c)``."""
    A_edge, c_edge = edge_rows(problem.n, margin)
    return with_rows(problem.arrays(), A_edge, c_edge), A_edge, c_edge


def keeps_margin(points: np.ndarray, margin: float) -> np.ndarray:
    """Points at least ``margin`` inside the simplex (within round-off of the dtype)."""
    points = np.asarray(points, np.float64)
    slack = 1e-6 * max(margin, 1e-12) + 1e-12
    return np.min(points, axis=1) >= margin - slack


def least_violating(q: Query, arrays: ProblemArrays) -> np.ndarray:
    """The weight of smallest squared-hinge violation of a penalty search."""
    problem = q.problem
    found, viol = penalty_search(
        starts(problem.n, q.num_starts, q.seed, problem.dtype), arrays, problem.variant, 400, TARGET
    )
    return np.asarray(found, np.float64)[int(np.argmin(np.asarray(viol)))]


def answer(
    q: Query, query: str, found: np.ndarray, key, margin: float, exact: tuple, arrays: ProblemArrays
) -> PointAnswer:
    """The best verified point of ``found`` by ``key`` (smaller is better), or the
    least-violating weight when none is consistent."""
    problem = q.problem
    found = np.asarray(found, np.float64).reshape(-1, problem.n)
    ok = (
        problem.consistent(found) & keeps_margin(found, margin) if len(found) else np.zeros(0, bool)
    )
    if ok.any():
        values = np.where(ok, key(found), np.inf)
        weight, verified, consistent = found[int(np.argmin(values))], True, True
    else:
        weight, verified, consistent = least_violating(q, arrays), False, False
    b = float(problem.balance_at(weight[None])[0])
    exact_weight, exact_distance, exact_balance = exact
    return PointAnswer(
        query,
        weight,
        float(np.linalg.norm(weight - q.reference)),
        b,
        problem.variant,
        q.reference,
        verified,
        consistent,
        exact_weight,
        exact_distance,
        exact_balance,
        q.agents,
        q.edge_margin,
        bool(consistent and margin < q.edge_margin),
    )


def solve_with_margin(q: Query, solve) -> Any:
    """``solve(margin)`` at the query's edge margin; again at 0 when that finds nothing
    consistent (the answer then lies within the margin of the edge)."""
    result = solve(q.edge_margin)
    if result.consistent or q.edge_margin == 0.0:
        return result
    if q.problem.linear and strict_point(q.problem) is None:
        return result  # nothing is consistent at all: no second search
    fallback = solve(0.0)
    return fallback if fallback.consistent else result


def nonlinear_pool(q: Query, arrays: ProblemArrays, margin: float, anchor: np.ndarray):
    """Seeds for the non-convex (threshold) queries: verified raster cells or samples and the
    verified ends of a feasibility search, with their anchor point first."""
    problem = q.problem
    cells, _ = classify_cells(problem, 120, 20_000, q.seed)
    good = problem.consistent(cells) & keeps_margin(cells, margin)
    star = problem.w_star
    probes = np.concatenate(
        [
            np.stack([q.reference, star]).astype(problem.dtype),
            starts(problem.n, 256, q.seed, problem.dtype),
        ]
    )
    probes, _ = penalty_search(probes, arrays, problem.variant, 400, TARGET)
    probes = np.asarray(probes)
    probes = probes[problem.consistent(probes) & keeps_margin(probes, margin)]
    return np.concatenate([anchor[None], np.asarray(cells)[good], probes]).astype(np.float64)


def repair(q: Query, points: np.ndarray, arrays: ProblemArrays) -> np.ndarray:
    """Augmented-Lagrangian end points pushed into the set by a short penalty search: where
    the multipliers had not converged, the nearest feasible point of each is kept instead."""
    repaired, _ = penalty_search(points, arrays, q.problem.variant, 400, TARGET)
    return np.asarray(repaired)


def seeds_from(q: Query, pool: np.ndarray, key) -> tuple[np.ndarray, np.ndarray]:
    """The best ``num_starts`` of ``pool`` by ``key``, topped up with Dirichlet starts."""
    order = np.argsort(key(pool))
    best = pool[order[: q.num_starts]]
    seeds = best
    if len(seeds) < q.num_starts:
        extra = np.asarray(starts(q.problem.n, q.num_starts - len(seeds), q.seed, q.problem.dtype))
        seeds = np.concatenate([seeds, extra])
    return seeds, best
