r"""Which candidates can win anywhere: the upper hull of the score rows, seen from the simplex.

Candidate $a$ wins on a set of positive measure of the open simplex exactly when some
$\mathbf w$ there gives it a positive margin $\min_{b \ne a} (S_a - S_b)\cdot\mathbf w > 0$; by
LP duality, it cannot win when a convex combination of the other rows is at least $S_a$ in every
agent (it is dominated, or lies under the upper hull of the others seen from the cone
$\mathbf w \ge 0$). Only the winnable candidates shape any winner region, so every geometric
analysis prunes first.

The pass, in float64 on scores scaled to ``max |S| = 1``:

1. identical rows are grouped; a group of two or more ties everywhere it would win, so none of
   its members is winnable, and :func:`prune` keeps one representative (the lowest index);
2. rows dominated by another row (``>=`` in every agent) drop out, by a blocked vectorised
   comparison against the rows of largest sum first;
3. every survivor that is the clear winner at one of a fixed set of interior probe weights is
   winnable (the probe weight is the certificate);
4. each remaining survivor gets one LP (``scipy.optimize.linprog``, HiGHS): maximise the margin
   $t$ over $\mathbf w$ in the simplex subject to $(S_b - S_a)\cdot\mathbf w + t \le 0$ for the
   other survivors (beating every undominated row beats every row). The margin is then
   recomputed exactly at the LP's weight.

:func:`winnable` answers whether the exact margin exceeds ``tol`` (default ``1e-12``, relative
to ``max |S|``). :func:`prune` keeps, conservatively, every row whose LP margin is above
``-1e-9`` (the LP's accuracy), so it never drops a candidate that wins somewhere; what it keeps
beyond the winnable ones has a region of measure zero, which the exact geometry then reports.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxreasons._errors import InputError

#: Margin (relative to ``max |S|``) below which :func:`prune` may drop a row.
PRUNE_TOL = 1e-9
#: Default margin (relative to ``max |S|``) above which :func:`winnable` counts a win.
WIN_TOL = 1e-12
_BLOCK = 64
_PROBES = 256


class HullInfo(NamedTuple):
    """What the hull pass found, per input row (internal)."""

    representative: np.ndarray  # (K,) lowest index of each row's group of identical rows
    group_size: np.ndarray  # (K,) size of that group
    margin: np.ndarray  # (K,) certified margin (relative to max|S|), -inf when none found
    keep: np.ndarray  # (K,) bool, representatives that :func:`prune` keeps


def _matrix(agent_scores) -> np.ndarray:
    S = np.asarray(agent_scores)
    if S.ndim != 2 or S.shape[0] < 1 or S.shape[1] < 2:
        raise InputError(
            "agent_scores", "a (K, n) matrix with K >= 1 and n >= 2", f"shape {S.shape}"
        )
    S = S.astype(np.float64)
    if not np.all(np.isfinite(S)):
        raise InputError("agent_scores", "finite numbers", "NaN or inf")
    return S


def _undominated(S: np.ndarray) -> np.ndarray:
    """Mask of the distinct rows of ``S`` that no other row weakly dominates."""
    K = S.shape[0]
    order = np.argsort(-S.sum(axis=1), kind="stable")
    alive = np.ones(K, bool)
    done = np.zeros(K, bool)
    while True:
        pivots = order[alive[order] & ~done[order]][:_BLOCK]
        if pivots.size == 0:
            return alive
        done[pivots] = True
        rest = np.nonzero(alive)[0]
        dom = np.all(S[rest][:, None, :] <= S[pivots][None, :, :], axis=2)
        dom &= rest[:, None] != pivots[None, :]
        alive[rest[dom.any(axis=1)]] = False


def _probe_weights(n: int) -> np.ndarray:
    rng = np.random.default_rng(20241215)
    return np.vstack([np.full((1, n), 1.0 / n), rng.dirichlet(np.ones(n), size=_PROBES)])


def _lp_margin(S: np.ndarray, a: int, rivals: np.ndarray) -> tuple[float, float]:
    """``(LP optimum, exact margin at the LP's weight)`` of candidate ``a`` against ``rivals``."""
    from scipy.optimize import linprog

    n = S.shape[1]
    A_ub = np.hstack([S[rivals] - S[a], np.ones((rivals.size, 1))])
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_eq = np.hstack([np.ones((1, n)), np.zeros((1, 1))])
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=np.zeros(rivals.size),
        A_eq=A_eq,
        b_eq=[1.0],
        bounds=[(0, None)] * n + [(None, 4.0)],
        method="highs",
        options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
    )
    if res.status != 0 or res.x is None:
        return 0.0, -np.inf  # undecided: kept by prune, not certified as a winner
    w = np.clip(res.x[:n], 0.0, None)
    w = w / w.sum()
    return float(-res.fun), float(np.min((S[a] - S[rivals]) @ w))


def hull_info(agent_scores, exact: bool = True) -> HullInfo:
    """The hull pass of the module docstring on a ``(K, n)`` matrix (internal).

    With ``exact=False`` step 4 (the LPs) is skipped: every undominated row is kept and only the
    probe certificates are recorded, for callers whose own geometry decides the rest."""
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
    lp_u = np.full(reps.size, -np.inf)  # the LP's optimum (or the certificate)
    alive = _undominated(U)
    idx = np.nonzero(alive)[0]
    if idx.size == 1:
        margin_u[idx] = lp_u[idx] = np.inf
    elif idx.size > 1:
        P = _probe_weights(n)
        sw = P @ U[idx].T  # (probes, survivors)
        top2 = np.sort(sw, axis=1)[:, -2:]
        arg = np.argmax(sw, axis=1)
        for p in np.nonzero(top2[:, 1] - top2[:, 0] > WIN_TOL)[0]:
            j = arg[p]
            margin_u[idx[j]] = max(margin_u[idx[j]], top2[p, 1] - top2[p, 0])
        lp_u[idx] = margin_u[idx] if exact else np.inf
        for j, a in enumerate(idx):
            if margin_u[a] > WIN_TOL or not exact:
                continue
            lp_u[a], margin_u[a] = _lp_margin(U, int(a), np.delete(idx, j))
    rep_of = reps[inverse]
    size = counts[inverse]
    margin = margin_u[inverse]
    keep = np.zeros(K, bool)
    keep[reps[(lp_u > -PRUNE_TOL) | (margin_u > 0)]] = True
    return HullInfo(rep_of, size, margin, keep)


def winnable(agent_scores, *, tol: float | None = None) -> np.ndarray:
    r"""``(K,)`` bool: the candidates that win on a set of positive measure of the open simplex.

    **Arguments:**

    - ``agent_scores``: $S$, ``(K, n)``, finite.
    - ``tol``: the smallest margin $\max_{\mathbf w}\min_{b\ne a}(S_a - S_b)\cdot\mathbf w$,
      relative to ``max |S|``, that counts as a win (default ``1e-12``).

    Members of a group of identical rows are never winnable (they tie wherever they lead).
    """
    tol = WIN_TOL if tol is None else float(tol)
    if not np.isfinite(tol) or tol < 0:
        raise InputError("tol", "a finite number >= 0", repr(tol))
    info = hull_info(agent_scores)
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
