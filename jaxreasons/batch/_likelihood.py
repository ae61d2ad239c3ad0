r"""The pooled logit (noisy-choice) fit of a collection, as map-reduce.

Map 1 (per block, on any worker, resumable like ``batch evaluate``): each scene with an
observed choice is evaluated to its agent-score matrix; every candidate row is kept (the
likelihood needs them all), written to ``DIR/scores.parquet``. Map 2 (per Newton iteration):
the scenes, cut into blocks of ``block_size`` in collection order and held by the workers
(scattered once), each return the log-likelihood, gradient and information of their scenes
at the current $\mathbf u$ (:func:`jaxreasons.inverse._logit.derivatives`). Reduce (here):
the sums, always in block order, drive the damped Newton step of
:func:`jaxreasons.inverse._likelihood.convex_fit`. A block computes the same numbers wherever
it runs and the driver adds them in the same order, so one process and a cluster give the
same fit.

The fit is the conditional logit in $\mathbf u = \beta\mathbf w$ (no balance factor; where
$\hat{\mathbf w}$ is interior the paper's model has the same optimum with
$\beta = \sum_i\hat u_i / B(\hat{\mathbf w})$, reported as ``beta_with_balance``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.batch._cluster import DaskRunner, runner
from jaxreasons.batch._collection import Collection, SceneRecord
from jaxreasons.batch._driver import (
    DEFAULT_BLOCK,
    BatchSummary,
    check_block_size,
    dtype_name,
    options,
    run_to_parts,
)
from jaxreasons.batch._evaluate import Settings
from jaxreasons.batch._parquet import Parts, pyarrow
from jaxreasons.batch._tasks import BlockResult, _evaluated, _use_dtype
from jaxreasons.inverse import _logit
from jaxreasons.io import _atomic


def scores_schema():
    """The columns of ``DIR/scores.parquet``: each observed scene's full score matrix."""
    pa, _ = pyarrow()
    return pa.schema(
        [
            ("index", pa.int64()),
            ("scene", pa.string()),
            ("source", pa.string()),
            ("time", pa.float64()),
            ("num_candidates", pa.int32()),
            ("agent_names", pa.list_(pa.string())),
            ("scores", pa.list_(pa.list_(pa.float64()))),
            ("observed", pa.string()),
            ("observed_index", pa.int32()),
        ]
    )


def score_block(records: list[SceneRecord], settings: Settings, dtype: str) -> BlockResult:
    """Map 1: every observed scene of the block as its full agent-score matrix."""
    import dataclasses

    result = BlockResult()
    settings = dataclasses.replace(settings, radius=False)
    for record, scenario, index, outcome in _evaluated(
        records, _use_dtype(dtype), settings, result
    ):
        if index is None:
            result.unobserved.append(record.name)
            continue
        names = tuple(scenario.candidate_names)
        result.rows.append(
            {
                "index": record.index,
                "scene": record.name,
                "source": record.source,
                "time": record.time,
                "num_candidates": len(names),
                "agent_names": list(scenario.agent_names),
                "scores": outcome.agent_scores.astype(np.float64).tolist(),
                "observed": names[index],
                "observed_index": int(index),
            }
        )
    result.rows.sort(key=lambda row: row["index"])
    result.failed.sort()
    return result


def block_derivatives(design: _logit.Design, u: np.ndarray) -> tuple:
    """Map 2: ``(log-likelihood, gradient, information)`` of one block at ``u``."""
    return _logit.derivatives(design, np.asarray(u, np.float64))


def block_value(design: _logit.Design, u: np.ndarray) -> float:
    """The log-likelihood of one block at ``u`` (the line search's probe)."""
    return _logit.log_likelihood(design, np.asarray(u, np.float64))


