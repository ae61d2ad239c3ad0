r"""Stability radii: how far the weights can move before the winner changes (NumPy, float64).

Axis order: points ``P``, rivals ``R``, agents ``n``.

At a point $\mathbf w$ won by $a$ (under the one tie rule, docs/sensitivity.md), the radius is
the Euclidean distance, within the simplex, to the nearest weight where a rival $b$ ties $a$:

$$r(\mathbf w) = \min_b \operatorname{dist}\big(\mathbf w,\ H_{ab}\big),\qquad
H_{ab} = \{\mathbf v \in \Delta^{n-1} : (S_a - S_b)\cdot\mathbf v = 0\}.$$

This is the distance to the boundary of $a$'s winner region: the segment from $\mathbf w$ to the
nearest point of any $H_{ab}$ stays in the simplex and leaves the region on the way, through a
decision facet, so no $H_{ab}$ is nearer than the region's boundary, and the facet's own rival
attains it. The minimum over *all* rows equals the one over the rows of the hull pass
(:func:`jaxreasons.weights.prune`), so no pass is run unless a round-off tie between distinct
rivals makes ``across`` depend on which rows are counted (then the pass's rows break it). Each
distance is one small projection (:mod:`jaxreasons.weights._tie_projection`), and most are never
computed: the projection onto the plane $\{\sum v_i = 1,\ \mathbf d\cdot\mathbf v = 0\}$ (one
closed-form step, vectorised over points and rivals) is a lower bound of the distance within
the simplex and *is* that distance when it has no negative weight. Only the rivals whose bound
is below the best distance found so far are projected exactly, a few per point and round.
A rival with $\mathbf d \ge 0$ on the whole simplex only ties $a$ on the boundary ($B = 0$) and
is no decision boundary.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxreasons import _checks as check
from jaxreasons.weights._hull import hull_info
from jaxreasons.weights._tie_projection import project_on_tie
from jaxreasons.weights._ties import check_tie_tol, decide_at, decision_dtype

#: Elements of one ``(points, rivals, n)`` block.
_BLOCK_ELEMENTS = 1 << 20
#: Rivals per point projected exactly in one round (smallest lower bounds first).
_ROUND = 8
#: Relative gap below which two distances are a round-off tie (also the bound's slack).
_NEAR = 1e-9


class StabilityRadius(NamedTuple):
    r"""Result of :func:`stability_radius`, batched like ``w``.

    - ``radius``: Euclidean distance (in the simplex plane, weight units) from $\mathbf w$ to the
      nearest point of the winner region's decision boundary; ``inf`` when the winner wins
      everywhere in the open simplex; 0 at a tie.
    - ``across``: the candidate whose region lies across that nearest boundary (at a round-off
      tie: the best other candidate; ``-1`` if none, and on the simplex boundary).
    - ``winner``: the winner under the tie rule, ``-1`` at a tie (and where some $w_i = 0$).
    - ``nearest``: ``(..., n)`` the nearest boundary point (``w`` itself at a tie, NaN if none).
    """

    radius: np.ndarray
    across: np.ndarray
    winner: np.ndarray
    nearest: np.ndarray


def _block(S, W, A, allowed):
    """Nearest tie of each point ``W[p]`` won by ``A[p]`` against the rows ``allowed``:
    ``(radius, across, nearest, ambiguous)``, ``ambiguous`` where distinct rivals are within
    round-off of the nearest. Arrays agent-first, ``(n, P, K)``: every sum over agents is a sum
    of planes."""
    P, n = W.shape
    d = np.empty((n, P, S.shape[0]))  # C order: each agent's plane contiguous, as sums need
    np.subtract(S[A].T[:, :, None], S.T[:, None, :], out=d)
    cross = (d.min(axis=0) < 0) & (d.max(axis=0) > 0) & allowed[None, :]
    Wt = W.T[:, :, None]
    # the plane's foot: v = w - lam - mu d with sum v = 1, d . v = 0 (support_solve, all agents)
    sd, sdd, sdw = d.sum(axis=0), (d * d).sum(axis=0), (d * Wt).sum(axis=0)
    sw = W.sum(axis=1)[:, None]
    det = n * sdd - sd * sd
    ok = np.abs(det) > 1e-300
    safe = np.where(ok, det, 1.0)
    lam = np.where(ok, ((sw - 1.0) * sdd - sd * sdw) / safe, 0.0)
    mu = np.where(ok, (n * sdw - sd * (sw - 1.0)) / safe, 0.0)
    V = Wt - mu * d - lam
    bound = np.where(cross, np.sqrt(((V - Wt) ** 2).sum(axis=0)), np.inf)
    exact = ok & np.all(V >= 0, axis=0)
    dist = np.where(cross & exact, bound, np.inf)
    pending = cross & ~exact
    while True:
        best = dist.min(axis=1, keepdims=True)
        due = np.where(pending & (bound <= best * (1 + _NEAR)), bound, np.inf)
        if not np.isfinite(due).any():
            break
        if due.shape[1] > _ROUND:
            kth = np.partition(due, _ROUND - 1, axis=1)[:, _ROUND - 1 : _ROUND]
            due = np.where(due <= kth, due, np.inf)
        p, b = np.nonzero(np.isfinite(due))
        v = project_on_tie(W[p], d[:, p, b].T)
        V[:, p, b] = v.T
        dist[p, b] = np.linalg.norm(v - W[p], axis=1)
        pending[p, b] = False
    j = np.argmin(dist, axis=1)
    rows = np.arange(P)
    radius = dist[rows, j]
    found = np.isfinite(radius)
    p, b = np.nonzero(dist <= radius[:, None] * (1 + _NEAR))
    distinct = np.any(S[b] != S[j[p]], axis=1)
    ambiguous = found & (np.bincount(p[distinct], minlength=P) > 0)
    nearest = np.where(found[:, None], V[:, rows, j].T, np.nan)
    return radius, np.where(found, j, -1), nearest, ambiguous


def _nearest_ties(S, W, A):
    """:func:`_block` over blocks of points, all rows as rivals; points where the nearest rival
    is a round-off tie are redone on the rows of the hull pass."""
    K, n = S.shape
    P = W.shape[0]
    radius, across, nearest = np.empty(P), np.empty(P, np.int64), np.empty((P, n))
    ambiguous = np.zeros(P, bool)
    step = max(1, _BLOCK_ELEMENTS // (K * n))
    every = np.ones(K, bool)
    for lo in range(0, P, step):
        sl = slice(lo, lo + step)
        radius[sl], across[sl], nearest[sl], ambiguous[sl] = _block(S, W[sl], A[sl], every)
    redo = np.flatnonzero(ambiguous)
    if redo.size:
        keep = hull_info(S, exact=False).keep
        for lo in range(0, redo.size, step):
            sel = redo[lo : lo + step]
            radius[sel], across[sel], nearest[sel], _ = _block(S, W[sel], A[sel], keep)
    return radius, across, nearest


def stability_radius(agent_scores, w, *, tie_tol: float | None = None) -> StabilityRadius:
    r"""How far the weights can move within the simplex before the winner changes.

    **Arguments:**

    - ``agent_scores``: $S$, ``(K, n)``.
    - ``w``: ``(n,)`` or ``(P, n)`` weights on the simplex.
    - ``tie_tol``: relative tie tolerance (default ``64 * eps`` of the dtype the scores are
      given in: the dtype rule of docs/sensitivity.md).

    The winner is the one decision (:func:`jaxreasons.weights.winners_at`): ranked by $S_w$
    under the tie rule ($B > 0$ scales every candidate alike in
    the open simplex; a point with some $w_i = 0$ is a tie). The cost is a closed-form bound per
    point and rival and an exact projection for the few rivals that the bound cannot rule out
    (module docstring); no region is built.
    """
    from jaxreasons.weights._regions import scores_np

    S = scores_np(agent_scores)
    tol = check_tie_tol(tie_tol, decision_dtype(agent_scores))
    k, n = S.shape
    w = np.asarray(check.simplex_array(w, "w", n), np.float64)
    single = w.ndim == 1
    pts = np.atleast_2d(w)
    P = pts.shape[0]
    sw = pts @ S.T
    winner = decide_at(agent_scores, pts, tol)  # the one decision, in the given dtype
    edge = np.min(pts, axis=1) <= 0
    radius = np.full(P, np.inf)
    across = np.full(P, -1, np.int64)
    nearest = np.full(pts.shape, np.nan)
    tie = winner < 0
    if k >= 2:
        top = np.argmax(sw, axis=1)
        runner = np.argmax(np.where(np.arange(k) == top[:, None], -np.inf, sw), axis=1)
        radius[tie], nearest[tie] = 0.0, pts[tie]
        across[tie & ~edge] = runner[tie & ~edge]
    sel = np.nonzero(~tie)[0]
    if sel.size and k >= 2:
        radius[sel], across[sel], nearest[sel] = _nearest_ties(S, pts[sel], winner[sel])
    if single:
        return StabilityRadius(radius[0], across[0], winner[0], nearest[0])
    return StabilityRadius(radius, across, winner, nearest)
