r"""Every polygon and polytope routine of the package, in one home (plain NumPy/SciPy, float64).

Axis order: vertices ``V``, constraints ``M``, agents ``n``; barycentric points sum to 1.

- :func:`simplex_polytope`: $\{\mathbf w \in \Delta^{n-1} : A\mathbf w \ge \mathbf b\}$, its
  vertices from Qhull's half-space intersection (``scipy.spatial.HalfspaceIntersection``) with an
  interior point from a Chebyshev-centre LP (``scipy.optimize.linprog``, HiGHS); its volume and
  centroid by the exact cone decomposition of :mod:`jaxreasons.weights._volumes` (vectorised
  over the face lattice when the polytope is simple, as generic winner regions are; else Qhull's
  hull for $n \le 6$ or the face-by-face recursion); for $n = 3$ the shoelace formula.
  ``Polytope.volume_method`` says which.
- :func:`polygon_area3`, :func:`polygon_centroid3`: a polygon on the 2-simplex (ordered
  barycentric vertices) as a fraction of the simplex, and its centre of mass.
- :func:`clip_polygon` (Sutherland-Hodgman in any 2-D chart) and :func:`clip_simplex_polygon`
  (a barycentric polygon cut by $G\mathbf w \ge \mathbf h$).

For the inverse (``jaxreasons/inverse/_geometry.py``): ``polygon_area3`` here replaces its
``polygon_area3`` (same chart, same result), ``clip_polygon`` replaces
``jaxreasons.weights._regions._clip`` (same arguments), and ``clip_simplex_polygon`` the loop of
``_halfplanes_of`` + ``_clip`` in ``polygon_iou3``; ``simplex_polytope`` is the one polytope
builder (no constraint-subset cap).

Degenerate inputs: a polytope of dimension below $n - 1$ (the Chebyshev radius is within
``tol`` of 0) is reduced to the affine hull of its implicit equalities (one LP per tight
constraint) before Qhull; when Qhull reports a precision error it is rerun with joggled input
(option ``QJ``). ``Polytope.method`` records which path was taken.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.weights._volumes import affine_rank, plane_basis, subfaces, volume_and_centroid

_SIMPLEX_CHART_AREA = 0.5  # the simplex {w1, w2 >= 0, w1 + w2 <= 1} in the (w1, w2) chart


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
    - ``method``: how the vertices were found: ``"qhull"``, ``"qhull-QJ"`` (joggled after a
      precision error), ``"reduced"`` (lower-dimensional, via its affine hull), ``"interval"``
      (``n = 2``), ``"empty"``.
    - ``volume_method``: how ``area`` and ``centroid`` were found: ``"face-lattice"``,
      ``"qhull"``, ``"cone"`` (see :mod:`jaxreasons.weights._volumes`), ``"shoelace"``
      (``n = 3``), ``"segment"`` (``n = 2``); ``""`` when empty or lower-dimensional.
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
    method: str = "qhull"
    volume_method: str = ""

    def facets(self, labels_only: bool = False) -> list[tuple[int, np.ndarray]]:
        """``[(label, vertex indices)]`` of the facets (faces of dimension ``dimension - 1``)."""
        return [(lab, idx) for lab, idx in facets(self) if not labels_only or lab >= 0]


# --- polygons on the 2-simplex -------------------------------------------------------------


def polygon_area3(vertices) -> float:
    """Area of a polygon on the 2-simplex (ordered barycentric ``(V, 3)``), as a fraction of it.

    Areas are affine invariants, so the chart $(w_1, w_2)$ gives the same fraction as the plane
    of :func:`jaxreasons.to_plane`."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.shape[0] < 3:
        return 0.0
    x, y = v[:, 0], v[:, 1]
    twice = np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))
    return float(abs(twice) / 2.0 / _SIMPLEX_CHART_AREA)


def polygon_centroid3(vertices) -> np.ndarray:
    """Centre of mass ``(3,)`` of an ordered polygon on the 2-simplex (NaN if degenerate)."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.shape[0] < 3:
        return np.full(3, np.nan)
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area2 = cross.sum()
    if area2 == 0:
        return np.full(3, np.nan)
    cx = ((x + xn) * cross).sum() / (3 * area2)
    cy = ((y + yn) * cross).sum() / (3 * area2)
    return np.array([cx, cy, 1.0 - cx - cy])


def clip_polygon(poly: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of the convex polygon ``poly`` ``(V, 2)`` (any 2-D chart)
    where ``coef[0] + coef[1] x + coef[2] y >= 0``."""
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


