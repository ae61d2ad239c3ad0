"""Checks of user input in plain Python and NumPy, before anything is traced.

The one home of every input rule of the package: one simplex tolerance
(:data:`SIMPLEX_TOLERANCE`), one meaning of ``w_star`` (:func:`w_star`: strictly positive
weights that sum to 1 within that tolerance; never normalised silently), one "integer >= 1"
(:func:`integer`), one score-matrix validator (:func:`score_matrix`). Types are exact: a number
is an ``int``/``float`` (or a NumPy real scalar), never a ``bool`` or a numeric string; a string
is a ``str``; a boolean is ``True``/``False``. Every failure raises
:class:`jaxreasons.InputError` naming the field and what was expected, with plain values in the
message (``nan``, not ``np.float64(nan)``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from jaxreasons._errors import InputError

#: Tolerance on ``sum(w) == 1`` for every weight vector on the simplex (weights, ``w_star``).
SIMPLEX_TOLERANCE = 1e-6
WEIGHT_SUM_TOLERANCE = SIMPLEX_TOLERANCE


def plain(value: Any) -> str:
    """A short plain rendering of a user value: ``nan``, ``0.5``, ``'abc'``, ``true``."""
    if isinstance(value, np.generic):
        value = value.item()
    elif isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float):
        text = repr(value)
    elif isinstance(value, np.ndarray):
        text = np.array2string(value, separator=", ", threshold=6)
    else:
        text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


_describe = plain


def _kind(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return f"the boolean {plain(value)}"
    if isinstance(value, str):
        return f"the string {plain(value)}"
    if value is None:
        return "null"
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, list | tuple):
        return "a list"
    return plain(value)


def is_number(value: Any) -> bool:
    """An exact real number: ``int``, ``float`` or a NumPy integer/float scalar (never a bool)."""
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, int | float | np.integer | np.floating):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def number(
    value: Any,
    field: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
) -> float:
    """A finite real number (bools and strings refused), optionally > 0, >= 0 or in a range."""
    if not is_number(value):
        raise InputError(field, "a number", _kind(value))
    try:
        value = float(value)
    except OverflowError:
        raise InputError(field, "a number a float64 can hold", "a larger integer") from None
    if not math.isfinite(value):
        raise InputError(field, "a finite number", plain(value))
    if positive and value <= 0:
        raise InputError(field, "a number > 0", plain(value))
    if nonnegative and value < 0:
        raise InputError(field, "a number >= 0", plain(value))
    if minimum is not None and maximum is not None and not minimum <= value <= maximum:
        raise InputError(field, f"a number in [{minimum:g}, {maximum:g}]", plain(value))
    if minimum is not None and value < minimum:
        raise InputError(field, f"a number >= {minimum:g}", plain(value))
    if maximum is not None and value > maximum:
        raise InputError(field, f"a number <= {maximum:g}", plain(value))
    return value


def integer(value: Any, field: str, minimum: int = 1, maximum: int | None = None) -> int:
    """An exact integer (not a bool, not a float such as ``5.0``) ``>= minimum``, ``<= maximum``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InputError(field, f"an integer >= {minimum}", _kind(value))
    value = int(value)
    if value < minimum:
        raise InputError(field, f"an integer >= {minimum}", str(value))
    if maximum is not None and value > maximum:
        raise InputError(field, f"an integer <= {maximum:,}", f"{value:,}")
    return value


def boolean(value: Any, field: str) -> bool:
    """Exactly ``true`` or ``false``."""
    if not isinstance(value, bool):
        raise InputError(field, "true or false", _kind(value))
    return value


def string(
    value: Any, field: str, *, choices: Sequence[str] | None = None, nonempty: bool = True
) -> str:
    """A ``str`` (non-empty unless told otherwise), optionally one of ``choices``."""
    if not isinstance(value, str):
        expected = f"one of {', '.join(choices)}" if choices else "a string"
        raise InputError(field, expected, _kind(value))
    if choices is not None and value not in choices:
        raise InputError(field, f"one of {', '.join(choices)}", plain(value))
    if nonempty and not value:
        raise InputError(field, "a non-empty string", "an empty one")
    return value


def mapping(value: Any, field: str) -> Mapping[str, Any]:
    """A JSON object / TOML table."""
    if not isinstance(value, Mapping):
        raise InputError(field, "an object (a table of keys)", _kind(value))
    return value


def names(value: Any, field: str, count: int | None = None) -> tuple[str, ...]:
    """A list of distinct non-empty names; a duplicate is refused naming both positions."""
    if not isinstance(value, list | tuple):
        raise InputError(field, "a list of names", _kind(value))
    if count is not None and len(value) != count:
        raise InputError(field, f"a list of {count} names", f"{len(value)}")
    seen: dict[str, int] = {}
    for i, name in enumerate(value):
        string(name, f"{field}[{i}]")
        if name in seen:
            raise InputError(
                f"{field}[{i}]",
                "distinct names",
                f"{plain(name)} again (first at {field}[{seen[name]}])",
            )
        seen[name] = i
    return tuple(value)


