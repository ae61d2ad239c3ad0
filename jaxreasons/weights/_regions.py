r"""Exact winner regions, stability radii and SMAA acceptability indices in weight space.

Axis order: candidates ``K``, agents ``n``, vertices ``V``, constraints ``M``, points ``P``.

Because $S_w(T_a) = \sum_i w_i S_{ai}$ is linear in $\mathbf w$ and $B(\mathbf w) \ge 0$ scales
every candidate alike, candidate $a$ wins exactly on the convex polytope

$$R_a = \{\mathbf w \in \Delta^{n-1} : (S_a - S_b)\cdot\mathbf w \ge 0 \ \ \forall b \ne a\},$$

the closure of the set where $a$ is the unique best (the simplex edges, where $B = 0$ and the
sweep reports ties, have measure zero). Its $(n-1)$-volume as a fraction of the simplex is the
exact first-rank acceptability of SMAA under uniform weights, its centroid the exact central
weight vector. A candidate whose score vector is not on the upper convex hull of the others'
(dominated, or inside their hull) has a region of dimension $< n - 1$: ``area == 0``,
``can_win == False``. Two candidates with identical scores tie everywhere: both get empty regions.

Everything here is plain NumPy in float64 (exact geometry, not a hot path), except the Monte
Carlo :func:`rank_acceptability`, which is jit-compiled JAX.

**Method and limits.** :func:`simplex_polytope` enumerates vertices by solving every
$(n-1)$-subset of the $M + n$ constraints (the given ones and $w_i \ge 0$) together with
$\sum_i w_i = 1$, keeping the feasible solutions (tolerance ``tol``, default 1e-9). That is
$\binom{M+n}{n-1}$ small solves: instant for $n = 3$ and any practical $K$, fine for $n \le 6$
with tens of constraints; more than :data:`MAX_SUBSETS` subsets is refused. The volume and
centroid come from a recursive pyramid (cone) decomposition over the faces, which is exact for
convex polytopes of any dimension; for ``n = 3`` the vertices are returned in counter-clockwise
order in the plane of :func:`jaxreasons.to_plane`.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.weights._simplex import to_plane

#: Largest number of constraint subsets :func:`simplex_polytope` enumerates.
MAX_SUBSETS = 2_000_000


class Polytope(NamedTuple):
    r"""The polytope $\{\mathbf w \in \Delta^{n-1} : A\mathbf w \ge \mathbf b\}$.

    - ``vertices``: ``(V, n)`` barycentric (for ``n = 3`` counter-clockwise in the plane).
    - ``area``: $(n-1)$-volume as a fraction of the simplex's (length for ``n = 2``), in [0, 1].
    - ``centroid``: ``(n,)`` centre of mass (of the vertices when the polytope is lower-dimensional;
      NaN when empty).
    - ``empty``: no weight satisfies the constraints.
    - ``dimension``: affine dimension, ``-1`` when empty, ``n - 1`` when full-dimensional.
    - ``normals``, ``offsets``: ``(M', n)``, ``(M',)`` the constraints as used, normalised so that
      ``normals @ w - offsets`` is the signed Euclidean distance (in the simplex plane) to the
      constraint's hyperplane; the given constraints first, then ``w_i >= 0``.
    - ``labels``: ``(M',)`` index of the given constraint each row came from, ``-1 - i`` for
      ``w_i >= 0``.
    - ``active``: ``(V, M')`` which constraints hold with equality at each vertex.
    - ``names``: the given constraints' names (or ``None``).
    """

    vertices: np.ndarray
    area: float
    centroid: np.ndarray
    empty: bool
    dimension: int
    normals: np.ndarray
    offsets: np.ndarray
    labels: np.ndarray
    active: np.ndarray
    names: tuple[str, ...] | None = None

    def facets(self, labels_only: bool = False) -> list[tuple[int, np.ndarray]]:
        """``[(label, vertex indices)]`` of the facets (faces of dimension ``dimension - 1``)."""
        return [(lab, idx) for lab, idx in _facets(self) if not labels_only or lab >= 0]


class Region(NamedTuple):
    """The winner region of one candidate (see the module docstring).

    - ``index``, ``name``: the candidate.
    - ``vertices``, ``area``, ``centroid``: as in :class:`Polytope`.
    - ``can_win``: the region is full-dimensional (some weights make it the unique best).
    - ``neighbours``: candidates across the region's decision edges (facets not on the simplex).
    - ``polytope``: the full :class:`Polytope`.
    """

    index: int
    name: str
    vertices: np.ndarray
    area: float
    centroid: np.ndarray
    can_win: bool
    neighbours: tuple[int, ...]
    polytope: Polytope


def _affine_rank(points: np.ndarray, tol: float) -> int:
    if points.shape[0] == 0:
        return -1
    if points.shape[0] == 1:
        return 0
    s = np.linalg.svd(points[1:] - points[0], compute_uv=False)
    return int(np.sum(s > tol))


def _affine_basis(points: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal rows spanning the directions of aff(points)."""
    if points.shape[0] <= 1:
        return np.zeros((0, points.shape[1]))
    _, s, vt = np.linalg.svd(points[1:] - points[0], full_matrices=False)
    return vt[s > tol]


def _normalise(normals: np.ndarray, offsets: np.ndarray, tol: float):
    """In-plane normals: on the simplex ``a.w >= b`` is ``g.w >= c`` with ``g = a - mean(a)``."""
    mean = normals.mean(axis=1)
    g = normals - mean[:, None]
    c = offsets - mean
    norm = np.linalg.norm(g, axis=1)
    scale = np.maximum(1.0, np.abs(normals).max(axis=1, initial=0.0))
    constant = norm <= tol * scale
    return g, c, norm, constant


def _check_constraints(normals, offsets, n=None):
    a = np.asarray(normals, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] < 2 or (n is not None and a.shape[1] != n):
        want = f"(M, {n})" if n is not None else "(M, n) with n >= 2"
        raise InputError("normals", f"a {want} matrix", f"shape {a.shape}")
    b = np.zeros(a.shape[0]) if offsets is None else np.asarray(offsets, dtype=np.float64)
    if b.shape != (a.shape[0],):
        raise InputError("offsets", f"({a.shape[0]},) values, one per normal", f"shape {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise InputError("normals", "finite numbers (normals and offsets)", "NaN or inf")
    return a, b


def simplex_polytope(normals, offsets=None, names=None, *, tol: float = 1e-9) -> Polytope:
    r"""The polytope $\{\mathbf w \in \Delta^{n-1} : A\mathbf w \ge \mathbf b\}$, exactly.

    **Arguments:**

    - ``normals``: $A$, ``(M, n)`` (``M`` may be 0: the whole simplex).
    - ``offsets``: $\mathbf b$, ``(M,)``, default zeros.
    - ``names``: optional names of the ``M`` constraints (kept in the result).
    - ``tol``: feasibility and degeneracy tolerance (in simplex-plane distance).

    Examples: ``w_cyclist >= w_driver`` is the row ``e_cyclist - e_driver`` with offset 0;
    a bound ``w_i >= l`` is ``e_i`` with offset ``l``; ``w_i <= u`` is ``-e_i`` with ``-u``.

    **Returns:** a :class:`Polytope` (see its fields).
    """
    a, b = _check_constraints(normals, offsets)
    m, n = a.shape
    if names is not None:
        names = tuple(str(x) for x in names)
        if len(names) != m:
            raise InputError("names", f"{m} constraint names", f"{len(names)}")
    g, c, norm, constant = _normalise(a, b, tol)
    infeasible = bool(np.any(constant & (c > tol)))
    keep = ~constant
    eye = np.eye(n)
    sg = eye - 1.0 / n
    sn = math.sqrt(1.0 - 1.0 / n)
    normals_used = np.concatenate([g[keep] / norm[keep, None], sg / sn], axis=0)
    offsets_used = np.concatenate([c[keep] / norm[keep], np.full(n, -1.0 / n / sn)])
    labels = np.concatenate([np.nonzero(keep)[0], -1 - np.arange(n)]).astype(np.int64)
    d = n - 1
    total = math.comb(normals_used.shape[0], d)
    if total > MAX_SUBSETS:
        raise InputError("normals", f"at most {MAX_SUBSETS} constraint subsets for vertex "
                         f"enumeration (n = {n})", f"{total} from {m} constraints")
    empty_poly = Polytope(np.zeros((0, n)), 0.0, np.full(n, np.nan), True, -1, normals_used,
                          offsets_used, labels, np.zeros((0, len(labels)), bool), names)
    if infeasible:
        return empty_poly
    combos = np.array(list(itertools.combinations(range(normals_used.shape[0]), d)),
                      dtype=np.int64).reshape(-1, d)
    mats = np.concatenate([normals_used[combos], np.ones((combos.shape[0], 1, n))], axis=1)
    rhs = np.concatenate([offsets_used[combos], np.ones((combos.shape[0], 1))], axis=1)
    det = np.linalg.det(mats)
    ok = np.abs(det) > 1e-12
    if not ok.any():
        return empty_poly
    pts = np.linalg.solve(mats[ok], rhs[ok][..., None])[..., 0]
    feasible = np.all(pts @ normals_used.T >= offsets_used - tol, axis=1)
    pts = pts[feasible]
    if pts.shape[0] == 0:
        return empty_poly
    verts = _dedupe(pts, 10 * tol)
    active = np.abs(verts @ normals_used.T - offsets_used) <= 10 * tol
    dim = _affine_rank(verts, 10 * tol)
    if n == 3 and verts.shape[0] >= 3:
        xy = to_plane(verts)
        angle = np.arctan2(*(xy - xy.mean(axis=0)).T[::-1])
        order = np.argsort(angle, kind="stable")
        verts, active = verts[order], active[order]
    if dim < d:
        return Polytope(verts, 0.0, verts.mean(axis=0), False, dim, normals_used, offsets_used,
                        labels, active, names)
    vol, centroid = _volume_centroid(verts, active, tol)
    simplex_volume = math.sqrt(n) / math.factorial(n - 1)
    return Polytope(verts, float(min(vol / simplex_volume, 1.0)), centroid, False, dim,
                    normals_used, offsets_used, labels, active, names)


def _dedupe(pts: np.ndarray, tol: float) -> np.ndarray:
    out: list[np.ndarray] = []
    for p in pts[np.lexsort(pts.T[::-1])]:
        if not any(np.max(np.abs(p - q)) <= tol for q in out):
            out.append(p)
    return np.array(out)


def _subfaces(verts, active, idx: np.ndarray, k: int, tol: float):
    """Distinct faces of dimension ``k - 1`` of the face ``idx`` (dimension ``k``)."""
    seen, out = set(), []
    for j in range(active.shape[1]):
        sub = idx[active[idx, j]]
        key = tuple(sub.tolist())
        if len(sub) == len(idx) or len(sub) < k or key in seen:
            continue
        seen.add(key)
        if _affine_rank(verts[sub], tol) == k - 1:
            out.append((j, sub))
    return out


def _volume_centroid(verts, active, tol):
    """$(n-1)$-volume and centroid of the full-dimensional polytope, by cones over facets."""
    cache: dict[tuple[int, ...], tuple[float, np.ndarray]] = {}

    def face(idx: np.ndarray, k: int):
        key = tuple(idx.tolist())
        if key in cache:
            return cache[key]
        pts = verts[idx]
        if k == 0:
            res = (1.0, pts[0])
        elif k == 1:
            lo, hi = _segment_ends(pts)
            res = (float(np.linalg.norm(hi - lo)), 0.5 * (lo + hi))
        else:
            apex = pts.mean(axis=0)
            vol, moment = 0.0, np.zeros(verts.shape[1])
            for _, sub in _subfaces(verts, active, idx, k, 10 * tol):
                sub_vol, sub_centroid = face(sub, k - 1)
                base = verts[sub]
                q = _affine_basis(base, 10 * tol)
                r = (apex - base[0]) - q.T @ (q @ (apex - base[0]))
                cone = float(np.linalg.norm(r)) * sub_vol / k
                vol += cone
                moment += cone * (apex + k * sub_centroid) / (k + 1)
            res = (vol, moment / vol if vol > 0 else apex)
        cache[key] = res
        return res

    return face(np.arange(verts.shape[0]), verts.shape[1] - 1)


def _segment_ends(pts):
    direction = pts[-1] - pts[0]
    if np.linalg.norm(direction) == 0:
        return pts[0], pts[0]
    t = (pts - pts[0]) @ direction
    return pts[np.argmin(t)], pts[np.argmax(t)]


def _facets(poly: Polytope):
    if poly.empty or poly.dimension < 1:
        return []
    idx = np.arange(poly.vertices.shape[0])
    return [(int(poly.labels[j]), sub) for j, sub in
            _subfaces(poly.vertices, poly.active, idx, poly.dimension, 1e-8)]


def _candidate_names(names, k: int) -> tuple[str, ...]:
    if names is None:
        return tuple(f"T{a + 1}" for a in range(k))
    names = tuple(str(x) for x in names)
    if len(names) != k:
        raise InputError("names", f"{k} candidate names", f"{len(names)}")
    return names


def _scores_np(agent_scores) -> np.ndarray:
    from jaxreasons.weights._sweep import check_agent_scores

    check_agent_scores(agent_scores)
    return np.asarray(agent_scores, dtype=np.float64)


def winner_regions(agent_scores, names=None, *, tol: float = 1e-9) -> list[Region]:
    r"""The exact winner region $R_a$ of every candidate, in candidate order.

    **Arguments:**

    - ``agent_scores``: $S$, ``(K, n)``.
    - ``names``: candidate names (default ``T1..TK``).
    - ``tol``: geometric tolerance, see :func:`simplex_polytope`.

    **Returns:** a list of :class:`Region`; the areas of the regions that can win sum to 1.
    """
    S = _scores_np(agent_scores)
    k, n = S.shape
    names = _candidate_names(names, k)
    regions = []
    for a in range(k):
        others = [b for b in range(k) if b != a]
        diff = S[a] - S[others] if others else np.zeros((0, n))
        g, c, _, constant = _normalise(diff, np.zeros(len(others)), tol)
        if np.any(constant & (np.abs(c) <= tol)):
            # Identical (up to a constant 0) to another candidate: tied everywhere.
            poly = simplex_polytope(np.ones((1, n)), [2.0], tol=tol)
        else:
            poly = simplex_polytope(diff, np.zeros(len(others)),
                                    [names[b] for b in others], tol=tol)
            poly = poly._replace(labels=np.array(
                [others[lab] if lab >= 0 else lab for lab in poly.labels], np.int64))
        full = not poly.empty and poly.dimension == n - 1
        neighbours = tuple(sorted({lab for lab, _ in _facets(poly) if lab >= 0})) if full else ()
        regions.append(Region(a, names[a], poly.vertices, poly.area if full else 0.0,
                              poly.centroid, full, neighbours, poly))
    return regions


class StabilityRadius(NamedTuple):
    r"""Result of :func:`stability_radius`, batched like ``w``.

    - ``radius``: Euclidean distance (in the simplex plane, weight units) from $\mathbf w$ to the
      nearest point of the winner region's decision boundary (its facets that are not on a
      simplex face); ``inf`` when the winner wins everywhere; 0 at a tie.
    - ``across``: the candidate whose region lies across that nearest boundary (``-1`` if none).
    - ``winner``: the winner under $S_w$ (lowest index among exact ties).
    - ``nearest``: ``(..., n)`` the nearest boundary point (``w`` itself at a tie, NaN if none).
    """

    radius: np.ndarray
    across: np.ndarray
    winner: np.ndarray
    nearest: np.ndarray


def stability_radius(agent_scores, w, *, regions: list[Region] | None = None,
                     tie_tol: float = 1e-12) -> StabilityRadius:
    r"""How far the weights can move within the simplex before the winner changes.

    The winner is ranked by $S_w$ (no balance: $B > 0$ scales every candidate alike in the interior;
    on the simplex edges, where $B = 0$ and :func:`jaxreasons.sweep` reports a tie, the radius is
    that of the $S_w$ winner). The radius is $\min_F \operatorname{dist}(\mathbf w, F)$ over the
    decision facets $F$ of the winner's region, each a convex polytope, computed exactly as the
    smallest distance to the affine hull of a face of $F$ whose foot lies in the region. At a tie
    (best and second-best $S_w$ within ``tie_tol``) the radius is 0 and ``across`` is the
    second-best candidate.

    **Arguments:**

    - ``agent_scores``: $S$, ``(K, n)``.
    - ``w``: ``(n,)`` or ``(P, n)`` weights on the simplex.
    - ``regions``: the output of :func:`winner_regions`, to reuse across calls.
    - ``tie_tol``: absolute tolerance on $S_w$ for a tie.
    """
    S = _scores_np(agent_scores)
    k, n = S.shape
    w = np.asarray(w, dtype=np.float64)
    if w.shape[-1:] != (n,) or w.ndim not in (1, 2):
        raise InputError("w", f"(n,) or (P, n) weights with n = {n}", f"shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < -1e-9) or np.any(
            np.abs(w.sum(axis=-1) - 1) > 1e-6):
        raise InputError("w", "finite weights on the simplex (w_i >= 0, sum 1)")
    single = w.ndim == 1
    pts = np.atleast_2d(w)
    regions = winner_regions(S) if regions is None else regions
    sw = pts @ S.T
    winner = np.argmax(sw, axis=1)
    order = np.sort(sw, axis=1)
    margin = order[:, -1] - order[:, -2] if k > 1 else np.full(len(pts), np.inf)
    second = np.argsort(-sw, axis=1, kind="stable")[:, 1] if k > 1 else np.full(len(pts), -1)
    radius = np.full(len(pts), np.inf)
    across = np.full(len(pts), -1, np.int64)
    nearest = np.full(pts.shape, np.nan)
    tie = margin <= tie_tol
    radius[tie], across[tie], nearest[tie] = 0.0, second[tie], pts[tie]
    for a in range(k):
        sel = np.nonzero((winner == a) & ~tie)[0]
        if sel.size == 0 or not regions[a].can_win:
            continue
        poly = regions[a].polytope
        x = pts[sel]
        best_d = np.full(sel.size, np.inf)
        best_lab = np.full(sel.size, -1, np.int64)
        best_p = np.full(x.shape, np.nan)
        for lab, idx in sorted(_facets(poly), key=lambda t: t[0]):
            if lab < 0:
                continue
            dist, foot = _distance_to_face(poly, idx, x)
            better = dist < best_d
            best_d[better], best_lab[better], best_p[better] = dist[better], lab, foot[better]
        radius[sel], across[sel], nearest[sel] = best_d, best_lab, best_p
    if single:
        return StabilityRadius(radius[0], across[0], winner[0], nearest[0])
    return StabilityRadius(radius, across, winner, nearest)


def _distance_to_face(poly: Polytope, idx: np.ndarray, x: np.ndarray):
    """Distance from points ``x`` (P, n) to the convex face ``idx`` of ``poly``, with the foot."""
    verts, active = poly.vertices, poly.active
    best_d = np.full(x.shape[0], np.inf)
    best_p = np.full(x.shape, np.nan)
    stack = [(idx, _affine_rank(verts[idx], 1e-8))]
    seen = set()
    while stack:
        face, k = stack.pop()
        key = tuple(face.tolist())
        if key in seen:
            continue
        seen.add(key)
        base = verts[face]
        q = _affine_basis(base, 1e-8)
        rel = x - base[0]
        foot = base[0] + (rel @ q.T) @ q
        inside = np.all(foot @ poly.normals.T >= poly.offsets - 1e-9, axis=1)
        dist = np.where(inside, np.linalg.norm(x - foot, axis=1), np.inf)
        better = dist < best_d
        best_d[better], best_p[better] = dist[better], foot[better]
        if k >= 1:
            stack.extend((sub, k - 1) for _, sub in _subfaces(verts, active, face, k, 1e-8))
    return best_d, best_p


class Acceptability(NamedTuple):
    r"""SMAA indices estimated from weight samples (:func:`rank_acceptability`).

    - ``rank``: ``(K, K)`` $b_a^r$, the fraction of samples where candidate ``a`` has rank ``r``
      (0 = best); each row and each column sums to 1.
    - ``pairwise``: ``(K, K)`` $p_{ab}$, the fraction where $S_w(T_a) > S_w(T_b)$.
    - ``central_weights``: ``(K, n)`` mean weight over the samples where ``a`` ranks first (NaN if
      it never does): the Monte Carlo central weight vector.
    - ``standard_error``: ``(K, K)`` binomial standard error of ``rank``.
    - ``num_samples``: number of samples.
    """

    rank: np.ndarray
    pairwise: np.ndarray
    central_weights: np.ndarray
    standard_error: np.ndarray
    num_samples: int


@jax.jit
def _acceptability_chunks(S, samples, valid):
    k = S.shape[0]

    def one(args):
        w, v = args
        sw = w @ S.T  # (c, K)
        order = jnp.argsort(-sw, axis=1, stable=True)  # order[:, r] = candidate at rank r
        vf = v.astype(S.dtype)
        rank_counts = jnp.einsum("c,crk->kr", vf, jax.nn.one_hot(order, k, dtype=S.dtype))
        pair = jnp.einsum("c,cab->ab", vf, (sw[:, :, None] > sw[:, None, :]).astype(S.dtype))
        first = jax.nn.one_hot(order[:, 0], k, dtype=S.dtype) * vf[:, None]
        return rank_counts, pair, first.T @ w

    rank, pair, wsum = jax.lax.map(one, (samples, valid))
    return rank.sum(0), pair.sum(0), wsum.sum(0)


def rank_acceptability(agent_scores, samples, *, chunk_size: int = 16384) -> Acceptability:
    r"""Monte Carlo SMAA: rank acceptability, pairwise winning indices and central weights.

    **Arguments:**

    - ``agent_scores``: $S$, ``(K, n)``.
    - ``samples``: ``(N, n)`` weights on the simplex, e.g. :func:`jaxreasons.dirichlet_samples`
      (uniform: the SMAA default of no preference information).
    - ``chunk_size``: samples per ``lax.map`` step (bounded memory).

    Candidates are ranked by $S_w$ (the balance $B$ is positive inside the simplex and does not
    change ranks); exact ties rank the lower index first. With uniform samples ``rank[:, 0]``
    estimates :attr:`Region.area` and ``central_weights`` :attr:`Region.centroid`.
    """
    S = jnp.asarray(_scores_np(agent_scores), dtype=jnp.result_type(float))
    k, n = S.shape
    w = jnp.asarray(samples, dtype=S.dtype)
    if w.ndim != 2 or w.shape[1] != n or w.shape[0] < 1:
        raise InputError("samples", f"a (N, {n}) array of weights", f"shape {tuple(w.shape)}")
    num = w.shape[0]
    chunk = min(chunk_size, num)
    m = -(-num // chunk)
    pad = m * chunk - num
    valid = jnp.arange(m * chunk) < num
    w_pad = jnp.concatenate([w, jnp.full((pad, n), 1.0 / n, S.dtype)]) if pad else w
    rank, pair, wsum = _acceptability_chunks(S, w_pad.reshape(m, chunk, n),
                                             valid.reshape(m, chunk))
    rank = np.asarray(rank, np.float64) / num
    pair = np.asarray(pair, np.float64) / num
    firsts = rank[:, 0] * num
    with np.errstate(invalid="ignore", divide="ignore"):
        central = np.where(firsts[:, None] > 0, np.asarray(wsum) / firsts[:, None], np.nan)
    return Acceptability(rank, pair, central, np.sqrt(rank * (1 - rank) / num), int(num))


_TRIANGLE_AREA = math.sqrt(3.0) / 4.0


def _clip(poly: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: keep the part of the convex polygon ``poly`` (V, 2) with
    ``coef[0] + coef[1] x + coef[2] y >= 0``."""
    if poly.shape[0] == 0:
        return poly
    val = coef[0] + poly @ coef[1:]
    inside = val >= 0
    if inside.all():
        return poly
    if not inside.any():
        return poly[:0]
    out = []
    v = poly.shape[0]
    for i in range(v):
        j = (i + 1) % v
        if inside[i]:
            out.append(poly[i])
        if inside[i] != inside[j]:
            t = val[i] / (val[i] - val[j])
            out.append(poly[i] + t * (poly[j] - poly[i]))
    return np.array(out)


def region_areas_3(agent_scores) -> tuple[np.ndarray, np.ndarray]:
    r"""Areas ``(K,)`` and centroids ``(K, 3)`` of the winner regions for ``n = 3``, fast.

    The same regions as :func:`winner_regions`, by clipping the triangle of
    :func:`jaxreasons.to_plane` with the half-planes $(S_a - S_b)\cdot\mathbf w \ge 0$
    (Sutherland-Hodgman); meant for many score matrices (parameter maps). Candidates tied with
    another everywhere get area 0; centroids of empty regions are NaN.
    """
    from jaxreasons.weights._simplex import TRIANGLE_VERTICES, from_plane

    S = np.asarray(agent_scores, dtype=np.float64)
    k = S.shape[0]
    # w = from_plane(x, y) is affine: w = w0 + x * wx + y * wy.
    w0 = from_plane(np.zeros(2))
    wx = from_plane(np.array([1.0, 0.0])) - w0
    wy = from_plane(np.array([0.0, 1.0])) - w0
    areas = np.zeros(k)
    centroids = np.full((k, 3), np.nan)
    for a in range(k):
        poly = TRIANGLE_VERTICES.copy()
        for b in range(k):
            if b == a:
                continue
            d = S[a] - S[b]
            coef = np.array([d @ w0, d @ wx, d @ wy])
            if np.all(np.abs(coef) <= 1e-12):
                poly = poly[:0]
            poly = _clip(poly, coef)
            if poly.shape[0] == 0:
                break
        if poly.shape[0] < 3:
            continue
        x, y = poly[:, 0], poly[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        area2 = cross.sum()
        if abs(area2) <= 1e-15:
            continue
        cx = ((x + xn) * cross).sum() / (3 * area2)
        cy = ((y + yn) * cross).sum() / (3 * area2)
        areas[a] = 0.5 * abs(area2) / _TRIANGLE_AREA
        centroids[a] = from_plane(np.array([cx, cy]))
    return areas, centroids
