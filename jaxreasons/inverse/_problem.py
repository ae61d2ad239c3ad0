r"""The constraint problem shared by every inverse query, and its exact oracle.

The rows ``G w >= h`` of the pruned scenes (:mod:`jaxreasons.inverse._scenes`) and the priors,
their normalised form for the searches (:class:`ProblemArrays`, a registered pytree), the exact
check of points by the one tie rule, and the exact polytope of the closure.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BalanceVariant
from jaxreasons.inverse._scenes import (
    Prior,
    Scene,
    SceneData,
    check_variant,
    decision_dtype,
    facet_labels,
    parse_prior,
    parse_thresholds,
    resolve_scenes,
)
from jaxreasons.weights._polytopes import simplex_polytope
from jaxreasons.weights._ties import balance_np, tie_tolerance, winner_margin_np

#: Every ``w_i >= FLOOR`` during the searches, so that ``B(w) > 0``.
FLOOR = 1e-7
#: Target margin of the searches (normalised units: a distance in ``w`` inside the set).
TARGET = 1e-5
#: Tightness tolerance of a vertex on a constraint (simplex-plane distance).
_TIGHT = 1e-9


def normalised(G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Rows $g\cdot\mathbf w \ge h$ as $A\mathbf w \ge c$ on the simplex with
    $\lVert A_r\rVert = 1$ ($g \mapsto Pg/\lVert Pg\rVert$, $P$ removing the component along
    $\mathbf 1$), so
    $A_r\cdot\mathbf w - c_r$ is the signed distance to the row's plane within the simplex.
    Constant rows get $A_r = 0$. Returns ``(A, c, norms)``."""
    centred = G - G.mean(axis=1, keepdims=True)
    norms = np.linalg.norm(centred, axis=1)
    constant = norms < 1e-12
    scale = np.where(constant, 1.0, norms)
    A = np.where(constant[:, None], 0.0, centred) / scale[:, None]
    return A, (h - G.mean(axis=1)) / scale, norms


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["A", "c", "lin_on", "T", "theta", "thr_on", "w_star"],
    meta_fields=[],
)
@dataclass(frozen=True)
class ProblemArrays:
    r"""The traced arrays of a problem for the compiled searches (row counts padded).

    - ``A`` ``(M, n)``, ``c`` ``(M,)``: normalised linear rows $A\mathbf w \ge c$ (scenes, with
      the tie band of the compute dtype folded into ``c``, and priors); ``lin_on`` masks them.
    - ``T`` ``(L, n)``, ``theta`` ``(L,)``: threshold rows $B\,T\mathbf w \ge \theta$; ``thr_on``.
    - ``w_star`` ``(n,)``: the balanced weights of $B$.
    """

    A: jax.Array
    c: jax.Array
    lin_on: jax.Array
    T: jax.Array
    theta: jax.Array
    thr_on: jax.Array
    w_star: jax.Array


def bucket(m: int) -> int:
    """A padded count: at least 8, then the next power of two (few compiles)."""
    return max(8, 1 << max(m - 1, 0).bit_length())


