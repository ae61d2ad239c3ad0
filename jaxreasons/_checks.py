"""Checks of user input in plain Python and NumPy, before anything is traced.

Every failure raises :class:`jaxreasons.InputError` naming the field and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from jaxreasons._errors import InputError

WEIGHT_SUM_TOLERANCE = 1e-6


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def number(value: Any, field: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite real number (bools rejected), optionally > 0 or >= 0."""
    if isinstance(value, bool | str | bytes) or np.ndim(value) != 0:
        raise InputError(field, "a number", _describe(value))
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(field, "a number", _describe(value)) from None
    if not math.isfinite(value):
        raise InputError(field, "a finite number", _describe(value))
    if positive and value <= 0:
        raise InputError(field, "a number > 0", _describe(value))
    if nonnegative and value < 0:
        raise InputError(field, "a number >= 0", _describe(value))
    return value


def array(value: Any, field: str, *, ndim: int, length: int | None = None,
          min_length: int = 1) -> np.ndarray:
    """A finite float64 NumPy array with ``ndim`` dimensions; the first axis long enough."""
    if isinstance(value, str | bytes | Mapping):
        raise InputError(field, f"a {ndim}-d array of numbers", _describe(value))
    try:
        out = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(field, f"a {ndim}-d array of numbers (not ragged)",
                         "ragged or non-numeric data") from None
    if out.ndim != ndim:
        raise InputError(field, f"a {ndim}-d array of numbers", f"{out.ndim}-d shape {out.shape}")
    if out.ndim >= 1 and out.shape[0] < min_length:
        raise InputError(field, f"at least {min_length} values", f"{out.shape[0]}")
    if length is not None and out.shape[0] != length:
        raise InputError(field, f"{length} values (the same length as every other trajectory)",
                         f"{out.shape[0]}")
    if not np.all(np.isfinite(out)):
        raise InputError(field, "finite numbers (no NaN or inf)", "a non-finite value")
    return out


def check_parameters(values: Mapping[str, Any], field: str) -> dict[str, float]:
    """Known reason parameters with finite values; rates >= 0 and thresholds >= 0."""
    from jaxreasons.engine._types import PARAMETER_NAMES

    if not isinstance(values, Mapping):
        raise InputError(field, "an object of parameter values", _describe(values))
    out = {}
    for name, value in values.items():
        if name not in PARAMETER_NAMES:
            raise InputError(f"{field}.{name}", f"one of {', '.join(PARAMETER_NAMES)}",
                             "an unknown parameter")
        out[name] = number(value, f"{field}.{name}", nonnegative=True)
    return out


def simplex_weights(values: Any, names: Sequence[str], field: str) -> np.ndarray:
    """Weights on the simplex, from a mapping by agent name or a sequence in agent order."""
    if isinstance(values, Mapping):
        unknown = [k for k in values if k not in names]
        if unknown:
            raise InputError(f"{field}.{unknown[0]}", f"an agent name ({', '.join(names)})",
                             "an unknown agent")
        missing = [k for k in names if k not in values]
        if missing:
            raise InputError(f"{field}.{missing[0]}", "a weight for every agent", "nothing")
        w = np.array([number(values[k], f"{field}.{k}") for k in names])
    else:
        w = array(values, field, ndim=1)
        if w.shape[0] != len(names):
            raise InputError(field, f"{len(names)} weights ({', '.join(names)})", f"{w.shape[0]}")
    for name, value in zip(names, w, strict=True):
        if value < 0:
            raise InputError(f"{field}.{name}", "a weight >= 0", f"{value:g}")
    if abs(w.sum() - 1.0) > WEIGHT_SUM_TOLERANCE:
        raise InputError(field, f"weights summing to 1 (within {WEIGHT_SUM_TOLERANCE:g})",
                         f"a sum of {w.sum():.9g}")
    return w


def parameters_or_default(values: Mapping[str, Any] | None) -> dict[str, float]:
    """Checked parameter overrides (an empty dict when ``None``)."""
    return {} if values is None else check_parameters(values, "parameters")
