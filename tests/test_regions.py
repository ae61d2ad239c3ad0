import itertools
import json
import math

import numpy as np
import pytest
from _helpers import load_npz

from jaxreasons._errors import InputError
from jaxreasons.weights import (
    rank_acceptability,
    simplex_polytope,
    stability_radius,
    winner_regions,
)
from jaxreasons.weights._regions import region_areas_3
from jaxreasons.weights._simplex import simplex_grid, to_plane
from jaxreasons.weights._sweep import sweep

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64


def uniform_samples(seed, n, num):
    """Uniform weights on the simplex from NumPy (the JAX sampler is tested in test_simplex)."""
    return np.random.default_rng(seed).dirichlet(np.ones(n), size=num)


def shoelace_fraction(vertices):
    xy = to_plane(vertices)
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / (math.sqrt(3) / 4)


@pytest.mark.parametrize("n,k,divisions", [(2, 4, 60), (3, 6, 30), (4, 5, 12), (5, 4, 8)])
def test_grid_winners_lie_in_exact_regions(n, k, divisions):
    rng = np.random.default_rng(10 + n)
    S = rng.random((k, n))
    regions = winner_regions(S)
    assert [r.index for r in regions] == list(range(k))
    assert math.isclose(sum(r.area for r in regions), 1.0, abs_tol=1e-9)
    W = np.asarray(simplex_grid(n, divisions))
    tol = 1e-9
    res = sweep(S, W, tie_tol=tol)
    winner = np.asarray(res.winner)
    sw = W @ S.T
    for p, a in enumerate(winner):
        if a >= 0:
            assert regions[a].can_win
            # inside the exact polytope: (S_a - S_b) . w >= 0 for every b
            assert np.all(sw[p, a] - sw[p] >= -1e-12), (p, a)
        else:
            # a tie is on a boundary (within the tolerance) or on a B = 0 edge
            top = np.sort(sw[p])
            assert np.any(W[p] == 0) or top[-1] - top[-2] <= tol * top[-1] + 1e-15
    # and each region's interior point (centroid) is won there
    for r in regions:
        if r.can_win:
            assert np.argmax(S @ r.centroid) == r.index


@pytest.mark.parametrize("n", [3, 4])
def test_monte_carlo_acceptability_matches_exact_areas(n):
    rng = np.random.default_rng(20 + n)
    S = rng.random((5, n))
    regions = winner_regions(S)
    acc = rank_acceptability(S, uniform_samples(n, n, 40000))
    areas = np.array([r.area for r in regions])
    se = np.sqrt(areas * (1 - areas) / acc.num_samples)
    assert np.all(np.abs(acc.rank[:, 0] - areas) <= 3 * se + 1e-12)
    assert acc.ties == 0.0  # no sample of a continuous law lands on a boundary
    np.testing.assert_allclose(acc.rank.sum(axis=0), 1.0)
    np.testing.assert_allclose(acc.rank.sum(axis=1), 1.0)
    off = ~np.eye(5, dtype=bool)
    np.testing.assert_allclose((acc.pairwise + acc.pairwise.T)[off], 1.0)
    big = int(np.argmax(areas))
    np.testing.assert_allclose(acc.central_weights[big], regions[big].centroid, atol=0.01)
    never = areas == 0
    assert np.all(np.isnan(acc.central_weights[never]))


def test_rank_acceptability_against_loop():
    rng = np.random.default_rng(3)
    S = rng.random((4, 3))
    W = uniform_samples(5, 3, 300)
    acc = rank_acceptability(S, W, chunk_size=64)
    rank = np.zeros((4, 4))
    pair = np.zeros((4, 4))
    for w in W:
        s = S @ w
        for r, a in enumerate(sorted(range(4), key=lambda a: (-s[a], a))):
            rank[a, r] += 1
        pair += s[:, None] > s[None, :]
    np.testing.assert_allclose(acc.rank, rank / len(W))
    np.testing.assert_allclose(acc.pairwise, pair / len(W))


def test_off_hull_and_duplicate_candidates():
    S = np.array([[0.9, 0.1, 0.2], [0.1, 0.9, 0.3], [0.2, 0.2, 0.9], [0.0, 0.0, 0.0]])
    inner = 0.98 * S[:3].mean(axis=0)  # strictly inside the hull of the first three
    regions = winner_regions(np.vstack([S[:3], inner]), names=["A", "B", "C", "D"])
    assert regions[3].area == 0 and not regions[3].can_win and regions[3].name == "D"
    assert math.isclose(sum(r.area for r in regions), 1.0, abs_tol=1e-9)
    dup = winner_regions(np.vstack([S[:3], S[1]]))
    assert dup[1].area == 0 and dup[3].area == 0 and not dup[1].can_win
    assert math.isclose(dup[0].area + dup[2].area + 0.0, 1.0 - _mc_share(S[:3], 1), abs_tol=0.02)


