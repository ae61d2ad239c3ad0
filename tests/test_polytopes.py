"""Polytopes in the simplex against independent computations (scipy ConvexHull, brute force,
Monte Carlo), and the polygon routines against hand values."""

import itertools
import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from jaxreasons.weights import (
    clip_simplex_polygon,
    polygon_area3,
    polygon_centroid3,
    simplex_polytope,
    winner_regions,
)


def plane_coordinates(points):
    """An isometric chart of the simplex plane, written independently: Gram-Schmidt on e_i -
    e_n."""
    n = points.shape[1]
    basis = []
    for i in range(n - 1):
        v = np.eye(n)[i] - np.eye(n)[n - 1]
        for b in basis:
            v = v - (v @ b) * b
        basis.append(v / np.linalg.norm(v))
    return (points - np.eye(n)[n - 1]) @ np.array(basis).T


def hull_fraction(vertices):
    n = vertices.shape[1]
    simplex = ConvexHull(plane_coordinates(np.eye(n))).volume
    return ConvexHull(plane_coordinates(vertices)).volume / simplex


def delaunay_centroid(vertices):
    """Centre of mass from scipy's Delaunay triangulation of the vertices (simplex centroids
    weighted by their volumes), mapped back to barycentric coordinates."""
    from scipy.spatial import Delaunay

    x = plane_coordinates(vertices)
    simplices = x[Delaunay(x).simplices]  # (T, n, n - 1)
    vol = np.abs(np.linalg.det(simplices[:, 1:] - simplices[:, :1]))
    centre = (vol[:, None] * simplices.mean(axis=1)).sum(axis=0) / vol.sum()
    # invert the chart: a least-squares solve on the affine map of the vertices
    A = np.hstack([x, np.ones((len(x), 1))])
    coef = np.linalg.lstsq(A, vertices, rcond=None)[0]
    return np.append(centre, 1.0) @ coef


def brute_force_vertices(A, b):
    n = A.shape[1]
    rows = list(A) + list(np.eye(n))
    rhs = list(b) + [0.0] * n
    found = []
    for combo in itertools.combinations(range(len(rows)), n - 1):
        M = np.vstack([np.array([rows[i] for i in combo]), np.ones(n)])
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        v = np.linalg.solve(M, np.array([rhs[i] for i in combo] + [1.0]))
        if all(r @ v >= h - 1e-9 for r, h in zip(rows, rhs, strict=True)):
            if not any(np.allclose(v, f, atol=1e-9) for f in found):
                found.append(v)
    return np.array(found)


@pytest.mark.parametrize("n,m", [(4, 5), (5, 7), (6, 8), (7, 6)])
def test_volume_and_vertices_against_scipy_hull_and_brute_force(n, m):
    rng = np.random.default_rng(n * 10 + m)
    checked = 0
    for _ in range(4):
        A = rng.normal(size=(m, n))
        inner = rng.dirichlet(np.ones(n))  # strictly feasible: b below A @ inner
        b = A @ inner - 0.05 * rng.random(m)
        poly = simplex_polytope(A, b)
        want = brute_force_vertices(A, b)
        assert poly.dimension == n - 1 and poly.method == "qhull"
        assert poly.vertices.shape == want.shape
        for v in want:
            assert np.min(np.abs(poly.vertices - v).max(axis=1)) < 1e-9
        assert math.isclose(poly.area, hull_fraction(poly.vertices), rel_tol=1e-9)
        assert poly.volume_method == "face-lattice"  # generic: a simple polytope
        np.testing.assert_allclose(poly.centroid, delaunay_centroid(poly.vertices), atol=1e-10)
        np.testing.assert_allclose(poly.vertices @ np.ones(n), 1.0, atol=1e-12)
        checked += 1
    assert checked == 4


def test_exact_regions_n5_against_hull_and_monte_carlo():
    rng = np.random.default_rng(3)
    S = rng.random((12, 5))
    regions = winner_regions(S)
    mc = winner_regions(S, method="monte_carlo", num_samples=200_000, seed=1)
    W = rng.dirichlet(np.ones(5), size=200_000)
    counts = np.bincount(np.argmax(W @ S.T, axis=1), minlength=12) / len(W)
    for r, q in zip(regions, mc, strict=True):
        assert q.method == "monte_carlo" and q.vertices.shape == (0, 5)
        assert q.can_win == r.can_win
        if r.can_win:
            assert math.isclose(r.area, hull_fraction(r.vertices), rel_tol=1e-9)
        se = math.sqrt(max(r.area * (1 - r.area), 1e-12) / len(W))
        assert abs(counts[r.index] - r.area) <= 4 * se
        assert abs(q.area - r.area) <= 4 * max(q.standard_error, 1e-12) + 1e-12
    assert math.isclose(sum(r.area for r in regions), 1.0, abs_tol=1e-9)