def clip_simplex_polygon(vertices, normals, offsets=None) -> np.ndarray:
    r"""The part of an ordered barycentric polygon ``(V, 3)`` with $G\mathbf w \ge \mathbf h$.

    ``normals`` $G$ ``(M, 3)``, ``offsets`` $\mathbf h$ ``(M,)`` (default 0). Returns the ordered
    barycentric vertices (``(0, 3)`` when nothing is left)."""
    G = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    h = np.zeros(G.shape[0]) if offsets is None else np.asarray(offsets, np.float64)
    poly = np.asarray(vertices, dtype=np.float64)[:, :2]
    # G w = G0 w1 + G1 w2 + G2 (1 - w1 - w2) in the (w1, w2) chart.
    coefs = np.stack([G[:, 2] - h, G[:, 0] - G[:, 2], G[:, 1] - G[:, 2]], axis=1)
    for coef in coefs:
        poly = clip_polygon(poly, coef)
        if poly.shape[0] == 0:
            return np.zeros((0, 3))
    return np.concatenate([poly, 1.0 - poly.sum(axis=1, keepdims=True)], axis=1)


# --- polytopes in the simplex ----------------------------------------------------------------


def normalise_constraints(normals: np.ndarray, offsets: np.ndarray, tol: float):
    """In-plane normals: on the simplex ``a.w >= b`` is ``g.w >= c`` with ``g = a - mean(a)``.

    Returns ``(g, c, |g|, constant)``; ``constant`` marks rows with ``g = 0`` (``a.w`` is the
    same on the whole simplex)."""
    mean = normals.mean(axis=1)
    g = normals - mean[:, None]
    c = offsets - mean
    norm = np.linalg.norm(g, axis=1)
    scale = np.maximum(1.0, np.abs(normals).max(axis=1, initial=0.0))
    constant = norm <= tol * scale
    return g, c, norm, constant


def check_constraints(normals, offsets, n=None):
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


def _chebyshev(G: np.ndarray, h: np.ndarray) -> tuple[float, np.ndarray | None]:
    """Largest ball in ``{x : G x >= h}`` (unit rows): ``(radius, centre)``; ``(-inf, None)``
    when infeasible. The radius is capped at 1 (every set here lies in the unit simplex)."""
    from scipy.optimize import linprog

    d = G.shape[1]
    c = np.zeros(d + 1)
    c[-1] = -1.0
    A_ub = np.hstack([-G, np.ones((G.shape[0], 1))])
    res = linprog(c, A_ub=A_ub, b_ub=-h, bounds=[(None, None)] * d + [(None, 1.0)], method="highs")
    if res.status != 0 or res.x is None:
        return -np.inf, None
    return float(res.x[-1]), res.x[:d]


def _max_slack(G: np.ndarray, h: np.ndarray, i: int, tol: float) -> float:
    from scipy.optimize import linprog

    d = G.shape[1]
    res = linprog(-G[i], A_ub=-G, b_ub=-(h - tol), bounds=[(None, None)] * d, method="highs")
    return float(-res.fun - h[i]) if res.status == 0 else 0.0


def _dedupe(pts: np.ndarray, tol: float) -> np.ndarray:
    """Merge points closer than ``tol`` (max norm), keeping the first of each cluster."""
    if pts.shape[0] <= 1:
        return pts
    from scipy.spatial import cKDTree

    tree = cKDTree(pts)
    keep = np.ones(pts.shape[0], bool)
    for i, j in sorted(tree.query_pairs(tol, p=np.inf)):
        if keep[i] and keep[j]:
            keep[j] = False
    return pts[keep]


def _chebyshev_many(blocks: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple[float, Any]]:
    """:func:`_chebyshev` of several sets in one LP: the blocks are independent, so maximising
    the sum of the radii maximises each (one HiGHS call instead of one per set)."""
    from scipy.optimize import linprog
    from scipy.sparse import block_diag

    if len(blocks) <= 1:
        return [_chebyshev(G, h) for G, h in blocks]
    d = blocks[0][0].shape[1]
    A_ub = block_diag([np.hstack([-G, np.ones((G.shape[0], 1))]) for G, _ in blocks], "csr")
    c = np.tile(np.r_[np.zeros(d), -1.0], len(blocks))
    bounds = ([(None, None)] * d + [(None, 1.0)]) * len(blocks)
    b_ub = np.concatenate([-h for _, h in blocks])
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0 or res.x is None:  # (the radius is free below: never infeasible)
        return [_chebyshev(G, h) for G, h in blocks]
    x = res.x.reshape(len(blocks), d + 1)
    return [(float(row[-1]), row[:d]) for row in x]


