r"""The benchmark workloads: each builds its inputs, checks the baselines against the engine,
then times the engine, the NumPy baseline, the authors' per-point loop and the machine's limit.

Every workload returns a :class:`Section` (rows of timings, notes, targets) that
:mod:`benchmarks.__main__` renders into RESULTS.md and the scaling plot.

Sizes: ``W`` weight points, ``K`` candidates, ``T`` time steps, ``n`` agents.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from . import _baselines as base
from ._harness import (
    Ceilings,
    Timing,
    fmt_bytes,
    fmt_count,
    fmt_ratio,
    fmt_time,
    peak_rss_of,
    repeat_timer,
    run_command,
    time_jax,
    time_python,
)

REPO_ROOT = Path(__file__).resolve().parent.parent

#: The authors' figure for their per-point sweep, as published with their code: 1,326 points in 4.5 s.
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
    inverse_ladder: tuple[tuple[int, int], ...] = ((16, 50), (64, 100), (256, 200),
                                                   (1024, 400))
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
        return cls(quick=True, dtype=dtype, repeat=2, budget_s=0.05, paper_python_points=40,
                   dense_sizes=(10**4,), dense_python_points=3,
                   planner_candidates=(100,), planner_steps=(20,), planner_max_cells=10**4,
                   planner_python_cells=400, planner_target=(100, 20), agents=(3, 5),
                   agents_points=1000, agents_candidates=4, agents_python_points=100,
                   inverse_ladder=((8, 20),), inverse_numpy_divisions=(25,),
                   stream_points=10**5, stream_numpy_blocks=1, cold_reproduce=False,
                   cold_floor=False,
                   paper_builder=False)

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


def _jnp_dtype(config: Config):
    import jax.numpy as jnp

    return jnp.dtype(config.dtype)


def _block(value: Any) -> Any:
    import jax

    return jax.block_until_ready(value)


def _timed_call(call: Callable[[], Any], config: Config, repeat: int | None = None) -> Timing:
    """Time a Python-level engine call (not one jitted function).

    The first call compiles and doubles as the warm-up; compile = first call - steady.
    """
    start = time.perf_counter()
    _block(call())
    first = time.perf_counter() - start
    steady, median, count = repeat_timer(lambda: _block(call()), repeat=repeat or config.repeat,
                                         warmup=0, budget_s=config.budget_s)
    return Timing(steady=steady, median=median, compile=max(first - steady, 0.0), repeat=count)


def _assert_close(what: str, engine: Any, baseline: Any, atol: float) -> float:
    engine = np.asarray(engine, dtype=np.float64)
    baseline = np.asarray(baseline, dtype=np.float64)
    if engine.shape != baseline.shape:
        raise AssertionError(f"{what}: shapes differ, engine {engine.shape}, "
                             f"baseline {baseline.shape}")
    diff = float(np.max(np.abs(engine - baseline))) if engine.size else 0.0
    if not diff <= atol:
        raise AssertionError(f"{what}: baseline disagrees with the engine, max |diff| = "
                             f"{diff:.3g} > {atol:.3g}")
    return diff


def _assert_winners(what: str, engine_winner: Any, engine_margin: Any, baseline_winner: Any,
                    margin_tol: float = 1e-4) -> int:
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
# Scenarios
# ---------------------------------------------------------------------------------------------


_PAPER_CACHE: dict[tuple[str, bool], tuple[Any, str]] = {}


def paper_scenario(config: Config) -> tuple[Any, str]:
    """The paper's four candidates: the overtaking builder's scenario, else the example file.

    ``--quick`` uses the example file (the builder compiles its generators, ~20 s cold).
    Built once per run and dtype.
    """
    key = (config.dtype, config.paper_builder)
    if key in _PAPER_CACHE:
        return _PAPER_CACHE[key]
    from jaxreasons.engine._evaluate import scenario_with_dtype

    scenario = None
    if config.paper_builder:
        try:
            from jaxreasons.scenarios import overtaking  # type: ignore[attr-defined]

            scenario = overtaking("paper").scenario
            source = "`jaxreasons.scenarios.overtaking('paper').scenario`"
        except ImportError:
            source = "`jaxreasons/data/example.json` (the overtaking builder was not importable)"
    else:
        source = "`jaxreasons/data/example.json` (--quick)"
    if scenario is None:
        from jaxreasons.io import load_scenario

        path = REPO_ROOT / "jaxreasons" / "data" / "example.json"
        if not path.exists():
            import jaxreasons

            path = Path(jaxreasons.__file__).parent / "data" / "example.json"
        scenario = load_scenario(path)
    _PAPER_CACHE[key] = (scenario_with_dtype(scenario, _jnp_dtype(config)), source)
    return _PAPER_CACHE[key]


def synthetic_scenario(num_candidates: int, num_steps: int, config: Config, seed: int = 0):
    """``K`` seeded overtaking-like candidates of ``T`` steps behind a 5 km/h cyclist.

    Each candidate drives at 4-9 m/s and swerves by 0-4 m to the left (across the divider at
    y = 0) for 1.5-4 s at a random time, with the heading of its path; the cyclist rides at
    1.39 m/s, 8 m ahead, 2.5 m right of the divider. Counters start at t_elapsed = 6 s,
    t_follow = 4 s (as after a following phase), so both time thresholds are crossed.
    Built with the dataclasses directly (no per-candidate Python checks).
    """
    import jax.numpy as jnp

    from jaxreasons.engine._reasons import PAPER_AGENTS
    from jaxreasons.engine._types import Candidates, Entities, Initial, Params, Road, Scenario

    dtype = _jnp_dtype(config)
    rng = np.random.default_rng(seed)
    dt = 0.1
    t = np.arange(num_steps) * dt
    speed = rng.uniform(4.0, 9.0, size=(num_candidates, 1))
    swerve = rng.uniform(0.0, 4.0, size=(num_candidates, 1))
    onset = rng.uniform(0.5, 0.3 * num_steps * dt + 0.5, size=(num_candidates, 1))
    duration = rng.uniform(1.5, 4.0, size=(num_candidates, 1))
    rise = 1.0 / (1.0 + np.exp(-(t - onset) * 6.0 / duration))
    fall = 1.0 / (1.0 + np.exp((t - onset - duration) * 6.0 / duration))
    x = speed * t
    y = -1.75 + swerve * rise * fall
    heading = np.arctan2(np.gradient(y, dt, axis=1), np.broadcast_to(speed, y.shape))
    cx = 8.0 + 1.39 * t
    cy = np.full(num_steps, -2.5)
    arr = lambda v: jnp.asarray(v, dtype)  # noqa: E731
    end = float(x.max()) + 50.0
    return Scenario(
        dt=arr(dt), road=Road(arr([[-50.0, 0.0], [end, 0.0]]), arr(3.5)),
        candidates=Candidates(arr(x), arr(y), arr(heading), arr(4.5), arr(2.0),
                              tuple(f"c{k}" for k in range(num_candidates))),
        entities=Entities(arr(cx[None]), arr(cy[None]), ("cyclist",)),
        initial=Initial(arr(6.0), arr(4.0)), params=Params.default(dtype),
        weights=arr(np.full(3, 1.0 / 3.0)), cyclist=0, agents=PAPER_AGENTS)


def _subset(scenario: Any, count: int) -> Any:
    """The first ``count`` candidates of a scenario (for the Python baseline's timed subset)."""
    from jaxreasons.engine._types import Candidates

    c = scenario.candidates
    return scenario.replace(candidates=Candidates(c.x[:count], c.y[:count], c.heading[:count],
                                                  c.length, c.width, c.names[:count]))


# ---------------------------------------------------------------------------------------------
# Machine limits for the rows
# ---------------------------------------------------------------------------------------------


def _bare_matmul(weights: Any, agent_scores: Any, repeat: int, budget: float) -> Timing:
    """A bare jitted ``(W, n) @ (n, K)``: what merely forming the scores costs."""
    return time_jax(lambda w, s: w @ s.T, weights, agent_scores, repeat=repeat, budget_s=budget)


def _bare_exp(count: int, dtype: Any, repeat: int, budget: float) -> Timing:
    """A bare jitted elementwise ``exp`` over ``count`` values, reduced to one per 100."""
    import jax.numpy as jnp

    x = jnp.linspace(-3.0, 0.0, count, dtype=dtype)
    return time_jax(lambda v: jnp.exp(v), x, repeat=repeat, budget_s=budget)


# ---------------------------------------------------------------------------------------------
# 1. The paper sweep
# ---------------------------------------------------------------------------------------------


def paper_sweep(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons.engine._evaluate import agent_scores
    from jaxreasons.weights._simplex import simplex_grid
    from jaxreasons.weights._sweep import sweep

    scenario, source = paper_scenario(config)
    dtype = _jnp_dtype(config)
    grid = simplex_grid(3, 50, dtype=dtype)
    W, K, T = grid.shape[0], len(scenario.candidate_names), scenario.num_steps
    section = Section(
        "paper", "paper sweep", "Paper sweep (end to end: reasons + sweep)",
        f"The paper's weight sweep: {K} candidates x {T} steps, the 0.02 simplex grid "
        f"({W:,} points). Engine: `agent_scores` then `sweep` (scores, winner, margin, best, "
        f"B), timed as one call. Scenario: {source}.")

    def engine():
        return sweep(agent_scores(scenario), grid)

    arrays = base.scenario_arrays(scenario)
    grid_np = np.asarray(grid)
    result = engine()
    # Agreement before timing: NumPy (all points), Python (the timed subset of points).
    np_scores, np_winner, _, _ = base.numpy_end_to_end(arrays, grid_np)
    diff_np = _assert_close("paper sweep, NumPy scores", result.scores, np_scores, config.atol)
    _assert_winners("paper sweep, NumPy winners", result.winner, result.margin, np_winner)
    points = min(config.paper_python_points, W)
    scene = base.PythonScene(arrays)
    sub = grid_np.astype(np.float64)[:points].tolist()
    py_scores, py_winner = base.python_sweep(scene, sub)
    diff_py = _assert_close("paper sweep, Python scores", np.asarray(result.scores)[:points],
                            py_scores, config.atol)
    _assert_winners("paper sweep, Python winners", np.asarray(result.winner)[:points],
                    np.asarray(result.margin)[:points], py_winner)

    jax_t = _timed_call(engine, config)
    numpy_t = time_python(lambda: base.numpy_end_to_end(arrays, grid_np), repeat=config.repeat,
                          budget_s=config.budget_s)
    py_t = time_python(lambda: base.python_sweep(scene, sub), repeat=1, warmup=0,
                       scale=W / points)
    scores_t = time_jax(lambda s: agent_scores(s), scenario, repeat=config.repeat,
                        budget_s=config.budget_s)
    result_scores = agent_scores(scenario)
    sweep_t = _timed_call(lambda: sweep(result_scores, grid), config)
    itemsize = np.dtype(config.dtype).itemsize
    moved = (3 * K * T + 2 * T) * itemsize + W * 3 * itemsize + W * (K + 4) * itemsize
    bare = _bare_matmul(grid, result_scores, config.repeat, config.budget_s)
    fused_diff = []
    fused_t = time_jax(
        lambda s, g: _sweep_unrolled(agent_scores(s), g), scenario, grid, repeat=config.repeat,
        budget_s=config.budget_s,
        check=lambda out: fused_diff.append(
            _assert_close("paper sweep, fused what-if scores", result.scores, out[0],
                          config.atol)))
    row = Row(f"K={K}, T={T}, W={W:,}", W, jax_t, numpy_t, py_t, ceilings.move_time(moved), bare,
              {"reasons only": fmt_time(scores_t.steady), "sweep only": fmt_time(sweep_t.steady),
               "what-if: one fused jit": fmt_time(fused_t.steady)})
    section.rows.append(row)
    section.extra_columns = ("reasons only", "sweep only", "what-if: one fused jit")
    quoted = AUTHORS_QUOTED_SWEEP_S / jax_t.steady
    speed = row.speedup(py_t)
    section.notes += [
        f"Agreement checked before timing: NumPy max |diff| {diff_np:.2g} on all points, "
        f"the Python loop {diff_py:.2g} on its {points:,} points; winners identical wherever "
        "the engine's margin exceeds 1e-4.",
        (f"The authors' loop was timed on {points:,} of the {W:,} points and scaled linearly "
         f"to all of them ({py_t.steady / W * 1e3:.3g} ms per point here; the authors report "
         f"~3.4 ms per point, {AUTHORS_QUOTED_SWEEP_S} s in all)." if points < W else
         f"The authors' loop ran on all {W:,} points ({py_t.steady / W * 1e3:.3g} ms per "
         f"point here; the authors report ~3.4 ms per point, {AUTHORS_QUOTED_SWEEP_S} s)."),
        f"Against the authors' own figure of {AUTHORS_QUOTED_SWEEP_S} s the engine is "
        f"{fmt_ratio(quoted)} faster.",
        f"What-if (benchmarks' own, not the engine's API): `agent_scores` and a sweep kernel "
        f"with n and K unrolled in one jitted call take {fmt_time(fused_t.steady)} "
        f"({fmt_ratio(py_t.steady / fused_t.steady)} vs the loop) and agree with `sweep` to "
        f"{fused_diff[0]:.2g}.",
    ]
    section.targets.append(Target(
        "paper sweep >= 1e4x faster than the authors' per-point loop",
        f"{fmt_ratio(speed)} vs the loop measured here, {fmt_ratio(quoted)} vs the authors' "
        f"{AUTHORS_QUOTED_SWEEP_S} s", speed is not None and speed >= 1e4,
        "" if speed and speed >= 1e4 else
        f"fixed per-call cost, not arithmetic: the reasons take {fmt_time(scores_t.steady)}, "
        f"`sweep` {fmt_time(sweep_t.steady)} for 1,326 points while its bare matmul takes "
        f"{fmt_time(bare.steady)}; `sweep` validates its inputs on the host (a device-to-host "
        "copy of S), pads and reshapes blocks and slices its outputs in separate dispatches. "
        f"One fused jitted call takes {fmt_time(fused_t.steady)} "
        f"({fmt_ratio(py_t.steady / fused_t.steady)} vs the loop)"))
    section.targets.append(_numpy_target("paper sweep", [row], why=_SWEEP_OVERHEAD_WHY))
    return section


_SWEEP_OVERHEAD_WHY = (
    "at small W the engine's fixed per-call cost dominates (host-side validation of S and "
    "the options, block padding and reshapes, output slicing: each a separate dispatch), and "
    "at large W its reductions over the tiny n and K axes (see the sweep profile); a single "
    "jitted kernel with those axes unrolled, called without host round trips, would be at or "
    "under the bare-kernel column")


def _numpy_target(name: str, rows: list[Row], factor: float = 1.0, why: str = "") -> Target:
    goal = (f"{name}: >= NumPy baseline speed at every size" if factor == 1.0 else
            f"{name}: >= {factor:g}x the NumPy baseline")
    timed = [r for r in rows if r.numpy is not None]
    if not timed:
        return Target(goal, "no size with a comparable NumPy time", None)
    ratios = [r.speedup(r.numpy) for r in timed]
    worst = min(ratios)
    best = max(ratios)
    worst_row = timed[ratios.index(worst)].label
    slow = [r.label for r, q in zip(timed, ratios, strict=True) if q < factor]
    return Target(goal, f"worst {fmt_ratio(worst)} ({worst_row}), best {fmt_ratio(best)}",
                  worst >= factor,
                  "" if not slow else f"below at {', '.join(slow)}" + (f": {why}" if why else ""))


# ---------------------------------------------------------------------------------------------
# 2. Dense weight maps
# ---------------------------------------------------------------------------------------------


def dense_maps(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons.engine._evaluate import agent_scores
    from jaxreasons.weights._simplex import dirichlet_samples
    from jaxreasons.weights._sweep import sweep

    scenario, source = paper_scenario(config)
    dtype = _jnp_dtype(config)
    S = agent_scores(scenario)
    K = S.shape[0]
    arrays = base.scenario_arrays(scenario)
    scene = base.PythonScene(arrays)
    S_np = np.asarray(S)
    section = Section(
        "dense", "dense map", "Dense weight maps",
        f"`sweep` of the paper's {K} candidates (agent scores fixed, from {source}) at W "
        "uniform Dirichlet weight points: balanced scores (W, K), winner, margin, best and B. "
        "NumPy: `B(w) * (w @ S.T)`, argmax and a partition for the margin. Authors' loop: "
        "re-evaluates every candidate's reasons at each point, as in their code.")
    itemsize = np.dtype(config.dtype).itemsize
    for W in config.dense_sizes:
        w = dirichlet_samples(1, 3, W, dtype=dtype)
        w_np = np.asarray(w)
        result = sweep(S, w)
        np_scores, np_winner, np_margin, _ = base.numpy_sweep(S_np, w_np)
        diff = _assert_close(f"dense map W={W}, NumPy scores", result.scores, np_scores,
                             config.atol)
        _assert_close(f"dense map W={W}, NumPy margins", result.margin, np_margin, config.atol)
        _assert_winners(f"dense map W={W}, NumPy winners", result.winner, result.margin,
                        np_winner)
        points = min(config.dense_python_points, W)
        sub = w_np[:points].astype(np.float64).tolist()
        py_scores, py_winner = base.python_sweep(scene, sub)
        _assert_close(f"dense map W={W}, Python scores", np.asarray(result.scores)[:points],
                      py_scores, config.atol)
        del result, np_scores
        jax_t = _timed_call(lambda w=w: sweep(S, w), config)
        numpy_t = time_python(lambda w_np=w_np: base.numpy_sweep(S_np, w_np),
                              repeat=config.repeat, budget_s=config.budget_s)
        py_t = time_python(lambda sub=sub: base.python_sweep(scene, sub), repeat=1, warmup=0,
                           scale=W / points)
        moved = W * 3 * itemsize + W * (K + 3) * itemsize + W * 4
        bare = _bare_matmul(w, S, config.repeat, config.budget_s)
        light = _timed_call(lambda w=w: sweep(S, w, keep_scores=False), config)
        section.rows.append(Row(f"W={fmt_count(W)}", W, jax_t, numpy_t, py_t,
                                ceilings.move_time(moved), bare,
                                {"keep_scores=False": fmt_time(light.steady),
                                 "write (W,K) only": fmt_time(ceilings.write_time(
                                     W * K * itemsize))}))
        section.notes.append(f"W={fmt_count(W)}: NumPy max |diff| {diff:.2g}; Python loop timed "
                             f"on {points} points and scaled linearly.")
        del w, w_np
    section.extra_columns = ("keep_scores=False", "write (W,K) only")
    table, prof = sweep_profile(config)
    section.tables.append(table)
    million = [r for r in section.rows if r.size == 10**6]
    if million:
        t = million[0].jax.steady
        section.targets.append(Target("a 1e6-point map of 4 candidates < 20 ms",
                                      fmt_time(t), t < 0.020,
                                      "" if t < 0.020 else _sweep_why(million[0], prof)))
    else:
        section.targets.append(Target("a 1e6-point map of 4 candidates < 20 ms",
                                      "not run at this size (--quick)", None))
    section.targets.append(_numpy_target("dense maps", section.rows, why=_SWEEP_OVERHEAD_WHY))
    return section


def _sweep_why(row: Row, prof: dict[str, Timing]) -> str:
    f = lambda key: fmt_time(prof[key].steady) if key in prof else "-"  # noqa: E731
    return (f"the arithmetic is not the limit (bare (W, n) @ (n, K): "
            f"{fmt_time(row.bare.steady if row.bare else None)}, bandwidth floor "
            f"{fmt_time(row.floor)}); the sweep profile shows the kernel's reductions over tiny "
            f"axes are slow on XLA:CPU: the sum over n in the sweep's form {f('sum')} (unrolled: "
            f"{f('sum_unrolled')}), `balance` {f('balance')} (unrolled: "
            f"{f('balance_unrolled')}), `top_k` over K = 4 {f('top_k')}. The same outputs from "
            f"one jitted kernel with n and K unrolled take {f('what_if')} at 1e6 points, which "
            "would meet the target; the rest is the sweep's host-side block loop and "
            "concatenation")


def _balance_unrolled(w):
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


def _sweep_unrolled(S, w):
    """What-if sweep kernel: the engine's outputs with the n and K axes unrolled."""
    import jax.numpy as jnp

    K, n = S.shape
    b = _balance_unrolled(w)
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


def sweep_profile(config: Config) -> tuple[str, dict[str, Timing]]:
    """Where a 1e6-point sweep spends its time: pieces of the kernel, jitted separately.

    Returns the Markdown table and the timings by short key (``matmul``, ``sum``,
    ``balance``, ``top_k``, ``what_if``, ``sweep``).
    """
    import jax
    import jax.numpy as jnp

    from jaxreasons.engine._aggregate import balance
    from jaxreasons.weights._simplex import dirichlet_samples
    from jaxreasons.weights._sweep import sweep

    W = 10**6 if not config.quick else 10**4
    dtype = _jnp_dtype(config)
    rng = np.random.default_rng(0)
    S = jnp.asarray(rng.uniform(size=(4, 3)), dtype)
    w = dirichlet_samples(2, 3, W, dtype=dtype)
    rows = []
    timings: dict[str, Timing] = {}

    def add(key: str, name: str, fn: Callable[..., Any], *args: Any) -> None:
        t = time_jax(fn, *args, repeat=config.repeat, budget_s=config.budget_s)
        rows.append([name, fmt_time(t.steady), fmt_time(t.compile)])
        timings[key] = t

    add("matmul", "`w @ S.T` (matmul)", lambda w, s: w @ s.T, w, S)
    add("sum", "`sum(w[:, None, :] * S[None], -1)` (the sweep's form)",
        lambda w, s: jnp.sum(w[:, None, :] * s[None, :, :], axis=-1), w, S)
    add("sum_unrolled", "the same sum written as `w[:, 0:1] * S[:, 0] + ...` (unrolled over n)",
        lambda w, s: sum(w[:, i:i + 1] * s[:, i] for i in range(s.shape[1])), w, S)
    add("balance", "`balance(w)`", lambda w: balance(w), w)
    add("balance_unrolled", "`balance(w)` written with the n columns unrolled",
        _balance_unrolled, w)
    add("top_k", "`lax.top_k(scores, 2)`", lambda x: jax.lax.top_k(x, 2)[0], w @ S.T)
    add("argmax", "`argmax(scores, -1)`", lambda x: jnp.argmax(x, axis=-1), w @ S.T)
    add("what_if", "what-if: scores, winner, margin, best, B with n and K unrolled "
        "(benchmarks' own kernel, one jit)", _sweep_unrolled, S, w)
    t = _timed_call(lambda: sweep(S, w), config)
    rows.append(["`sweep(S, w)` (whole call)", fmt_time(t.steady), fmt_time(t.compile)])
    timings["sweep"] = t
    engine = sweep(S, w)
    scores, _, margin, best, b = jax.jit(_sweep_unrolled)(S, w)
    diff = max(_assert_close("what-if sweep scores", engine.scores, scores, config.atol),
               _assert_close("what-if sweep margins", engine.margin, margin, config.atol),
               _assert_close("what-if sweep balance", engine.balance, b, config.atol))
    from ._harness import markdown_table

    return (f"Sweep profile at W = {fmt_count(W)}, K = 4, n = 3 (each piece jitted alone; the "
            f"what-if kernel agrees with `sweep` to {diff:.2g}):\n\n"
            + markdown_table(["piece", "steady", "compile"], rows)), timings


# ---------------------------------------------------------------------------------------------
# 3. Planner scale: the reason kernels
# ---------------------------------------------------------------------------------------------


def planner_scale(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons.engine._evaluate import agent_scores

    section = Section(
        "planner", "reason kernels", "Planner scale: the reason kernels",
        "`agent_scores` (geometry d_veh and d_vc, all three reasons with their counters, "
        "uniform mean; (K, 3) out) on K synthetic overtaking candidates of T steps "
        "(`synthetic_scenario`). NumPy: geometry vectorised over (K, T), a loop over T for "
        "the counters. Authors' loop: per candidate and step in Python, timed on a subset of "
        "candidates and scaled linearly to K.")
    itemsize = np.dtype(config.dtype).itemsize
    skipped = []
    for T in config.planner_steps:
        for K in config.planner_candidates:
            if K * T > config.planner_max_cells:
                skipped.append(f"K={fmt_count(K)} x T={T}")
                continue
            scenario = synthetic_scenario(K, T, config)
            arrays = base.scenario_arrays(scenario)
            numpy_values = base.numpy_agent_scores(arrays, config.np_dtype)
            count = max(1, min(K, config.planner_python_cells // T))
            scene = base.PythonScene(base.scenario_arrays(_subset(scenario, count)))
            py_values = [base.python_candidate_values(scene, k) for k in range(count)]
            diffs = []

            def check(engine, numpy_values=numpy_values, py_values=py_values, count=count,
                      K=K, T=T):
                diffs.append(_assert_close(f"planner K={K} T={T}, NumPy", engine,
                                           numpy_values, config.atol))
                _assert_close(f"planner K={K} T={T}, Python", np.asarray(engine)[:count],
                              py_values, config.atol)

            jax_t = time_jax(lambda s: agent_scores(s), scenario, repeat=config.repeat,
                             budget_s=config.budget_s, check=check)
            diff = diffs[0]
            numpy_t = time_python(lambda: base.numpy_agent_scores(arrays, config.np_dtype),
                                  repeat=config.repeat, budget_s=config.budget_s)
            py_t = time_python(
                lambda: [base.python_candidate_values(scene, k) for k in range(count)],
                repeat=1, warmup=0, scale=K / count)
            moved = 3 * K * T * itemsize + 2 * T * itemsize + 3 * K * itemsize
            bare = _bare_exp(3 * K * T, _jnp_dtype(config), config.repeat, config.budget_s)
            section.rows.append(Row(f"K={fmt_count(K)}, T={T}", K * T, jax_t, numpy_t, py_t,
                                    ceilings.move_time(moved), bare,
                                    {"steps/s (engine)": f"{K * T / jax_t.steady:.3g}",
                                     "NumPy max diff": f"{diff:.1g}"}, group=f"T={T}"))
            del scenario, arrays
    section.extra_columns = ("steps/s (engine)", "NumPy max diff")
    if skipped:
        section.notes.append(
            "Not run (over the cap of K x T <= " f"{fmt_count(config.planner_max_cells)} "
            "candidate-steps, to stay within memory and the run's time budget): "
            + ", ".join(skipped) + ".")
    section.notes.append("Bare kernel: a jitted `exp` over 3 K T values (one per reason and "
                         "step), the compute floor of three exponentials per step.")
    K, T = config.planner_target
    hit = [r for r in section.rows if r.label == f"K={fmt_count(K)}, T={T}"]
    goal = f"{fmt_count(K)} candidates x {T} steps through all three reasons < 10 ms"
    table, prof = kernel_profile(config, ceilings, hit[0].jax if hit else None)
    section.tables.append(table)
    if hit and not config.quick:
        t = hit[0].jax.steady
        f = lambda key: fmt_time(prof[key].steady) if key in prof else "-"  # noqa: E731
        reasons = sum(v.steady for k, v in prof.items() if k.startswith("reason:"))
        why = (f"the geometry dominates: jitted alone, the engine's input builder (d_veh, "
               f"d_vc and the stacked step inputs) takes {f('inputs')}, about the whole "
               f"call, with d_veh {f('d_veh')} and d_vc {f('d_vc')} (d_vc written in "
               f"components: {f('d_vc_what_if')}); the three reason kernels from precomputed "
               f"inputs take {fmt_time(reasons)} together, and the bare floor of 3 exp per "
               f"step is {fmt_time(3 * K * T / ceilings.exp_rate)}. Writing the geometry in "
               "components (no stacked (..., 2) axes, no (T, K, 3) ego stack when no reason "
               "reads it) would bring the call to about the reasons' time plus d_veh")
        section.targets.append(Target(goal, fmt_time(t), t < 0.010, "" if t < 0.010 else why))
    else:
        section.targets.append(Target(goal, "not run at this size (--quick)", None))
    section.targets.append(_numpy_target(
        "reason kernels at planner scale", section.rows, 3.0,
        why="the largest sizes fall out of cache: the engine materialises the time-major "
            "copies and stacked step inputs of (T, K) arrays before the scans (see the kernel "
            "profile), so its memory traffic grows faster than NumPy's per-step loop"))
    return section


def kernel_profile(config: Config, ceilings: Ceilings,
                   whole: Timing | None = None) -> tuple[str, dict[str, Timing]]:
    """Where the planner-scale target spends its time: geometry, each reason, the whole call.

    ``whole`` is the row's own timing of ``agent_scores`` at this size, if there is one.
    The pieces follow the engine's own layout: its time-major input builder and per-reason
    kernel (``_time_major_inputs``, ``run_reason_on_candidates``). ``--quick`` profiles one
    reason only.
    """
    import jax
    import jax.numpy as jnp

    import jaxreasons.engine._evaluate as ev
    import jaxreasons.engine._reasons as rs
    from jaxreasons.engine._geometry import distance, lane_margin

    from ._harness import markdown_table

    K, T = config.planner_target
    scenario = synthetic_scenario(K, T, config)
    c, e = scenario.candidates, scenario.entities
    build = ev._time_major_inputs
    run_one = rs.run_reason_on_candidates
    x, y, h = c.x, c.y, c.heading
    cx, cy = e.x[scenario.cyclist][None, :], e.y[scenario.cyclist][None, :]
    layout = "(K, T)"
    rows = []
    timings: dict[str, Timing] = {}

    def add(key: str, name: str, fn: Callable[..., Any], *args: Any) -> Timing:
        t = time_jax(fn, *args, repeat=config.repeat, budget_s=config.budget_s)
        rows.append([name, fmt_time(t.steady), fmt_time(t.compile)])
        timings[key] = t
        return t

    if whole is not None:
        rows.append(["`agent_scores` (whole call, from the table above)",
                     fmt_time(whole.steady), fmt_time(whole.compile)])
    else:
        add("whole", "`agent_scores` (whole call)", lambda s: ev.agent_scores(s), scenario)
    if not config.quick:
        add("per_step", "`per_step_values` (K, 3, T) out", lambda s: ev.per_step_values(s),
            scenario)
    add("inputs", f"`{build.__name__}` (geometry d_veh, d_vc and the stacked step inputs)",
        build, scenario)
    add("d_veh", f"`lane_margin` (d_veh alone, {layout})", lane_margin, x, y, h, c.length,
        c.width, scenario.road.divider)
    engine_vc = add("d_vc", f"`distance` (d_vc alone, {layout})", distance, x, y, cx, cy)

    def vc_components(x, y, cx, cy):
        dx, dy = x - cx, y - cy
        return jnp.sqrt(dx * dx + dy * dy)

    what_if = add("d_vc_what_if",
                  "what-if: d_vc as `sqrt(dx*dx + dy*dy)` in components (no size-2 axis)",
                  vc_components, x, y, cx, cy)
    diff = _assert_close("what-if d_vc", distance(x, y, cx, cy), vc_components(x, y, cx, cy),
                         config.atol)
    inputs = jax.jit(build)(scenario)
    ctx = ev._context(scenario, None, None)
    for agent in rs.PAPER_AGENTS if not config.quick else rs.PAPER_AGENTS[2:]:
        reason = agent.reasons[0]
        add(f"reason:{reason.name}", f"reason `{reason.name}` from precomputed inputs"
            + (" (lax.scan over T)" if reason.init is not None else ""),
            lambda inputs, ctx, r=reason: run_one(r, inputs, ctx), inputs, ctx)
    itemsize = np.dtype(config.dtype).itemsize
    rows.append(["bandwidth floor: read x, y, heading once",
                 fmt_time(ceilings.move_time(3 * K * T * itemsize)), "-"])
    rows.append(["bare kernel: one `exp` per reason and step",
                 fmt_time(3 * K * T / ceilings.exp_rate), "-"])
    saving = engine_vc.steady - what_if.steady
    return (f"Kernel profile at K = {fmt_count(K)}, T = {T} ({config.dtype}, each piece jitted "
            f"alone; the what-if d_vc agrees with the engine's to {diff:.2g} m and would save "
            f"about {fmt_time(max(saving, 0.0))} of d_vc time):\n\n"
            + markdown_table(["piece", "steady", "compile"], rows)), timings


# ---------------------------------------------------------------------------------------------
# 4. Number of agents
# ---------------------------------------------------------------------------------------------


def agents_scaling(config: Config, ceilings: Ceilings) -> Section:
    import jax.numpy as jnp

    from jaxreasons.weights._simplex import dirichlet_samples
    from jaxreasons.weights._sweep import sweep

    dtype = _jnp_dtype(config)
    K, W = config.agents_candidates, config.agents_points
    section = Section(
        "agents", "agents", "Number of agents n = 3..10 on the sweep",
        f"`sweep` of a seeded random (K = {K}, n) agent-score matrix at W = {fmt_count(W)} "
        "uniform Dirichlet points in n dimensions. The authors' loop here is the per-point "
        "loop over the given matrix (no reasons to re-evaluate for synthetic agents), which "
        "flatters it.")
    itemsize = np.dtype(config.dtype).itemsize
    rng = np.random.default_rng(3)
    for n in config.agents:
        S_np = rng.uniform(0.2, 1.0, size=(K, n)).astype(config.np_dtype)
        S = jnp.asarray(S_np)
        w = dirichlet_samples(4, n, W, dtype=dtype)
        w_np = np.asarray(w)
        result = sweep(S, w)
        np_scores, np_winner, _, _ = base.numpy_sweep(S_np, w_np)
        _assert_close(f"agents n={n}, NumPy scores", result.scores, np_scores, config.atol)
        _assert_winners(f"agents n={n}, NumPy winners", result.winner, result.margin, np_winner)
        points = min(W, config.agents_python_points)
        sub = w_np[:points].astype(np.float64).tolist()
        S_list = S_np.astype(np.float64).tolist()
        py_scores, _ = base.python_sweep_matrix(S_list, sub)
        _assert_close(f"agents n={n}, Python scores", np.asarray(result.scores)[:points],
                      py_scores, config.atol)
        jax_t = _timed_call(lambda S=S, w=w: sweep(S, w), config)
        numpy_t = time_python(lambda S_np=S_np, w_np=w_np: base.numpy_sweep(S_np, w_np),
                              repeat=config.repeat, budget_s=config.budget_s)
        py_t = time_python(lambda S_list=S_list, sub=sub: base.python_sweep_matrix(S_list, sub),
                           repeat=1, warmup=0, scale=W / points)
        moved = W * n * itemsize + W * (K + 3) * itemsize + W * 4
        bare = _bare_matmul(w, S, config.repeat, config.budget_s)
        section.rows.append(Row(f"n={n}", n, jax_t, numpy_t, py_t, ceilings.move_time(moved),
                                bare))
    section.targets.append(_numpy_target("agents n = 3..10", section.rows,
                                         why=_SWEEP_OVERHEAD_WHY))
    return section


# ---------------------------------------------------------------------------------------------
# 5. Inverse queries
# ---------------------------------------------------------------------------------------------


def _lattice64(divisions: int) -> np.ndarray:
    """The 3-agent simplex lattice in float64 NumPy (exact k / N), whatever JAX's x64 setting."""
    from jaxreasons.weights._simplex import grid_size, simplex_grid_blocks

    size = grid_size(3, divisions)
    return next(simplex_grid_blocks(3, divisions, block_size=size, dtype=np.float64))


def inverse_queries(config: Config, ceilings: Ceilings) -> Section:
    section = Section(
        "inverse", "inverse", "Inverse queries: time to a region at IoU >= 0.98",
        "`consistent_region(S, observed)` for each candidate of the paper scenario that wins "
        "somewhere (n = 3, no threshold, so the exact region is a convex polytope): the "
        "gradient search's region (convex hull of its verified points) against the exact "
        "polytope, by IoU. The ladder raises (Dirichlet starts, Adam steps; the default "
        "30-division lattice of extra starts is kept) until IoU >= 0.98; the time is that of "
        "the first rung reaching it. NumPy baseline: classify a simplex lattice with the "
        "vectorised sweep and take the convex hull of the winning points, on finer lattices "
        "until IoU >= 0.98. Authors' loop: their 0.02-grid per-point sweep and its winning "
        "points' hull. *exact* is the engine's own exact polytope (`Problem.exact_polytope`), "
        "the oracle.")
    if importlib.util.find_spec("jaxreasons.inverse._inverse") is None:
        section.notes.append("Not run: `jaxreasons.inverse._inverse` does not exist in this checkout.")
        section.targets.append(Target("inverse: >= NumPy baseline speed", "module missing",
                                      None))
        return section

    from jaxreasons.engine._evaluate import agent_scores
    from jaxreasons.inverse import _geometry as geo
    from jaxreasons.inverse._inverse import consistent_region

    from ._harness import markdown_table

    scenario, _ = paper_scenario(config)
    S = np.asarray(agent_scores(scenario), dtype=np.float64)
    K = S.shape[0]
    scene = base.PythonScene(base.scenario_arrays(scenario))
    inverse_dtype = config.dtype
    # The authors' loop, once: its time on a subset of the 0.02 grid, scaled to the grid.
    grid = _lattice64(50)
    points = min(config.paper_python_points, len(grid))
    start = time.perf_counter()
    _, py_winner = base.python_sweep(scene, grid[:points].tolist())
    py_time = (time.perf_counter() - start) * len(grid) / points
    _, grid_winner, grid_margin, _ = base.numpy_sweep(S, grid)
    _assert_winners("inverse, loop vs NumPy winners on the 0.02 grid", grid_winner[:points],
                    grid_margin[:points], py_winner)
    py_t = Timing(py_time, py_time, None, 1, None if points == len(grid) else points / len(grid))
    rows_table = []
    repeat = min(config.repeat, 3)
    for observed in range(K):
        name = scenario.candidate_names[observed]
        first_starts, first_steps = config.inverse_ladder[0]
        probe = consistent_region(S, observed, num_starts=first_starts, steps=first_steps,
                                  resolution=20, dtype=inverse_dtype)
        exact = probe.exact_vertices
        if exact is None or not probe.exact_area:
            rows_table.append([name, "never wins (empty exact region)", "-", "-", "-", "-"])
            continue
        exact_t = time_python(lambda p=probe.problem: p.exact_polytope(), repeat=repeat,
                              budget_s=config.budget_s)
        # Engine ladder.
        reached = None
        ladder: list[tuple[int, int, float, Timing]] = []
        for starts, steps in config.inverse_ladder:
            def call(starts=starts, steps=steps, observed=observed):
                return consistent_region(S, observed, num_starts=starts, steps=steps,
                                         resolution=20, dtype=inverse_dtype)

            t0 = time.perf_counter()
            out = call()
            first = time.perf_counter() - t0
            steady, median, count = repeat_timer(call, repeat=repeat, warmup=0,
                                                 budget_s=config.budget_s)
            iou = out.iou if out.iou is not None else 0.0
            ladder.append((starts, steps, iou,
                           Timing(steady, median, max(first - steady, 0.0), count)))
            if iou >= 0.98:
                reached = ladder[-1]
                break
        engine = reached or ladder[-1]
        # NumPy lattice baseline.
        np_result = None
        for divisions in config.inverse_numpy_divisions:
            lattice = _lattice64(divisions)

            def numpy_region(lattice=lattice, observed=observed):
                _, winner, margin, _ = base.numpy_sweep(S, lattice)
                inside = lattice[(winner == observed) & (margin > 0)]
                return geo.convex_hull3(inside) if len(inside) >= 3 else np.zeros((0, 3))

            hull = numpy_region()
            iou = geo.polygon_iou3(hull, exact) if len(hull) else 0.0
            t = time_python(numpy_region, repeat=repeat, budget_s=config.budget_s)
            np_result = (divisions, iou, t)
            if iou >= 0.98:
                break
        inside = grid[(grid_winner == observed) & (grid_margin > 0)]
        py_iou = geo.polygon_iou3(geo.convex_hull3(inside), exact) if len(inside) >= 3 else 0.0
        rows_table.append([
            name, f"{probe.exact_area:.4f}",
            f"{engine[2]:.4f} ({engine[0]} starts x {engine[1]} steps): "
            + fmt_time(engine[3].steady) + ("" if reached else ", IoU 0.98 not reached"),
            f"{np_result[1]:.4f} (lattice {np_result[0]}): {fmt_time(np_result[2].steady)}"
            + ("" if np_result[1] >= 0.98 else ", IoU 0.98 not reached"),
            f"{py_iou:.4f}: {fmt_time(py_time)}", fmt_time(exact_t.steady)])
        numpy_reached = np_result[1] >= 0.98
        section.rows.append(Row(
            f"{name} region", observed, engine[3], np_result[2] if numpy_reached else None,
            py_t, None, exact_t,
            {"engine IoU": f"{engine[2]:.4f}" + ("" if reached else " (< 0.98)"),
             "NumPy IoU": f"{np_result[1]:.4f} at lattice {np_result[0]}"
             + ("" if numpy_reached else f" (< 0.98; {fmt_time(np_result[2].steady)})"),
             "loop IoU": f"{py_iou:.4f}"}))
    section.extra_columns = ("engine IoU", "NumPy IoU", "loop IoU")
    section.tables.append(markdown_table(
        ["observed", "exact area (fraction of simplex)", "engine IoU (settings): time",
         "NumPy lattice IoU: time", "authors' 0.02 grid IoU: time", "exact polytope"],
        rows_table))
    section.notes += [
        "The engine's `consistent_region` also classifies a raster (resolution 20 here, the "
        "smallest useful; the default is 200) and computes the exact polytope; both are in "
        "its time. For n = 3 and scores linear in w the lattice hull and the exact polytope "
        "are the strongest competitors; the gradient search is built for thresholds, several "
        "scenes and n > 3, where neither shortcut exists. "
        + (f"The authors' loop time is for {points:,} of the 1,326 grid points, scaled "
           "linearly; " if points < len(grid) else "The authors' loop ran on all 1,326 grid "
           "points; ") + "its winners are checked against the NumPy sweep's.",
        "Here the *bare kernel* column is the exact polytope's time (the oracle, possible "
        "only for n = 3 without thresholds), and *NumPy* is left empty where its lattice "
        "ladder never reached IoU 0.98 (its best IoU and time are in the NumPy IoU column)."]
    compared = [r for r in section.rows if r.numpy is not None]
    target = _numpy_target(
        "inverse queries (time to IoU >= 0.98)", compared,
        why="for a large region a coarse NumPy lattice hull reaches IoU 0.98 in tens of "
            "milliseconds, while `consistent_region` pays a fixed cost per query (the compiled "
            "Adam search over its starts, host-side verification, a raster classification and "
            "the exact polytope); for the small regions the lattice needs 1600+ divisions and "
            "still misses 0.98. Without a threshold the exact polytope alone answers the "
            "query in under a millisecond here (the bare-kernel column); routing such queries "
            "to it and keeping the search for thresholds and several scenes would beat both")
    if len(compared) < len(section.rows):
        target.measured += (f"; NumPy's lattice never reached IoU 0.98 for "
                            f"{len(section.rows) - len(compared)} of {len(section.rows)} regions")
    section.targets.append(target)
    return section


# ---------------------------------------------------------------------------------------------
# 6. Streaming W = 1e8: peak memory
# ---------------------------------------------------------------------------------------------


def _grid_divisions(points: int) -> int:
    """Smallest N whose 3-agent lattice has at least ``points`` points."""
    N = int(math.sqrt(2 * points)) - 2
    while (N + 1) * (N + 2) // 2 < points:
        N += 1
    return N


def streaming(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons.engine._evaluate import agent_scores

    scenario, _ = paper_scenario(config)
    S = np.asarray(agent_scores(scenario)).astype(np.float64)
    N = _grid_divisions(config.stream_points)
    W = (N + 1) * (N + 2) // 2
    block = 1 << 20
    section = Section(
        "stream", "streamed 1e8", "Streaming W = 1e8: peak memory",
        f"`sweep_summary` (win counts) over the {W:,}-point lattice (`simplex_grid_blocks(3, "
        f"{N})`, blocks of {block:,} rows) of the paper's 4 candidates, in a fresh process; "
        "the peak RSS is that process's own high-water mark. The NumPy baseline generates the "
        "same lattice blocks in NumPy and streams them through the vectorised sweep and "
        f"`bincount`, in its own process (first {config.stream_numpy_blocks} block(s), time "
        "scaled linearly to all). Peak RSS is read by each child as `VmHWM` from "
        "`/proc/self/status`, not `getrusage`'s `ru_maxrss`: Linux carries `ru_maxrss` over "
        "from the parent across fork and exec, so a child of the (large) harness process "
        "would report the harness's own size.")
    setup = (
        "import time, numpy as np\n"
        + ("import jax; jax.config.update('jax_enable_x64', True)\n"
           if config.dtype == "float64" else "")
        + f"S = np.array({S.tolist()!r})\n")
    engine_code = setup + (
        "import jax, jax.numpy as jnp\n"
        "from jaxreasons.weights._sweep import sweep_summary\n"
        "from jaxreasons.weights._simplex import simplex_grid, simplex_grid_blocks\n"
        f"S = jnp.asarray(S, '{config.dtype}')\n"
        f"sweep_summary(S, iter([simplex_grid(3, 10, dtype='{config.dtype}')]))\n"
        "print('FLOOR_KIB', _peak_kib())\n"
        f"blocks = simplex_grid_blocks(3, {N}, block_size={block}, dtype=np.{config.dtype})\n"
        "t0 = time.perf_counter()\n"
        "summary = sweep_summary(S, blocks)\n"
        "print('RESULT', time.perf_counter() - t0, summary.total, "
        "' '.join(map(str, summary.counts.tolist())), summary.ties)\n")
    numpy_code = setup + (
        "import itertools, sys\n"
        f"sys.path.insert(0, {str(REPO_ROOT)!r})\n"
        "from benchmarks._baselines import numpy_lattice_blocks, numpy_stream_counts\n"
        f"S = S.astype('{config.dtype}')\n"
        f"blocks = itertools.islice(numpy_lattice_blocks({N}, {block}, "
        f"np.{config.dtype}), {config.stream_numpy_blocks})\n"
        "t0 = time.perf_counter()\n"
        "counts, total = numpy_stream_counts(S, blocks)\n"
        "print('RESULT', time.perf_counter() - t0, total, "
        "' '.join(map(str, counts.tolist())))\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    peak, wall, out = peak_rss_of(engine_code, cwd=str(REPO_ROOT), env=env)
    lines = out.splitlines()
    floor_peak = 1024.0 * int([x for x in lines if x.startswith("FLOOR_KIB")][0].split()[1])
    fields = [x for x in lines if x.startswith("RESULT")][0].split()
    engine_s, total = float(fields[1]), int(fields[2])
    counts = np.array(fields[3:3 + S.shape[0]], dtype=np.int64)
    ties = int(fields[3 + S.shape[0]])
    if total != W:
        raise AssertionError(f"streamed sweep counted {total} points, expected {W}")
    np_peak, _, np_out = peak_rss_of(numpy_code, cwd=str(REPO_ROOT), env=env)
    np_fields = [x for x in np_out.splitlines() if x.startswith("RESULT")][0].split()
    np_s, np_total = float(np_fields[1]), int(np_fields[2])
    np_counts = np.array(np_fields[3:3 + S.shape[0]], dtype=np.int64)
    np_scaled = np_s * W / np_total
    # Agreement: the engine's counts on the same first blocks against the NumPy process's.
    from jaxreasons.weights._simplex import simplex_grid_blocks
    from jaxreasons.weights._sweep import sweep_summary

    first = list(itertools.islice(simplex_grid_blocks(3, N, block_size=block,
                                                      dtype=config.np_dtype),
                                  config.stream_numpy_blocks))
    mine = list(itertools.islice(base.numpy_lattice_blocks(N, block, config.np_dtype),
                                 config.stream_numpy_blocks))
    for a, b in zip(first, mine, strict=True):
        _assert_close("streamed lattice blocks", a, b, 0.0)
    check = sweep_summary(S.astype(config.np_dtype), iter(first))
    off = int(np.abs(check.counts - np_counts).sum()) - check.ties
    if off > max(10, np_total * 1e-5):
        raise AssertionError(f"streamed counts differ: engine {check.counts.tolist()} "
                             f"(+{check.ties} ties) vs NumPy {np_counts.tolist()}")
    itemsize = np.dtype(config.dtype).itemsize
    moved = W * 3 * (8 + itemsize)  # lattice generated in float64/int64, cast, read by the kernel
    section.rows.append(Row(
        f"W={W:,}", W, Timing(engine_s, engine_s, None, 1),
        Timing(np_scaled, np_scaled, None, 1, np_total / W), None,
        ceilings.move_time(moved), None,
        {"peak RSS (engine process)": fmt_bytes(peak),
         "RSS after imports and a tiny sweep": fmt_bytes(floor_peak),
         "peak RSS (NumPy process)": fmt_bytes(np_peak),
         "points/s (engine)": f"{W / engine_s:.3g}"}))
    section.extra_columns = ("peak RSS (engine process)", "RSS after imports and a tiny sweep",
                             "peak RSS (NumPy process)", "points/s (engine)")
    section.notes += [
        f"Engine wall time includes generating the lattice blocks (NumPy, in the engine's "
        f"process). Counts: {counts.tolist()} won, {ties:,} ties (the B = 0 edges and "
        "round-off ties). Fresh-process total wall time "
        f"{fmt_time(wall)} (imports and compiles included).",
        "The floor column is the memory traffic of generating, casting and reading the "
        "lattice once at the measured copy bandwidth.",
    ]
    limit = 1.5e9
    if W >= 10**8:
        section.targets.append(Target("W = 1e8 streamed within 1.5 GB", fmt_bytes(peak),
                                      peak <= limit,
                                      "" if peak <= limit else "see the RSS columns"))
    else:
        section.targets.append(Target("W = 1e8 streamed within 1.5 GB",
                                      f"{fmt_bytes(peak)} at W = {W:,} (--quick)", None))
    section.targets.append(_numpy_target("streamed sweep", section.rows,
                                         why=_SWEEP_OVERHEAD_WHY))
    return section


# ---------------------------------------------------------------------------------------------
# 7. Cold start of the main-job command
# ---------------------------------------------------------------------------------------------


def _cli_argv() -> list[str]:
    script = Path(sys.executable).parent / "jaxreasons"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "jaxreasons.cli"]


def cold_start(config: Config, ceilings: Ceilings) -> Section:
    has_reproduce = importlib.util.find_spec("jaxreasons.cli._reproduce") is not None
    use_reproduce = has_reproduce and config.cold_reproduce
    tmp = tempfile.mkdtemp(prefix="jaxreasons-bench-")
    example = REPO_ROOT / "jaxreasons" / "data" / "example.json"
    if use_reproduce:
        args = ["reproduce", "--out", os.path.join(tmp, "reproduce")]
        shown = "jaxreasons reproduce --out TMP"
    else:
        args = ["evaluate", str(example)]
        shown = "jaxreasons evaluate jaxreasons/data/example.json"
    section = Section(
        "cold", "cold start", "Cold start of the main-job command",
        f"`{shown}` in a fresh process, end to end (interpreter start, imports, JAX "
        "compilation, work, output). Limit: a fresh process that only imports JAX and runs one "
        "trivial jitted op.")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    try:
        wall, _ = run_command(_cli_argv() + args, cwd=tmp, env=env, timeout=600)
        floor = None
        if config.cold_floor:
            floor, _ = run_command(
                [sys.executable, "-c",
                 "import jax, jax.numpy as jnp; jax.jit(lambda x: x + 1)(jnp.zeros(3))"
                 ".block_until_ready()"], cwd=tmp, env=env)
        bare_python, _ = run_command([sys.executable, "-c", "pass"], cwd=tmp, env=env)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    section.rows.append(Row(shown, 1, Timing(wall, wall, None, 1), None, None, None,
                            None if floor is None else Timing(floor, floor, None, 1),
                            {"python -c pass": fmt_time(bare_python)}))
    section.extra_columns = ("python -c pass",)
    if not has_reproduce:
        section.notes.append("`jaxreasons reproduce` does not exist in this checkout; the "
                             "evaluate command was timed instead.")
    elif not use_reproduce:
        section.notes.append("--quick times `jaxreasons evaluate` instead of the full "
                             "`jaxreasons reproduce`.")
    section.notes.append("No persistent JAX compilation cache is used (JAX_COMPILATION_CACHE_DIR "
                         "is removed from the environment), so every compile is paid.")
    goal = "main-job command (`jaxreasons reproduce`) < 30 s cold"
    if use_reproduce:
        section.targets.append(Target(goal, fmt_time(wall), wall < 30.0,
                                      "" if wall < 30.0 else "profile the reproduce steps"))
    else:
        section.targets.append(Target(goal, f"{fmt_time(wall)} for `{shown}` (not reproduce)",
                                      None))
    return section


WORKLOADS: tuple[tuple[str, Callable[[Config, Ceilings], Section]], ...] = (
    ("paper", paper_sweep),
    ("dense", dense_maps),
    ("planner", planner_scale),
    ("agents", agents_scaling),
    ("inverse", inverse_queries),
    ("stream", streaming),
    ("cold", cold_start),
)
