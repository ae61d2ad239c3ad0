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
- :func:`resolution`: whether the observations are resolved at the precision the scores came
  in (every scene row cleared by more than that dtype's tie band), and if not which scenes
  are not: linear programs (HiGHS) on every rival row of every scene.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from jaxreasons.inverse._optim import dual_projection, dual_step, penalty_search
from jaxreasons.inverse._problem import FLOOR, TARGET, Problem, _observed_wins, normalised
from jaxreasons.weights._ties import tie_tolerance

#: Tolerances of HiGHS for the margin programs: far below the float32 tie band (7.6e-6), so
#: that margins of 1e-8 are decided by the program and not by its default 1e-7 tolerance.
LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
#: Rows per scene (or item) that the first program of a row generation starts from (plus a
#: scene's own bounding rivals), and the most violated rows added per scene per round.
_FIRST_ROWS = 16
#: Most items whose subsets :func:`most_explained` enumerates (else a mixed-integer program).
MAX_ENUMERATED_ITEMS = 6
#: Edge margin of the weights that may show an observation unresolvable (see
#: :func:`resolution`): nearer the simplex boundary B vanishes and every score ties.
RESOLUTION_EDGE = 1e-4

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
    rows = problem.rows_of(active)
    scenes = len(problem.scenes)
    blocks = [
        (problem.A[sel], problem.strict[sel], None)
        for s in range(scenes)
        if (sel := rows & (problem.row_item == s)).any()
    ]
    closed = rows & (problem.row_item >= scenes)
    t, w = _max_margin_rows(problem, blocks, closed, 0.0)
    if w is None or not t > 0:
        return None
    return w


def feasible(problem: Problem, active: np.ndarray, starts: np.ndarray, steps: int) -> bool:
    """Exact where linear (:func:`strict_point` confirmed by the oracle, no search); for
    thresholds, some search end point verified."""
    if problem.linear:
        # the margin program is exact: where its optimum does not win, the largest margin is
        # within the tie band, and no other weight wins either
        point = strict_point(problem, active)
        return point is not None and bool(problem.consistent(point[None], active)[0])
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


def most_explained(problem: Problem, infeasible: list | None = None) -> np.ndarray | None:
    r"""The least-violating weight of a linear problem, exactly: the items (scenes and priors)
    that the most weights can explain together, by a mixed-integer program (HiGHS,
    :func:`scipy.optimize.milp`) with one binary $z_j$ per item,

    $$\max \sum_j z_j \quad\text{s.t.}\quad A_r\mathbf w \ge c_r + \delta - M(1 - z_{j(r)}),
    \ w_i \ge \delta,\ \textstyle\sum w = 1,$$

    rows normalised (so $|A_r\mathbf w - c_r| < M = 4$ on the simplex), $\delta$ =
    ``TARGET``; then the most interior weight of that set of items (:func:`strict_point`).
    By row generation, as in :func:`_max_margin_rows`: the program on a few rows per item has the
    larger optimum, and one whose weight holds every row of the items it explains is the full
    program's. ``None`` when the solver gives no optimum.

    With at most :data:`MAX_ENUMERATED_ITEMS` items the same optimum comes from the margin
    programs of the subsets of items, largest first (at most $2^k - 1$ programs of a few
    milliseconds, where the mixed-integer program's weak relaxation costs more); a subset
    holding one of the item masks ``infeasible`` (known infeasible, such as those the
    deletion filter met) is infeasible too, and skipped."""
    k = len(problem.items)
    known = [np.asarray(m, bool) for m in infeasible or ()]
    if k <= MAX_ENUMERATED_ITEMS:
        for size in range(k, 0, -1):
            for members in itertools.combinations(range(k), size):
                active = np.zeros(k, bool)
                active[list(members)] = True
                if any(np.all(active[m]) for m in known):
                    continue
                point = strict_point(problem, active)
                if point is not None:
                    return point
        return None
    return _most_explained_milp(problem)


def _most_explained_milp(problem: Problem) -> np.ndarray | None:
    """:func:`most_explained` by the mixed-integer program, for many items."""
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_matrix, hstack

    n, k = problem.n, len(problem.items)
    A, c, item = problem.A, problem.strict + TARGET, problem.row_item
    big = 4.0
    centre = np.full(n, 1.0 / n)
    pick = np.zeros(len(A), bool)
    for j in range(k):
        rows = np.flatnonzero(item == j)
        pick[rows[np.argsort(A[rows] @ centre - c[rows])[:_FIRST_ROWS]]] = True
    while True:
        sub = np.flatnonzero(pick)
        z = coo_matrix(
            (np.full(len(sub), -big), (np.arange(len(sub)), item[sub])), shape=(len(sub), k)
        )
        res = milp(
            np.r_[np.zeros(n), -np.ones(k)],
            constraints=[
                LinearConstraint(hstack([coo_matrix(A[sub]), z]), c[sub] - big, np.inf),
                LinearConstraint(np.r_[np.ones(n), np.zeros(k)][None], 1.0, 1.0),
            ],
            integrality=np.r_[np.zeros(n), np.ones(k)],
            bounds=Bounds(np.r_[np.full(n, TARGET), np.zeros(k)], np.ones(n + k)),
            options={"mip_rel_gap": 0.0},
        )
        if res.x is None:
            return None
        w, active = np.asarray(res.x[:n], np.float64), np.asarray(res.x[n:]) > 0.5
        gap = A @ w - c
        bad = (gap < -1e-9) & active[item] & ~pick
        if not bad.any():
            break
        for j in np.unique(item[bad]):
            rows = np.flatnonzero(bad & (item == j))
            pick[rows[np.argsort(gap[rows])[:_FIRST_ROWS]]] = True
    point = strict_point(problem, active)
    if point is None:
        w = np.clip(w, 0.0, 1.0)
        return w / w.sum()
    return point


def diagnose(
    problem: Problem,
    points: np.ndarray,
    loss: np.ndarray,
    cells: np.ndarray,
    starts: np.ndarray,
    steps: int,
) -> Inconsistency:
    """The least-violating weight and a deletion filter: drop every item whose removal keeps
    the rest infeasible.

    Linear problems: each deletion step is one margin program (:func:`strict_point`), and
    the weight is :func:`most_explained`'s (exact), which skips every subset holding a set the
    filter found infeasible. With a threshold: the best of ``points`` and
    ``cells`` by the oracle's count (ties: the smaller squared-hinge ``loss``), and the
    deletion steps also try the searches."""
    active = np.ones(len(problem.items), bool)
    infeasible = [active.copy()]
    for i in range(len(problem.items)):
        active[i] = False
        if feasible(problem, active, starts, steps):
            active[i] = True
        else:
            infeasible.append(active.copy())
    conflicts = tuple(problem.items[i] for i in np.flatnonzero(active))
    exact = most_explained(problem, infeasible) if problem.linear else None
    if exact is not None:
        pool, pool_loss = exact[None], np.zeros(1)
    else:
        pool = np.concatenate([points, np.asarray(cells, points.dtype)], axis=0)
        pool_loss = np.concatenate([loss, np.full(len(cells), np.inf)])
    scene_ok, prior_ok = problem.explained(pool)
    ok = np.concatenate([scene_ok, prior_ok], axis=1)
    count = ok.sum(axis=1)
    best = np.lexsort((pool_loss, -count))[0]
    violated = tuple(problem.items[i] for i in np.flatnonzero(~ok[best]))
    return Inconsistency(
        np.asarray(pool[best], np.float64),
        violated,
        conflicts,
        float(count[best]) / len(problem.items),
    )


@dataclass(frozen=True)
class Resolution:
    r"""Whether the observations are resolved at the precision their scores came in.

    - ``dtype``: that precision (the coarsest of the compute dtype and the scores' dtypes).
    - ``resolved``: some weight explains every scene with each observed candidate ahead of every
      rival by more than ``dtype``'s tie band.
    - ``within_band``: some weight at least :data:`RESOLUTION_EDGE` inside the simplex has
      every observed candidate ahead, tied, or behind by less than that band: the scores as
      given cannot refute the observations.
    - ``unresolved``: indices of the scenes that need the band (an inclusion-minimal set:
      with every other scene resolved, these cannot be).
    - ``weight``: a weight where every scene outside ``unresolved`` is resolved and those in it
      are within the band (``None`` when nothing is within the band).
    """

    dtype: np.dtype
    resolved: bool
    within_band: bool
    unresolved: tuple[int, ...]
    weight: np.ndarray | None


def _scene_band_rows(problem: Problem, s: int, band: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Every rival row of scene ``s`` as the tie rule reads it, normalised: the observed
    candidate wins by more than ``band`` (relative) where $((1 - \text{band}) S_o - S_b)\cdot
    \mathbf w > 0$ (scores $\ge 0$), ``band < 0`` loosening the rows by as much."""
    scene = problem.scenes[s]
    S = scene.scores.astype(problem.resolution).astype(np.float64)
    o = scene.observed
    G = (1.0 - band) * S[o][None] - np.delete(S, o, axis=0)
    A, c, _ = normalised(G, np.zeros(len(G)))
    return A, c


def _margin_program(problem: Problem, A: np.ndarray, c: np.ndarray, closed, edge: float):
    """``max t`` s.t. ``A w - t >= c``, ``w_i - t >= 0``, ``w_i >= edge``, the linear rows
    ``closed`` (a mask, the priors) held without margin: ``(t, w)``, ``t = -inf`` when
    infeasible."""
    n = problem.n
    A = np.concatenate([A, np.eye(n)])
    c = np.concatenate([c, np.zeros(n)])
    A_ub = np.concatenate(
        [
            np.concatenate([-A, np.ones((len(A), 1))], axis=1),
            np.concatenate([-problem.A[closed], np.zeros((int(closed.sum()), 1))], axis=1),
        ]
    )
    b_ub = np.concatenate([-c, -problem.c[closed]])
    from scipy.optimize import linprog  # imported here: scipy.optimize takes ~0.3 s

    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=A_ub,
        b_ub=b_ub,
        A_eq=np.r_[np.ones(n), 0.0][None],
        b_eq=[1.0],
        bounds=[(edge, 1.0)] * n + [(None, 1.0)],
        method="highs",
        options=LP_OPTIONS,
    )
    if res.status != 0:
        return -np.inf, None
    return float(-res.fun), np.clip(np.asarray(res.x[:n], np.float64), 0.0, 1.0)


def _max_margin_rows(problem: Problem, blocks, closed, edge: float, at=None):
    """The largest margin ``t`` with every block's rows ``A w - t >= c`` and ``w_i >=
    max(t, edge)``, the rows ``closed`` held: ``(t, w)`` (``t = -inf`` when infeasible).

    By row generation: the program on each block's rows of the mask it comes with (or none)
    and its ``_FIRST_ROWS`` rows nearest violation at ``at`` (default the centre); every row
    the optimum violates is added (the most violated first, up to ``_FIRST_ROWS`` per block and
    round) until it violates none. A program on fewer rows has the larger optimum, so
    ``t <= 0`` on a subset is exact, and an optimum that holds every row is the full
    program's."""
    n = problem.n
    point = np.full(n, 1.0 / n) if at is None else np.asarray(at, np.float64)
    chosen = []
    for A, c, first in blocks:
        pick = np.zeros(len(A), bool) if first is None else first.copy()
        pick[np.argsort(A @ point - c, kind="stable")[:_FIRST_ROWS]] = True
        chosen.append(pick)
    while True:
        sub_A = [A[p] for (A, _, _), p in zip(blocks, chosen)]
        sub_c = [c[p] for (_, c, _), p in zip(blocks, chosen)]
        t, w = _margin_program(
            problem,
            np.concatenate(sub_A + [np.zeros((0, n))]),
            np.concatenate(sub_c + [np.zeros(0)]),
            closed,
            edge,
        )
        if w is None or not t > 0:
            return t, w
        added = False
        for (A, c, _), pick in zip(blocks, chosen):
            gap = A @ w - c - t
            bad = np.flatnonzero((gap < -1e-12) & ~pick)
            if len(bad):
                pick[bad[np.argsort(gap[bad], kind="stable")[:_FIRST_ROWS]]] = True
                added = True
        if not added:
            return t, w


def _max_margin(problem: Problem, bands: np.ndarray, edge: float, at=None):
    """:func:`_max_margin_rows` on every rival row of every scene at relative ``bands[s]``
    (see :func:`_scene_band_rows`), starting from the rows nearest violation at ``at`` (and,
    for $n = 3$, each scene's few bounding rivals); the priors held closed."""
    blocks = []
    for s, scene in enumerate(problem.scenes):
        A, c = _scene_band_rows(problem, s, bands[s])
        first = np.zeros(len(A), bool)
        if problem.n == 3:
            first[scene.rivals - (scene.rivals > scene.observed)] = True  # indices without o
        blocks.append((A, c, first))
    return _max_margin_rows(problem, blocks, problem.row_item >= len(problem.scenes), edge, at)


def _holds(problem: Problem, w: np.ndarray | None, bands: np.ndarray, t: float) -> bool:
    """The margin program found a positive margin and, where its band is the resolution's
    own, the one tie rule confirms the scene there (in the resolution dtype)."""
    if w is None or not t > 0:
        return False
    tol = tie_tolerance(problem.resolution)
    b = problem.balance_at(w[None].astype(np.float64))
    for s, scene in enumerate(problem.scenes):
        if bands[s] >= tol and not _observed_wins(scene, w[None], b, problem.resolution)[0]:
            return False
    return True


def resolution(problem: Problem, consistent: bool) -> Resolution:
    """Whether ``problem``'s scenes are resolved at ``problem.resolution`` (see
    :class:`Resolution`); ``consistent`` is the query's own verdict in its dtype.

    Consistent: where the query's dtype is no finer than the resolution, the scenes are
    resolved by construction and no program runs; else one margin program with every scene
    at the resolution's band, and where that fails a greedy pass from every scene at the
    query's band that moves each scene in turn to the resolution's band and keeps it there
    where the program stays feasible. Not consistent: where the scene rows hold in the
    query's own band, what fails is no tie (``within_band`` false; the weight is returned for
    the caller to check); else the same greedy pass between minus the resolution's band
    (at least :data:`RESOLUTION_EDGE` inside the simplex) and the query's band."""
    res_tol = tie_tolerance(problem.resolution)
    own_tol = tie_tolerance(problem.dtype)
    count = len(problem.scenes)
    if consistent:
        if own_tol >= res_tol:
            return Resolution(problem.resolution, True, True, (), None)
        strong = np.full(count, res_tol)
        t, w = _max_margin(problem, strong, 0.0)
        if _holds(problem, w, strong, t):
            return Resolution(problem.resolution, True, True, (), w)
        weak_band, strong_band, edge = own_tol, res_tol, 0.0
    else:
        # explained in the query's own band: what fails is not a tie (a threshold, say)
        t, w = _max_margin(problem, np.full(count, own_tol), 0.0)
        if t > 0:
            return Resolution(problem.resolution, False, False, (), w)
        weak_band, strong_band, edge = -res_tol, own_tol, RESOLUTION_EDGE
    bands = np.full(count, weak_band)
    t, w = _max_margin(problem, bands, edge)
    if not t > 0:
        return Resolution(problem.resolution, False, False, (), None)
    for s in range(count):
        bands[s] = strong_band
        t_s, w_s = _max_margin(problem, bands, edge, at=w)
        if t_s > 0:
            t, w = t_s, w_s
        else:
            bands[s] = weak_band
    unresolved = tuple(int(s) for s in np.flatnonzero(bands == weak_band))
    return Resolution(problem.resolution, False, True, unresolved, w)
