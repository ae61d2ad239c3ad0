r"""Exact geometry for the inverse queries (plain NumPy, float64): the oracle side.

Everything here is exact up to floating-point rounding and involves no optimisation:

- :func:`convex_hull3`: the convex hull of points on the 2-simplex (monotone chain).
- :func:`polygon_iou3`: intersection over union of two convex polygons on the 2-simplex (areas
  and clipping by the package's polygon routines, ``jaxreasons/weights/_polytopes.py``).
- :func:`nearest_in_polytope`: the exact Euclidean projection of a point onto
  $\{\mathbf w \in \Delta^{n-1} : G\mathbf w \ge \mathbf h\}$ by enumerating candidate faces.
- :func:`triangle_cells`: the centroids of the $D^2$ congruent small triangles that tile the
  2-simplex (a raster where every cell has the same area, $1/D^2$ of the simplex), and the
  outline segments of a mask over them.

Barycentric points have shape ``(..., 3)`` (for $n = 3$) and sum to 1. Areas are fractions of
the simplex (dimensionless): they are affine invariants, so the chart $(w_1, w_2)$ is used.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from jaxreasons.weights._polytopes import clip_polygon, polygon_area3

_EPS = 1e-12


def _chart(points: np.ndarray) -> np.ndarray:
    return np.asarray(points, dtype=np.float64)[..., :2]


def _unchart(xy: np.ndarray) -> np.ndarray:
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return np.concatenate([xy, 1.0 - xy.sum(axis=1, keepdims=True)], axis=1)


def convex_hull3(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise in the chart) of points on the 2-simplex, ``(V, 3)``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if points.shape[0] == 0:
        return np.zeros((0, 3))
    xy = np.unique(np.round(_chart(points), 15), axis=0)
    if xy.shape[0] < 3:
        return _unchart(xy)
    # Python floats (IEEE doubles, the same arithmetic as NumPy float64 scalars, much faster)
    pts = [tuple(p) for p in _drop_interior(xy).tolist()]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return _unchart(np.asarray(lower[:-1] + upper[:-1]))


def _drop_interior(xy: np.ndarray, margin: float = 1e-9) -> np.ndarray:
    """Akl-Toussaint filter: drop the (sorted, unique) chart points lying more than ``margin``
    inside the polygon of the extreme points along 8 directions; none of them is a hull
    vertex, so the monotone chain gives the same hull on far fewer points. Order is kept."""
    x, y = xy[:, 0], xy[:, 1]
    keys = np.stack([x, x + y, y, y - x, -x, -x - y, -y, x - y])
    extreme = np.unique(np.argmax(keys, axis=1))
    if extreme.size < 3:
        return xy
    poly = xy[extreme]
    centre = poly.mean(axis=0)
    order = np.argsort(np.arctan2(poly[:, 1] - centre[1], poly[:, 0] - centre[0]))
    poly = poly[order]
    edge = np.roll(poly, -1, axis=0) - poly  # counter-clockwise edges
    length = np.hypot(edge[:, 0], edge[:, 1])
    if np.any(length <= 0):
        return xy
    # signed distance of every point to the left of every edge (> 0: inside)
    rel = xy[:, None, :] - poly[None, :, :]
    dist = (edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]) / length
    interior = np.all(dist > margin, axis=1)
    return xy[~interior]


def _halfplanes_of(poly: np.ndarray) -> np.ndarray:
    """Coefficients ``(V, 3)`` ``(c0, cx, cy)``, each half-plane ``c0 + cx w1 + cy w2 >= 0`` in
    the chart, whose intersection is the convex ``poly``."""
    xy = _chart(poly)
    centre = xy.mean(axis=0)
    coefs = []
    for i in range(xy.shape[0]):
        a, b = xy[i], xy[(i + 1) % xy.shape[0]]
        edge = b - a
        normal = np.array([-edge[1], edge[0]])
        if np.dot(normal, centre - a) < 0:
            normal = -normal
        coefs.append([-float(np.dot(normal, a)), normal[0], normal[1]])
    return np.asarray(coefs)


def polygon_iou3(first: np.ndarray, second: np.ndarray) -> float:
    """Intersection over union of two convex polygons on the 2-simplex (1.0 if both are empty)."""
    area_a, area_b = polygon_area3(first), polygon_area3(second)
    if area_a == 0.0 and area_b == 0.0:
        return 1.0
    if area_a == 0.0 or area_b == 0.0:
        return 0.0
    poly = _chart(first)
    for coef in _halfplanes_of(np.asarray(second, np.float64)):
        poly = clip_polygon(poly, coef)
        if poly.shape[0] < 3:
            return 0.0
    inter = polygon_area3(_unchart(poly))
    return float(inter / (area_a + area_b - inter))


def nearest_in_polytope(
    normals: np.ndarray,
    offsets: np.ndarray,
    reference: np.ndarray,
    tol: float = 1e-10,
    max_faces: int = 200_000,
) -> np.ndarray | None:
    r"""Exact Euclidean projection of ``reference`` onto $P = \{\mathbf w \ge 0, \sum w = 1,
    G\mathbf w \ge \mathbf h\}$; ``None`` if $P$ is empty (or too many faces to enumerate).

    The projection lies in the relative interior of exactly one face of $P$, and is then the
    projection onto that face's affine hull. So the candidates are, for every set $A$ of at
    most $n - 1$ constraints, the projection onto $\{\sum w = 1, \text{rows of } A \text{ tight}\}$;
    every feasible candidate is a point of $P$, and the nearest of them is the projection.
    """
    normals = np.asarray(normals, np.float64).reshape(-1, reference.shape[-1])
    offsets = np.asarray(offsets, np.float64).reshape(-1)
    r = np.asarray(reference, np.float64)
    n = r.shape[0]
    rows = np.concatenate([np.eye(n), normals], axis=0)
    rhs = np.concatenate([np.zeros(n), offsets])
    total = rows.shape[0]
    count = sum(math.comb(total, k) for k in range(n))
    if count > max_faces:
        return None
    best, best_d = None, np.inf
    ones = np.ones((1, n))
    for k in range(n):
        for active in itertools.combinations(range(total), k):
            eq = np.concatenate([ones, rows[list(active)]], axis=0)
            b = np.concatenate([[1.0], rhs[list(active)]])
            # Minimise |w - r|^2 s.t. eq w = b:  w = r - eq^T (eq eq^T)^+ (eq r - b).
            gram = eq @ eq.T
            try:
                lam = np.linalg.lstsq(gram, eq @ r - b, rcond=None)[0]
            except np.linalg.LinAlgError:
                continue
            w = r - eq.T @ lam
            if np.max(np.abs(eq @ w - b)) > 1e-9:
                continue  # inconsistent tight set
            if np.all(rows @ w - rhs >= -tol):
                d = float(np.linalg.norm(w - r))
                if d < best_d:
                    best, best_d = w, d
    return best


@functools.lru_cache(maxsize=8)
def _triangle_cells(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ii, jj = np.meshgrid(np.arange(d), np.arange(d), indexing="ij")
    i, j = ii.ravel(), jj.ravel()  # i major, j minor: the order of the cells
    up_sel, down_sel = j < d - i, j < d - 1 - i
    up = np.stack([i[up_sel], j[up_sel], d - 1 - i[up_sel] - j[up_sel]], axis=1)
    down = np.stack([i[down_sel], j[down_sel], d - 2 - i[down_sel] - j[down_sel]], axis=1)
    up, down = up.astype(np.int64).reshape(-1, 3), down.astype(np.int64).reshape(-1, 3)
    centroids = np.concatenate([(up + 1.0 / 3.0) / d, (down + 2.0 / 3.0) / d], axis=0)
    is_up = np.concatenate([np.ones(len(up), bool), np.zeros(len(down), bool)])
    out = (centroids, is_up, np.concatenate([up, down], axis=0))
    for array in out:
        array.flags.writeable = False  # cached: shared by every call
    return out


def triangle_cells(divisions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The $D^2$ small triangles tiling the 2-simplex, $D$ = ``divisions``.

    **Returns:** ``(centroids (D^2, 3), up (D^2,) bool, ijk (D^2, 3) int)``: each cell's centroid,
    whether it is an "up" triangle (vertices $(i+1,j,k), (i,j+1,k), (i,j,k+1)$ over $D$ with
    $i+j+k = D-1$) or a "down" one (vertices $(i+1,j+1,k), (i+1,j,k+1), (i,j+1,k+1)$ over $D$,
    $i+j+k = D-2$), and its integer corner $(i, j, k)$. Every cell is $1/D^2$ of the simplex.
    The up cells come first, then the down ones, each ordered by $i$ then $j$. The arrays are
    cached and read-only.
    """
    return _triangle_cells(int(divisions))