def row_bucket(m: int) -> int:
    """A padded constraint-row count: :func:`bucket` up to 16, then the next multiple of 16
    (padded rows are computed too, so coarse powers of two would waste up to half the work)."""
    return bucket(m) if m <= 16 else -(-m // 16) * 16


class Problem:
    """All constraints of a query; ``items`` name what can conflict (scenes, then priors).

    Raw rows ``G w >= h`` (the closure of the consistent set, for the exact polytope), their
    normalised form ``A w >= c``, each tagged with its item; ``strict`` adds the dtype's tie
    band to the scene rows, so that a point satisfying them wins under the tie rule.

    Three dtypes: ``dtype`` decides winners (its tie band; the oracle's arithmetic is float64
    on the scores cast to it) and is the dtype of the points a query returns;
    ``search_dtype`` is what the JAX searches run in (``dtype`` where JAX has it, float32
    with x64 off); ``resolution`` is the coarsest of ``dtype`` and the dtypes the scores came
    in: differences below its tie band are not in the data.
    """

    def __init__(
        self,
        scenes: list[SceneData],
        prior: Prior,
        thresholds: np.ndarray | None,
        variant: BalanceVariant,
        w_star: np.ndarray,
        dtype: Any,
    ):
        n = scenes[0].scores.shape[1]
        self.n, self.scenes, self.prior = n, scenes, prior
        self.variant, self.w_star, self.thresholds = variant, w_star, thresholds
        self.dtype = np.dtype(dtype)
        self.search_dtype = np.dtype(jax.dtypes.canonicalize_dtype(self.dtype))
        self.resolution = max(
            [self.dtype] + [np.dtype(s.input_dtype) for s in scenes],
            key=lambda d: float(np.finfo(d).eps),
        )
        self.items = tuple(s.label for s in scenes) + prior.labels
        tol = float(tie_tolerance(self.dtype))
        raw, offs, item, band = [], [], [], []
        for s, scene in enumerate(scenes):
            top = float(np.max(np.abs(scene.scores[scene.observed])))
            if not scene.winnable:
                raw.append(np.zeros(n))  # 0 >= 1: never explained
                offs.append(1.0)
                item.append(s)
                band.append(0.0)
            for b in scene.rivals:
                raw.append(scene.scores[scene.observed] - scene.scores[b])
                offs.append(0.0)
                item.append(s)
                band.append(2.0 * tol * max(top, 1e-300))
        for r in range(prior.rows.shape[0]):
            raw.append(prior.rows[r])
            offs.append(prior.offsets[r])
            item.append(len(scenes) + r)
            band.append(0.0)
        self.G = np.asarray(raw, np.float64).reshape(-1, n)
        self.h = np.asarray(offs, np.float64)
        self.row_item = np.asarray(item, np.int64)
        self.A, self.c, norms = normalised(self.G, self.h)
        self.strict = self.c + np.asarray(band) / np.where(norms < 1e-12, 1.0, norms)
        if thresholds is not None:
            self.T = np.stack([s.scores[s.observed] for s in scenes])
            self.theta = thresholds
            self.thr_item = np.arange(len(scenes))
        else:
            self.T, self.theta = np.zeros((0, n)), np.zeros((0,))
            self.thr_item = np.zeros((0,), np.int64)

    @property
    def linear(self) -> bool:
        return self.thresholds is None

    def rows_of(self, active_items: np.ndarray | None) -> np.ndarray:
        """Which linear rows belong to the active items (all rows when ``None``)."""
        if active_items is None:
            return np.ones(len(self.row_item), bool)
        return np.asarray(active_items, bool)[self.row_item]

    def arrays(
        self, active_items: np.ndarray | None = None, rows: np.ndarray | None = None
    ) -> ProblemArrays:
        """The traced arrays in the problem's dtype, rows of inactive items masked; row counts
        are padded to buckets so that queries of similar size reuse one compiled kernel.
        ``rows`` (indices of linear rows) keeps only those, all active."""
        dtype = self.search_dtype
        lin_on = self.rows_of(active_items)
        A, strict = self.A, self.strict
        if rows is not None:
            A, strict, lin_on = A[rows], strict[rows], np.ones(len(rows), bool)
        thr_on = (
            np.ones(len(self.thr_item), bool)
            if active_items is None
            else np.asarray(active_items, bool)[self.thr_item]
        )
        m, m_pad = len(lin_on), row_bucket(len(lin_on))
        t, t_pad = len(thr_on), row_bucket(len(thr_on)) if len(thr_on) else 0
        return ProblemArrays(
            A=jnp.asarray(np.pad(A, ((0, m_pad - m), (0, 0))), dtype),
            c=jnp.asarray(np.pad(strict, (0, m_pad - m)), dtype),
            lin_on=jnp.asarray(np.pad(lin_on, (0, m_pad - m))),
            T=jnp.asarray(np.pad(self.T, ((0, t_pad - t), (0, 0))), dtype),
            theta=jnp.asarray(np.pad(self.theta, (0, t_pad - t)), dtype),
            thr_on=jnp.asarray(np.pad(thr_on, (0, t_pad - t))),
            w_star=jnp.asarray(self.w_star, dtype),
        )

    # ---- the exact oracle ---------------------------------------------------------------

    def balance_at(self, points: Any) -> np.ndarray:
        r"""$B(\mathbf w)$ at points ``(W, n)`` (the points in the problem's dtype), in float64
        as the tie-rule oracle (:func:`jaxreasons.weights.winners_at`) computes it."""
        w = np.asarray(points).astype(self.dtype).astype(np.float64)
        return balance_np(w, self.w_star, self.variant)

    def explained(self, points: Any) -> tuple[np.ndarray, np.ndarray]:
        r"""Exact check of points ``(W, n)``: ``(explained (W, scenes), prior_ok (W, priors))``.

        Scene $s$ is explained where the one tie rule names its observed candidate the winner
        (so $B > 0$ and no tie) and, with a threshold, $B\,S_o\cdot\mathbf w \ge \theta_s$."""
        w = np.asarray(points)
        if w.ndim != 2 or w.shape[1] != self.n:
            raise InputError("points", f"an array (W, {self.n})", f"shape {tuple(w.shape)}")
        w = w.astype(self.dtype, copy=False)
        w64 = w.astype(np.float64)
        b64 = self.balance_at(w64)
        cols = []
        for s, scene in enumerate(self.scenes):
            # A necessary condition first (o's own rows hold); the tie rule then runs on the
            # points that pass, in blocks of bounded size.
            rows = self.row_item == s
            ok = np.all(w64 @ self.G[rows].T >= self.h[rows], axis=1)
            todo = np.flatnonzero(ok)
            block = max(1, (1 << 22) // scene.scores.shape[0])
            for lo in range(0, len(todo), block):
                idx = todo[lo : lo + block]
                ok[idx] = _observed_wins(scene, w64[idx], b64[idx], self.dtype)
            if self.thresholds is not None:
                chosen = scene.scores[scene.observed].astype(self.dtype).astype(np.float64)
                ok &= b64 * (w64 @ chosen) >= self.thresholds[s]
            cols.append(ok)
        scene_ok = np.stack(cols, axis=1)
        if self.prior.rows.shape[0]:
            values = w.astype(np.float64) @ self.prior.rows.T - self.prior.offsets
            prior_ok = values >= -1e-12
        else:
            prior_ok = np.zeros((w.shape[0], 0), bool)
        return scene_ok, prior_ok

    def consistent(self, points: Any, active_items: np.ndarray | None = None) -> np.ndarray:
        """Exact: every active item (scene and prior) holds at each point, ``(W,)`` bool."""
        scene_ok, prior_ok = self.explained(points)
        ok = np.concatenate([scene_ok, prior_ok], axis=1)
        if active_items is not None:
            ok = ok[:, np.asarray(active_items, bool)]
        return np.all(ok, axis=1)

    def exact_polytope(self, active_items: np.ndarray | None = None):
        r"""The closure of the consistent set (linear case) as ``(vertices (V, n), area)``
        (fraction of the simplex) by :func:`jaxreasons.simplex_polytope`; ``(0, n)`` vertices
        and area 0 when empty."""
        poly = self.polytope(active_items)
        if poly.empty:
            return np.zeros((0, self.n)), 0.0
        return np.asarray(poly.vertices, np.float64), float(poly.area)

    def polytope(self, active_items: np.ndarray | None = None):
        """The :class:`jaxreasons.Polytope` of the active items' raw rows."""
        rows = self.rows_of(active_items)
        return simplex_polytope(self.G[rows], self.h[rows])

    def search_rows(self, active_items: np.ndarray | None = None) -> np.ndarray:
        r"""Indices of the active linear rows that bound the set the linear search projects
        onto, $\{A\mathbf w \ge \mathbf c_{strict} + \delta,\ w_i \ge$ ``FLOOR``$\}$ (its
        facets): the same set, so the same projections, from far fewer rows (a scene of
        hundreds of candidates keeps tens of rows, of which the intersection binds a few).
        All active rows when that set is empty or not full-dimensional. Cached."""
        key = None if active_items is None else np.asarray(active_items, bool).tobytes()
        cache = self.__dict__.setdefault("_search_rows", {})
        if key not in cache:
            rows = np.flatnonzero(self.rows_of(active_items))
            n = self.n
            poly = simplex_polytope(
                np.concatenate([self.A[rows], np.eye(n)]),
                np.concatenate([self.strict[rows] + TARGET, np.full(n, FLOOR)]),
            )
            if not poly.empty and poly.dimension == n - 1:
                labels = facet_labels(poly)
                rows = rows[labels[labels < len(rows)]]
            cache[key] = rows
        return cache[key]

    def facet_rows(self, active_items: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The raw rows ``(G, h)`` of the active items that bound the polytope (tight at
        ``n - 1`` or more of its vertices): the same set, far fewer rows."""
        rows = np.flatnonzero(self.rows_of(active_items))
        poly = simplex_polytope(self.G[rows], self.h[rows])
        if poly.empty or poly.dimension < self.n - 1:
            return self.G[rows], self.h[rows]
        keep = rows[facet_labels(poly)]
        return self.G[keep], self.h[keep]


def _observed_wins(scene: SceneData, w: np.ndarray, b: np.ndarray, dtype) -> np.ndarray:
    r"""Whether the tie rule names the observed candidate the winner at each point: the rule
    (:func:`jaxreasons.weights.winners_at`) depends on the best and second-best final scores
    only, so it is applied to $B\,S_o\cdot\mathbf w$ against $B \max_{b \ne o} S_b\cdot\mathbf w$
    (the scores cast to the compute dtype, the arithmetic in float64 as the oracle's)."""
    if scene.scores.shape[0] == 1:
        return np.ones(len(w), bool)  # no rival: it wins everywhere, as in winners_at
    sw = w @ scene.scores.astype(dtype).astype(np.float64).T
    mine = sw[:, scene.observed].copy()
    sw[:, scene.observed] = -np.inf
    pair = b[:, None] * np.stack([mine, sw.max(axis=1)], axis=1)
    winner, _, _ = winner_margin_np(pair, tie_tolerance(dtype))
    return winner == 0


def build(
    items: list[Scene],
    *,
    agent_names,
    threshold,
    bounds,
    orderings,
    balance_variant,
    w_star,
    phi,
    dtype,
) -> tuple[Problem, tuple[str, ...]]:
    """Check every input of a query and assemble its :class:`Problem`."""
    scenes, agents = resolve_scenes(items, agent_names, phi)
    prior = parse_prior(bounds, orderings, agents)
    thresholds = parse_thresholds(threshold, len(scenes))
    variant = check_variant(balance_variant)
    star = _checks.w_star(w_star, len(agents))
    return Problem(scenes, prior, thresholds, variant, star, decision_dtype(dtype)), agents


def upper_bound_vertices(constraints: int, dim: int) -> int:
    """McMullen's upper bound on the vertices of a ``dim``-polytope with ``constraints``
    facets (the dual cyclic polytope): the cost estimate of an exact polytope."""
    if dim <= 2:
        return constraints
    m, lo, hi = constraints, dim // 2, (dim + 1) // 2
    return math.comb(m - hi, lo) + math.comb(m - lo - 1, hi - 1)