def _mc_share(S, a):
    W = uniform_samples(0, 3, 20000)
    return np.mean(np.argmax(W @ S.T, axis=1) == a)


def clipped_regions(S):
    """Winner polygons for n = 3 by clipping the triangle (Sutherland-Hodgman), in the chart
    (w1, w2): an implementation independent of the package's half-space intersection."""
    out = []
    for a in range(S.shape[0]):
        poly = [np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([0.0, 1.0])]
        for b in range(S.shape[0]):
            if b == a or not poly:
                continue
            d = S[a] - S[b]
            if np.all(d == 0):
                poly = []
                break
            f = [d[2] + (d[0] - d[2]) * p[0] + (d[1] - d[2]) * p[1] for p in poly]
            new = []
            for i in range(len(poly)):
                j = (i + 1) % len(poly)
                if f[i] >= 0:
                    new.append(poly[i])
                if (f[i] >= 0) != (f[j] >= 0):
                    t = f[i] / (f[i] - f[j])
                    new.append(poly[i] + t * (poly[j] - poly[i]))
            poly = new
        if len(poly) < 3:
            out.append((0.0, np.full(3, np.nan)))
            continue
        x = np.array([p[0] for p in poly])
        y = np.array([p[1] for p in poly])
        cross = x * np.roll(y, -1) - np.roll(x, -1) * y
        area2 = cross.sum()
        cx = ((x + np.roll(x, -1)) * cross).sum() / (3 * area2)
        cy = ((y + np.roll(y, -1)) * cross).sum() / (3 * area2)
        out.append((abs(area2), np.array([cx, cy, 1 - cx - cy])))  # the chart simplex: 1/2
    return out


@pytest.mark.parametrize("K", [3, 6, 40, 300])
def test_n3_regions_against_polygon_clipping(K):
    rng = np.random.default_rng(4 + K)
    for _ in range(3 if K < 100 else 1):
        S = rng.random((K, 3))
        regions = winner_regions(S)
        fast_areas, fast_centroids = region_areas_3(S)
        for r, (area, centroid) in zip(regions, clipped_regions(S), strict=True):
            assert math.isclose(r.area, area, rel_tol=1e-9, abs_tol=1e-12)
            assert r.can_win == (area > 1e-12)
            assert math.isclose(fast_areas[r.index], area, rel_tol=1e-9, abs_tol=1e-12)
            if not r.can_win:
                continue
            np.testing.assert_allclose(r.centroid, centroid, atol=1e-9)
            np.testing.assert_allclose(fast_centroids[r.index], centroid, atol=1e-9)
            assert math.isclose(shoelace_fraction(r.vertices), r.area, rel_tol=1e-9)
            # counter-clockwise order: positive signed area
            xy = to_plane(r.vertices)
            signed = np.dot(xy[:, 0], np.roll(xy[:, 1], -1)) - np.dot(
                xy[:, 1], np.roll(xy[:, 0], -1)
            )
            assert signed > 0
        assert math.isclose(sum(r.area for r in regions), 1.0, abs_tol=1e-9)


@pytest.mark.parametrize("n", [3, 5])
def test_regions_independent_of_candidate_order(n):
    rng = np.random.default_rng(30 + n)
    S = rng.random((25, n))
    S[7] = S[3]  # an identical pair stays an identical pair
    perm = rng.permutation(25)
    first = winner_regions(S)
    second = winner_regions(S[perm])
    for j, a in enumerate(perm):
        r, q = first[a], second[j]
        assert r.can_win == q.can_win
        assert math.isclose(r.area, q.area, rel_tol=1e-9, abs_tol=1e-12)
        assert {int(perm[b]) for b in q.neighbours} == set(r.neighbours)
        if r.can_win:
            np.testing.assert_allclose(r.centroid, q.centroid, atol=1e-9)
    assert not first[3].can_win and not first[7].can_win


