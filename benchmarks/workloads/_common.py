"""Records, agreement checks and machine limits shared by every workload.

A workload builds its inputs, checks the baselines against the engine, then times the engine,
the NumPy baseline, the authors' per-point loop and the machine's limit, and returns a
:class:`Section` that :mod:`benchmarks.__main__` renders into RESULTS.md and the scaling plot.

Sizes: ``W`` weight points, ``K`` candidates, ``T`` time steps, ``n`` agents.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._harness import Timing, _median, fmt_ratio, repeat_timer, time_jax

#: The checkout's root (the streaming and cold-start workloads run child processes there).
REPO_ROOT = Path(__file__).resolve().parents[2]

#: The authors' figure for their per-point sweep, as published with their code: 1,326 points
#: in 4.5 s.
AUTHORS_QUOTED_SWEEP_S = 4.5


# ---------------------------------------------------------------------------------------------
# Configuration and result records
# ---------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Config:
    """Sizes and repeat counts of one run (``quick`` for the test suite)."""

    quick: bool
    dtype: str = "float32"
    repeat: int = 10
    budget_s: float = 2.0
    paper_python_points: int = 1326
    dense_sizes: tuple[int, ...] = (10**4, 10**5, 10**6, 10**7)
    dense_python_points: int = 20
    planner_candidates: tuple[int, ...] = (10**2, 10**3, 10**4, 10**5)
    planner_steps: tuple[int, ...] = (50, 100, 500)
    planner_max_cells: int = 10**7
    planner_python_cells: int = 20_000
    planner_target: tuple[int, int] = (10**4, 100)
    agents: tuple[int, ...] = (3, 4, 5, 6, 7, 8, 9, 10)
    agents_points: int = 10**5
    agents_candidates: int = 8
    agents_python_points: int = 2_000
    inverse_ladder: tuple[tuple[int, int], ...] = ((16, 50), (64, 100), (256, 200), (1024, 400))
    inverse_numpy_divisions: tuple[int, ...] = (25, 50, 100, 200, 400, 800, 1600)
    stream_points: int = 10**8
    stream_numpy_blocks: int = 8
    cold_reproduce: bool = True
    cold_floor: bool = True
    paper_builder: bool = True

    @classmethod
    def full(cls, dtype: str = "float32") -> Config:
        return cls(quick=False, dtype=dtype)

    @classmethod
    def small(cls, dtype: str = "float32") -> Config:
        """Tiny sizes so that the whole harness runs in seconds (no meaningful timings)."""
        return cls(
            quick=True,
            dtype=dtype,
            repeat=2,
            budget_s=0.05,
            paper_python_points=40,
            dense_sizes=(10**4,),
            dense_python_points=3,
            planner_candidates=(100,),
            planner_steps=(20,),
            planner_max_cells=10**4,
            planner_python_cells=400,
            planner_target=(100, 20),
            agents=(3, 5),
            agents_points=1000,
            agents_candidates=4,
            agents_python_points=100,
            inverse_ladder=((8, 20),),
            inverse_numpy_divisions=(25,),
            stream_points=10**5,
            stream_numpy_blocks=1,
            cold_reproduce=False,
            cold_floor=False,
            paper_builder=False,
        )

    @property
    def np_dtype(self) -> Any:
        return np.dtype(self.dtype)

    @property
    def atol(self) -> float:
        """Agreement tolerance between engine and baselines on scores in [0, 1]."""
        return 5e-5 if self.dtype == "float32" else 1e-9


@dataclasses.dataclass
class Row:
    """One size of one workload (times in s; ``None`` where not measured)."""

    label: str
    size: float
    jax: Timing
    numpy: Timing | None = None
    python: Timing | None = None
    floor: float | None = None
    bare: Timing | None = None
    extra: dict[str, str] = dataclasses.field(default_factory=dict)
    group: str = ""

    def speedup(self, baseline: Timing | None) -> float | None:
        return None if baseline is None else baseline.steady / self.jax.steady

    @property
    def limit(self) -> float | None:
        """The machine's ceiling for this row: the slower of the bandwidth floor and bare kernel."""
        values = [v for v in (self.floor, self.bare.steady if self.bare else None) if v]
        return max(values) if values else None


@dataclasses.dataclass
class Target:
    """A target of the benchmark plan, its measured value and whether this run met it."""

    goal: str
    measured: str
    met: bool | None
    why: str = ""


@dataclasses.dataclass
class Section:
    key: str
    short: str
    title: str
    what: str
    rows: list[Row] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)
    tables: list[str] = dataclasses.field(default_factory=list)
    targets: list[Target] = dataclasses.field(default_factory=list)
    extra_columns: tuple[str, ...] = ()


def jnp_dtype(config: Config):
    import jax.numpy as jnp

    return jnp.dtype(config.dtype)


def block_until_ready(value: Any) -> Any:
    import jax

    return jax.block_until_ready(value)


def timed_call(call: Callable[[], Any], config: Config, repeat: int | None = None) -> Timing:
    """Time a Python-level engine call (not one jitted function).

    The first call compiles and doubles as the warm-up; compile = first call - steady.
    """
    start = time.perf_counter()
    block_until_ready(call())
    first = time.perf_counter() - start
    steady, median, count = repeat_timer(
        lambda: block_until_ready(call()),
        repeat=repeat or config.repeat,
        warmup=0,
        budget_s=config.budget_s,
    )
    return Timing(steady=steady, median=median, compile=max(first - steady, 0.0), repeat=count)


