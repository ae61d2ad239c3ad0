r"""Volume and centroid of a full-dimensional polytope in the simplex, from its vertices and
its vertex/constraint incidence (plain NumPy/SciPy, float64).

Axis order: vertices ``V``, constraints ``M``, agents ``n``; ``d = n - 1`` is the dimension.

Every method is the same exact cone (pyramid) decomposition or a triangulation; they differ in
cost and in what they assume:

- ``"face-lattice"`` (:func:`lattice_volume_centroid`): for a *simple* polytope (exactly ``d``
  constraints tight at every vertex, as in generic winner regions) every subset of a vertex's
  tight constraints is a face, so the face lattice comes from ``2^d`` bit masks per vertex
  without any geometry, and the cone recursion
  $\mathrm{vol}_k(F) = \frac1k \sum_{G} \mathrm{dist}(c_F, \mathrm{aff}\,G)\,\mathrm{vol}_{k-1}(G)$
  over the facets $G$ of each face $F$ (apex $c_F$ the mean of its vertices) runs one lattice
  level at a time as array operations. The distance is the slack of $c_F$ in $G$'s constraint
  over the length of that constraint's normal projected onto $F$'s directions, which is
  $\sqrt{\det \Gamma_G / \det \Gamma_F}$ with $\Gamma$ the Gram matrix of the tight normals.
- ``"cone"`` (:func:`volume_centroid`): the same recursion face by face in Python, for any
  convex polytope (non-simple vertices included): the fallback.
- ``"qhull"`` (:func:`hull_volume_centroid`): Qhull's triangulated hull of the vertices, kept
  for non-simple polytopes with ``n <= 6``, where it is faster than the Python recursion.

Measured on four random winner regions at ``n = 8``, ``K = 50`` (160 to 1,298 vertices; the
workload benchmarks/workloads/regions_planner.py): the face lattice took about 0.1 s per
region where Qhull's hull took 0.4 to 27 s and the Python recursion 5 to 32 s; Qhull's hull
was also wrong there, by 1.3 % on one region (merged facets; the face lattice and the
recursion agreed to 1e-15 and with a 2e7-sample Monte Carlo).
"""

from __future__ import annotations

import math

import numpy as np

#: Largest ``n`` whose non-simple polytopes get their volume from Qhull's hull of the vertices
#: (above it, or when Qhull fails, the Python cone recursion). At n = 8 Qhull's hull was slower
#: and inexact; at n = 10 it failed with a wide-merge error.
QHULL_VOLUME_MAX_AGENTS = 6


def plane_basis(n: int) -> np.ndarray:
    """``(n, n - 1)`` orthonormal basis of the plane $\\sum_i w_i = 0$."""
    u, _, _ = np.linalg.svd(np.eye(n) - 1.0 / n)
    return u[:, : n - 1]


def affine_rank(points: np.ndarray, tol: float) -> int:
    """Affine dimension of a point set (``-1`` when empty)."""
    if points.shape[0] == 0:
        return -1
    if points.shape[0] == 1:
        return 0
    s = np.linalg.svd(points[1:] - points[0], compute_uv=False)
    return int(np.sum(s > tol))


