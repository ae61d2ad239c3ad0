"""The one tolerance helper of the test suite: per-dtype tolerances in one place."""

import numpy as np

TOLERANCES = {
    np.dtype("float32"): {"rtol": 2e-5, "atol": 2e-6},
    np.dtype("float64"): {"rtol": 1e-11, "atol": 1e-12},
}


def tolerance(dtype) -> dict:
    return TOLERANCES[np.dtype(dtype)]


def assert_close(actual, expected, dtype=np.float64, **override):
    """``numpy.testing.assert_allclose`` with the tolerances of ``dtype``."""
    tol = {**tolerance(dtype), **override}
    np.testing.assert_allclose(np.asarray(actual, dtype=np.float64),
                               np.asarray(expected, dtype=np.float64), **tol)