def timed_rounds(
    calls: dict[str, Callable[[], Any]], config: Config, repeat: int, rounds: int
) -> dict[str, Timing]:
    """:func:`timed_call` for several Python-level calls, interleaved: ``rounds`` rounds of
    ``repeat`` calls of each in turn, every figure the minimum over all its rounds, so that a
    transient on a shared machine (a few hundred ms) cannot set one row's figure alone."""
    first = {}
    for name, call in calls.items():
        start = time.perf_counter()
        block_until_ready(call())
        first[name] = time.perf_counter() - start
    best = {name: math.inf for name in calls}
    medians: dict[str, list[float]] = {name: [] for name in calls}
    counts = dict.fromkeys(calls, 0)
    for _ in range(max(1, rounds)):
        for name, call in calls.items():
            steady, median, count = repeat_timer(
                lambda call=call: block_until_ready(call()),
                repeat=repeat,
                warmup=0,
                budget_s=config.budget_s,
            )
            best[name] = min(best[name], steady)
            medians[name].append(median)
            counts[name] += count
    return {
        name: Timing(
            steady=best[name],
            median=_median(medians[name]),
            compile=max(first[name] - best[name], 0.0),
            repeat=counts[name],
        )
        for name in calls
    }


def assert_close(what: str, engine: Any, baseline: Any, atol: float) -> float:
    engine = np.asarray(engine, dtype=np.float64)
    baseline = np.asarray(baseline, dtype=np.float64)
    if engine.shape != baseline.shape:
        raise AssertionError(
            f"{what}: shapes differ, engine {engine.shape}, baseline {baseline.shape}"
        )
    diff = float(np.max(np.abs(engine - baseline))) if engine.size else 0.0
    if not diff <= atol:
        raise AssertionError(
            f"{what}: baseline disagrees with the engine, max |diff| = {diff:.3g} > {atol:.3g}"
        )
    return diff


def assert_winners(
    what: str,
    engine_winner: Any,
    engine_margin: Any,
    baseline_winner: Any,
    margin_tol: float = 1e-4,
) -> int:
    """Winners must agree wherever the engine's margin is clear of round-off; returns the count."""
    ew = np.asarray(engine_winner)
    em = np.asarray(engine_margin, dtype=np.float64)
    bw = np.asarray(baseline_winner)
    clear = (ew >= 0) & (em > margin_tol)
    bad = int(np.sum(ew[clear] != bw[clear]))
    if bad:
        raise AssertionError(f"{what}: {bad} of {int(clear.sum())} clear winners differ")
    return int(clear.sum())


# ---------------------------------------------------------------------------------------------
# Machine limits for the rows
# ---------------------------------------------------------------------------------------------


def bare_matmul(weights: Any, agent_scores: Any, repeat: int, budget: float) -> Timing:
    """A bare jitted ``(W, n) @ (n, K)``: what merely forming the scores costs."""
    return time_jax(lambda w, s: w @ s.T, weights, agent_scores, repeat=repeat, budget_s=budget)


def bare_exp(count: int, dtype: Any, repeat: int, budget: float) -> Timing:
    """A bare jitted elementwise ``exp`` over ``count`` values, reduced to one per 100."""
    import jax.numpy as jnp

    x = jnp.linspace(-3.0, 0.0, count, dtype=dtype)
    return time_jax(lambda v: jnp.exp(v), x, repeat=repeat, budget_s=budget)


SWEEP_OVERHEAD_WHY = (
    "at small W the engine's fixed per-call cost dominates (host-side validation of S and "
    "the options, block padding and reshapes, output slicing: each a separate dispatch), and "
    "at large W its reductions over the tiny n and K axes (see the sweep profile); a single "
    "jitted kernel with those axes unrolled, called without host round trips, would be at or "
    "under the bare-kernel column"
)


def numpy_target(name: str, rows: list[Row], factor: float = 1.0, why: str = "") -> Target:
    goal = (
        f"{name}: >= NumPy baseline speed at every size"
        if factor == 1.0
        else f"{name}: >= {factor:g}x the NumPy baseline"
    )
    timed = [r for r in rows if r.numpy is not None]
    if not timed:
        return Target(goal, "no size with a comparable NumPy time", None)
    ratios = [r.speedup(r.numpy) for r in timed]
    worst = min(ratios)
    best = max(ratios)
    worst_row = timed[ratios.index(worst)].label
    slow = [r.label for r, q in zip(timed, ratios, strict=True) if q < factor]
    return Target(
        goal,
        f"worst {fmt_ratio(worst)} ({worst_row}), best {fmt_ratio(best)}",
        worst >= factor,
        "" if not slow else f"below at {', '.join(slow)}" + (f": {why}" if why else ""),
    )


def balance_unrolled(w):
    """$B$ of eq. (6), uniform $w^*$, with the agent axis unrolled (no size-n reductions)."""
    import jax.numpy as jnp

    n = w.shape[-1]
    ws = 1.0 / n
    cols = [w[:, i] for i in range(n)]
    sq = sum((c - ws) ** 2 for c in cols)
    smallest = cols[0]
    for c in cols[1:]:
        smallest = jnp.minimum(smallest, c)
    return (1.0 - jnp.sqrt(sq / n) / math.sqrt(n * ws * ws)) * (smallest / ws)


def sweep_unrolled(S, w):
    """What-if sweep kernel: the engine's outputs with the n and K axes unrolled."""
    import jax.numpy as jnp

    K, n = S.shape
    b = balance_unrolled(w)
    cols = [b * sum(w[:, i] * S[k, i] for i in range(n)) for k in range(K)]
    best = cols[0]
    second = jnp.full_like(best, -jnp.inf)
    winner = jnp.zeros(best.shape, jnp.int32)
    for k in range(1, K):
        c = cols[k]
        better = c > best
        second = jnp.where(better, best, jnp.maximum(second, c))
        winner = jnp.where(better, k, winner)
        best = jnp.maximum(best, c)
    return jnp.stack(cols, axis=1), winner, best - second, best, b
