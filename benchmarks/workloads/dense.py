"""Dense weight maps: `sweep` of the paper's four candidates at 1e4 .. 1e7 weight points,
with a profile of the sweep kernel's pieces."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _baselines as base
from .. import _numba_baselines as nb
from .._harness import (
    Ceilings,
    Timing,
    fmt_count,
    fmt_ratio,
    fmt_time,
    markdown_table,
    time_jax,
    time_python,
)
from ._common import (
    SWEEP_OVERHEAD_WHY,
    Config,
    Row,
    Section,
    Target,
    assert_close,
    assert_winners,
    balance_unrolled,
    bare_matmul,
    jnp_dtype,
    numpy_target,
    sweep_unrolled,
    timed_call,
)
from ._scenarios import paper_scenario


def dense_maps(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons.engine._kernels import agent_scores
    from jaxreasons.weights._simplex import dirichlet_samples
    from jaxreasons.weights._sweep import sweep

    scenario, source = paper_scenario(config)
    dtype = jnp_dtype(config)
    S = agent_scores(scenario)
    K = S.shape[0]
    arrays = base.scenario_arrays(scenario)
    scene = base.PythonScene(arrays)
    S_np = np.asarray(S)
    section = Section(
        "dense",
        "dense map",
        "Dense weight maps",
        f"`sweep` of the paper's {K} candidates (agent scores fixed, from {source}) at W "
        "uniform Dirichlet weight points: balanced scores (W, K), winner, margin, best and B. "
        "NumPy: `B(w) * (w @ S.T)`, argmax and a partition for the margin. Numba: the plain "
        "loop over points (and over K and n inside), `@njit` on one thread and "
        "`@njit(parallel=True)` with `prange` over the points. Authors' loop: "
        "re-evaluates every candidate's reasons at each point, as in their code.",
    )
    no_numba = nb.missing()
    numba_columns = _numba_columns(no_numba)
    numba_compile: dict[str, float] = {}
    itemsize = np.dtype(config.dtype).itemsize
    for W in config.dense_sizes:
        w = dirichlet_samples(1, 3, W, dtype=dtype)
        w_np = np.asarray(w)
        result = sweep(S, w)
        np_scores, np_winner, np_margin, _ = base.numpy_sweep(S_np, w_np)
        diff = assert_close(f"dense map W={W}, NumPy scores", result.scores, np_scores, config.atol)
        assert_close(f"dense map W={W}, NumPy margins", result.margin, np_margin, config.atol)
        assert_winners(f"dense map W={W}, NumPy winners", result.winner, result.margin, np_winner)
        points = min(config.dense_python_points, W)
        sub = w_np[:points].astype(np.float64).tolist()
        py_scores, py_winner = base.python_sweep(scene, sub)
        assert_close(
            f"dense map W={W}, Python scores",
            np.asarray(result.scores)[:points],
            py_scores,
            config.atol,
        )
        jax_t = timed_call(lambda w=w: sweep(S, w), config)
        numba_cells = {c: "-" for c in numba_columns}
        if no_numba is None:
            for column, parallel in zip(numba_columns, (False, True), strict=True):
                t = nb.time_numba(
                    lambda w_np=w_np, parallel=parallel: nb.numba_sweep(S_np, w_np, parallel),
                    repeat=config.repeat,
                    budget_s=config.budget_s,
                    check=lambda out, W=W, result=result: _check_numba(out, result, W, config),
                )
                numba_compile.setdefault(column, t.compile or 0.0)
                numba_cells[column] = f"{fmt_time(t.steady)} ({fmt_ratio(t.steady / jax_t.steady)})"
        del result, np_scores
        numpy_t = time_python(
            lambda w_np=w_np: base.numpy_sweep(S_np, w_np),
            repeat=config.repeat,
            budget_s=config.budget_s,
        )
        py_t = time_python(
            lambda sub=sub: base.python_sweep(scene, sub), repeat=1, warmup=0, scale=W / points
        )
        moved = W * 3 * itemsize + W * (K + 3) * itemsize + W * 4
        bare = bare_matmul(w, S, config.repeat, config.budget_s)
        light = timed_call(lambda w=w: sweep(S, w, keep_scores=False), config)
        section.rows.append(
            Row(
                f"W={fmt_count(W)}",
                W,
                jax_t,
                numpy_t,
                py_t,
                ceilings.move_time(moved),
                bare,
                {
                    "keep_scores=False": fmt_time(light.steady),
                    "write (W,K) only": fmt_time(ceilings.write_time(W * K * itemsize)),
                    **numba_cells,
                },
            )
        )
        section.notes.append(
            f"W={fmt_count(W)}: NumPy max |diff| {diff:.2g}; Python loop timed "
            f"on {points} points and scaled linearly."
        )
        del w, w_np
    section.extra_columns = ("keep_scores=False", "write (W,K) only", *numba_columns)
    section.notes.append(_numba_note(no_numba, numba_compile))
    table, prof = sweep_profile(config)
    section.tables.append(table)
    million = [r for r in section.rows if r.size == 10**6]
    if million:
        t = million[0].jax.steady
        section.targets.append(
            Target(
                "a 1e6-point map of 4 candidates < 20 ms",
                fmt_time(t),
                t < 0.020,
                "" if t < 0.020 else _sweep_why(million[0], prof),
            )
        )
    else:
        section.targets.append(
            Target(
                "a 1e6-point map of 4 candidates < 20 ms", "not run at this size (--quick)", None
            )
        )
    section.targets.append(numpy_target("dense maps", section.rows, why=SWEEP_OVERHEAD_WHY))
    return section


def _numba_columns(no_numba: str | None) -> tuple[str, str]:
    threads = "all cores" if no_numba else f"{nb.threads()} threads"
    return ("Numba loop (vs engine)", f"Numba prange, {threads} (vs engine)")


def _numba_note(no_numba: str | None, compile_s: dict[str, float]) -> str:
    if no_numba:
        return f"Numba columns empty: {no_numba}."
    compiled = ", ".join(f"{name.split(' (')[0]} {fmt_time(t)}" for name, t in compile_s.items())
    return (
        "Numba: times after compilation (in parentheses: Numba time / engine time, above 1 "
        f"means the engine is faster); compile time on the first call, not in the rows: "
        f"{compiled}. Checked against the engine before timing (scores, margins, balance, "
        "winners where the margin is clear)."
    )


def _check_numba(out: Any, result: Any, W: int, config: Config) -> None:
    scores, winner, margin, _, b = out
    assert_close(f"dense map W={W}, Numba scores", result.scores, scores, config.atol)
    assert_close(f"dense map W={W}, Numba margins", result.margin, margin, config.atol)
    assert_close(f"dense map W={W}, Numba balance", result.balance, b, config.atol)
    assert_winners(f"dense map W={W}, Numba winners", result.winner, result.margin, winner)


def _sweep_why(row: Row, prof: dict[str, Timing]) -> str:
    f = lambda key: fmt_time(prof[key].steady) if key in prof else "-"  # noqa: E731
    return (
        f"the arithmetic is not the limit (bare (W, n) @ (n, K): "
        f"{fmt_time(row.bare.steady if row.bare else None)}, bandwidth floor "
        f"{fmt_time(row.floor)}); the sweep profile shows the kernel's reductions over tiny "
        f"axes are slow on XLA:CPU: the sum over n in the sweep's form {f('sum')} (unrolled: "
        f"{f('sum_unrolled')}), `balance` {f('balance')} (unrolled: "
        f"{f('balance_unrolled')}), `top_k` over K = 4 {f('top_k')}. The same outputs from "
        f"one jitted kernel with n and K unrolled take {f('what_if')} at 1e6 points, which "
        "would meet the target; the rest is the sweep's host-side block loop and "
        "concatenation"
    )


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
    dtype = jnp_dtype(config)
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
    add(
        "sum",
        "`sum(w[:, None, :] * S[None], -1)` (the sweep's form)",
        lambda w, s: jnp.sum(w[:, None, :] * s[None, :, :], axis=-1),
        w,
        S,
    )
    add(
        "sum_unrolled",
        "the same sum written as `w[:, 0:1] * S[:, 0] + ...` (unrolled over n)",
        lambda w, s: sum(w[:, i : i + 1] * s[None, :, i] for i in range(s.shape[1])),
        w,
        S,
    )
    add("balance", "`balance(w)`", lambda w: balance(w), w)
    add("balance_unrolled", "`balance(w)` written with the n columns unrolled", balance_unrolled, w)
    add("top_k", "`lax.top_k(scores, 2)`", lambda x: jax.lax.top_k(x, 2)[0], w @ S.T)
    add("argmax", "`argmax(scores, -1)`", lambda x: jnp.argmax(x, axis=-1), w @ S.T)
    add(
        "what_if",
        "what-if: scores, winner, margin, best, B with n and K unrolled "
        "(benchmarks' own kernel, one jit)",
        sweep_unrolled,
        S,
        w,
    )
    t = timed_call(lambda: sweep(S, w), config)
    rows.append(["`sweep(S, w)` (whole call)", fmt_time(t.steady), fmt_time(t.compile)])
    timings["sweep"] = t
    engine = sweep(S, w)
    scores, _, margin, best, b = jax.jit(sweep_unrolled)(S, w)
    diff = max(
        assert_close("what-if sweep scores", engine.scores, scores, config.atol),
        assert_close("what-if sweep margins", engine.margin, margin, config.atol),
        assert_close("what-if sweep balance", engine.balance, b, config.atol),
    )
    return (
        f"Sweep profile at W = {fmt_count(W)}, K = 4, n = 3 (each piece jitted alone; the "
        f"what-if kernel agrees with `sweep` to {diff:.2g}):\n\n"
        + markdown_table(["piece", "steady", "compile"], rows)
    ), timings


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = dense_maps