class BlockSums:
    """The blocks of a design held in this process or by a cluster's workers, and the
    block-order sums of their derivatives (the reduce)."""

    def __init__(self, designs: Sequence[_logit.Design], pool: Any):
        self.pool = pool
        self.cluster = isinstance(pool, DaskRunner)
        self.calls = 0
        if self.cluster:
            self.handles = pool.client.scatter(list(designs), broadcast=False)
        else:
            self.handles = list(designs)

    def _map(self, fn: Callable, u: np.ndarray) -> list:
        self.calls += 1
        if not self.cluster:
            return [fn(d, u) for d in self.handles]
        client = self.pool.client
        futures = client.map(fn, self.handles, u=np.asarray(u), pure=False)
        return client.gather(futures)

    def derivatives(self, u: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        parts = self._map(block_derivatives, u)
        ll = math.fsum(p[0] for p in parts)
        grad = np.sum([p[1] for p in parts], axis=0)
        info = np.sum([p[2] for p in parts], axis=0)
        return ll, grad, info

    def value(self, u: np.ndarray) -> float:
        return math.fsum(self._map(block_value, u))


@dataclass(frozen=True)
class PooledLikelihood:
    """The answer of :func:`likelihood_collection`.

    - ``weight``, ``beta`` ($\\sum_i \\hat u_i$), ``u``, ``log_likelihood``, ``covariance``
      (of $\\hat{\\mathbf w}$), ``intervals`` (per agent at ``level``), ``region`` (a
      :class:`jaxreasons.inverse.CredibleRegion`), ``beta_se``, ``beta_at_bound``,
      ``beta_with_balance`` (``None`` where a weight is zero).
    - ``scenes``: the pooled scene names (collection order); ``blocks``, ``iterations``,
      ``converged``, ``passes`` (map-2 rounds); ``summary``, ``unobserved``.
    """

    weight: np.ndarray
    beta: float
    u: np.ndarray
    log_likelihood: float
    covariance: np.ndarray
    intervals: np.ndarray
    region: Any
    beta_se: float | None
    beta_at_bound: bool
    beta_with_balance: float | None
    agent_names: tuple[str, ...]
    scenes: tuple[str, ...]
    candidates: int
    blocks: int
    iterations: int
    converged: bool
    passes: int
    level: float
    summary: BatchSummary
    unobserved: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        s = self.summary
        return {
            "scenes": len(self.scenes),
            "candidate_rows": self.candidates,
            "agent_names": list(self.agent_names),
            "weight": self.weight.tolist(),
            "beta": self.beta,
            "beta_se": self.beta_se,
            "beta_at_bound": self.beta_at_bound,
            "beta_with_balance": self.beta_with_balance,
            "u": self.u.tolist(),
            "log_likelihood": self.log_likelihood,
            "covariance": self.covariance.tolist(),
            "level": self.level,
            "intervals": {
                a: [float(lo), float(hi)] for a, (lo, hi) in zip(self.agent_names, self.intervals)
            },
            "region": self.region.to_dict(),
            "blocks": self.blocks,
            "iterations": self.iterations,
            "converged": self.converged,
            "passes": self.passes,
            "collection": {
                "total": s.total,
                "pooled": len(self.scenes),
                "unobserved": list(self.unobserved),
                "failed": [{"scene": n, "error": m} for n, m in s.failed],
            },
        }


def designs_of(rows: list[dict[str, Any]], block_size: int) -> tuple:
    """Rows of ``scores.parquet`` (any order) as ``(designs per block, agents, names)``."""
    if not rows:
        raise InputError(
            "scenes",
            "at least one scene with an observed choice",
            "none (give 'observed' per scene; see docs/batch.md)",
        )
    rows = sorted(rows, key=lambda r: r["index"])
    agents = tuple(rows[0]["agent_names"])
    for r in rows:
        if tuple(r["agent_names"]) != agents:
            raise InputError(
                f"scene {r['scene']}",
                f"the agents {', '.join(agents)} of the first scene",
                ", ".join(r["agent_names"]),
            )
    designs = []
    for start in range(0, len(rows), block_size):
        part = rows[start : start + block_size]
        designs.append(
            _logit.design(
                [np.asarray(r["scores"], np.float64) for r in part],
                [int(r["observed_index"]) for r in part],
            )
        )
    return designs, agents, tuple(r["scene"] for r in rows)


def fit_blocks(
    designs: Sequence[_logit.Design],
    agents: tuple[str, ...],
    pool: Any,
    *,
    level: float = 0.95,
    beta_bounds: tuple[float, float] = (1e-2, 1e4),
) -> tuple:
    """The Newton fit over blocks held by ``pool``: ``(ConvexFit, BlockSums)``."""
    from jaxreasons.inverse._likelihood import beta_limits, convex_fit

    whole = _logit.Design(
        np.concatenate([d.rows for d in designs]),
        np.concatenate([[0], np.cumsum(np.concatenate([d.counts for d in designs]))[:-1]]),
        np.concatenate([d.counts for d in designs]),
        np.concatenate([d.observed for d in designs]),
    )
    _logit.check_identified(whole, agents)
    del whole
    lo, hi = beta_limits(None, beta_bounds)
    sums = BlockSums(designs, pool)
    cf = convex_fit(sums.derivatives, sums.value, len(agents), lo, hi)
    return cf, sums


def likelihood_collection(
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
    level: float = 0.95,
    beta_bounds: tuple[float, float] = (1e-2, 1e4),
) -> PooledLikelihood:
    """The pooled logit fit of every observed choice in the collection ``scenes``.

    Writes into the folder ``out``: ``scores.parquet`` (every observed scene's score matrix,
    the map output; resumable like :func:`jaxreasons.batch.evaluate_collection`) and
    ``likelihood.json`` (:meth:`PooledLikelihood.to_dict`). ``settings`` give $\\Phi$, the
    balance variant and $\\mathbf w^*$ (the latter two only for ``beta_with_balance``);
    ``level`` of the intervals and region. Other arguments as for
    :func:`jaxreasons.batch.inverse_collection`; the same ``workers`` / ``scheduler`` run both
    maps.
    """
    import time

    from jaxreasons.inverse._credible import wald_region
    from jaxreasons.weights._ties import balance_np

    start = time.perf_counter()
    settings = (settings or Settings()).checked()
    dtype = dtype_name(dtype)
    size = check_block_size(block_size)
    level = _logit.check_level(level)
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError(str(folder), "a folder for the likelihood results", "a file")
    collection = Collection(scenes)
    opts = options(settings, dtype)
    opts.pop("weights")
    opts["stability_radius"] = False
    parts = Parts(folder / "scores.parquet", opts)
    schema = scores_schema()
    unobserved: list[str] = []
    pool = runner(workers, scheduler)
    try:
        summary = run_to_parts(
            score_block,
            collection,
            parts,
            schema,
            settings,
            dtype,
            on_block=lambda result: unobserved.extend(result.unobserved),
            block_size=size,
            workers=workers,
            scheduler=scheduler,
            strict=strict,
            on_error=on_error,
            progress=progress,
            pool=pool,
        )
        _, pq = pyarrow()
        rows = pq.read_table(parts.out).to_pylist()
        summary.rows = len(rows)
        designs, agents, names = designs_of(rows, size)
        del rows
        cf, sums = fit_blocks(designs, agents, pool, level=level, beta_bounds=beta_bounds)
    finally:
        pool.close()
    summary.seconds = time.perf_counter() - start
    u = cf.u
    region = wald_region(cf.weight, cf.covariance_w, level, agents)
    star = None if settings.w_star is None else np.asarray(settings.w_star)
    with_b = None
    if np.all(u > 0):
        with_b = float(u.sum() / balance_np(cf.weight, star, settings.balance_variant))
    beta_se = None
    if not (cf.at_upper or cf.at_lower):
        beta_se = math.sqrt(max(float(np.sum(cf.covariance_u)), 0.0))
    result = PooledLikelihood(
        cf.weight,
        float(u.sum()),
        u,
        cf.result.log_likelihood,
        cf.covariance_w,
        region.intervals,
        region,
        beta_se,
        bool(cf.at_upper),
        with_b,
        agents,
        names,
        int(sum(int(d.rows.shape[0]) for d in designs)),
        len(designs),
        cf.result.iterations,
        cf.result.converged,
        sums.calls,
        level,
        summary,
        tuple(unobserved),
    )
    _atomic.write_json(folder / "likelihood.json", result.to_dict(), indent=1)
    return result
