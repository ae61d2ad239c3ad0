r"""Exact winner regions in weight space.

Axis order: candidates ``K``, agents ``n``, vertices ``V``.

Because $S_w(T_a) = \sum_i w_i S_{ai}$ is linear in $\mathbf w$ and $B(\mathbf w) > 0$ scales
every candidate alike in the open simplex, candidate $a$ wins exactly on the convex polytope

$$R_a = \{\mathbf w \in \Delta^{n-1} : (S_a - S_b)\cdot\mathbf w \ge 0 \ \ \forall b \ne a\},$$

the closure of the set where $a$ is the unique best (its boundary, where the tie rule of
docs/sensitivity.md reports ``-1``, has measure zero). Its $(n-1)$-volume as a fraction of the
simplex is the exact first-rank acceptability of SMAA under uniform weights, its centroid the
exact central weight vector.

**Pruning first.** Only candidates on the upper hull of the rows of $S$ seen from the simplex
cone can win (:func:`jaxreasons.weights.prune`); the others get ``area == 0``,
``can_win == False`` and no vertices (``polytope.method == "pruned"``). A group of identical
rows ties wherever it leads: its members get empty regions too, and that area is a tie area.

**n = 3: the upper envelope** (:mod:`jaxreasons.weights._envelope`). One Qhull half-space
intersection of the ``K + 4`` half-spaces above the planes $z = S_w(T_a)$ gives every vertex
of every region at once, in $O(K \log K)$, and is itself the pruning pass (a row whose plane
never reaches the envelope gets no face); vertex order, areas, centroids and rivals come from
array operations over all faces, so a region costs a few slices.

**n >= 4.** One :func:`jaxreasons.simplex_polytope` per winnable candidate against the other
kept rows (Qhull vertices from a Chebyshev-centre interior point; the exact cone-decomposition
volume, vectorised over the face lattice when the region is simple, as generic regions are:
``polytope.volume_method`` says which method ran, see :mod:`jaxreasons.weights._volumes`).
The cost grows with the number of vertices; before starting, it is bounded by the upper bound
theorem (McMullen) summed over the regions, and a bound above ``max_vertices`` is refused
(``method="exact"``) or answered by Monte Carlo (``method="auto"``), or the caller asks for
Monte Carlo directly (``method="monte_carlo"``): areas and centroids from uniform samples, with
the binomial standard error, and no vertices.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.weights._envelope import envelope_faces, identical_groups
from jaxreasons.weights._hull import hull_info
from jaxreasons.weights._polytopes import (
    Polytope,
    facets,
    polytope_from_vertices,
    simplex_polytopes,
)
from jaxreasons.weights._ties import decide_at, decision_dtype, tie_tolerance

RegionMethod = Literal["exact", "monte_carlo", "auto"]

#: Default bound (upper bound theorem, summed over the regions) above which exact regions
#: are refused or replaced by Monte Carlo.
MAX_VERTICES = 5_000_000


class Region(NamedTuple):
    """The winner region of one candidate (see the module docstring).

    - ``index``, ``name``: the candidate.
    - ``vertices``, ``area``, ``centroid``: as in :class:`Polytope` (``(0, n)`` vertices and the
      Monte Carlo estimates with ``method == "monte_carlo"``).
    - ``can_win``: the region is full-dimensional (some weights make it the unique best).
    - ``neighbours``: candidates across the region's decision edges (facets not on the simplex).
    - ``polytope``: the full :class:`Polytope` (``None`` for Monte Carlo).
    - ``standard_error``: of ``area`` (0 when exact).
    - ``method``: ``"exact"`` or ``"monte_carlo"``.
    """

    index: int  # type: ignore[assignment]  # a field named like tuple.index, kept for the API
    name: str
    vertices: np.ndarray
    area: float
    centroid: np.ndarray
    can_win: bool
    neighbours: tuple[int, ...]
    polytope: Polytope | None
    standard_error: float = 0.0
    method: str = "exact"


def candidate_names(names, k: int) -> tuple[str, ...]:
    if names is None:
        return tuple(f"T{a + 1}" for a in range(k))
    names = tuple(str(x) for x in names)
    if len(names) != k:
        raise InputError("names", f"{k} candidate names", f"{len(names)}")
    return names


def scores_np(agent_scores) -> np.ndarray:
    """The checked ``(K, n)`` matrix in float64 NumPy."""
    return check.score_array(agent_scores).astype(np.float64)


def _empty_polytope(n: int, method: str) -> Polytope:
    arrays = [
        np.zeros((0, n)),
        np.full(n, np.nan),
        np.zeros((0, n)),
        np.zeros(0),
        np.zeros(0, np.int64),
        np.zeros((0, 0), bool),
    ]
    for x in arrays:
        x.flags.writeable = False  # shared by every pruned candidate's region
    v, c, g, h, lab, act = arrays
    return Polytope(v, 0.0, c, True, -1, g, h, lab, act, None, method)


def _pruned(names: tuple[str, ...], n: int) -> list[Region]:
    """One empty region per candidate (``tuple.__new__``: thousands of them at n = 3)."""
    none = _empty_polytope(n, "pruned")
    rest = (none.vertices, 0.0, none.centroid, False, (), none, 0.0, "exact")
    return [tuple.__new__(Region, (a, name, *rest)) for a, name in enumerate(names)]


def _region(a: int, name: str, poly: Polytope, labels: np.ndarray) -> Region:
    n = poly.vertices.shape[1]
    poly = poly._replace(
        labels=np.array([labels[lab] if lab >= 0 else lab for lab in poly.labels], np.int64)
    )
    full = not poly.empty and poly.dimension == n - 1 and poly.area > 0
    neighbours = tuple(sorted({lab for lab, _ in facets(poly) if lab >= 0})) if full else ()
    return Region(
        a, name, poly.vertices, poly.area if full else 0.0, poly.centroid, full, neighbours, poly
    )


def _ubt(m: int, d: int) -> float:
    """Upper bound theorem: most vertices of a d-polytope with m facets."""
    if m <= d:
        return float(m)
    return float(math.comb(m - (d + 1) // 2, d // 2) + math.comb(m - d // 2 - 1, (d - 1) // 2))


def _monte_carlo(S, kept, names, num_samples, seed, tie, S_given) -> list[Region]:
    K, n = S.shape
    rng = np.random.default_rng(seed)
    counts = np.zeros(K)
    moment = np.zeros((K, n))
    rows = np.nonzero(kept)[0]
    done = 0
    while done < num_samples:
        m = min(100_000, num_samples - done)
        w = rng.standard_exponential((m, n))  # normalised: uniform on the simplex
        w /= w.sum(axis=1, keepdims=True)
        win = decide_at(S_given[rows], w, tie)  # the one decision, in the given dtype
        ok = win >= 0
        counts[rows] += np.bincount(win[ok], minlength=rows.size)
        for i in range(n):
            moment[rows, i] += np.bincount(win[ok], w[ok, i], rows.size)
        done += m
    regions = []
    for a in range(K):
        f = counts[a] / num_samples
        centroid = moment[a] / counts[a] if counts[a] else np.full(n, np.nan)
        regions.append(
            Region(
                a,
                names[a],
                np.zeros((0, n)),
                float(f),
                centroid,
                bool(kept[a]),
                (),
                None,
                float(math.sqrt(f * (1 - f) / num_samples)),
                "monte_carlo",
            )
        )
    return regions


def winner_regions(
    agent_scores,
    names=None,
    *,
    tol: float = 1e-9,
    method: RegionMethod = "exact",
    max_vertices: int = MAX_VERTICES,
    num_samples: int = 1_000_000,
    seed: int = 0,
) -> list[Region]:
    r"""The winner region $R_a$ of every candidate, in candidate order.

    **Main arguments:**

    - ``agent_scores``: $S$, ``(K, n)``.
    - ``names``: candidate names (default ``T1..TK``).
    - ``method``: ``"exact"`` (refuses, with :class:`InputError`, a size whose vertex bound
      exceeds ``max_vertices``), ``"monte_carlo"``, or ``"auto"`` (exact when within the bound,
      else Monte Carlo). ``n = 3`` is always exact.

    **Other arguments:** ``tol`` the geometric tolerance (see :func:`simplex_polytope`);
    ``max_vertices`` the bound of the module docstring; ``num_samples`` and ``seed`` of the
    Monte Carlo estimate (uniform weights).

    **Returns:** a list of :class:`Region`; the areas of the regions that can win sum to 1 minus
    the area where identical rows lead.
    """
    if method not in ("exact", "monte_carlo", "auto"):
        raise InputError("method", "one of exact, monte_carlo, auto", repr(method))
    max_vertices = check.integer(max_vertices, "max_vertices")
    num_samples = check.integer(num_samples, "num_samples")
    S = scores_np(agent_scores)
    K, n = S.shape
    names = candidate_names(names, K)
    if n == 3:
        faces3 = _regions3(S, names, tol)
        if faces3 is not None:
            return faces3
    info = hull_info(S, exact=n != 3)
    rows = np.nonzero(info.keep)[0]
    alone = info.group_size == 1
    if n >= 4 and method != "monte_carlo":
        bound = sum(_ubt(rows.size - 1 + n, n - 1) for a in rows if alone[a])
        if bound > max_vertices:
            if method == "exact":
                raise InputError(
                    "agent_scores",
                    f"at most max_vertices = {max_vertices} region vertices "
                    "(upper bound theorem) for method='exact'; use method='auto' or "
                    "'monte_carlo'",
                    f"a bound of {bound:.3g} (n = {n}, {rows.size} candidates on the hull)",
                )
            method = "monte_carlo"
    if n >= 4 and method == "monte_carlo":
        band = tie_tolerance(decision_dtype(agent_scores))
        regions = _monte_carlo(
            S, info.keep, names, int(num_samples), seed, band, np.asarray(agent_scores)
        )
        winnable = alone & (info.margin > band)
        return [r._replace(can_win=bool(winnable[r.index])) for r in regions]
    regions = _pruned(names, n)
    own = [int(a) for a in rows if alone[a]]
    rivals = [rows[rows != a] for a in own]
    problems = [(S[a] - S[o], np.zeros(o.size), [names[b] for b in o]) for a, o in zip(own, rivals)]
    for a, o, poly in zip(own, rivals, simplex_polytopes(problems, tol=tol), strict=True):
        regions[a] = _region(a, names[a], poly, o)
    return regions


def region_areas_3(agent_scores, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    r"""Areas ``(K,)`` and centroids ``(K, 3)`` of the winner regions for ``n = 3``.

    The same regions as :func:`winner_regions` (the same envelope, without the per-region
    polytopes), for callers that need only the areas and centroids of many score matrices
    (parameter maps). Regions that cannot win get area 0 and NaN centroids.
    """
    S = scores_np(agent_scores)
    K = S.shape[0]
    areas, centroids = np.zeros(K), np.full((K, 3), np.nan)
    rep, size = identical_groups(S)
    rows = np.nonzero(rep == np.arange(K))[0]
    if rows.size < 2:
        return _regions_areas(winner_regions(S, tol=tol))
    faces = envelope_faces(S, rows, tol)
    full = (size[faces.candidate] == 1) & (faces.area > tol * tol)
    areas[faces.candidate[full]] = faces.area[full]
    centroids[faces.candidate[full]] = faces.centroid[full]
    if np.any((size[faces.candidate] == 1) & ~full):  # slivers: as winner_regions decides
        return _regions_areas(winner_regions(S, tol=tol))
    return areas, centroids


def _regions_areas(regions: list[Region]) -> tuple[np.ndarray, np.ndarray]:
    areas = np.array([r.area for r in regions])
    centroids = np.array([r.centroid if r.can_win else np.full(3, np.nan) for r in regions])
    return areas, centroids


def _regions3(S: np.ndarray, names: tuple[str, ...], tol: float) -> list[Region] | None:
    """Every region for ``n = 3`` from the envelope's faces (see ``_envelope``); ``None``
    when fewer than two distinct rows leave no envelope to build."""
    K = S.shape[0]
    rep, size = identical_groups(S)
    rows = np.nonzero(rep == np.arange(K))[0]
    if rows.size < 2:
        return None
    regions = _pruned(names, 3)
    faces = envelope_faces(S, rows, tol)
    sg = (np.eye(3) - 1.0 / 3) / math.sqrt(2.0 / 3.0)
    s_off = np.full(3, -1.0 / 3 / math.sqrt(2.0 / 3.0))
    s_lab = -1 - np.arange(3)
    # every face's rival constraints (S_a - S_b) . w >= 0, normalised in the plane, at once
    owner = np.repeat(faces.candidate, np.diff(faces.rival_start))
    diff = S[owner] - S[faces.rival]
    mean = diff.mean(axis=1)
    g = diff - mean[:, None]
    norm = np.linalg.norm(g, axis=1)
    g_all, c_all = g / norm[:, None], -mean / norm
    for f, a in enumerate(faces.candidate.tolist()):
        if size[a] != 1:
            continue
        lo, hi = faces.rival_start[f], faces.rival_start[f + 1]
        others = faces.rival[lo:hi]
        xy = faces.xy[faces.start[f] : faces.start[f + 1]]
        verts = np.concatenate([xy, 1.0 - xy.sum(axis=1, keepdims=True)], axis=1)
        normals = np.concatenate([g_all[lo:hi], sg])
        offsets = np.concatenate([c_all[lo:hi], s_off])
        labels = np.concatenate([others, s_lab])
        rival_names = tuple(names[b] for b in others.tolist())
        if faces.area[f] <= tol * tol:  # a sliver or a touch: decided as for any polytope
            poly = polytope_from_vertices(
                verts,
                normals,
                offsets,
                np.concatenate([np.arange(hi - lo), s_lab]),
                rival_names,
                "qhull",
                tol,
            )
            regions[a] = _region(a, names[a], poly, others)
            continue
        active = np.abs(verts @ normals.T - offsets) <= 10 * tol
        poly = Polytope(
            verts,
            float(faces.area[f]),
            faces.centroid[f],
            False,
            2,
            normals,
            offsets,
            labels,
            active,
            rival_names,
            "qhull",
            "shoelace",
        )
        edges = active[:, : hi - lo].sum(axis=0) >= 2  # decision edges: two vertices on them
        regions[a] = Region(
            a,
            names[a],
            verts,
            float(faces.area[f]),
            faces.centroid[f],
            True,
            tuple(others[edges].tolist()),
            poly,
        )
    return regions


# Old import paths still used elsewhere in the package (cli/_sweep.py, inverse/_geometry.py)
# until those modules import from jaxreasons.weights / weights._polytopes.
from jaxreasons.weights._acceptability import rank_acceptability  # noqa: E402, F401
from jaxreasons.weights._polytopes import clip_polygon as _clip  # noqa: E402, F401
