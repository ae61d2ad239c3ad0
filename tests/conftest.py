"""Test configuration: strict promotion everywhere, float64 only where a test asks for it.

- Every test runs with ``jax_numpy_dtype_promotion="strict"`` and
  ``jax_numpy_rank_promotion="raise"``: an implicit dtype or rank promotion is an error.
- x64 is off, as for a user who never touches it, unless a test asks for float64: the
  ``x64`` marker (on a test, a class, or a module's ``pytestmark = pytest.mark.x64``) or the
  float64 case of the ``dtype`` fixture. The switch is made before the test's fixtures are
  built, and while an ``x64`` module is imported, so its module constants and fixtures are
  float64 too.
  ``tests/test_float32_mode.py`` also runs the README's API path and the CLI in a fresh process
  without ``JAX_ENABLE_X64`` and without strict promotion.
- ``slow`` marks the end-to-end tests; CI runs them all (``-m "not slow"`` for a quick pass).
- JAX's persistent compilation cache (``jaxreasons._compile_cache``) is on for the suite, in
  ``jaxreasons-jax/`` under pytest's cache folder (``.pytest_cache/``; ``JAXREASONS_CACHE_DIR``
  names another, ``JAXREASONS_CACHE=0`` turns it off), shared with the CLI runs in
  subprocesses: a rerun loads the programs an earlier run compiled. ``pytest --cache-clear``
  empties it with the rest of pytest's cache.
- Data comes from the installed package (``example_path``: ``importlib.resources``) or from
  ``source_root``, the folder holding ``tests/`` beside ``benchmarks/``, ``notebooks/`` and
  ``sweeps/``: the checkout, or the copy of the sdist's folders that ``.ci/run`` tests the
  installed wheel from.
"""

import os
import re

os.environ.setdefault("MPLBACKEND", "Agg")

from importlib import resources  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_enable_x64", False)

SOURCE_ROOT = Path(__file__).resolve().parent.parent


def pytest_configure(config: pytest.Config) -> None:
    from jaxreasons import _compile_cache

    if _compile_cache.ENV_DIR not in os.environ and config.cache is not None:
        # the CLI runs in subprocesses share the folder (and leave the user's alone)
        os.environ[_compile_cache.ENV_DIR] = str(config.cache.mkdir("jaxreasons-jax"))
    _compile_cache.enable()


def _wants_x64(item: pytest.Item) -> bool:
    if item.get_closest_marker("x64") is not None:
        return True
    callspec = getattr(item, "callspec", None)
    return callspec is not None and callspec.params.get("dtype") == "float64"


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    jax.config.update("jax_enable_x64", _wants_x64(item))


_MODULE_X64 = re.compile(r"^pytestmark\s*=.*\bx64\b", re.MULTILINE)


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector: pytest.Collector):
    # A module's constants are built when it is imported, at collection: in float64 for an
    # x64 module (``pytestmark`` naming the marker), as its tests run.
    if isinstance(collector, pytest.Module):
        text = collector.path.read_text(encoding="utf-8")
        jax.config.update("jax_enable_x64", bool(_MODULE_X64.search(text)))
    try:
        return (yield)
    finally:
        jax.config.update("jax_enable_x64", False)


@pytest.fixture(params=["float32", "float64"])
def dtype(request) -> np.dtype:
    """Each test that takes ``dtype`` runs in float32 (x64 off) and in float64 (x64 on)."""
    return np.dtype(request.param)


@pytest.fixture(scope="session")
def example_path():
    """The packaged example scenario (the paper's overtaking scene, T1-T4), as a file path."""
    with resources.as_file(resources.files("jaxreasons") / "data" / "example.json") as path:
        yield Path(path)


@pytest.fixture(scope="session")
def source_root() -> Path:
    """The folder holding ``tests/``, ``benchmarks/``, ``notebooks/`` and ``sweeps/``."""
    missing = [
        name for name in ("benchmarks", "notebooks", "sweeps") if not (SOURCE_ROOT / name).is_dir()
    ]
    if missing:
        pytest.fail(
            f"{SOURCE_ROOT} lacks {', '.join(missing)}: run the tests from a checkout or "
            "as .ci/run does (the sdist's tests/, benchmarks/, notebooks/ and sweeps/)"
        )
    return SOURCE_ROOT