def _leaves_ok(item: Any, depth: int) -> bool:
    if depth == 0:
        return is_number(item)
    if not isinstance(item, list | tuple):
        return False
    for x in item:
        if type(x) is float or type(x) is int:
            if depth != 1:
                return False
        elif not _leaves_ok(x, depth - 1):
            return False
    return True


def _first_bad_leaf(item: Any, depth: int, path: str) -> tuple[str, Any, int]:
    if depth == 0 or not isinstance(item, list | tuple):
        return path, item, depth
    for i, x in enumerate(item):
        if not _leaves_ok(x, depth - 1):
            return _first_bad_leaf(x, depth - 1, f"{path}[{i}]")
    return path, item, depth


def _exact_array(value: Any, field: str, ndim: int) -> np.ndarray:
    """``value`` as float64 when every entry is an exact number (lists) or the dtype is real."""
    if isinstance(value, list | tuple):
        if not _leaves_ok(value, ndim):
            where, leaf, depth = _first_bad_leaf(value, ndim, "")
            what = "a number" if depth == 0 else "a list"
            raise InputError(
                field,
                f"a {ndim}-d array of numbers",
                f"{_kind(leaf)} at {where} where {what} belongs" if where else _kind(leaf),
            )
        try:
            return np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise InputError(
                field, f"a {ndim}-d array of numbers (not ragged)", "ragged data"
            ) from None
    if isinstance(value, str | bytes | Mapping) or value is None or isinstance(value, bool):
        raise InputError(field, f"a {ndim}-d array of numbers", _kind(value))
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise InputError(field, f"a {ndim}-d array of numbers", f"dtype {arr.dtype}")
    return arr.astype(np.float64)


def array(
    value: Any, field: str, *, ndim: int, length: int | None = None, min_length: int = 1
) -> np.ndarray:
    """A finite float64 NumPy array with ``ndim`` dimensions; the first axis long enough.

    Lists must hold exact numbers (no bools, no numeric strings); arrays a real dtype.
    """
    out = _exact_array(value, field, ndim)
    if out.ndim != ndim:
        raise InputError(field, f"a {ndim}-d array of numbers", f"{out.ndim}-d shape {out.shape}")
    if out.ndim >= 1 and out.shape[0] < min_length:
        raise InputError(field, f"at least {min_length} values", f"{out.shape[0]}")
    if length is not None and out.shape[0] != length:
        raise InputError(
            field, f"{length} values (the same length as every other trajectory)", f"{out.shape[0]}"
        )
    bad = ~np.isfinite(out)
    if bad.any():
        where = tuple(np.argwhere(bad)[0])
        raise InputError(
            field,
            "finite numbers (no NaN or inf)",
            f"{plain(out[where])} at {''.join(f'[{i}]' for i in where)}",
        )
    return out


def real_array(value: Any, field: str, expected: str) -> Any:
    """``value`` as an array of real numbers, or :class:`InputError` naming ``field``: ragged
    nesting, strings, ``None``, objects, booleans and complex numbers are refused here rather
    than by NumPy's own exceptions. An array (NumPy, JAX, a tracer) is returned as it is, so
    device arrays are never copied to the host; anything else becomes a NumPy array."""
    if hasattr(value, "dtype") and hasattr(value, "shape"):
        arr = value
    else:
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError):
            raise InputError(field, expected, _kind(value)) from None
    dtype = np.dtype(arr.dtype)
    if dtype.kind not in "iuf":
        raise InputError(field, f"{expected} of real numbers", f"dtype {dtype}")
    return arr


def fits_dtype(values: Any, dtype: Any, field: str) -> None:
    """Refuse values whose cast to the compute ``dtype`` overflows (1e39 in float32)."""
    limit = float(np.finfo(dtype).max)
    arr = np.asarray(values, np.float64)
    big = np.abs(arr) > limit
    if big.any():
        idx = tuple(np.argwhere(big)[0]) if arr.ndim else ()
        raise InputError(
            field + "".join(f"[{i}]" for i in idx),
            f"a magnitude <= {limit:.4g} (the {np.dtype(dtype)} compute dtype)",
            plain(arr[idx]),
        )


