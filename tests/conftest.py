import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)


@pytest.fixture(params=["float32", "float64"])
def dtype(request):
    """Each test that takes ``dtype`` runs in float32 and in float64."""
    import numpy as np

    return np.dtype(request.param)
