"""The paper sweep, end to end: the reasons of the paper's four candidates, then the sweep
over the 0.02 simplex grid, timed as one call."""

from __future__ import annotations

import numpy as np

from .. import _baselines as base
from .._harness import Ceilings, fmt_ratio, fmt_time, time_jax, time_python
from ._common import (
    AUTHORS_QUOTED_SWEEP_S,
    SWEEP_OVERHEAD_WHY,
    Config,
    Row,
    Section,
    Target,
    assert_close,
    assert_winners,
    bare_matmul,
    jnp_dtype,
    numpy_target,
    sweep_unrolled,
    timed_call,
    timed_rounds,
)
from ._scenarios import paper_scenario

#: Timed calls of the µs-scale rows (each row stops early at ``config.budget_s``).
_MICRO_REPEAT = 300
#: Interleaved rounds of the one-call rows (``sweep_scenario``, the two calls, the no-op and
#: the compiled program): each figure is its minimum over all rounds.
_MICRO_ROUNDS = 5


def paper_sweep(config: Config, ceilings: Ceilings) -> Section:
    import jax

    from jaxreasons.engine._kernels import agent_scores
    from jaxreasons.weights._simplex import simplex_grid
    from jaxreasons.weights._sweep import sweep
    from jaxreasons.weights._sweep_scenario import sweep_scenario

    scenario, source = paper_scenario(config)
    dtype = jnp_dtype(config)
    grid = simplex_grid(3, 50, dtype=dtype)
    W, K, T = grid.shape[0], len(scenario.candidate_names), scenario.num_steps
    section = Section(
        "paper",
        "paper sweep",
        "Paper sweep (end to end: reasons + sweep)",
        f"The paper's weight sweep: {K} candidates x {T} steps, the 0.02 simplex grid "
        f"({W:,} points). Engine: `sweep_scenario(scenario, grid)` (scores, winner, margin, "
        f"best, B; the reasons and the sweep in one jitted call), timed as one call; beside it "
        f"`sweep(agent_scores(scenario), grid)`, the two-call form it replaces. Scenario: "
        f"{source}.",
    )

    def engine():
        return sweep_scenario(scenario, grid)

    def two_calls():
        return sweep(agent_scores(scenario), grid)

    arrays = base.scenario_arrays(scenario)
    grid_np = np.asarray(grid)
    result = engine()
    for name, a, b in zip(result._fields, result, two_calls(), strict=True):
        if not np.array_equal(np.asarray(a), np.asarray(b)):
            raise AssertionError(f"paper sweep: sweep_scenario's {name} differs from the two calls")
    # Agreement before timing: NumPy (all points), Python (the timed subset of points).
    np_scores, np_winner, _, _ = base.numpy_end_to_end(arrays, grid_np)
    diff_np = assert_close("paper sweep, NumPy scores", result.scores, np_scores, config.atol)
    assert_winners("paper sweep, NumPy winners", result.winner, result.margin, np_winner)
    points = min(config.paper_python_points, W)
    scene = base.PythonScene(arrays)
    sub = grid_np.astype(np.float64)[:points].tolist()
    py_scores, py_winner = base.python_sweep(scene, sub)
    diff_py = assert_close(
        "paper sweep, Python scores", np.asarray(result.scores)[:points], py_scores, config.atol
    )
    assert_winners(
        "paper sweep, Python winners",
        np.asarray(result.winner)[:points],
        np.asarray(result.margin)[:points],
        py_winner,
    )

    # Calls of a few hundred µs on a shared machine: the minimum of many calls (within the
    # time budget), not of config.repeat (10), which is mostly scheduling noise at this scale.
    many = config.repeat if config.quick else max(config.repeat, _MICRO_REPEAT)
    # The one-call rows that are compared with each other run interleaved, in rounds.
    noop = jax.jit(lambda s, g: s.dt)  # the floor of any jitted call on these arguments
    # The host/device split of the one call: its compiled program called directly on the
    # prepared arguments (no checks, no argument processing beyond the executable's own).
    program, program_args = _compiled_program(scenario, grid)
    rounds = timed_rounds(
        {
            "engine": engine,
            "two_calls": two_calls,
            "noop": lambda: noop(scenario, grid),
            "program": lambda: program(*program_args),
        },
        config,
        repeat=many,
        rounds=1 if config.quick else _MICRO_ROUNDS,
    )
    jax_t, two_t, noop_t, program_t = (
        rounds[k] for k in ("engine", "two_calls", "noop", "program")
    )
    numpy_t = time_python(
        lambda: base.numpy_end_to_end(arrays, grid_np),
        repeat=config.repeat,
        budget_s=config.budget_s,
    )
    py_t = time_python(lambda: base.python_sweep(scene, sub), repeat=1, warmup=0, scale=W / points)
    scores_t = time_jax(lambda s: agent_scores(s), scenario, repeat=many, budget_s=config.budget_s)
    result_scores = agent_scores(scenario)
    sweep_t = timed_call(lambda: sweep(result_scores, grid), config, repeat=many)
    itemsize = np.dtype(config.dtype).itemsize
    moved = (3 * K * T + 2 * T) * itemsize + W * 3 * itemsize + W * (K + 4) * itemsize
    bare = bare_matmul(grid, result_scores, config.repeat, config.budget_s)
    fused_diff = []
    fused_t = time_jax(
        lambda s, g: sweep_unrolled(agent_scores(s), g),
        scenario,
        grid,
        repeat=config.repeat,
        budget_s=config.budget_s,
        check=lambda out: fused_diff.append(
            assert_close("paper sweep, fused what-if scores", result.scores, out[0], config.atol)
        ),
    )
    row = Row(
        f"K={K}, T={T}, W={W:,}",
        W,
        jax_t,
        numpy_t,
        py_t,
        ceilings.move_time(moved),
        bare,
        {
            "agent_scores then sweep": fmt_time(two_t.steady),
            "reasons only": fmt_time(scores_t.steady),
            "sweep only": fmt_time(sweep_t.steady),
            "what-if: one fused jit": fmt_time(fused_t.steady),
            "no-op jit, same arguments": fmt_time(noop_t.steady),
            "its compiled program alone": fmt_time(program_t.steady),
        },
    )
    section.rows.append(row)
    section.extra_columns = (
        "agent_scores then sweep",
        "reasons only",
        "sweep only",
        "what-if: one fused jit",
        "no-op jit, same arguments",
        "its compiled program alone",
    )
    quoted = AUTHORS_QUOTED_SWEEP_S / jax_t.steady
    speed = row.speedup(py_t)
    section.notes += [
        f"`sweep_scenario`, `agent_scores` then `sweep`, the no-op jit and the compiled "
        f"program run interleaved: {_MICRO_ROUNDS if not config.quick else 1} rounds of "
        f"{many} calls of each in turn, each figure the minimum over all its rounds.",
        f"Agreement checked before timing: NumPy max |diff| {diff_np:.2g} on all points, "
        f"the Python loop {diff_py:.2g} on its {points:,} points; winners identical wherever "
        "the engine's margin exceeds 1e-4.",
        (
            f"The authors' loop was timed on {points:,} of the {W:,} points and scaled linearly "
            f"to all of them ({py_t.steady / W * 1e3:.3g} ms per point here; the authors report "
            f"~3.4 ms per point, {AUTHORS_QUOTED_SWEEP_S} s in all)."
            if points < W
            else f"The authors' loop ran on all {W:,} points ({py_t.steady / W * 1e3:.3g} ms per "
            f"point here; the authors report ~3.4 ms per point, {AUTHORS_QUOTED_SWEEP_S} s)."
        ),
        f"Against the authors' own figure of {AUTHORS_QUOTED_SWEEP_S} s the engine is "
        f"{fmt_ratio(quoted)} faster.",
        f"What-if (benchmarks' own, not the engine's API): `agent_scores` and a sweep kernel "
        f"with n and K unrolled in one jitted call take {fmt_time(fused_t.steady)} "
        f"({fmt_ratio(py_t.steady / fused_t.steady)} vs the loop) and agree with `sweep` to "
        f"{fused_diff[0]:.2g}.",
    ]
    section.targets.append(
        Target(
            "paper sweep >= 1e4x faster than the authors' per-point loop",
            f"{fmt_ratio(speed)} vs the loop measured here, {fmt_ratio(quoted)} vs the authors' "
            f"{AUTHORS_QUOTED_SWEEP_S} s",
            speed is not None and speed >= 1e4,
            ""
            if speed and speed >= 1e4
            else "fixed per-call cost, not arithmetic: the reasons take "
            f"{fmt_time(scores_t.steady)}, "
            f"`sweep` {fmt_time(sweep_t.steady)} for 1,326 points while its bare matmul takes "
            f"{fmt_time(bare.steady)}, and any jitted call on these arguments "
            f"{fmt_time(noop_t.steady)}",
        )
    )
    one_call = jax_t.steady < 100e-6
    section.targets.append(
        Target(
            "the paper's sweep end to end (reasons + 1,326 points) as one call < 100 µs",
            f"{fmt_time(jax_t.steady)} (`sweep_scenario`; `agent_scores` then `sweep`: "
            f"{fmt_time(two_t.steady)})",
            one_call,
            ""
            if one_call
            else f"one jitted program with no host round trip: the compiled program alone "
            f"(prepared arguments, no checks) takes {fmt_time(program_t.steady)}, "
            f"a no-op jit on the scenario's arrays and the grid {fmt_time(noop_t.steady)}, "
            f"the reasons alone {fmt_time(scores_t.steady)} (one `lax.scan` of {T} steps for "
            f"both counters) and the sweep alone {fmt_time(sweep_t.steady)}",
        )
    )
    section.targets.append(numpy_target("paper sweep", [row], why=SWEEP_OVERHEAD_WHY))
    return section


def _compiled_program(scenario, grid):
    """``sweep_scenario(scenario, grid)``'s compiled program and the arguments it is called
    with (as prepared by the first call): the time of the program without the host's work."""
    from jaxreasons.weights import _sweep_scenario as one_call

    packed, loose, layout = one_call._prepared(scenario)
    dtype = scenario.candidates.x.dtype
    consts, tol = one_call._options(len(scenario.agents), dtype, "formula", None, None)
    args = (packed, loose, None, None, None, None, grid, consts, tol)
    options = dict(layout=layout, phi="mean", balance_variant="formula", mode="full", mask=False)
    return one_call._packed_sweep.lower(*args, **options).compile(), args


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = paper_sweep
