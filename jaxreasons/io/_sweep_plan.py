"""Size preflight of a sweep definition: memory and time estimates, checked before a run.

:func:`plan_weights` decides whether a weight map keeps per-point outputs or streams blocks of
:data:`STREAM_BLOCK` points, and refuses sizes estimated beyond :data:`SECONDS_LIMIT` or the
memory limit; :func:`plan_parameters` does the same for a parameter grid. Each refusal is one
:class:`InputError` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.io._sweep_def import SweepDefinition, parameters_section, weights_section

#: Longest estimated run accepted (seconds); the estimates below are for a 2-core CPU.
SECONDS_LIMIT = 2 * 3600
_SWEEP_SECONDS = 2e-7  # per weight point and candidate (streamed sweep_summary)
_ACCEPT_SECONDS = 5e-7  # per acceptability sample and candidate
_KERNEL_SECONDS = 2e-8  # per parameter point, candidate and time step (agent_scores)
_REGION_SECONDS = 2e-3  # per parameter point and 4 candidates (exact regions, n = 3)
#: Weight points per streamed block.
STREAM_BLOCK = 1 << 20


@dataclass(frozen=True)
class WeightsPlan:
    """How a weight map runs: ``streamed`` keeps win counts only (no per-point outputs)."""

    points: int
    streamed: bool
    keep_scores: bool
    point_bytes: int
    seconds: float


def _seconds(value: float) -> str:
    return f"{value:.3g} s" if value < 3600 else f"{value / 3600:.3g} h"


def fits_time(field: str, value: Any, seconds: float, limit: float = SECONDS_LIMIT) -> None:
    """Refuse a size whose estimated run time exceeds ``limit`` seconds."""
    if seconds > limit:
        raise InputError(
            field,
            f"a size that runs within the limit of {_seconds(limit)}",
            f"{check.plain(value)}, estimated {_seconds(seconds)}",
        )


def weight_points(defn: SweepDefinition, n: int) -> int:
    """Number of weight points: ``comb(divisions + n - 1, n - 1)`` or ``samples``."""
    spec = weights_section(defn)
    if spec.divisions is not None:
        return math.comb(spec.divisions + n - 1, n - 1)
    return int(spec.samples or 0)


def plan_weights(
    defn: SweepDefinition, k: int, n: int, itemsize: int, limit: int | None = None
) -> WeightsPlan:
    """Estimate memory and time of a weight map; stream or refuse (one line naming the field).

    Per-point outputs (``sweep.npz`` arrays, ``points.csv``) are kept when they fit in
    :func:`jaxreasons._checks.memory_limit`; otherwise the sweep streams blocks of
    :data:`STREAM_BLOCK` points and keeps win counts only. A run estimated beyond
    :data:`SECONDS_LIMIT` is refused, as are chunk sizes and acceptability samples that do not
    fit in memory or time.
    """
    spec = weights_section(defn)
    limit = check.memory_limit() if limit is None else limit
    field, value = (
        ("weights.divisions", spec.divisions)
        if spec.divisions is not None
        else ("weights.samples", spec.samples)
    )
    points = weight_points(defn, n)
    keep = points * k <= 50_000_000
    point_bytes = 2 * itemsize * (n + 2 + (k + 1) * keep) + 8
    if defn.output.points_csv:
        point_bytes += 2 * 8 * (n + 4 + k) + 16 * (n + 4 + k)
    streamed = points * point_bytes > limit
    seconds = points * max(k, 2) * _SWEEP_SECONDS
    fits_time(field, value, seconds)
    block_bytes = 32 * min(spec.chunk_size, points) * (n + k + 4) * itemsize * 2
    check.fits_memory("weights.chunk_size", spec.chunk_size, block_bytes, limit)
    acc = spec.acceptability_samples
    if acc:
        check.fits_memory(
            "weights.acceptability_samples",
            acc,
            acc * n * itemsize * 4 + min(acc, 16384) * k * k * itemsize * 4,
            limit,
        )
        fits_time("weights.acceptability_samples", acc, acc * max(k, 2) * _ACCEPT_SECONDS)
    return WeightsPlan(points, streamed, keep and not streamed, point_bytes, seconds)


def plan_parameters(
    defn: SweepDefinition, k: int, n: int, steps: int, itemsize: int, limit: int | None = None
) -> None:
    """Refuse a parameter grid whose kernels, regions or tables do not fit memory or time."""
    spec = parameters_section(defn)
    limit = check.memory_limit() if limit is None else limit
    grid = spec.grid_points
    big = max(range(len(spec.axes)), key=lambda i: spec.axes[i].num)
    axis = spec.axes[big]
    field = f"parameters.axis[{big}].{'num' if axis.given is None else 'values'}"
    bytes_needed = grid * (k * steps * 24 * itemsize + k * n * 8 * 4 + 200 * k)
    check.fits_memory(field, axis.num, bytes_needed, limit)
    seconds = grid * k * steps * _KERNEL_SECONDS
    if spec.regions:
        seconds += grid * _REGION_SECONDS * max(k / 4, 1) * (1 if n == 3 else 10)
    fits_time(field, axis.num, seconds)
