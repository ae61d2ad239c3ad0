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
from jaxreasons.inverse._problem import TARGET, Problem, ProblemArrays
from jaxreasons.inverse._query import EDGE_MARGIN, POINT_FIELDS, QueryOptions, check, merged
from jaxreasons.inverse._region import classify_cells, preflight
from jaxreasons.inverse._scenes import reference_weight
from jaxreasons.inverse._search import strict_point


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
    query: str,
    agent_scores: Any,
    observed: Any,
    scenes: Any,
    options: QueryOptions | None,
    keywords: dict,
    reference: Any = None,
) -> Query:
    """Check every input of a point query (the shared body, :func:`check`) and build its
    problem; ``reference`` given positionally overrides the options' field."""
    if reference is not None:
        keywords = {**keywords, "reference": reference}
    opts = merged(query, POINT_FIELDS, options, keywords)
    q = check("point", agent_scores, observed, scenes, opts)
    problem = q.problem
    margin = _checks.number(opts.edge_margin, "edge_margin", minimum=0.0, maximum=0.5 / problem.n)
    preflight(problem, num_starts=q.num_starts, steps=q.steps, lattice=0)
    return Query(
        problem,
        q.agents,
        reference_weight(opts.reference, problem.n),
        q.num_starts,
        q.steps,
        q.seed,
        margin,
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
        starts(problem.n, q.num_starts, q.seed, problem.search_dtype),
        arrays,
        problem.variant,
        400,
        TARGET,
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
            np.stack([q.reference, star]).astype(problem.search_dtype),
            starts(problem.n, 256, q.seed, problem.search_dtype),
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
        extra = np.asarray(
            starts(q.problem.n, q.num_starts - len(seeds), q.seed, q.problem.search_dtype)
        )
        seeds = np.concatenate([seeds, extra])
    return seeds, best


def _deviation_scale(problem: Problem) -> float:
    """The divisor of the RMS deviation in $B$ (``formula``: $\\lVert\\mathbf w^*\\rVert_2$)."""
    star = np.asarray(problem.w_star, np.float64)
    return float(np.sqrt(np.sum(star**2))) if problem.variant == "formula" else 1.0


def polish(q: Query, seeds: np.ndarray, query: str, margin: float, count: int = 4) -> np.ndarray:
    r"""The float64 finish of a point query: SciPy's SLSQP from the best ``count`` distinct
    ``seeds`` (best first) on the same set the searches aim at, kept a margin inside it
    (scene rows $A\mathbf w \ge c_{strict} + \delta$ over the rows that bound the set,
    $w_i \ge m$, and with a threshold $B\,T_s\cdot\mathbf w \ge \theta_s + \delta_B$, $B$'s
    minimum written as an epigraph $\mu \le w_i / w^*_i$ so that every function is smooth).

    ``query``: ``"nearest"`` ($\min \tfrac12\lVert\mathbf w - \mathbf r\rVert^2$) or
    ``"balanced"`` ($\max B$). The searches before it run in the search dtype (float32 with
    x64 off), whose last bits differ between CPUs; this step takes their end points to the
    optimum of the same problem in float64, so the answer does not depend on those bits.
    Returns the polished points ``(P, n)`` (each still to be verified by the oracle)."""
    from scipy.optimize import minimize

    problem = q.problem
    n = problem.n
    seeds = np.asarray(seeds, np.float64).reshape(-1, n)
    if not len(seeds):
        return np.zeros((0, n))
    _, keep = np.unique(np.round(seeds, 9), axis=0, return_index=True)
    seeds = seeds[np.sort(keep)][:count]
    rows = problem.search_rows()
    A = problem.A[rows]
    c = problem.strict[rows] + TARGET
    star = np.asarray(problem.w_star, np.float64)
    scale = _deviation_scale(problem)
    T, theta = np.asarray(problem.T, np.float64), np.asarray(problem.theta, np.float64)
    ref = np.asarray(q.reference, np.float64)

    def parts(x):
        w, mu = x[:n], x[n]
        d = w - star
        rms = np.sqrt(max(np.sum(d**2) / n, 1e-30))
        return w, mu, 1.0 - rms / scale, d / (n * rms * scale)

    def objective(x):
        w, mu, dev, _ = parts(x)
        if query == "nearest":
            return 0.5 * float(np.sum((w - ref) ** 2))
        return -float(dev * mu)

    def gradient(x):
        w, mu, dev, ddev = parts(x)
        if query == "nearest":
            return np.r_[w - ref, 0.0]
        return np.r_[mu * ddev, -dev]  # d(-(1 - rms/s) mu)/dw = mu d(rms/s)/dw

    constraints = [
        {"type": "eq", "fun": lambda x: np.sum(x[:n]) - 1.0, "jac": lambda x: np.r_[np.ones(n), 0]},
        {
            "type": "ineq",
            "fun": lambda x: x[:n] / star - x[n],
            "jac": lambda x: np.hstack([np.diag(1.0 / star), -np.ones((n, 1))]),
        },
    ]
    if len(A):
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: A @ x[:n] - c,
                "jac": lambda x: np.hstack([A, np.zeros((len(A), 1))]),
            }
        )
    if len(theta):

        def thr(x):
            w, mu, dev, _ = parts(x)
            return dev * mu * (T @ w) - theta - 1e-9

        def thr_jac(x):
            w, mu, dev, ddev = parts(x)
            tw = T @ w
            dw = -mu * np.outer(tw, ddev) + dev * mu * T
            return np.hstack([dw, (dev * tw)[:, None]])

        constraints.append({"type": "ineq", "fun": thr, "jac": thr_jac})
    out = []
    low = margin * (1.0 + 1e-9) + 1e-12
    for seed in seeds:
        x0 = np.r_[seed, float(np.min(seed / star))]
        res = minimize(
            objective,
            x0,
            jac=gradient,
            method="SLSQP",
            bounds=[(low, 1.0)] * n + [(0.0, None)],
            constraints=constraints,
            options={"ftol": 1e-15, "maxiter": 200},
        )
        w = np.asarray(res.x[:n], np.float64)
        if np.all(np.isfinite(w)):
            out.append(w / np.sum(w))
    return np.asarray(out, np.float64).reshape(-1, n)


def finished(q: Query, found: np.ndarray, key, query: str, margin: float) -> np.ndarray:
    """``found`` with the float64 :func:`polish` of its best verified points appended (or of
    its best points by ``key`` when none is verified yet)."""
    problem = q.problem
    found = np.asarray(found, np.float64).reshape(-1, problem.n)
    if not len(found):
        return found
    ok = problem.consistent(found) & keeps_margin(found, margin)
    pool = found[ok] if ok.any() else found
    pool = pool[np.argsort(key(pool), kind="stable")]
    return np.concatenate([found, polish(q, pool, query, margin)], axis=0)