def test_size_refused_up_front_or_answered_by_monte_carlo():
    from jaxreasons import InputError

    rng = np.random.default_rng(5)
    S = rng.random((200, 10))
    with pytest.raises(InputError, match="max_vertices.*bound of"):
        winner_regions(S, max_vertices=1000)
    auto = winner_regions(S, method="auto", max_vertices=1000, num_samples=20_000)
    assert all(r.method == "monte_carlo" for r in auto)
    assert math.isclose(sum(r.area for r in auto), 1.0, abs_tol=1e-12)
    with pytest.raises(InputError, match="method"):
        winner_regions(S, method="fast")


def test_degenerate_polytopes_report_their_method():
    # parallel and duplicate rows: the same half-space three times
    dup = simplex_polytope([[1.0, -1.0, 0.0, 0.0]] * 3 + [[2.0, -2.0, 0.0, 0.0]], [0.0] * 4)
    half = simplex_polytope([[1.0, -1.0, 0.0, 0.0]], [0.0])
    assert math.isclose(dup.area, 0.5, rel_tol=1e-12) and math.isclose(half.area, 0.5)
    assert dup.method in ("qhull", "qhull-QJ")
    # an equality given as two inequalities: a lower-dimensional polytope, via its affine hull
    flat = simplex_polytope([[1.0, -1.0, 0.0, 0.0], [-1.0, 1.0, 0.0, 0.0]], [0.0, 0.0])
    assert flat.method == "reduced" and flat.dimension == 2 and flat.area == 0
    np.testing.assert_allclose(flat.vertices[:, 0], flat.vertices[:, 1], atol=1e-12)
    assert flat.vertices.shape[0] == 3  # the triangle w0 = w1 in the 3-simplex
    point = simplex_polytope(np.vstack([np.eye(3), -np.eye(3)]), [1 / 3] * 3 + [-1 / 3] * 3)
    assert point.dimension == 0 and np.allclose(point.vertices, 1 / 3)
    empty = simplex_polytope([[1.0, 0.0, 0.0, 0.0]], [1.5])
    assert empty.empty and empty.method == "empty"
    # a vertex where many constraints meet (non-simple): the centre of the simplex
    star = np.array([np.eye(4)[i] - np.eye(4)[j] for i in range(4) for j in range(4) if i < j])
    cone = simplex_polytope(star, np.zeros(len(star)))
    assert math.isclose(cone.area, 1 / 24, rel_tol=1e-9)  # w0 >= w1 >= w2 >= w3: 1 of 4!
    assert cone.volume_method == "qhull"  # non-simple, n <= 6: Qhull's hull of the vertices
    # the same ordering cone for n = 7 (non-simple, n > 6): the face-by-face recursion; its
    # vertices are the averages of the first k unit vectors, so the centroid is their mean
    star7 = np.array([np.eye(7)[i] - np.eye(7)[j] for i in range(7) for j in range(i + 1, 7)])
    cone7 = simplex_polytope(star7, np.zeros(len(star7)))
    assert cone7.volume_method == "cone" and math.isclose(cone7.area, 1 / 5040, rel_tol=1e-9)
    corners = np.array([np.r_[np.full(k, 1.0 / k), np.zeros(7 - k)] for k in range(1, 8)])
    np.testing.assert_allclose(cone7.centroid, corners.mean(axis=0), atol=1e-12)


def test_polygon_routines_by_hand():
    tri = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    assert math.isclose(polygon_area3(tri), 1.0)
    np.testing.assert_allclose(polygon_centroid3(tri), 1 / 3)
    # w0 >= 1/2: the corner triangle with a quarter of the area
    corner = clip_simplex_polygon(tri, [[1.0, 0.0, 0.0]], [0.5])
    assert math.isclose(polygon_area3(corner), 0.25)
    np.testing.assert_allclose(polygon_centroid3(corner), [2 / 3, 1 / 6, 1 / 6])
    assert clip_simplex_polygon(tri, [[1.0, 0.0, 0.0]], [1.5]).shape == (0, 3)
    assert polygon_area3(tri[:2]) == 0.0
