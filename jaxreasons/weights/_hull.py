r"""Which candidates can win anywhere: the upper hull of the score rows, seen from the simplex.

Candidate $a$ wins on a set of positive measure of the open simplex exactly when some
$\mathbf w$ there gives it a positive margin $\min_{b \ne a} (S_a - S_b)\cdot\mathbf w > 0$; by
LP duality, it cannot win when a convex combination of the other rows is at least $S_a$ in every
agent (it is dominated, or lies under the upper hull of the others seen from the cone
$\mathbf w \ge 0$). Equivalently, $a$ can win exactly when $S_a$ is a vertex of
$P = \operatorname{conv}(S) - \mathbb R^n_{\ge 0}$. Only the winnable candidates shape any
winner region, so every geometric analysis prunes first.

The pass, in float64 on scores scaled to ``max |S| = 1``, every step vectorised:

1. identical rows are grouped; a group of two or more ties everywhere it would win, so none of
   its members is winnable, and :func:`prune` keeps one representative (the lowest index);
2. rows weakly dominated by another row drop out (one array comparison, in blocks);
3. certificates of a win: the exact margin of each survivor at its own direction
   $S_a / \sum S_a$, at a fixed set of interior probe weights, and, for $n = 3$, at the mean of
   the normals of its facets on Qhull's hull of $P$ cut by a floor far below (the rows and, for
   every row and agent, the row with that agent lowered to the floor: a polytope with the same
   tangent cone as $P$ at every row, so the same vertices among the rows);
4. certificates of no win ($n = 3$): a row inside that hull by a distance $\delta$ has margin at
   most $-\delta/\sqrt n$;
5. each survivor still undecided gets its margin LP: maximise $t$ over $\mathbf w$ in the
   simplex subject to $(S_b - S_a)\cdot\mathbf w + t \le 0$. All of them are solved as one
   block-diagonal LP (``scipy.optimize.linprog``, HiGHS) with constraint generation: each block
   starts from a few rivals and takes in the rivals its optimum violates until none does. The
   margin is then recomputed exactly at the LP's weight.

Margins count against every other distinct row (a dominated near-copy of $a$ included).
:func:`winnable` answers whether the exact margin exceeds ``tol`` (relative to ``max |S|``;
default the tie band of the dtype the scores are given in, so a candidate that no function
ever names, its every win inside the band, is not winnable). :func:`prune` keeps,
conservatively, every row whose margin bound is above
``-1e-9`` (the LP's accuracy), so it never drops a candidate that wins somewhere; what it keeps
beyond the winnable ones has a region of measure zero, which the exact geometry then reports.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.weights._ties import decision_dtype, tie_tolerance

#: Margin (relative to ``max |S|``) below which :func:`prune` may drop a row.
PRUNE_TOL = 1e-9
#: Default margin (relative to ``max |S|``) above which :func:`winnable` counts a win.
WIN_TOL = 1e-12
_PROBES = 256
#: Elements of one block of the dominance comparison.
_BLOCK_ELEMENTS = 1 << 22
#: Rivals a margin LP starts from, and the most added per block and round.
_LP_RIVALS = 8
_LP_ROUNDS = 12


class HullInfo(NamedTuple):
    """What the hull pass found, per input row (internal)."""

    representative: np.ndarray  # (K,) lowest index of each row's group of identical rows
    group_size: np.ndarray  # (K,) size of that group
    margin: np.ndarray  # (K,) certified margin (relative to max|S|), -inf when none found
    keep: np.ndarray  # (K,) bool, representatives that :func:`prune` keeps


def _matrix(agent_scores) -> np.ndarray:
    return check.score_array(agent_scores).astype(np.float64)


def undominated(S: np.ndarray) -> np.ndarray:
    """Mask of the rows of ``S`` that no other row weakly dominates (``>=`` in every agent);
    of identical rows the first is kept."""
    K, n = S.shape
    alive = np.ones(K, bool)
    step = max(1, _BLOCK_ELEMENTS // max(K, 1))
    later = np.arange(K)[None, :]
    for lo in range(0, K, step):
        block = S[lo : lo + step]
        rows = lo + np.arange(block.shape[0])[:, None]
        # one agent at a time: (block, K) boolean planes, no (block, K, n) temporaries
        le = block[:, None, 0] <= S[None, :, 0]
        less = block[:, None, 0] < S[None, :, 0]
        for i in range(1, n):
            le &= block[:, None, i] <= S[None, :, i]
            less |= block[:, None, i] < S[None, :, i]
        alive[lo : lo + step] = ~np.any(le & (less | (later < rows)), axis=1)
    return alive


def _probe_weights(n: int) -> np.ndarray:
    rng = np.random.default_rng(20241215)
    return np.vstack([np.full((1, n), 1.0 / n), rng.dirichlet(np.ones(n), size=_PROBES)])


def _scores(W: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``W @ U.T`` one agent at a time: with a handful of agents BLAS gains nothing and, on a
    loaded machine, its threads cost more than the product."""
    out = W[:, None, 0] * U[None, :, 0]
    for i in range(1, W.shape[1]):
        out += W[:, None, i] * U[None, :, i]
    return out