def raster_outline(mask: np.ndarray, divisions: int) -> np.ndarray:
    """Segments ``(E, 2, 3)`` (barycentric end points) separating cells in ``mask`` from cells
    outside it or from the simplex boundary; the outline of a raster region.

    First the edges of every down cell whose neighbour across it differs (down cells in order,
    edges opposite corners 0, 1, 2), then the edges of masked up cells on the simplex boundary."""
    d = int(divisions)
    _, is_up, ijk = triangle_cells(d)
    mask = np.asarray(mask, bool)
    num_up = int(is_up.sum())
    # down cell (i, j, k) borders the up cells (i+1, j, k), (i, j+1, k), (i, j, k+1); the up
    # cell with corner (a, b, .) has index a d - a (a - 1) / 2 + b.
    down = ijk[num_up:]
    i, j, k = down.T
    nb_i = np.stack([i + 1, i, i], axis=1)
    nb_j = np.stack([j, j + 1, j], axis=1)
    neighbour = nb_i * d - nb_i * (nb_i - 1) // 2 + nb_j  # (D_down, 3)
    differs = mask[num_up:, None] != mask[neighbour]
    ends = np.stack(
        [
            np.stack([np.stack([i + 1, j + 1, k], -1), np.stack([i + 1, j, k + 1], -1)], 1),
            np.stack([np.stack([i + 1, j + 1, k], -1), np.stack([i, j + 1, k + 1], -1)], 1),
            np.stack([np.stack([i + 1, j, k + 1], -1), np.stack([i, j + 1, k + 1], -1)], 1),
        ],
        axis=1,
    )  # (D_down, 3 edges, 2 ends, 3)
    inner = ends[differs]
    # masked up cells: the edge opposite vertex `axis` lies on w_axis = 0 when ijk[axis] == 0
    up = ijk[:num_up][mask[:num_up]]
    i, j, k = up.T
    verts = np.stack(
        [np.stack([i + 1, j, k], -1), np.stack([i, j + 1, k], -1), np.stack([i, j, k + 1], -1)],
        axis=1,
    )  # (U, 3 vertices, 3)
    pairs = np.array([(1, 2), (0, 2), (0, 1)])
    edges = verts[:, pairs]  # (U, 3 edges, 2 ends, 3)
    outer = edges[up == 0]
    segments = np.concatenate([inner, outer], axis=0)
    if not len(segments):
        return np.zeros((0, 2, 3))
    return segments.astype(np.float64) / d
