r"""Stability radii: how far the weights can move before the winner changes (NumPy, float64).

Axis order: points ``P``, rivals ``R``, agents ``n``.

At a point $\mathbf w$ won by $a$ (under the one tie rule, docs/sensitivity.md), the radius is
the Euclidean distance, within the simplex, to the nearest weight where a rival $b$ ties $a$:

$$r(\mathbf w) = \min_b \operatorname{dist}\big(\mathbf w,\ H_{ab}\big),\qquad
H_{ab} = \{\mathbf v \in \Delta^{n-1} : (S_a - S_b)\cdot\mathbf v = 0\}.$$

This is the distance to the boundary of $a$'s winner region: the segment from $\mathbf w$ to the
nearest point of any $H_{ab}$ stays in the simplex and leaves the region on the way, through a
decision facet, so no $H_{ab}$ is nearer than the region's boundary, and the facet's own rival
attains it. Only the rows that survive the hull pass (:func:`jaxreasons.weights.prune`) are
needed; no region is built. Each distance is one small projection: with a multiplier $\mu$ for
the hyperplane, the projection is $\mathbf v = P_\Delta(\mathbf w - \mu\,\mathbf d)$ with
$\mathbf d = S_a - S_b$ and $\mathbf d\cdot\mathbf v = 0$; $\mathbf d \cdot P_\Delta(\mathbf w -
\mu\mathbf d)$ is non-increasing in $\mu$, so $\mu$ is found by bisection (vectorised over
points and rivals) and then solved exactly on the support of $\mathbf v$ (two linear equations).
A rival with $\mathbf d \ge 0$ on the whole simplex only ties $a$ on the boundary ($B = 0$) and
is no decision boundary.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.weights._hull import hull_info
from jaxreasons.weights._ties import check_tie_tol, winner_margin_np

_BISECTIONS = 200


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


def project_simplex(y: np.ndarray) -> np.ndarray:
    """Euclidean projection of each row of ``y`` ``(m, n)`` onto the probability simplex."""
    u = -np.sort(-y, axis=1)
    css = np.cumsum(u, axis=1) - 1.0
    ind = np.arange(1, y.shape[1] + 1)
    rho = np.sum(u - css / ind > 0, axis=1) - 1
    theta = css[np.arange(y.shape[0]), rho] / (rho + 1)
    return np.maximum(y - theta[:, None], 0.0)


def project_on_tie(w: np.ndarray, d: np.ndarray) -> np.ndarray:
    r"""Projection ``(m, n)`` of each ``w`` onto $\{\mathbf v \in \Delta : \mathbf d\cdot
    \mathbf v = 0\}$ (rows with ``min d < 0 < max d``, so the set is not empty)."""
    lo = np.full(w.shape[0], -np.pi / 2)
    hi = np.full(w.shape[0], np.pi / 2)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        v = project_simplex(w - np.tan(mid)[:, None] * d)
        up = np.sum(d * v, axis=1) > 0  # d.v still positive: a larger mu is needed
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    v = project_simplex(w - np.tan(0.5 * (lo + hi))[:, None] * d)
    # Exact on the support T: v_T = w_T - mu d_T - lam, sum v_T = 1, d_T . v_T = 0.
    T = v > 0
    t = T.sum(axis=1)
    sd, sdd = np.sum(d * T, axis=1), np.sum(d * d * T, axis=1)
    sw, sdw = np.sum(w * T, axis=1), np.sum(d * w * T, axis=1)
    det = t * sdd - sd * sd
    ok = np.abs(det) > 1e-300
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = np.where(ok, ((sw - 1.0) * sdd - sd * sdw) / det, 0.0)
        mu = np.where(ok, (t * sdw - sd * (sw - 1.0)) / det, 0.0)
    exact = np.where(T, w - mu[:, None] * d - lam[:, None], 0.0)
    good = (
        ok
        & np.all(exact >= -1e-12, axis=1)
        & np.all(np.where(T, True, w - mu[:, None] * d - lam[:, None] <= 1e-12), axis=1)
    )
    exact = np.maximum(exact, 0.0)
    return np.where(good[:, None], exact, v)


def stability_radius(agent_scores, w, *, tie_tol: float | None = None) -> StabilityRadius:
    r"""How far the weights can move within the simplex before the winner changes.

    **Arguments:**

    - ``agent_scores``: $S$, ``(K, n)``.
    - ``w``: ``(n,)`` or ``(P, n)`` weights on the simplex.
    - ``tie_tol``: relative tie tolerance (default ``64 * eps`` of the score dtype).

    The winner is ranked by $S_w$ under the tie rule ($B > 0$ scales every candidate alike in
    the open simplex; a point with some $w_i = 0$ is a tie). The cost is one hull pass and one
    projection per point and rival (module docstring).
    """
    from jaxreasons.weights._regions import scores_np

    dtype = np.asarray(agent_scores).dtype
    S = scores_np(agent_scores)
    tol = check_tie_tol(tie_tol, dtype if np.issubdtype(dtype, np.floating) else np.float64)
    k, n = S.shape
    w = np.asarray(w, dtype=np.float64)
    if w.shape[-1:] != (n,) or w.ndim not in (1, 2):
        raise InputError("w", f"(n,) or (P, n) weights with n = {n}", f"shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < -1e-9) or np.any(np.abs(w.sum(axis=-1) - 1) > 1e-6):
        raise InputError("w", "finite weights on the simplex (w_i >= 0, sum 1)")
    single = w.ndim == 1
    pts = np.atleast_2d(w)
    P = pts.shape[0]
    sw = pts @ S.T
    winner, _, _ = winner_margin_np(sw, tol)
    edge = np.min(pts, axis=1) <= 0
    if k >= 2:
        winner = np.where(edge, -1, winner).astype(np.int32)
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
        info = hull_info(S, exact=False)
        rows = np.nonzero(info.keep)[0]
        for p in sel:
            a = winner[p]
            rivals = rows[rows != a]
            d = S[a] - S[rivals]
            cross = (d.min(axis=1) < 0) & (d.max(axis=1) > 0)
            rivals, d = rivals[cross], d[cross]
            if rivals.size == 0:
                continue
            v = project_on_tie(np.broadcast_to(pts[p], d.shape), d)
            dist = np.linalg.norm(v - pts[p], axis=1)
            j = int(np.argmin(dist))
            radius[p], across[p], nearest[p] = dist[j], rivals[j], v[j]
    if single:
        return StabilityRadius(radius[0], across[0], winner[0], nearest[0])
    return StabilityRadius(radius, across, winner, nearest)