def _margins_at(U: np.ndarray, cand: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Exact margin of each candidate ``cand[j]`` at weight ``W[j]`` against every other row."""
    sw = _scores(W, U)
    mine = sw[np.arange(len(cand)), cand]
    sw[np.arange(len(cand)), cand] = -np.inf
    return mine - sw.max(axis=1) if U.shape[0] > 1 else np.full(len(cand), np.inf)


def _simplex_point(W: np.ndarray) -> np.ndarray:
    """Rows clipped to ``>= 0`` and scaled to sum 1 (a zero row stays zero)."""
    W = np.clip(W, 0.0, None)
    total = W.sum(axis=1, keepdims=True)
    return np.where(total > 0, W / np.where(total > 0, total, 1.0), 0.0)


def _qhull3(U: np.ndarray, idx: np.ndarray):
    """Facet certificates and interior bounds of the survivors ``idx`` for ``n = 3``:
    ``(weights (len(idx), 3), upper (len(idx),))``, ``upper`` a bound on the margin (``inf``
    where none is proven), or ``None`` when Qhull fails."""
    from scipy.spatial import ConvexHull, QhullError

    n = U.shape[1]
    V = U[idx]
    floor = float(V.min()) - 2.0 * n - 1.0
    F = np.repeat(V, n, axis=0)
    F[np.arange(F.shape[0]), np.tile(np.arange(n), V.shape[0])] = floor
    try:
        hull = ConvexHull(np.concatenate([V, F]))
    except (QhullError, ValueError):
        return None
    normals, offsets = hull.equations[:, :n], hull.equations[:, n]
    weights = np.zeros((len(idx), n))
    for corner in range(hull.simplices.shape[1]):
        ends = hull.simplices[:, corner]
        mine = ends < len(idx)
        np.add.at(weights, ends[mine], normals[mine])
    is_vertex = np.zeros(len(idx), bool)
    is_vertex[hull.vertices[hull.vertices < len(idx)]] = True
    depth = -np.max(_scores(V, normals) + offsets, axis=1)  # distance inside the hull
    upper = np.where(~is_vertex & (depth > PRUNE_TOL), -depth / np.sqrt(n), np.inf)
    return _simplex_point(np.where(is_vertex[:, None], weights, 0.0)), upper


def lp_margins(U: np.ndarray, cand: np.ndarray, w0: np.ndarray):
    """Margin LPs of candidates ``cand`` (rows of ``U``) against every other row, as one
    block-diagonal LP with constraint generation from starting weights ``w0``.

    **Returns:** ``(optimum (C,), exact margin at the optimum's weight (C,), weights (C, n))``;
    optimum 0 and margin ``-inf`` where the solver failed (undecided)."""
    C, K = len(cand), U.shape[0]
    optimum, exact = np.zeros(C), np.full(C, -np.inf)
    W = np.array(w0, np.float64)
    if K == 1:
        return np.full(C, np.inf), np.full(C, np.inf), W
    sw = _scores(W, U)
    sw[np.arange(C), cand] = -np.inf
    take = min(_LP_RIVALS, K - 1)
    first = np.argpartition(-sw, take - 1, axis=1)[:, :take]
    rivals = [set(row.tolist()) for row in first]
    todo = np.arange(C)
    for round_ in range(_LP_ROUNDS + 1):
        if round_ == _LP_ROUNDS:  # still violated: every rival at once
            for j in todo:
                rivals[j] = set(range(K)) - {int(cand[j])}
        t, w = _block_lp(U, cand[todo], [rivals[j] for j in todo])
        if t is None:
            return optimum, exact, W
        W[todo], optimum[todo] = w, t
        gap = np.sum(U[cand[todo]] * w, axis=1)[:, None] - _scores(w, U)
        gap[np.arange(len(todo)), cand[todo]] = np.inf
        exact[todo] = gap.min(axis=1)
        violated = gap < t[:, None] - 1e-12
        again = violated.any(axis=1)
        for j, row, g in zip(todo[again], violated[again], gap[again]):
            worst = np.flatnonzero(row)
            worst = worst[np.argsort(g[worst])[:_LP_RIVALS]]
            rivals[j].update(worst.tolist())
        todo = todo[again]
        if todo.size == 0:
            break
    return optimum, exact, W


def _block_lp(U: np.ndarray, cand: np.ndarray, rivals: list[set[int]]):
    """One LP: for each block ``j`` maximise ``t_j`` s.t. ``(U_b - U_a) . w_j + t_j <= 0`` for
    ``b`` in ``rivals[j]``, ``w_j`` in the simplex, ``t_j <= 4``. ``(t, w)`` or ``(None, None)``."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    n = U.shape[1]
    C, width = len(cand), n + 1
    block = np.concatenate([np.full(len(r), j) for j, r in enumerate(rivals)]).astype(np.int64)
    other = np.concatenate([np.fromiter(r, np.int64, len(r)) for r in rivals])
    R = block.size
    coef = np.concatenate([U[other] - U[cand[block]], np.ones((R, 1))], axis=1)
    cols = block[:, None] * width + np.arange(width)[None, :]
    A_ub = coo_matrix(
        (coef.ravel(), (np.repeat(np.arange(R), width), cols.ravel())), shape=(R, C * width)
    ).tocsr()
    eq_cols = (np.arange(C)[:, None] * width + np.arange(n)[None, :]).ravel()
    A_eq = coo_matrix(
        (np.ones(C * n), (np.repeat(np.arange(C), n), eq_cols)), shape=(C, C * width)
    ).tocsr()
    c = np.zeros(C * width)
    c[n::width] = -1.0
    bounds = np.tile(np.r_[np.zeros(n), -np.inf][:, None], (C, 1))
    upper = np.tile(np.r_[np.full(n, np.inf), 4.0][:, None], (C, 1))
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=np.zeros(R),
        A_eq=A_eq,
        b_eq=np.ones(C),
        bounds=np.concatenate([bounds, upper], axis=1),
        # the dual simplex without presolve: the fastest on these many small blocks
        method="highs-ds",
        options={
            "presolve": False,
            "primal_feasibility_tolerance": 1e-10,
            "dual_feasibility_tolerance": 1e-10,
        },
    )
    if res.status != 0 or res.x is None:
        return None, None
    x = res.x.reshape(C, width)
    return x[:, n], _simplex_point(x[:, :n])


def hull_info(agent_scores, exact: bool = True, tol: float = WIN_TOL) -> HullInfo:
    """The hull pass of the module docstring on a ``(K, n)`` matrix (internal).

    Every survivor whose certified margin is at most ``tol`` gets its LP (step 5), so that
    ``margin > tol`` decides a win. With ``exact=False`` the LPs are skipped: every row not
    proven unable to win is kept and only the certificates are recorded, for callers whose own
    geometry decides the rest."""
    S = _matrix(agent_scores)
    K, n = S.shape
    scale = float(np.max(np.abs(S)))
    S = S / scale if scale > 0 else S
    _, first, inverse, counts = np.unique(
        S, axis=0, return_index=True, return_inverse=True, return_counts=True
    )
    inverse = inverse.reshape(-1)
    reps = first  # lowest index of each group (np.unique returns first occurrences)
    U = S[reps]
    margin_u = np.full(reps.size, -np.inf)  # certified: the exact margin at a known weight
    bound_u = np.full(reps.size, -np.inf)  # an upper bound of the margin (LP or interior)
    idx = np.flatnonzero(undominated(U))
    if reps.size == 1:
        margin_u[:] = bound_u[:] = np.inf
    elif idx.size:
        bound_u[idx] = np.inf
        # certificates: own direction, probes, and (n = 3) facet normals
        tries = [_simplex_point(U[idx])]
        P = _probe_weights(n)
        sw = _scores(P, U[idx])
        winner = np.argmax(sw, axis=1)
        score = np.sort(sw, axis=1)
        gap = score[:, -1] - score[:, -2] if idx.size > 1 else np.full(len(P), np.inf)
        # each survivor's probe of largest gap among those where it leads
        order = np.lexsort((gap, winner))
        last = np.r_[winner[order][1:] != winner[order][:-1], True]
        best_probe = np.zeros((idx.size, n))
        best_probe[winner[order][last]] = P[order][last]
        tries.append(best_probe)
        if n == 3 and idx.size >= 2:
            found = _qhull3(U, idx)
            if found is not None:
                tries.append(found[0])
                bound_u[idx] = np.minimum(bound_u[idx], found[1])
        best_w = np.zeros((idx.size, n))
        for W in tries:
            m = np.where(W.sum(axis=1) > 0, _margins_at(U, idx, W), -np.inf)
            better = m > margin_u[idx]
            margin_u[idx[better]] = m[better]
            best_w[better] = W[better]
        todo = (margin_u[idx] <= tol) & (bound_u[idx] > -PRUNE_TOL)
        if exact and todo.any():
            start = np.where(best_w[todo].sum(axis=1, keepdims=True) > 0, best_w[todo], 1.0 / n)
            opt, m, _ = lp_margins(U, idx[todo], start)
            sel = idx[todo]
            bound_u[sel] = np.where(np.isfinite(m), opt, bound_u[sel])
            margin_u[sel] = np.maximum(margin_u[sel], m)
    rep_of = reps[inverse]
    size = counts[inverse]
    margin = margin_u[inverse]
    keep = np.zeros(K, bool)
    keep[reps[(bound_u > -PRUNE_TOL) | (margin_u > 0)]] = True
    return HullInfo(rep_of, size, margin, keep)


def candidate_margin(agent_scores, a: int) -> float:
    r"""The exact largest margin $\max_{\mathbf w}\min_{b \ne a}(S_a - S_b)\cdot\mathbf w$ of
    candidate ``a`` over the simplex, relative to ``max |S|`` (0 when another row equals
    $S_a$; ``inf`` for a single candidate), at the LP's weight (internal; the inverse's
    per-scene test)."""
    S = _matrix(agent_scores)
    K, n = S.shape
    if K == 1:
        return float("inf")
    scale = float(np.max(np.abs(S)))
    S = S / scale if scale > 0 else S
    cand = np.array([int(a)])
    start = _simplex_point(S[cand])
    if start.sum() <= 0:
        start = np.full((1, n), 1.0 / n)
    _, m, _ = lp_margins(S, cand, start)
    return float(m[0])


def winnable(agent_scores, *, tol: float | None = None) -> np.ndarray:
    r"""``(K,)`` bool: the candidates that win on a set of positive measure of the open simplex.

    **Arguments:**

    - ``agent_scores``: $S$, ``(K, n)``, finite.
    - ``tol``: the smallest margin $\max_{\mathbf w}\min_{b\ne a}(S_a - S_b)\cdot\mathbf w$,
      relative to ``max |S|``, that counts as a win (default the tie band of the one
      decision, ``64 * eps`` of the dtype the scores are given in: docs/sensitivity.md).

    Members of a group of identical rows are never winnable (they tie wherever they lead).
    """
    tol = tie_tolerance(decision_dtype(agent_scores)) if tol is None else float(tol)
    if not np.isfinite(tol) or tol < 0:
        raise InputError("tol", "a finite number >= 0", repr(tol))
    info = hull_info(agent_scores, tol=tol)
    return (info.margin > tol) & (info.group_size == 1)


def prune(agent_scores) -> tuple[np.ndarray, np.ndarray]:
    r"""Drop the candidates that cannot win anywhere, before any geometry.

    **Returns:** ``(kept, reduced)``: ``kept`` the sorted indices (into the user's rows) of the
    candidates kept, ``reduced = agent_scores[kept]``. Every candidate that wins somewhere is
    kept; of a group of identical rows only the lowest index is kept (the group's members tie
    wherever it leads, so the group's region in ``reduced`` is a tie region for the caller).
    The winner at any weight is the same for ``reduced`` as for the full matrix, up to the
    index map ``kept`` and the identical-row groups.
    """
    info = hull_info(agent_scores)
    kept = np.nonzero(info.keep)[0]
    return kept, np.asarray(agent_scores)[kept]
