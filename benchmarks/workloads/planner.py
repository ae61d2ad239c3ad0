"""Planner scale: `agent_scores` on K synthetic candidates of T steps, with a profile of
the geometry and each reason kernel."""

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
    Config,
    Row,
    Section,
    Target,
    assert_close,
    bare_exp,
    jnp_dtype,
    numpy_target,
)
from ._scenarios import first_candidates, synthetic_scenario


def planner_scale(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons.engine._kernels import agent_scores

    section = Section(
        "planner",
        "reason kernels",
        "Planner scale: the reason kernels",
        "`agent_scores` (geometry d_veh and d_vc, all three reasons with their counters, "
        "uniform mean; (K, 3) out) on K synthetic overtaking candidates of T steps "
        "(`synthetic_scenario`). NumPy: geometry vectorised over (K, T), a loop over T for "
        "the counters. Numba: the same geometry and reasons as a plain loop per candidate and "
        "step (the counters as a user writes them), `@njit` on one thread and "
        "`@njit(parallel=True)` with `prange` over the candidates. Authors' loop: per "
        "candidate and step in Python, timed on a subset of candidates and scaled linearly "
        "to K.",
    )
    no_numba = nb.missing()
    threads = "all cores" if no_numba else f"{nb.threads()} threads"
    numba_columns = ("Numba loop (vs engine)", f"Numba prange, {threads} (vs engine)")
    numba_compile: dict[str, float] = {}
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
            scene = base.PythonScene(base.scenario_arrays(first_candidates(scenario, count)))
            py_values = [base.python_candidate_values(scene, k) for k in range(count)]
            diffs = []

            def check(
                engine, numpy_values=numpy_values, py_values=py_values, count=count, K=K, T=T
            ):
                diffs.append(
                    assert_close(f"planner K={K} T={T}, NumPy", engine, numpy_values, config.atol)
                )
                assert_close(
                    f"planner K={K} T={T}, Python",
                    np.asarray(engine)[:count],
                    py_values,
                    config.atol,
                )

            jax_t = time_jax(
                lambda s: agent_scores(s),
                scenario,
                repeat=config.repeat,
                budget_s=config.budget_s,
                check=check,
            )
            diff = diffs[0]
            numpy_t = time_python(
                lambda arrays=arrays: base.numpy_agent_scores(arrays, config.np_dtype),
                repeat=config.repeat,
                budget_s=config.budget_s,
            )
            py_t = time_python(
                lambda: [base.python_candidate_values(scene, k) for k in range(count)],
                repeat=1,
                warmup=0,
                scale=K / count,
            )
            numba_cells = {c: "-" for c in numba_columns}
            if no_numba is None:
                inputs = nb.reason_inputs(arrays, config.np_dtype)
                for column, parallel in zip(numba_columns, (False, True), strict=True):
                    t = nb.time_numba(
                        lambda inputs=inputs, parallel=parallel: nb.numba_agent_scores(
                            inputs, parallel
                        ),
                        repeat=config.repeat,
                        budget_s=config.budget_s,
                        check=lambda out, numpy_values=numpy_values, K=K, T=T: assert_close(
                            f"planner K={K} T={T}, Numba", out, numpy_values, config.atol
                        ),
                    )
                    numba_compile.setdefault(column, t.compile or 0.0)
                    ratio = fmt_ratio(t.steady / jax_t.steady)
                    numba_cells[column] = f"{fmt_time(t.steady)} ({ratio})"
                del inputs
            moved = 3 * K * T * itemsize + 2 * T * itemsize + 3 * K * itemsize
            bare = bare_exp(3 * K * T, jnp_dtype(config), config.repeat, config.budget_s)
            section.rows.append(
                Row(
                    f"K={fmt_count(K)}, T={T}",
                    K * T,
                    jax_t,
                    numpy_t,
                    py_t,
                    ceilings.move_time(moved),
                    bare,
                    {
                        "steps/s (engine)": f"{K * T / jax_t.steady:.3g}",
                        "NumPy max diff": f"{diff:.1g}",
                        **numba_cells,
                    },
                    group=f"T={T}",
                )
            )
            del scenario, arrays
    section.extra_columns = ("steps/s (engine)", "NumPy max diff", *numba_columns)
    if no_numba:
        section.notes.append(f"Numba columns empty: {no_numba}.")
    else:
        compiled = ", ".join(
            f"{name.split(' (')[0]} {fmt_time(t)}" for name, t in numba_compile.items()
        )
        section.notes.append(
            "Numba: times after compilation (in parentheses: Numba time / engine time, above "
            f"1 means the engine is faster); compile time on the first call, not in the rows: "
            f"{compiled}. Checked before timing against the NumPy baseline, which is checked "
            "against the engine on the same inputs."
        )
    if skipped:
        section.notes.append(
            "Not run (over the cap of K x T <= "
            f"{fmt_count(config.planner_max_cells)} "
            "candidate-steps, to stay within memory and the run's time budget): "
            + ", ".join(skipped)
            + "."
        )
    section.notes.append(
        "Bare kernel: a jitted `exp` over 3 K T values (one per reason and "
        "step), the compute floor of three exponentials per step."
    )
    K, T = config.planner_target
    hit = [r for r in section.rows if r.label == f"K={fmt_count(K)}, T={T}"]
    goal = f"{fmt_count(K)} candidates x {T} steps through all three reasons < 10 ms"
    table, prof = kernel_profile(config, ceilings, hit[0].jax if hit else None)
    section.tables.append(table)
    if hit and not config.quick:
        t = hit[0].jax.steady
        f = lambda key: fmt_time(prof[key].steady) if key in prof else "-"  # noqa: E731
        reasons = sum(v.steady for k, v in prof.items() if k.startswith("reason:"))
        why = (
            f"the geometry dominates: jitted alone, the engine's input builder (d_veh, "
            f"d_vc and the stacked step inputs) takes {f('inputs')}, about the whole "
            f"call, with d_veh {f('d_veh')} and d_vc {f('d_vc')} (d_vc written in "
            f"components: {f('d_vc_what_if')}); the three reason kernels from precomputed "
            f"inputs take {fmt_time(reasons)} together, and the bare floor of 3 exp per "
            f"step is {fmt_time(3 * K * T / ceilings.exp_rate)}. Writing the geometry in "
            "components (no stacked (..., 2) axes, no (T, K, 3) ego stack when no reason "
            "reads it) would bring the call to about the reasons' time plus d_veh"
        )
        section.targets.append(Target(goal, fmt_time(t), t < 0.010, "" if t < 0.010 else why))
    else:
        section.targets.append(Target(goal, "not run at this size (--quick)", None))
    section.targets.append(
        numpy_target(
            "reason kernels at planner scale",
            section.rows,
            3.0,
            why="the largest sizes fall out of cache: the engine materialises the time-major "
            "copies and stacked step inputs of (T, K) arrays before the scans (see the kernel "
            "profile), so its memory traffic grows faster than NumPy's per-step loop",
        )
    )
    return section


def kernel_profile(
    config: Config, ceilings: Ceilings, whole: Timing | None = None
) -> tuple[str, dict[str, Timing]]:
    """Where the planner-scale target spends its time: geometry, each reason, the whole call.

    ``whole`` is the row's own timing of ``agent_scores`` at this size, if there is one.
    The pieces follow the engine's own layout: its time-major input builder and per-reason
    kernel (``time_major_inputs``, ``run_reason_on_candidates``). ``--quick`` profiles one
    reason only.
    """
    import jax
    import jax.numpy as jnp

    import jaxreasons.engine._kernels as ev
    import jaxreasons.engine._reasons as rs
    from jaxreasons.engine._geometry import distance, lane_margin
    from jaxreasons.engine._inputs import reason_context, select_entities, time_major_inputs

    K, T = config.planner_target
    scenario = synthetic_scenario(K, T, config)
    c, e = scenario.candidates, scenario.entities
    build = time_major_inputs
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
        rows.append(
            [
                "`agent_scores` (whole call, from the table above)",
                fmt_time(whole.steady),
                fmt_time(whole.compile),
            ]
        )
    else:
        add("whole", "`agent_scores` (whole call)", lambda s: ev.agent_scores(s), scenario)
    if not config.quick:
        add(
            "per_step", "`per_step_values` (K, 3, T) out", lambda s: ev.per_step_values(s), scenario
        )
    add(
        "inputs",
        f"`{build.__name__}` (geometry d_veh, d_vc and the stacked step inputs)",
        build,
        scenario,
    )
    add(
        "d_veh",
        f"`lane_margin` (d_veh alone, {layout})",
        lane_margin,
        x,
        y,
        h,
        c.length,
        c.width,
        scenario.road.divider,
    )
    engine_vc = add("d_vc", f"`distance` (d_vc alone, {layout})", distance, x, y, cx, cy)

    def vc_components(x, y, cx, cy):
        dx, dy = x - cx, y - cy
        return jnp.sqrt(dx * dx + dy * dy)

    what_if = add(
        "d_vc_what_if",
        "what-if: d_vc as `sqrt(dx*dx + dy*dy)` in components (no size-2 axis)",
        vc_components,
        x,
        y,
        cx,
        cy,
    )
    diff = assert_close(
        "what-if d_vc", distance(x, y, cx, cy), vc_components(x, y, cx, cy), config.atol
    )
    # Each reason as the engine runs it: its entity selection and its context.
    anon, selection, overrides = ev.prepare(scenario)
    inputs = jax.jit(build)(anon)
    reasons, _ = rs.flat_reasons(anon.agents)
    for index, reason in enumerate(reasons):
        if config.quick and index < len(reasons) - 1:
            continue
        idx = selection[index] if selection else None
        ctx = reason_context(anon, anon.params, None, idx, overrides[index] if overrides else None)
        add(
            f"reason:{reason.name}",
            f"reason `{reason.name}` from precomputed inputs"
            + (" (lax.scan over T)" if reason.init is not None else ""),
            lambda inputs, ctx, r=reason, i=idx: run_one(r, select_entities(inputs, i), ctx),
            inputs,
            ctx,
        )
    itemsize = np.dtype(config.dtype).itemsize
    rows.append(
        [
            "bandwidth floor: read x, y, heading once",
            fmt_time(ceilings.move_time(3 * K * T * itemsize)),
            "-",
        ]
    )
    rows.append(
        ["bare kernel: one `exp` per reason and step", fmt_time(3 * K * T / ceilings.exp_rate), "-"]
    )
    saving = engine_vc.steady - what_if.steady
    return (
        f"Kernel profile at K = {fmt_count(K)}, T = {T} ({config.dtype}, each piece jitted "
        f"alone; the what-if d_vc agrees with the engine's to {diff:.2g} m and would save "
        f"about {fmt_time(max(saving, 0.0))} of d_vc time):\n\n"
        + markdown_table(["piece", "steady", "compile"], rows)
    ), timings


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = planner_scale
