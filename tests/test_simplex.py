import itertools
import math

import numpy as np
import pytest

from jaxreasons._errors import InputError
from jaxreasons.weights._simplex import (
    TRIANGLE_VERTICES,
    dirichlet_blocks,
    dirichlet_samples,
    from_plane,
    grid_size,
    simplex_grid,
    simplex_grid_blocks,
    to_plane,
)

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64


@pytest.mark.parametrize("n,divisions", [(2, 1), (2, 7), (3, 4), (4, 5), (5, 3)])
def test_grid_is_every_lattice_point_once(n, divisions):
    grid = np.asarray(simplex_grid(n, divisions, dtype=np.float64))
    expected = {c for c in itertools.product(range(divisions + 1), repeat=n) if sum(c) == divisions}
    got = [tuple(int(round(x)) for x in row) for row in grid * divisions]
    assert len(got) == len(set(got)) == len(expected) == math.comb(divisions + n - 1, n - 1)
    assert set(got) == expected
    np.testing.assert_allclose(grid.sum(axis=1), 1.0, atol=1e-12)
    assert grid_size(n, divisions) == len(expected)


def test_paper_grid_size():
    grid = simplex_grid(3, 50)
    assert grid.shape == (1326, 3)
    steps = np.unique(np.round(np.asarray(grid, np.float64)[:, 0], 9))
    np.testing.assert_allclose(np.diff(steps), 0.02, atol=1e-6)


@pytest.mark.parametrize("bad", [0, -3, 1.5, True])
def test_bad_divisions(bad):
    with pytest.raises(InputError, match="divisions"):
        simplex_grid(3, bad)


def test_bad_n():
    with pytest.raises(InputError, match="^n:"):
        simplex_grid(1, 10)


@pytest.mark.parametrize("n,divisions,block", [(3, 20, 17), (4, 9, 50), (2, 30, 4)])
def test_blocks_equal_grid(n, divisions, block):
    blocks = list(simplex_grid_blocks(n, divisions, block_size=block))
    assert all(b.shape[0] == block for b in blocks[:-1])
    np.testing.assert_array_equal(
        np.concatenate(blocks), np.asarray(simplex_grid(n, divisions, dtype=np.float64))
    )


def test_dirichlet_seeded_and_on_simplex():
    a = np.asarray(dirichlet_samples(3, 4, 20000))
    b = np.asarray(dirichlet_samples(3, 4, 20000))
    c = np.asarray(dirichlet_samples(4, 4, 20000))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.all(a >= 0)
    np.testing.assert_allclose(a.sum(axis=1), 1.0, atol=1e-12)
    # uniform on the simplex: marginal w_i ~ Beta(1, n - 1), mean 1/n, variance (n-1)/(n^2 (n+1))
    np.testing.assert_allclose(a.mean(axis=0), 0.25, atol=0.01)
    np.testing.assert_allclose(a.var(axis=0), 3 / (16 * 5), rtol=0.05)


def test_dirichlet_blocks():
    blocks = list(dirichlet_blocks(1, 3, 1000, block_size=300))
    assert [b.shape[0] for b in blocks] == [300, 300, 300, 100]
    np.testing.assert_allclose(np.concatenate(blocks).sum(axis=1), 1.0, atol=1e-12)
    with pytest.raises(InputError, match="concentration"):
        dirichlet_samples(0, 3, 10, concentration=-1.0)


def test_plane_mapping():
    np.testing.assert_allclose(to_plane(np.eye(3)), TRIANGLE_VERTICES)
    np.testing.assert_allclose(TRIANGLE_VERTICES[2], [0.5, math.sqrt(3) / 2])
    w = np.asarray(dirichlet_samples(0, 3, 50, dtype=np.float64))
    xy = to_plane(w)
    np.testing.assert_allclose(xy, w[:, 1:2] * [1.0, 0.0] + w[:, 2:3] * TRIANGLE_VERTICES[2])
    np.testing.assert_allclose(from_plane(xy), w, atol=1e-12)
    np.testing.assert_allclose(to_plane([1 / 3, 1 / 3, 1 / 3]), [0.5, math.sqrt(3) / 6])
    with pytest.raises(InputError):
        to_plane(np.ones((2, 4)))