def _vertices(G: np.ndarray, h: np.ndarray, tol: float, ball=None) -> tuple[np.ndarray, str]:
    """Vertices ``(V, d)`` of ``{x : G x >= h}`` (unit rows, bounded), and the method used;
    ``ball`` its Chebyshev ``(radius, centre)`` when already known."""
    d = G.shape[1]
    if d == 1:
        g = G[:, 0]
        lo = np.max(h[g > 0] / g[g > 0], initial=-np.inf)
        hi = np.min(h[g < 0] / g[g < 0], initial=np.inf)
        if lo > hi + tol:
            return np.zeros((0, 1)), "empty"
        return np.unique(np.array([[lo], [max(lo, hi)]]), axis=0), "interval"
    radius, centre = _chebyshev(G, h) if ball is None else ball
    if centre is None or radius < -tol:
        return np.zeros((0, d)), "empty"
    if radius > tol:
        from scipy.spatial import HalfspaceIntersection, QhullError

        halfspaces = np.hstack([-G, h[:, None]])
        try:
            pts = HalfspaceIntersection(halfspaces, centre).intersections
            method = "qhull"
        except QhullError:
            pts = HalfspaceIntersection(halfspaces, centre, qhull_options="QJ").intersections
            method = "qhull-QJ"
        return _dedupe(pts, 10 * tol), method
    # Lower-dimensional: restrict to the affine hull of the implicit equalities.
    tight = np.nonzero(G @ centre - h <= 10 * tol)[0]
    eq = np.array([i for i in tight if _max_slack(G, h, int(i), tol) <= 10 * tol], np.int64)
    if eq.size == 0:
        eq = tight[:1]
    _, s, vt = np.linalg.svd(G[eq])
    rank = int(np.sum(s > 1e-9))
    null = vt[rank:].T  # (d, k)
    x0 = centre + np.linalg.pinv(G[eq]) @ (h[eq] - G[eq] @ centre)
    if null.shape[1] == 0:
        ok = np.all(G @ x0 >= h - 10 * tol)
        return (x0[None] if ok else np.zeros((0, d))), "reduced"
    rest = np.setdiff1d(np.arange(G.shape[0]), eq)
    Gr = G[rest] @ null
    norm = np.linalg.norm(Gr, axis=1)
    const = norm <= 1e-12
    if np.any(h[rest][const] - G[rest][const] @ x0 > 10 * tol):
        return np.zeros((0, d)), "empty"
    hr = (h[rest] - G[rest] @ x0)[~const] / norm[~const]
    sub, _ = _vertices(Gr[~const] / norm[~const, None], hr, tol)
    return x0 + sub @ null.T, "reduced"


def simplex_polytope(normals, offsets=None, names=None, *, tol: float = 1e-9) -> Polytope:
    r"""The polytope $\{\mathbf w \in \Delta^{n-1} : A\mathbf w \ge \mathbf b\}$, exactly.

    **Arguments:**

    - ``normals``: $A$, ``(M, n)`` (``M`` may be 0: the whole simplex).
    - ``offsets``: $\mathbf b$, ``(M,)``, default zeros.
    - ``names``: optional names of the ``M`` constraints (kept in the result).
    - ``tol``: feasibility and degeneracy tolerance (in simplex-plane distance).

    Examples: ``w_cyclist >= w_driver`` is the row ``e_cyclist - e_driver`` with offset 0;
    a bound ``w_i >= l`` is ``e_i`` with offset ``l``; ``w_i <= u`` is ``-e_i`` with ``-u``.

    **Returns:** a :class:`Polytope` (see its fields and the module docstring for the method).
    """
    return simplex_polytopes([(normals, offsets, names)], tol=tol)[0]


def simplex_polytopes(problems, *, tol: float = 1e-9) -> list[Polytope]:
    """:func:`simplex_polytope` of each ``(normals, offsets, names)`` in ``problems`` (the same
    ``n``), with one LP for all the interior points."""
    setups = [_setup(normals, offsets, names, tol) for normals, offsets, names in problems]
    if not setups:
        return []
    n = setups[0][0].shape[1]
    Q = plane_basis(n)
    w0 = np.full(n, 1.0 / n)
    planes = [(N @ Q, off - N @ w0) for N, off, _, _, _ in setups]
    todo = [i for i, setup in enumerate(setups) if not setup[4]]
    balls: dict[int, Any] = dict.fromkeys(todo)
    if n > 2:  # (an interval needs no interior point)
        balls.update(zip(todo, _chebyshev_many([planes[i] for i in todo]), strict=True))
    out = []
    for i, (N, off, labels, names, _) in enumerate(setups):
        x, method = _vertices(*planes[i], tol, balls[i]) if i in balls else (Q[:0], "empty")
        if x.shape[0] == 0:
            out.append(_empty(N, off, labels, names))
            continue
        out.append(polytope_from_vertices(w0 + x @ Q.T, N, off, labels, names, method, tol))
    return out