def test_simplex_polytope_constraints():
    whole = simplex_polytope(np.zeros((0, 4)))
    assert math.isclose(whole.area, 1.0) and whole.vertices.shape == (4, 4)
    np.testing.assert_allclose(whole.centroid, 0.25)
    # w_cyclist >= w_driver halves the triangle
    half = simplex_polytope([[0.0, -1.0, 1.0]], [0.0], names=["cyclist>=driver"])
    assert math.isclose(half.area, 0.5) and half.names == ("cyclist>=driver",)
    # w_0 >= 1/2: a corner simplex scaled by 1/2: (1/2)^(n-1) of the volume
    for n in (2, 3, 4, 5):
        corner = simplex_polytope([np.eye(n)[0]], [0.5])
        assert math.isclose(corner.area, 0.5 ** (n - 1), rel_tol=1e-9)
        expected = np.full(n, 0.5 / n)
        expected[0] += 0.5
        np.testing.assert_allclose(corner.centroid, expected, atol=1e-12)
    empty = simplex_polytope([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], [0.7, -0.2])
    assert empty.empty and empty.area == 0 and empty.dimension == -1
    segment = simplex_polytope([[1.0, -1.0, 0.0], [-1.0, 1.0, 0.0]], [0.0, 0.0])
    assert not segment.empty and segment.dimension == 1 and segment.area == 0
    with pytest.raises(InputError, match="offsets"):
        simplex_polytope([[1.0, 0.0, 0.0]], [0.1, 0.2])
    with pytest.raises(InputError, match="normals"):
        simplex_polytope([[np.nan, 0.0, 0.0]], [0.1])


def point_segment_distance(p, a, b):
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t * ab))


def test_stability_radius_is_distance_to_polygon_edges():
    rng = np.random.default_rng(6)
    S = rng.random((5, 3))
    regions = winner_regions(S)
    W = uniform_samples(9, 3, 200)
    res = stability_radius(S, W)
    for p, w in enumerate(W):
        r = regions[int(res.winner[p])]
        V = r.vertices
        dists = []
        for i in range(len(V)):
            a, b = V[i], V[(i + 1) % len(V)]
            on_simplex_edge = np.any((np.abs(a) < 1e-12) & (np.abs(b) < 1e-12))
            if not on_simplex_edge:
                # plane distance: the map to the plane is an isometry up to the factor sqrt(2)
                dists.append(
                    point_segment_distance(to_plane(w), to_plane(a), to_plane(b)) * math.sqrt(2)
                )
        assert math.isclose(res.radius[p], min(dists), rel_tol=1e-7, abs_tol=1e-12)
        # crossing the nearest boundary changes the winner to `across`
        direction = res.nearest[p] - w
        beyond = w + direction * (1 + 1e-6) + 1e-9 * direction / np.linalg.norm(direction)
        if np.all(beyond > 0):
            assert np.argmax(S @ beyond) != r.index
        inside = w + direction * (1 - 1e-6)
        assert np.argmax(S @ inside) == r.index


def test_stability_radius_n4_against_sampling():
    rng = np.random.default_rng(8)
    S = rng.random((4, 4))
    w = np.array([0.3, 0.25, 0.25, 0.2])
    res = stability_radius(S, w)
    a = int(res.winner)
    # no point of the simplex closer than the radius has another winner
    d = rng.normal(size=(20000, 4))
    d -= d.mean(axis=1, keepdims=True)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = w + d * res.radius * rng.random((20000, 1)) * 0.999
    ok = np.all(pts >= 0, axis=1)
    assert np.all(np.argmax(pts[ok] @ S.T, axis=1) == a)
    assert np.argmax(S @ res.nearest) in (a, int(res.across))
    np.testing.assert_allclose(np.linalg.norm(res.nearest - w), res.radius, rtol=1e-9)


def test_stability_radius_ties_and_errors():
    S = np.array([[0.6, 0.2, 0.4], [0.2, 0.6, 0.4]])
    res = stability_radius(S, [0.3, 0.3, 0.4])
    assert res.radius == 0 and int(res.across) == 1 and int(res.winner) == -1
    edge = stability_radius(S, [0.7, 0.0, 0.3])  # B = 0: a tie, whoever leads S_w
    assert edge.radius == 0 and int(edge.winner) == -1 and int(edge.across) == -1
    alone = stability_radius(np.array([[0.5, 0.5, 0.5]]), [0.2, 0.3, 0.5])
    assert np.isinf(alone.radius) and int(alone.across) == -1
    with pytest.raises(InputError, match="^w"):
        stability_radius(S, [0.5, 0.5])
    with pytest.raises(InputError, match="agent_scores"):
        winner_regions(np.array([[0.1, np.nan, 0.2]]))
    with pytest.raises(InputError, match="names"):
        winner_regions(S, names=["only one"])


def test_lexicographic_brute_force_vertices_n4():
    """Vertices of a region equal a brute-force enumeration written independently."""
    rng = np.random.default_rng(9)
    S = rng.random((3, 4))
    r = winner_regions(S)[int(np.argmax(S.sum(axis=1)))]
    A = [S[r.index] - S[b] for b in range(3) if b != r.index] + list(np.eye(4))
    found = []
    for combo in itertools.combinations(range(len(A)), 3):
        M = np.vstack([np.array([A[i] for i in combo]), np.ones(4)])
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        v = np.linalg.solve(M, np.array([0.0, 0.0, 0.0, 1.0]))
        if all(np.dot(a, v) >= -1e-9 for a in A):
            if not any(np.allclose(v, f, atol=1e-9) for f in found):
                found.append(v)
    assert len(found) == len(r.vertices)
    for v in found:
        assert np.min(np.abs(r.vertices - v).max(axis=1)) < 1e-9


