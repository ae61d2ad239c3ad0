"""Shared test helpers: the one tolerance helper and the one recompile guard.

- :func:`assert_close` (with :data:`TOLERANCES`, :func:`tolerance`): array or pytree comparison
  with per-dtype tolerances kept in one place.
- :func:`count_compiles`: a context manager counting JAX traces and compilations inside a
  block, through :mod:`jax.monitoring` listeners, so production code needs no test hooks. Use
  it to show that new weight or parameter values do not recompile::

      f(w1)                         # warm-up: traces and compiles once
      with count_compiles() as seen:
          f(w2)                     # same shapes and dtypes, new values
      assert seen.compiles == 0 and seen.traces == 0, seen.names
"""

from __future__ import annotations

import contextlib
import dataclasses
import numbers
from collections.abc import Iterator

import jax
import numpy as np

TOLERANCES = {
    np.dtype("float32"): {"rtol": 2e-5, "atol": 2e-6},
    np.dtype("float64"): {"rtol": 1e-11, "atol": 1e-12},
}


def tolerance(dtype) -> dict:
    """``rtol`` and ``atol`` for arrays computed in ``dtype`` (float32 or float64)."""
    return TOLERANCES[np.dtype(dtype)]


def _compared_dtype(actual) -> np.dtype:
    dtype = np.asarray(actual).dtype
    return dtype if dtype in TOLERANCES else np.dtype("float64")


def _is_array(value) -> bool:
    """An array, a number or a (nested) list or tuple of numbers, not a NamedTuple."""
    return isinstance(value, np.ndarray | jax.Array | numbers.Number | np.generic) or (
        isinstance(value, list | tuple) and not hasattr(value, "_fields")
    )


def assert_close(actual, expected, dtype=None, **override):
    """``numpy.testing.assert_allclose`` with the tolerances of ``dtype``.

    ``actual`` and ``expected`` are array-likes, or pytrees of the same structure (compared
    leaf by leaf). ``dtype`` is the precision the code under test ran in; by default each
    leaf of ``actual``'s own float dtype (float64 for integers and Python numbers).
    ``override`` replaces ``rtol`` or ``atol`` where a test derives a tolerance of its own
    (state why in the test).
    """
    if _is_array(actual) and _is_array(expected):
        pairs = [(actual, expected)]
    else:
        actual_leaves, actual_tree = jax.tree.flatten(actual, is_leaf=_is_array)
        expected_leaves, expected_tree = jax.tree.flatten(expected, is_leaf=_is_array)
        if actual_tree != expected_tree:
            raise AssertionError(f"pytree structures differ: {actual_tree} != {expected_tree}")
        pairs = list(zip(actual_leaves, expected_leaves, strict=True))
    for a, e in pairs:
        tol = {**tolerance(dtype if dtype is not None else _compared_dtype(a)), **override}
        np.testing.assert_allclose(
            np.asarray(a, dtype=np.float64), np.asarray(e, dtype=np.float64), **tol
        )


_TRACE_EVENT = "/jax/core/compile/jaxpr_trace_duration"
_LOWER_EVENT = "/jax/core/compile/jaxpr_to_mlir_module_duration"


@dataclasses.dataclass
class CompileCount:
    """What :func:`count_compiles` saw: ``traces`` (jaxprs traced), ``compiles`` (modules
    lowered for compilation, whether the backend or a persistent cache then answers) and the
    function ``names`` of both, in order, for a failure message."""

    traces: int = 0
    compiles: int = 0
    names: list[str] = dataclasses.field(default_factory=list)

    def of(self, name: str) -> int:
        """Traces plus compiles of functions whose name contains ``name``."""
        return sum(name in seen for seen in self.names)


@contextlib.contextmanager
def count_compiles() -> Iterator[CompileCount]:
    """Recompile guard: count JAX traces and compilations while the block runs.

    Every jitted call, including the small jits behind eager ``jax.numpy`` operations, is
    counted; a call that hits JAX's in-memory caches adds nothing.
    """
    seen = CompileCount()

    def listener(event: str, duration: float, **kwargs) -> None:
        if event not in (_TRACE_EVENT, _LOWER_EVENT):
            return
        if event == _TRACE_EVENT:
            seen.traces += 1
        else:
            seen.compiles += 1
        seen.names.append(
            f"{'trace' if event == _TRACE_EVENT else 'compile'} {kwargs.get('fun_name', '?')}"
        )

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield seen
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


def load_npz(path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, with the file closed again (an open one warns)."""
    with np.load(path) as data:
        return {key: data[key] for key in data.files}