def score_matrix(value: Any, field: str, *, unit_interval: bool = True) -> np.ndarray:
    """The one score-matrix validator: a ``(K, n)`` float64 matrix, ``K >= 1``, ``n >= 2``.

    Entries are exact numbers, finite, and (``unit_interval``) in [0, 1], where agent scores lie.
    A failing entry is named ``field[k][i]``.
    """
    if (
        isinstance(value, list | tuple)
        and value
        and all(isinstance(r, list | tuple) for r in value)
    ):
        widths = {len(r) for r in value}
        if len(widths) != 1:
            first = len(value[0])
            k = next(i for i, r in enumerate(value) if len(r) != first)
            raise InputError(
                f"{field}[{k}]",
                f"{first} scores, as in row 0 (rows of equal length: n agents)",
                f"{len(value[k])}",
            )
    arr = _exact_array(value, field, 2)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 2:
        raise InputError(
            field, "a (K, n) matrix with K >= 1 candidates and n >= 2 agents", f"shape {arr.shape}"
        )
    bad = ~np.isfinite(arr)
    if unit_interval:
        bad |= (arr < 0) | (arr > 1)
    if bad.any():
        k, i = np.argwhere(bad)[0]
        expected = "a finite score in [0, 1]" if unit_interval else "a finite score"
        raise InputError(f"{field}[{k}][{i}]", expected, plain(arr[k, i]))
    return arr


def w_star(value: Any, n: int, field: str = "w_star") -> np.ndarray:
    """The balanced weights $w^*$: ``None`` -> uniform; else ``n`` weights > 0 summing to 1.

    The one meaning of ``w_star`` across the package: a point strictly inside the simplex
    (the sum within :data:`SIMPLEX_TOLERANCE`); it is never normalised, because $B$ depends on
    its scale.
    """
    if value is None:
        return np.full((n,), 1.0 / n)
    w = array(value, field, ndim=1)
    if w.shape[0] != n:
        raise InputError(field, f"{n} weights (one per agent)", f"{w.shape[0]}")
    for i, x in enumerate(w):
        if x <= 0:
            raise InputError(f"{field}[{i}]", "a weight > 0", plain(x))
    if abs(w.sum() - 1.0) > SIMPLEX_TOLERANCE:
        raise InputError(
            field, f"weights summing to 1 (within {SIMPLEX_TOLERANCE:g})", f"a sum of {w.sum():.9g}"
        )
    return w


def interval(low: float | None, high: float | None, field: str) -> None:
    """Refuse a range whose low end exceeds its high end."""
    if low is not None and high is not None and low > high:
        raise InputError(field, "low <= high", f"{plain(low)} > {plain(high)}")


# ----------------------------------------------------------------------------- sizes

#: Never plan to use more than this, whatever the machine reports (bytes).
MEMORY_CAP = 16 * 2**30


def memory_limit() -> int:
    """Bytes one computation may plan to use: half the available memory, at most MEMORY_CAP."""
    available = 0
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    available = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    if available <= 0:
        try:
            available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            available = 4 * 2**30
    return int(min(available // 2, MEMORY_CAP))


def _bytes(n: float) -> str:
    for unit, size in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20), ("kB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def fits_memory(field: str, value: Any, estimate_bytes: float, limit: int | None = None) -> None:
    """Refuse a size whose estimated memory exceeds ``limit`` (default :func:`memory_limit`)."""
    limit = memory_limit() if limit is None else limit
    if estimate_bytes > limit:
        raise InputError(
            field,
            f"a size whose memory fits the limit of {_bytes(limit)} "
            "(half the available memory, at most 16 GB)",
            f"{plain(value)}, needing about {_bytes(estimate_bytes)}",
        )


def simplex_weights(values: Any, names: Sequence[str], field: str) -> np.ndarray:
    """Weights on the simplex, from a mapping by agent name or a sequence in agent order."""
    if isinstance(values, Mapping):
        unknown = [k for k in values if k not in names]
        if unknown:
            raise InputError(
                f"{field}.{unknown[0]}", f"an agent name ({', '.join(names)})", "an unknown agent"
            )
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
            raise InputError(f"{field}.{name}", "a weight >= 0", plain(value))
    if abs(w.sum() - 1.0) > SIMPLEX_TOLERANCE:
        raise InputError(
            field, f"weights summing to 1 (within {SIMPLEX_TOLERANCE:g})", f"a sum of {w.sum():.9g}"
        )
    return w


def check_parameters(values: Mapping[str, Any], field: str) -> dict[str, float]:
    """Known reason parameters with finite values; rates >= 0 and thresholds >= 0, the
    comfort bounds (which divide) > 0."""
    from jaxreasons.engine._types import PARAMETER_NAMES, POSITIVE_PARAMETERS

    if not isinstance(values, Mapping):
        raise InputError(field, "an object of parameter values", _describe(values))
    out = {}
    for name, value in values.items():
        if name not in PARAMETER_NAMES:
            raise InputError(
                f"{field}.{name}", f"one of {', '.join(PARAMETER_NAMES)}", "an unknown parameter"
            )
        positive = name in POSITIVE_PARAMETERS
        out[name] = number(value, f"{field}.{name}", nonnegative=not positive, positive=positive)
    return out


def parameters_or_default(values: Mapping[str, Any] | None) -> dict[str, float]:
    """Checked parameter overrides (an empty dict when ``None``)."""
    return {} if values is None else check_parameters(values, "parameters")