def _oversize_toml(tmp_path):
    """A weight map whose exact regions exceed the default vertex bound (n = 10, K = 40)."""
    S = np.round(np.random.default_rng(12).random((40, 10)), 6)
    rows = ", ".join("[" + ", ".join(f"{x:.6f}" for x in row) + "]" for row in S)
    path = tmp_path / "big.toml"
    path.write_text(
        f'kind = "weights"\n[scores]\nmatrix = [{rows}]\n[weights]\ndivisions = 2\n'
        "acceptability_samples = 0\n[output]\nfigures = false\npoints_csv = false\n",
        encoding="utf-8",
    )
    return path, S


def test_cli_oversize_refused_in_one_line(tmp_path, capsys):
    from _hostile import refused

    path, _ = _oversize_toml(tmp_path)
    out = tmp_path / "out"
    line = refused(capsys, ["sweep", path, "--out", out], "weights.regions", out)
    assert "--oversize monte-carlo" in line and "bound of" in line


def test_cli_oversize_monte_carlo_reports_standard_errors(tmp_path, capsys):
    import csv

    from jaxreasons.cli import main

    path, S = _oversize_toml(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--oversize", "monte-carlo"]) == 0
    assert "Monte Carlo" in capsys.readouterr().out
    with open(out / "regions.csv", encoding="utf-8", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert {r["area_method"] for r in table} == {"monte_carlo"}
    area = np.array([float(r["exact_area"]) for r in table])
    se = np.array([float(r["area_standard_error"]) for r in table])
    np.testing.assert_allclose(se, np.sqrt(area * (1 - area) / 1_000_000), rtol=1e-5, atol=1e-12)
    assert se.max() > 0 and math.isclose(area.sum(), 1.0, abs_tol=1e-9)
    # an independent estimate from NumPy's own sampler
    W = uniform_samples(99, 10, 200_000)
    ref = np.bincount(np.argmax(W @ S.T, axis=1), minlength=40) / len(W)
    both = np.sqrt(se**2 + ref * (1 - ref) / len(W))
    assert np.all(np.abs(area - ref) <= 4 * both + 1e-12)
    data = load_npz(out / "sweep.npz")
    np.testing.assert_allclose(data["region_standard_error"], se, rtol=1e-5, atol=1e-12)
    assert json.loads((out / "summary.json").read_text())["regions"] == "monte_carlo"


def test_n8_regions_against_monte_carlo_and_face_lattice():
    rng = np.random.default_rng(8)
    S = rng.random((14, 8))
    regions = winner_regions(S)
    assert math.isclose(sum(r.area for r in regions), 1.0, abs_tol=1e-9)
    W = uniform_samples(81, 8, 400_000)
    share = np.bincount(np.argmax(W @ S.T, axis=1), minlength=14) / len(W)
    for r in regions:
        se = math.sqrt(max(r.area * (1 - r.area), 1e-12) / len(W))
        assert abs(share[r.index] - r.area) <= 4 * se
        if r.can_win:
            assert r.polytope.volume_method == "face-lattice"
            inside = W[np.argmax(W @ S.T, axis=1) == r.index]
            if len(inside) > 2000:  # the centroid against the samples' mean
                spread = inside.std(axis=0) / math.sqrt(len(inside))
                assert np.all(np.abs(inside.mean(axis=0) - r.centroid) <= 5 * spread + 1e-12)


@pytest.mark.parametrize("lift", [1e-5, -1e-7])
def test_n3_planted_slivers_and_near_ties_against_clipping(lift):
    """A row planted just above (a sliver winner) or just below (never wins) the segment
    between two winners: the envelope, which is the n = 3 pruning pass, decides as clipping."""
    rng = np.random.default_rng(17)
    S = rng.random((30, 3))
    regions = winner_regions(S)
    first = next(r for r in regions if r.can_win and r.neighbours)
    a, b = first.index, first.neighbours[0]
    planted = np.vstack([S, 0.5 * (S[a] + S[b]) + lift])
    for order in (np.arange(31), rng.permutation(31)):
        P = planted[order]
        got = winner_regions(P)
        want = clipped_regions(P)
        for r, (area, centroid) in zip(got, want, strict=True):
            assert math.isclose(r.area, area, rel_tol=1e-9, abs_tol=1e-12)
            assert r.can_win == (area > 1e-12)
        sliver = got[int(np.nonzero(order == 30)[0][0])]
        assert sliver.can_win == (lift > 0)
