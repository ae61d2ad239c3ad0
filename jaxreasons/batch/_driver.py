"""The batch driver: stream a collection in blocks, run them, write parts, merge, report.

Shared by ``jaxreasons batch evaluate`` and ``jaxreasons batch inverse``: scenes already
done are skipped, unreadable scenes are reported by name (or abort the run under
``strict``), and the blocks run in this process or on a Dask cluster.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.batch._cluster import runner
from jaxreasons.batch._collection import Collection, SceneRecord
from jaxreasons.batch._evaluate import Settings
from jaxreasons.batch._parquet import Parts, evaluate_schema, table
from jaxreasons.batch._tasks import BlockResult, evaluate_block

#: Scenes per block: one task, one part file.
DEFAULT_BLOCK = 256


@dataclass
class BatchSummary:
    """What a batch run did: ``total`` scenes in the collection, ``evaluated`` now,
    ``already`` found done, ``failed`` ``(name, message)`` skipped, ``rows`` in the output."""

    total: int = 0
    evaluated: int = 0
    already: int = 0
    failed: list[tuple[str, str]] = field(default_factory=list)
    rows: int = 0
    seconds: float = 0.0


def dtype_name(dtype: Any) -> str:
    import jax.numpy as jnp

    name = np.dtype(dtype if dtype is not None else jnp.result_type(float)).name
    if name not in ("float32", "float64"):
        raise InputError("dtype", "float32 or float64", repr(name))
    return name


def check_block_size(block_size: Any) -> int:
    return check.integer(block_size, "block_size")


def blocks(
    collection: Collection, skip: set[str], size: int, counter: dict[str, int]
) -> Iterator[list[SceneRecord]]:
    """Blocks of ``size`` records in collection order, without the names in ``skip``."""
    block: list[SceneRecord] = []
    for record in collection:
        if record.error is None and record.name in skip:
            counter["already"] += 1
            continue
        block.append(record)
        if len(block) == size:
            yield block
            block = []
    if block:
        yield block


def run_blocks(
    task: Callable,
    collection: Collection,
    skip: set[str],
    settings: Settings,
    dtype: str,
    *,
    block_size: int,
    workers: int | None,
    scheduler: str | None,
    strict: bool,
    on_result: Callable[[BlockResult], None],
    on_error: Callable[[str, str], None] | None,
    progress: Callable[[int, int | None], None] | None,
    summary: BatchSummary,
    pool: Any = None,
) -> None:
    """Run ``task`` over the blocks; ``on_result`` gets each block's result as it finishes.
    ``pool``: a runner of :mod:`jaxreasons.batch._cluster` to use (and leave open) instead
    of one made from ``workers`` / ``scheduler``."""
    counter = {"already": 0}
    done = 0
    own = pool is None
    pool = runner(workers, scheduler) if own else pool
    if progress is not None:
        progress(len(skip), summary.total)
    try:
        for result in pool.map(
            task, blocks(collection, skip, block_size, counter), settings, dtype
        ):
            on_result(result)
            summary.evaluated += len(result.rows) + len(result.unobserved)
            for _, name, message in result.failed:
                summary.failed.append((name, message))
                if on_error is not None:
                    on_error(name, message)
            if strict and result.failed:
                _, name, message = result.failed[0]
                raise InputError(
                    f"scene {name}", "a valid scene (--strict stops at the first bad one)", message
                )
            done += len(result.rows) + len(result.failed) + len(result.unobserved)
            if progress is not None:
                progress(counter["already"] + done, summary.total)
    finally:
        if own:
            pool.close()
        summary.already = counter["already"]


def run_to_parts(
    block_fn: Callable[..., BlockResult],
    collection: Collection,
    parts: Parts,
    schema: Any,
    settings: Settings,
    dtype: str,
    *,
    on_block: Callable[[BlockResult], None] | None = None,
    **run: Any,
) -> BatchSummary:
    """The one block-and-merge driver: ``block_fn`` over the blocks of ``collection`` that
    ``parts`` does not hold yet, each block's rows written as a part (``on_block`` sees each
    result first), then the parts merged; ``summary.rows`` is the merged row count. ``run``:
    the keyword arguments of :func:`run_blocks` (block size, workers, scheduler, strict,
    on_error, progress)."""
    skip = parts.done()
    summary = BatchSummary(total=len(collection))

    def write(result: BlockResult) -> None:
        if on_block is not None:
            on_block(result)
        if result.rows:
            parts.write(table(result.rows, schema, parts.options))

    run_blocks(block_fn, collection, skip, settings, dtype, on_result=write, summary=summary, **run)
    if parts.files() or not parts.out.exists():
        summary.rows = parts.merge(schema)
    else:
        summary.rows = len(skip)
    return summary


def options(settings: Settings, dtype: str) -> dict[str, Any]:
    """The settings that decide a table's values (stored with it; a resume must match)."""
    return {
        "weights": None if settings.weights is None else list(settings.weights),
        "phi": settings.phi,
        "discount": settings.discount,
        "balance_variant": settings.balance_variant,
        "w_star": None if settings.w_star is None else list(settings.w_star),
        "stability_radius": settings.radius,
        "dtype": dtype,
    }


def evaluate_collection(
    scenes: str | os.PathLike,
    out: str | os.PathLike,
    *,
    settings: Settings | None = None,
    dtype: Any = None,
    strict: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    block_size: int = DEFAULT_BLOCK,
    on_error: Callable[[str, str], None] | None = None,
    progress: Callable[[int, int | None], None] | None = None,
) -> BatchSummary:
    """Evaluate every scene of the collection ``scenes`` into the Parquet table ``out``.

    **Arguments:**

    - ``scenes``: a folder of scene files or a JSON-lines file (see
      :class:`jaxreasons.batch.Collection`).
    - ``out``: the Parquet file; parts of an unfinished run sit in ``OUT.parts/`` and are
      resumed: scenes already written are skipped.
    - ``settings``: the evaluation options (:class:`jaxreasons.batch.Settings`).
    - ``dtype``: float32 or float64 (default JAX's default float).
    - ``strict``: raise on the first bad scene instead of reporting and skipping it.
    - ``workers`` (a local Dask cluster of that many processes) or ``scheduler`` (a Dask
      scheduler address); neither: this process.
    - ``block_size``: scenes per task and part file.
    - ``on_error(name, message)``: called for each skipped scene; ``progress(done, total)``.

    **Returns:** a :class:`BatchSummary`.
    """
    import time

    start = time.perf_counter()
    settings = (settings or Settings()).checked()
    dtype = dtype_name(dtype)
    size = check_block_size(block_size)
    collection = Collection(scenes)
    parts = Parts(out, options(settings, dtype))
    summary = run_to_parts(
        evaluate_block,
        collection,
        parts,
        evaluate_schema(),
        settings,
        dtype,
        block_size=size,
        workers=workers,
        scheduler=scheduler,
        strict=strict,
        on_error=on_error,
        progress=progress,
    )
    summary.seconds = time.perf_counter() - start
    return summary
