r"""The searches behind every query, the exact feasibility oracle and the diagnosis of
inconsistent observations.

- :func:`search`: move every start into the consistent set (the exact dual projection where
  the set is linear, squared-hinge Adam where a threshold makes it non-convex) and verify each
  end point by the exact oracle (:meth:`Problem.consistent`, the one tie rule).
- :func:`strict_point`: for a linear set, the linear program (HiGHS) that maximises the
  smallest margin $t$ of the scene rows (with the dtype's tie band) and of $w_i \ge t$ (so
  $B > 0$), the priors held closed. The set has a winner somewhere exactly when $t^* > 0$ and
  the oracle confirms the optimum; this decides ``consistent`` for linear problems.
- :func:`diagnose`: the least-violating weight and a minimal conflicting set (deletion filter).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from jaxreasons.inverse._optim import dual_projection, dual_step, penalty_search
from jaxreasons.inverse._problem import FLOOR, TARGET, Problem

#: Most faces (tight sets) the exact projection enumerates before it leaves the work to the
#: dual ascent.
MAX_PROJECTION_FACES = 4096


def exact_projection(problem: Problem, starts: np.ndarray, rows: np.ndarray):
    r"""The exact Euclidean projections of ``starts`` onto the linear search set
    $\{A_r\mathbf w \ge c_r + \delta\ (r \in$ ``rows``$),\ w_i \ge$ ``FLOOR``$\}$, the
    limit the dual ascent converges to, or ``None`` (empty set, or more than
    :data:`MAX_PROJECTION_FACES` faces). Each projection lies in the relative interior of one
    face, so it is the nearest feasible one of the projections onto the affine hulls of every
    set of at most $n - 1$ rows (with $\sum w = 1$): one affine map per set, applied to all
    starts at once."""
    n = problem.n
    G = np.concatenate([np.eye(n), problem.A[rows]])
    h = np.concatenate([np.full(n, FLOOR), problem.strict[rows] + TARGET])
    # counted before any set is built: the count grows like len(G)^(n-1)
    if sum(math.comb(len(G), k) for k in range(n)) > MAX_PROJECTION_FACES:
        return None
    sets = (c for k in range(n) for c in itertools.combinations(range(len(G)), k))
    r = np.asarray(starts, np.float64)
    best = np.full(len(r), np.inf)
    out = np.zeros_like(r)
    for tight in sets:
        eq = np.concatenate([np.ones((1, n)), G[list(tight)]])
        b = np.concatenate([[1.0], h[list(tight)]])
        pinv = np.linalg.pinv(eq @ eq.T)
        w = r - ((r @ eq.T - b) @ pinv.T) @ eq
        if np.max(np.abs(w[0] @ eq.T - b)) > 1e-9:
            continue  # the rows of this set cannot all be tight
        d = np.sum((w - r) ** 2, axis=1)
        better = np.all(w @ G.T - h >= -1e-12, axis=1) & (d < best)
        out[better], best[better] = w[better], d[better]
    if not np.all(np.isfinite(best)):
        return None
    return out


def search(problem: Problem, starts: np.ndarray, steps: int, active: np.ndarray | None = None):
    """``(points (N, n), loss (N,), verified (N,))`` from ``starts`` for the active items.

    Linear: on the rows that bound the set only (the same set), the exact projection where its
    faces are few enough (:func:`exact_projection`), else the dual ascent."""
    if problem.linear:
        rows = problem.search_rows(active)
        exact = exact_projection(problem, starts, rows)
        if exact is not None:
            points = exact.astype(problem.dtype)
            gap = problem.strict[rows] - points.astype(np.float64) @ problem.A[rows].T
            loss = 0.5 * np.sum(np.maximum(gap, 0.0) ** 2, axis=1)
            return points, loss, problem.consistent(points, active)
        arrays = problem.arrays(active, rows)
        points, loss = dual_projection(
            starts, None, arrays, dual_step(problem.A[rows]), steps, TARGET
        )
    else:
        arrays = problem.arrays(active)
        points, loss = penalty_search(starts, arrays, problem.variant, steps, TARGET)
    return np.asarray(points), np.asarray(loss), problem.consistent(points, active)


def strict_point(problem: Problem, active: np.ndarray | None = None) -> np.ndarray | None:
    """The most interior point of a linear problem's active rows, or ``None`` when the
    largest margin is not positive (nothing wins there under the tie rule)."""
    n = problem.n
    rows = problem.rows_of(active)
    scene_row = problem.row_item < len(problem.scenes)
    strict = rows & scene_row
    closed = rows & ~scene_row
    # variables (w_1..w_n, t): maximise t
    a_strict = np.concatenate([problem.A[strict], np.eye(n)])
    b_strict = np.concatenate([problem.strict[strict], np.zeros(n)])
    A_ub = np.concatenate(
        [
            np.concatenate([-a_strict, np.ones((len(a_strict), 1))], axis=1),
            np.concatenate([-problem.A[closed], np.zeros((int(closed.sum()), 1))], axis=1),
        ]
    )
    b_ub = np.concatenate([-b_strict, -problem.c[closed]])
    from scipy.optimize import linprog  # imported here: scipy.optimize takes ~0.3 s

    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=np.r_[np.ones(n), 0.0][None],
        b_eq=[1.0],
        bounds=[(0.0, 1.0)] * n + [(None, 1.0)],
        method="highs",
    )
    if res.status != 0 or -res.fun <= 0:
        return None
    return np.clip(np.asarray(res.x[:n], np.float64), 0.0, 1.0)


def feasible(problem: Problem, active: np.ndarray, starts: np.ndarray, steps: int) -> bool:
    """Exact where linear (:func:`strict_point` confirmed by the oracle); for thresholds, some
    search end point verified."""
    if problem.linear:
        point = strict_point(problem, active)
        if point is None:
            return False
        if problem.consistent(point[None], active)[0]:
            return True
    _, _, ok = search(problem, starts, steps, active)
    return bool(ok.any())


@dataclass(frozen=True)
class Inconsistency:
    """Why no weight explains every observation.

    - ``least_violating``: the weight that explains the most observations (ties: the smallest
      total squared-hinge violation), ``(n,)``.
    - ``violated``: the observations (and priors) it does not explain.
    - ``conflicts``: a minimal conflicting set (an irreducible infeasible subset, found by a
      deletion filter): these observations cannot all be explained, but any of them can be
      dropped to resolve this particular conflict.
    - ``explained_fraction``: the share of observations and priors explained there.
    """

    least_violating: np.ndarray
    violated: tuple[str, ...]
    conflicts: tuple[str, ...]
    explained_fraction: float

    def to_dict(self) -> dict:
        return {
            "least_violating": self.least_violating.tolist(),
            "violated": list(self.violated),
            "conflicts": list(self.conflicts),
            "explained_fraction": self.explained_fraction,
        }


def diagnose(
    problem: Problem,
    points: np.ndarray,
    loss: np.ndarray,
    cells: np.ndarray,
    starts: np.ndarray,
    steps: int,
) -> Inconsistency:
    """The least-violating weight among ``points`` and ``cells``, and a deletion filter: drop
    every item whose removal keeps the rest infeasible."""
    pool = np.concatenate([points, np.asarray(cells, points.dtype)], axis=0)
    pool_loss = np.concatenate([loss, np.full(len(cells), np.inf)])
    scene_ok, prior_ok = problem.explained(pool)
    ok = np.concatenate([scene_ok, prior_ok], axis=1)
    count = ok.sum(axis=1)
    best = np.lexsort((pool_loss, -count))[0]
    violated = tuple(problem.items[i] for i in np.flatnonzero(~ok[best]))
    active = np.ones(len(problem.items), bool)
    for i in range(len(problem.items)):
        active[i] = False
        if feasible(problem, active, starts, steps):
            active[i] = True
    conflicts = tuple(problem.items[i] for i in np.flatnonzero(active))
    return Inconsistency(
        np.asarray(pool[best], np.float64),
        violated,
        conflicts,
        float(count[best]) / len(problem.items),
    )