def _setup(normals, offsets, names, tol: float):
    """The checked constraints, normalised in the simplex plane with ``w >= 0`` appended:
    ``(normals, offsets, labels, names, infeasible)``."""
    a, b = check_constraints(normals, offsets)
    m, n = a.shape
    if names is not None:
        names = tuple(str(x) for x in names)
        if len(names) != m:
            raise InputError("names", f"{m} constraint names", f"{len(names)}")
    g, c, norm, constant = normalise_constraints(a, b, tol)
    keep = ~constant
    sg = np.eye(n) - 1.0 / n
    sn = math.sqrt(1.0 - 1.0 / n)
    normals_used = np.concatenate([g[keep] / norm[keep, None], sg / sn], axis=0)
    offsets_used = np.concatenate([c[keep] / norm[keep], np.full(n, -1.0 / n / sn)])
    labels = np.concatenate([np.nonzero(keep)[0], -1 - np.arange(n)]).astype(np.int64)
    return normals_used, offsets_used, labels, names, bool(np.any(constant & (c > tol)))


def _empty(normals_used, offsets_used, labels, names) -> Polytope:
    n = normals_used.shape[1]
    return Polytope(
        np.zeros((0, n)),
        0.0,
        np.full(n, np.nan),
        True,
        -1,
        normals_used,
        offsets_used,
        labels,
        np.zeros((0, len(labels)), bool),
        names,
        "empty",
    )


def polytope_from_vertices(
    verts, normals_used, offsets_used, labels, names, method, tol: float
) -> Polytope:
    """The :class:`Polytope` with these vertices and constraints (order, area, centroid)."""
    n = verts.shape[1]
    active = np.abs(verts @ normals_used.T - offsets_used) <= 10 * tol
    if n == 3 and verts.shape[0] >= 3:
        xy = verts[:, :2] - verts[:, :2].mean(axis=0)
        # counter-clockwise in the (w1, w2) chart is counter-clockwise in to_plane's too
        # (the map between them has positive determinant)
        order = np.argsort(np.arctan2(xy[:, 1], xy[:, 0]), kind="stable")
        verts, active = verts[order], active[order]
    # a polygon with a positive area is 2-dimensional (no SVD needed for the common case)
    dim = 2 if n == 3 and polygon_area3(verts) > tol * tol else affine_rank(verts, 10 * tol)
    if dim < n - 1:
        return Polytope(
            verts,
            0.0,
            verts.mean(axis=0),
            False,
            dim,
            normals_used,
            offsets_used,
            labels,
            active,
            names,
            method,
        )
    centroid: np.ndarray
    if n == 3:
        area, centroid, how = polygon_area3(verts), polygon_centroid3(verts), "shoelace"
    elif n == 2:
        lo, hi = verts[np.argmin(verts[:, 0])], verts[np.argmax(verts[:, 0])]
        area, centroid = float(np.linalg.norm(hi - lo) / math.sqrt(2.0)), 0.5 * (lo + hi)
        how = "segment"
    else:
        vol, centroid, how = volume_and_centroid(verts, normals_used, offsets_used, active, tol)
        area = vol / (math.sqrt(n) / math.factorial(n - 1))
    return Polytope(
        verts,
        float(min(area, 1.0)),
        centroid,
        False,
        dim,
        normals_used,
        offsets_used,
        labels,
        active,
        names,
        method,
        how,
    )


def facets(poly: Polytope):
    """``[(label, vertex indices)]`` of the facets of ``poly``."""
    if poly.empty or poly.dimension < 1:
        return []
    if poly.volume_method == "face-lattice":  # simple: every tight constraint is a facet
        cols = np.nonzero(poly.active.any(axis=0))[0]
        return [(int(poly.labels[j]), np.nonzero(poly.active[:, j])[0]) for j in cols]
    idx = np.arange(poly.vertices.shape[0])
    return [
        (int(poly.labels[j]), sub)
        for j, sub in subfaces(poly.vertices, poly.active, idx, poly.dimension, 1e-8)
    ]
