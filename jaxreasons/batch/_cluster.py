"""Where blocks run: in this process (the default) or on a Dask cluster.

Dask ``distributed`` is the optional extra ``jaxreasons[cluster]``, imported only when a
cluster is asked for: ``workers=N`` starts a ``LocalCluster`` of N single-threaded worker
processes on 127.0.0.1, ``scheduler=ADDRESS`` joins a running cluster (whose workers must
have jaxreasons installed). Blocks are submitted with a bounded number in flight, so the
collection is never all in memory, and results come back as they finish; callers order them.
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from jaxreasons._errors import InputError

CLUSTER_EXTRA = "pip install 'jaxreasons[cluster]'"


def _distributed(option: str):
    try:
        import distributed
    except ImportError:
        raise InputError(
            option,
            f"the cluster extra ({CLUSTER_EXTRA})",
            "the distributed package is not installed",
        ) from None
    return distributed


class InProcess:
    """Runs every block here, one after another."""

    workers = 1

    def map(self, fn: Callable, blocks: Iterable[Any], *args: Any) -> Iterator[Any]:
        for block in blocks:
            yield fn(block, *args)

    def close(self) -> None:
        pass


class DaskRunner:
    """Runs blocks as Dask tasks; at most ``2 x workers`` blocks are in flight."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        option = "--scheduler" if scheduler else "--workers"
        distributed = _distributed(option)
        self._distributed = distributed
        self.cluster = None
        if scheduler:
            try:
                self.client = distributed.Client(scheduler, timeout="30s")
            except (OSError, TimeoutError) as err:
                raise InputError(
                    "--scheduler",
                    "the address of a running Dask scheduler",
                    f"{scheduler!r} ({err})",
                ) from None
        else:
            if workers is None or workers < 1:
                raise InputError("--workers", "an integer >= 1", repr(workers))
            self.cluster = distributed.LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address="127.0.0.1:0",
                scheduler_port=0,
                silence_logs=logging.ERROR,
            )
            self.client = distributed.Client(self.cluster)
        self.workers = max(
            1, len(self.client.scheduler_info().get("workers", {})) or (workers or 1)
        )
        self._cache_setup()

    def _cache_setup(self) -> None:
        """Turn the persistent compilation cache on in every worker: this process's folder
        for a local cluster (one machine, one cache), else each worker's own default;
        off where this process turned it off (``--no-cache``, ``JAXREASONS_CACHE=0``)."""
        from jaxreasons import _compile_cache

        if not _compile_cache.wanted():
            return
        # a joined cluster's workers may be on other machines: each uses its own default
        folder = _compile_cache.enabled_dir() if self.cluster is not None else None
        with contextlib.suppress(Exception):
            self.client.run(_compile_cache.worker_setup, None if folder is None else str(folder))

    def map(self, fn: Callable, blocks: Iterable[Any], *args: Any) -> Iterator[Any]:
        as_completed = self._distributed.as_completed
        pending = as_completed()
        limit = 2 * self.workers
        in_flight = 0
        stream = iter(blocks)
        exhausted = False
        while True:
            while not exhausted and in_flight < limit:
                block = next(stream, None)
                if block is None:
                    exhausted = True
                    break
                with warnings.catch_warnings():
                    # a block is data by nature; Dask's hint to load data in the graph
                    # instead does not apply
                    warnings.filterwarnings("ignore", "Sending large graph", UserWarning)
                    pending.add(self.client.submit(fn, block, *args, pure=False))
                in_flight += 1
            if in_flight == 0:
                return
            future = next(pending)
            in_flight -= 1
            yield future.result()
            future.release()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


def runner(workers: int | None = None, scheduler: str | None = None):
    """In-process without ``workers`` and ``scheduler``; else a :class:`DaskRunner`."""
    if workers is not None and scheduler is not None:
        raise InputError("--workers", "either --workers or --scheduler, not both")
    if workers is None and scheduler is None:
        return InProcess()
    return DaskRunner(workers, scheduler)
