"""Number of agents: `sweep` of a random (K, n) score matrix for n = 3 .. 10."""

from __future__ import annotations

import numpy as np

from .. import _baselines as base
from .._harness import Ceilings, fmt_count, time_python
from ._common import (
    SWEEP_OVERHEAD_WHY,
    Config,
    Row,
    Section,
    assert_close,
    assert_winners,
    bare_matmul,
    jnp_dtype,
    numpy_target,
    timed_call,
)


def agents_scaling(config: Config, ceilings: Ceilings) -> Section:
    import jax.numpy as jnp

    from jaxreasons import dirichlet_samples, sweep

    dtype = jnp_dtype(config)
    K, W = config.agents_candidates, config.agents_points
    section = Section(
        "agents",
        "agents",
        "Number of agents n = 3..10 on the sweep",
        f"`sweep` of a seeded random (K = {K}, n) agent-score matrix at W = {fmt_count(W)} "
        "uniform Dirichlet points in n dimensions. The authors' loop here is the per-point "
        "loop over the given matrix (no reasons to re-evaluate for synthetic agents), which "
        "flatters it.",
    )
    itemsize = np.dtype(config.dtype).itemsize
    rng = np.random.default_rng(3)
    for n in config.agents:
        S_np = rng.uniform(0.2, 1.0, size=(K, n)).astype(config.np_dtype)
        S = jnp.asarray(S_np)
        w = dirichlet_samples(4, n, W, dtype=dtype)
        w_np = np.asarray(w)
        result = sweep(S, w)
        np_scores, np_winner, _, _ = base.numpy_sweep(S_np, w_np)
        assert_close(f"agents n={n}, NumPy scores", result.scores, np_scores, config.atol)
        assert_winners(f"agents n={n}, NumPy winners", result.winner, result.margin, np_winner)
        points = min(W, config.agents_python_points)
        sub = w_np[:points].astype(np.float64).tolist()
        S_list = S_np.astype(np.float64).tolist()
        py_scores, _ = base.python_sweep_matrix(S_list, sub)
        assert_close(
            f"agents n={n}, Python scores",
            np.asarray(result.scores)[:points],
            py_scores,
            config.atol,
        )
        jax_t = timed_call(lambda S=S, w=w: sweep(S, w), config)
        numpy_t = time_python(
            lambda S_np=S_np, w_np=w_np: base.numpy_sweep(S_np, w_np),
            repeat=config.repeat,
            budget_s=config.budget_s,
        )
        py_t = time_python(
            lambda S_list=S_list, sub=sub: base.python_sweep_matrix(S_list, sub),
            repeat=1,
            warmup=0,
            scale=W / points,
        )
        moved = W * n * itemsize + W * (K + 3) * itemsize + W * 4
        bare = bare_matmul(w, S, config.repeat, config.budget_s)
        section.rows.append(Row(f"n={n}", n, jax_t, numpy_t, py_t, ceilings.move_time(moved), bare))
    section.targets.append(numpy_target("agents n = 3..10", section.rows, why=SWEEP_OVERHEAD_WHY))
    return section


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = agents_scaling
