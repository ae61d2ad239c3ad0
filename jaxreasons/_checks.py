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

#: Tolerance on ``sum(w) == 1`` for every weight vector on the simplex (weights, weight
#: arrays of the sweeps and samples, ``w_star``, ``alpha``), in every dtype: the one simplex
#: rule is "finite, every ``w_i >= 0``, ``|sum(w) - 1| <= SIMPLEX_TOLERANCE``"
#: (:func:`on_simplex`, :func:`simplex_array`; the jitted sweeps apply the same test in their
#: compute dtype).
SIMPLEX_TOLERANCE = 1e-6
#: The balance variants (:func:`jaxreasons.balance`): eq. 6 as printed, and without the
#: division by ``||w*||`` (the paper's quoted value).
BALANCE_VARIANTS: tuple[str, ...] = ("formula", "reported")
#: What the simplex rule expects, in every message that refuses a weight.
SIMPLEX_EXPECTED = (
    f"weights on the simplex (finite, >= 0, summing to 1 within {SIMPLEX_TOLERANCE:g})"
)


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


def balance_variant(value: Any, field: str = "balance_variant") -> str:
    """The one check of a balance variant: one of :data:`BALANCE_VARIANTS`."""
    if not isinstance(value, str) or value not in BALANCE_VARIANTS:
        got = plain(value) if isinstance(value, str) else _kind(value)
        raise InputError(field, f"a balance variant (one of {', '.join(BALANCE_VARIANTS)})", got)
    return value


def keys(
    value: Mapping[str, Any], field: str, allowed: Any, required: Any = ()
) -> Mapping[str, Any]:
    """The one allowed-keys rule of every object read from a file or passed as a mapping: an
    unknown key is named (``field.key``) with the allowed ones; a missing required key is named
    too."""
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise InputError(
            f"{field}.{unknown[0]}" if field else unknown[0],
            f"one of the keys {', '.join(sorted(allowed))}",
            "an unknown key",
        )
    missing = [k for k in required if k not in value]
    if missing:
        raise InputError(f"{field}.{missing[0]}" if field else missing[0], "a value", "nothing")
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
    score_shape(arr.shape, field)
    _finite_scores(arr, field)
    if unit_interval:
        bad = (arr < 0) | (arr > 1)
        if bad.any():
            k, i = np.argwhere(bad)[0]
            raise InputError(f"{field}[{k}][{i}]", "a score in [0, 1]", plain(arr[k, i]))
    return arr


def score_array(value: Any, field: str = "agent_scores") -> np.ndarray:
    """The score-matrix rule for arrays passed to the API (NumPy, JAX, lists): real, ``(K, n)``
    with ``K >= 1``, ``n >= 2``, finite; the messages of :func:`score_matrix`. Returned as a
    NumPy array in the dtype it was given in (its :func:`decision dtype
    <jaxreasons.weights._ties.decision_dtype>`)."""
    arr = np.asarray(real_array(value, field, "a (K, n) matrix (rows of equal length)"))
    score_shape(arr.shape, field)
    _finite_scores(arr, field)
    return arr


def score_shape(shape: tuple, field: str = "agent_scores") -> None:
    """The shape rule of a score matrix (also for traced arrays, whose values are unknown)."""
    if len(shape) != 2 or shape[0] < 1 or shape[1] < 2:
        raise InputError(
            field, "a (K, n) matrix with K >= 1 candidates and n >= 2 agents", f"shape {shape}"
        )


def _finite_scores(arr: np.ndarray, field: str) -> None:
    bad = ~np.isfinite(arr.astype(np.float64))
    if bad.any():
        k, i = np.argwhere(bad)[0]
        raise InputError(f"{field}[{k}][{i}]", "a finite score", plain(arr[k, i]))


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


def on_simplex(w: Any) -> np.ndarray:
    """The one simplex rule on the rows of ``w (..., n)`` (NumPy): bool ``(...)``, each row
    finite with every entry ``>= 0`` and a sum (in float64) within :data:`SIMPLEX_TOLERANCE`
    of 1."""
    w = np.asarray(w)
    with np.errstate(invalid="ignore"):
        return (
            np.all(np.isfinite(w), axis=-1)
            & np.all(w >= 0, axis=-1)
            & (np.abs(np.sum(w, axis=-1, dtype=np.float64) - 1.0) <= SIMPLEX_TOLERANCE)
        )


def simplex_array(value: Any, field: str, n: int, *, ndim: tuple[int, ...] = (1, 2)) -> Any:
    """A weight vector ``(n,)`` or weight array ``(W, n)`` (``ndim`` allowed) under the one
    simplex rule; returned as given (an array keeps its dtype and device). A failing row is
    named with its index; one message for every weight array of the package."""
    shape_text = " or ".join("(n,)" if d == 1 else "(W, n)" for d in ndim)
    arr = real_array(value, field, f"{shape_text} weights with n = {n}")
    if arr.ndim not in ndim or arr.shape[-1] != n:
        raise InputError(field, f"{shape_text} weights with n = {n}", f"shape {tuple(arr.shape)}")
    ok = on_simplex(np.asarray(arr))
    if not np.all(ok):
        if arr.ndim == 1:
            raise InputError(field, SIMPLEX_EXPECTED, _row_text(np.asarray(arr)))
        row = int(np.argmin(ok))
        raise InputError(f"{field}[{row}]", SIMPLEX_EXPECTED, _row_text(np.asarray(arr)[row]))
    return arr


def _row_text(row: np.ndarray) -> str:
    total = float(np.sum(row, dtype=np.float64))
    return f"({', '.join(f'{x:.6g}' for x in row.tolist())}), a sum of {total:.9g}"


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
