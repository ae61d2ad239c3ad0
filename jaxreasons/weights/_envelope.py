r"""Winner regions for ``n = 3``: the faces of the upper envelope, in array operations.

Axis order: candidates ``K``, faces ``F``, vertices ``V`` (all faces' vertices end to end).

The regions are the faces of the upper envelope of the planes $z = S_w(T_a)$ over the triangle,
i.e. of the 3-D polytope
$\{(w_1, w_2, z) : z \ge S_w(T_a)\ \forall a,\ \mathbf w \in \Delta,\ z \le z_{top}\}$. One
Qhull half-space intersection (``scipy.spatial.HalfspaceIntersection``) of these ``K + 4``
half-spaces gives every vertex of every region at once, in $O(K \log K)$; a region's vertices
are those whose dual facet lists its candidate. Half-space intersection rather than a 2-D
clipping per candidate because one call answers all regions, and rather than a hand-written
envelope because Qhull handles the degenerate (non-simple) vertices.

That call is also the pruning pass for ``n = 3``: a row whose plane never reaches the envelope
(dominated, or under the hull of the others) gets no face. Only identical rows are grouped
before it (one sort), since coincident planes are degenerate input for Qhull. The vertex order,
areas, centroids and the rivals met at each face's vertices are then computed for all faces
together (segment sums over the vertices sorted by face and angle), so the cost per region is
a few array slices.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Faces(NamedTuple):
    """The envelope's faces (internal). Face ``f`` belongs to candidate ``candidate[f]``; its
    vertices, counter-clockwise in the ``(w1, w2)`` chart, are ``xy[start[f]:start[f + 1]]``
    and the candidates whose planes meet it at a vertex are
    ``rival[rival_start[f]:rival_start[f + 1]]`` (ascending)."""

    candidate: np.ndarray  # (F,)
    start: np.ndarray  # (F + 1,)
    xy: np.ndarray  # (V, 2)
    area: np.ndarray  # (F,) as a fraction of the simplex
    centroid: np.ndarray  # (F, 3) barycentric (NaN when the area is 0)
    rival_start: np.ndarray  # (F + 1,)
    rival: np.ndarray  # (R,)


def identical_groups(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(representative, size)``, both ``(K,)``: the lowest index of each row's group of
    identical rows and that group's size (one lexicographic sort)."""
    K = S.shape[0]
    order = np.lexsort(S.T[::-1])
    s = S[order]
    new = np.ones(K, bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    gid = np.empty(K, np.int64)
    gid[order] = np.cumsum(new) - 1
    first = order[new]  # lexsort is stable: each group's first entry is its lowest index
    return first[gid], np.bincount(gid)[gid]


def envelope_faces(S: np.ndarray, rows: np.ndarray, tol: float) -> Faces:
    """The faces of the upper envelope of the distinct rows ``S[rows]`` (module docstring)."""
    from scipy.spatial import HalfspaceIntersection, QhullError

    P = S[rows]
    R = rows.size
    top = float(np.max(np.abs(P))) + 1.0
    # z >= P2 + (P0 - P2) w1 + (P1 - P2) w2, in the form A x + b <= 0 with x = (w1, w2, z)
    planes = np.stack([P[:, 0] - P[:, 2], P[:, 1] - P[:, 2], -np.ones(R), P[:, 2]], 1)
    box = np.array([[-1.0, 0, 0, 0], [0, -1.0, 0, 0], [1.0, 1.0, 0, -1.0], [0, 0, 1.0, -top]])
    inner = np.array([1 / 3, 1 / 3, 0.5 * (float(np.max(P.mean(axis=1))) + top)])
    try:
        H = HalfspaceIntersection(np.vstack([planes, box]), inner)
    except QhullError:
        H = HalfspaceIntersection(np.vstack([planes, box]), inner, qhull_options="QJ")
    # Degenerate (or joggled) vertices can come out several times: one copy each.
    key = np.round(H.intersections[:, :2] / (10 * tol)).astype(np.int64)
    key -= key.min(axis=0)
    span = int(key.max()) + 1
    if span < 2**31:  # one integer per vertex: a much faster sort than rows
        _, first, inverse = np.unique(key @ [span, 1], return_index=True, return_inverse=True)
    else:
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    pts = H.intersections[first, :2]
    sizes = np.fromiter(map(len, H.dual_facets), np.int64, len(H.dual_facets))
    plane = np.concatenate([np.asarray(f, np.int64) for f in H.dual_facets])
    vertex = np.repeat(inverse.reshape(-1), sizes)
    on = plane < R  # the box's half-spaces bound no candidate's face
    code = np.unique(vertex[on] * R + plane[on])  # (vertex, plane) incidences, by vertex
    vertex, plane = code // R, code % R

    # faces: vertices sorted by plane, then counter-clockwise around the face's mean
    faces, face_of, counts = np.unique(plane, return_inverse=True, return_counts=True)
    xy = pts[vertex]
    mean = np.stack([np.bincount(face_of, xy[:, i]) for i in (0, 1)], 1) / counts[:, None]
    d = xy - mean[face_of]
    order = np.lexsort((np.arctan2(d[:, 1], d[:, 0]), face_of))
    xy, face_of = xy[order], face_of[order]
    start = np.concatenate([[0], np.cumsum(counts)])
    nxt = np.arange(1, xy.shape[0] + 1)
    nxt[start[1:] - 1] = start[:-1]  # each face's last vertex closes on its first
    x, y, xn, yn = xy[:, 0], xy[:, 1], xy[nxt, 0], xy[nxt, 1]
    cross = x * yn - xn * y
    twice = np.bincount(face_of, cross, faces.size)  # twice the chart area (the simplex: 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = np.bincount(face_of, (x + xn) * cross, faces.size) / (3 * twice)
        cy = np.bincount(face_of, (y + yn) * cross, faces.size) / (3 * twice)
    small = counts < 3
    area = np.where(small, 0.0, np.abs(twice))
    centroid = np.stack([cx, cy, 1.0 - cx - cy], 1)
    centroid[small | (twice == 0)] = np.nan

    # rivals: the other planes through each face's vertices (pairs within each vertex's list)
    vstart = np.concatenate([[0], np.cumsum(np.bincount(vertex, minlength=pts.shape[0]))])
    vsize = np.diff(vstart)[vertex]
    pos = np.arange(vertex.size) - vstart[vertex]
    own, other = [], []
    for o in range(1, int(vsize.max(initial=1))):
        ok = vsize > o
        own.append(plane[ok])
        other.append(plane[vstart[vertex[ok]] + (pos[ok] + o) % vsize[ok]])
    pair = np.unique(
        np.concatenate(own + [np.zeros(0, np.int64)]) * R
        + np.concatenate(other + [np.zeros(0, np.int64)])
    )
    owner = np.searchsorted(faces, pair // R)
    rival_start = np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=faces.size))])
    return Faces(
        rows[faces], start, xy, np.minimum(area, 1.0), centroid, rival_start, rows[pair % R]
    )