def affine_basis(points: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal rows spanning the directions of aff(points)."""
    if points.shape[0] <= 1:
        return np.zeros((0, points.shape[1]))
    _, s, vt = np.linalg.svd(points[1:] - points[0], full_matrices=False)
    return vt[s > tol]


def subfaces(verts, active, idx: np.ndarray, k: int, tol: float):
    """Distinct faces of dimension ``k - 1`` of the face ``idx`` (dimension ``k``)."""
    seen, out = set(), []
    for j in range(active.shape[1]):
        sub = idx[active[idx, j]]
        key = tuple(sub.tolist())
        if len(sub) == len(idx) or len(sub) < k or key in seen:
            continue
        seen.add(key)
        # distinct vertices on one supporting hyperplane: 2 of them span a segment already
        if k <= 2 or affine_rank(verts[sub], tol) == k - 1:
            out.append((j, sub))
    return out


def volume_and_centroid(verts, normals, offsets, active, tol: float):
    """``(volume, centroid, method)`` of a full-dimensional polytope (``n >= 4``): the face
    lattice when it is simple, else Qhull's hull (``n <= 6``) or the cone recursion."""
    n = verts.shape[1]
    fast = lattice_volume_centroid(verts, normals, offsets, active)
    if fast is not None:
        return fast[0], fast[1], "face-lattice"
    if n <= QHULL_VOLUME_MAX_AGENTS:
        vol, cen = hull_volume_centroid(verts)
        if vol is not None and cen is not None:
            return vol, cen, "qhull"
    vol, cen = volume_centroid(verts, active, tol)
    return vol, cen, "cone"


def lattice_volume_centroid(verts, normals, offsets, active):
    """Volume and centroid of a simple polytope by the face lattice (module docstring);
    ``None`` when some vertex does not have exactly ``d`` independent tight constraints.

    ``normals`` ``(M, n)`` are unit and in the simplex plane, so ``normals @ w - offsets`` is
    the Euclidean distance to each constraint's hyperplane; ``active`` ``(V, M)``."""
    V, n = verts.shape
    M, d = active.shape[1], n - 1
    if V < d + 1 or np.any(active.sum(axis=1) != d):
        return None
    tight = np.nonzero(active)[1].reshape(V, d)  # each row's d constraints, ascending
    masks = np.arange(1 << d)
    bits = (masks[:, None] >> np.arange(d)) & 1  # (2^d, d)
    level = bits.sum(axis=1)  # codimension of the face a mask picks
    face = np.empty((V, 1 << d), np.int64)  # face id of (vertex, mask)
    first = [0]  # id of the first face of each codimension
    rep_v, rep_m, gram = [], [], []
    for c in range(d + 1):
        ms = np.nonzero(level == c)[0]
        cols = np.nonzero(bits[ms])[1].reshape(ms.size, c)  # (masks, c) bit positions
        keys = tight[:, cols].reshape(V * ms.size, c)  # vertex-major
        if c == 0:
            uniq, idx, inv = keys[:1], np.zeros(1, np.int64), np.zeros(V, np.int64)
        elif float(M) ** c < 2.0**62:  # one integer per key: a much faster sort than rows
            code = keys @ (M ** np.arange(c, dtype=np.int64))
            _, idx, inv = np.unique(code, return_index=True, return_inverse=True)
            uniq = keys[idx]
        else:
            uniq, idx, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        face[:, ms] = first[-1] + inv.reshape(V, ms.size)
        rep_v.append(idx // ms.size)
        rep_m.append(ms[idx % ms.size])
        g = normals[uniq]  # (F_c, c, n)
        gram.append(np.linalg.det(g @ g.transpose(0, 2, 1)) if c else np.ones(1))
        first.append(first[-1] + uniq.shape[0])
    if np.any(gram[d] <= 1e-12):  # nearly dependent tight normals: leave it to the recursion
        return None
    total = first[-1]
    gram_all = np.concatenate(gram)
    flat = face.reshape(-1)
    count = np.bincount(flat, minlength=total).astype(np.float64)
    apex = (
        np.stack(
            [np.bincount(flat, np.repeat(verts[:, i], 1 << d), total) for i in range(n)], axis=1
        )
        / count[:, None]
    )
    vol = np.zeros(total)
    vol[first[d] :] = 1.0
    centroid = apex.copy()  # a vertex's centroid is itself
    for c in range(d, 0, -1):  # children of codimension c, parents of c - 1
        k = d - c + 1  # the parents' dimension
        children = np.arange(first[c], first[c + 1])
        v, m = rep_v[c], rep_m[c]
        b = np.nonzero(bits[m])[1].reshape(m.size, c)  # the child's constraints, by position
        parent = face[v[:, None], m[:, None] ^ (1 << b)]  # drop one constraint: a parent
        j = tight[v[:, None], b]  # the dropped constraint (the child's facet within the parent)
        top = apex[parent]  # (children, c, n)
        slack = (normals[j] * top).sum(axis=2) - offsets[j]
        dist = slack * np.sqrt(gram_all[parent] / gram_all[children][:, None])
        cone = (dist * vol[children][:, None] / k).reshape(-1)
        p = parent.reshape(-1) - first[c - 1]
        size = first[c] - first[c - 1]
        lo = slice(first[c - 1], first[c])
        vol[lo] = np.bincount(p, cone, size)
        part = (top + k * centroid[children][:, None]).reshape(-1, n) * (cone / (k + 1))[:, None]
        moment = np.stack([np.bincount(p, part[:, i], size) for i in range(n)], axis=1)
        centroid[lo] = moment / vol[lo, None]
    return float(vol[0]), centroid[0]


def hull_volume_centroid(verts: np.ndarray):
    """$(n-1)$-volume and centroid from Qhull's triangulated convex hull of the vertices (cones
    from their mean over the boundary simplices); ``(None, None)`` when Qhull fails."""
    from scipy.spatial import ConvexHull, QhullError

    n = verts.shape[1]
    Q = plane_basis(n)
    x = (verts - verts.mean(axis=0)) @ Q
    try:
        hull = ConvexHull(x)
    except QhullError:
        return None, None
    simplices = x[hull.simplices]  # (F, d, d), cones from the origin (the vertices' mean)
    vols = np.abs(np.linalg.det(simplices)) / math.factorial(n - 1)
    total = float(vols.sum())
    if total <= 0:
        return None, None
    centre = (vols[:, None] * simplices.sum(axis=1)).sum(axis=0) / ((n) * total)
    return total, verts.mean(axis=0) + Q @ centre


def volume_centroid(verts, active, tol):
    """$(n-1)$-volume and centroid of a full-dimensional polytope, by cones over its facets."""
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
            for _, sub in subfaces(verts, active, idx, k, 10 * tol):
                sub_vol, sub_centroid = face(sub, k - 1)
                base = verts[sub]
                q = affine_basis(base, 10 * tol)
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
