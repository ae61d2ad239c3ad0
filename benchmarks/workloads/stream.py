"""Streaming W = 1e8: `sweep_summary` over lattice blocks in a fresh process, its peak
memory against a NumPy process doing the same."""

from __future__ import annotations

import itertools
import math
import os

import numpy as np

from .. import _baselines as base
from .._harness import Ceilings, Timing, fmt_bytes, fmt_time, peak_rss_of
from ._common import (
    REPO_ROOT,
    SWEEP_OVERHEAD_WHY,
    Config,
    Row,
    Section,
    Target,
    assert_close,
    numpy_target,
)
from ._scenarios import paper_scenario


def _grid_divisions(points: int) -> int:
    """Smallest N whose 3-agent lattice has at least ``points`` points."""
    N = int(math.sqrt(2 * points)) - 2
    while (N + 1) * (N + 2) // 2 < points:
        N += 1
    return N


def streaming(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons import agent_scores

    scenario, _ = paper_scenario(config)
    S = np.asarray(agent_scores(scenario)).astype(np.float64)
    N = _grid_divisions(config.stream_points)
    W = (N + 1) * (N + 2) // 2
    block = 1 << 20
    section = Section(
        "stream",
        "streamed 1e8",
        "Streaming W = 1e8: peak memory",
        f"`sweep_summary` (win counts) over the {W:,}-point lattice (`simplex_grid_blocks(3, "
        f"{N})`, blocks of {block:,} rows) of the paper's 4 candidates, in a fresh process; "
        "the peak RSS is that process's own high-water mark. The NumPy baseline generates the "
        "same lattice blocks in NumPy and streams them through the vectorised sweep and "
        f"`bincount`, in its own process (first {config.stream_numpy_blocks} block(s), time "
        "scaled linearly to all). Peak RSS is read by each child as `VmHWM` from "
        "`/proc/self/status`, not `getrusage`'s `ru_maxrss`: Linux carries `ru_maxrss` over "
        "from the parent across fork and exec, so a child of the (large) harness process "
        "would report the harness's own size.",
    )
    setup = (
        "import time, numpy as np\n"
        + (
            "import jax; jax.config.update('jax_enable_x64', True)\n"
            if config.dtype == "float64"
            else ""
        )
        + f"S = np.array({S.tolist()!r})\n"
    )
    engine_code = setup + (
        "import jax, jax.numpy as jnp\n"
        "from jaxreasons import simplex_grid, simplex_grid_blocks, sweep_summary\n"
        f"S = jnp.asarray(S, '{config.dtype}')\n"
        f"sweep_summary(S, iter([simplex_grid(3, 10, dtype='{config.dtype}')]))\n"
        "print('FLOOR_KIB', _peak_kib())\n"
        f"blocks = simplex_grid_blocks(3, {N}, block_size={block}, dtype=np.{config.dtype})\n"
        "t0 = time.perf_counter()\n"
        "summary = sweep_summary(S, blocks)\n"
        "print('RESULT', time.perf_counter() - t0, summary.total, "
        "' '.join(map(str, summary.counts.tolist())), summary.ties)\n"
    )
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
        "' '.join(map(str, counts.tolist())))\n"
    )
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    peak, wall, out = peak_rss_of(engine_code, cwd=str(REPO_ROOT), env=env)
    lines = out.splitlines()
    floor_peak = 1024.0 * int([x for x in lines if x.startswith("FLOOR_KIB")][0].split()[1])
    fields = [x for x in lines if x.startswith("RESULT")][0].split()
    engine_s, total = float(fields[1]), int(fields[2])
    counts = np.array(fields[3 : 3 + S.shape[0]], dtype=np.int64)
    ties = int(fields[3 + S.shape[0]])
    if total != W:
        raise AssertionError(f"streamed sweep counted {total} points, expected {W}")
    np_peak, _, np_out = peak_rss_of(numpy_code, cwd=str(REPO_ROOT), env=env)
    np_fields = [x for x in np_out.splitlines() if x.startswith("RESULT")][0].split()
    np_s, np_total = float(np_fields[1]), int(np_fields[2])
    np_counts = np.array(np_fields[3 : 3 + S.shape[0]], dtype=np.int64)
    np_scaled = np_s * W / np_total
    # Agreement: the engine's counts on the same first blocks against the NumPy process's.
    from jaxreasons import simplex_grid_blocks, sweep_summary

    first = list(
        itertools.islice(
            simplex_grid_blocks(3, N, block_size=block, dtype=config.np_dtype),
            config.stream_numpy_blocks,
        )
    )
    mine = list(
        itertools.islice(
            base.numpy_lattice_blocks(N, block, config.np_dtype), config.stream_numpy_blocks
        )
    )
    for a, b in zip(first, mine, strict=True):
        assert_close("streamed lattice blocks", a, b, 0.0)
    check = sweep_summary(S.astype(config.np_dtype), iter(first))
    off = int(np.abs(check.counts - np_counts).sum()) - check.ties
    if off > max(10, np_total * 1e-5):
        raise AssertionError(
            f"streamed counts differ: engine {check.counts.tolist()} "
            f"(+{check.ties} ties) vs NumPy {np_counts.tolist()}"
        )
    itemsize = np.dtype(config.dtype).itemsize
    moved = W * 3 * (8 + itemsize)  # lattice generated in float64/int64, cast, read by the kernel
    section.rows.append(
        Row(
            f"W={W:,}",
            W,
            Timing(engine_s, engine_s, None, 1),
            Timing(np_scaled, np_scaled, None, 1, np_total / W),
            None,
            ceilings.move_time(moved),
            None,
            {
                "peak RSS (engine process)": fmt_bytes(peak),
                "RSS after imports and a tiny sweep": fmt_bytes(floor_peak),
                "peak RSS (NumPy process)": fmt_bytes(np_peak),
                "points/s (engine)": f"{W / engine_s:.3g}",
            },
        )
    )
    section.extra_columns = (
        "peak RSS (engine process)",
        "RSS after imports and a tiny sweep",
        "peak RSS (NumPy process)",
        "points/s (engine)",
    )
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
        section.targets.append(
            Target(
                "W = 1e8 streamed within 1.5 GB",
                fmt_bytes(peak),
                peak <= limit,
                "" if peak <= limit else "see the RSS columns",
            )
        )
    else:
        section.targets.append(
            Target(
                "W = 1e8 streamed within 1.5 GB", f"{fmt_bytes(peak)} at W = {W:,} (--quick)", None
            )
        )
    section.targets.append(numpy_target("streamed sweep", section.rows, why=SWEEP_OVERHEAD_WHY))
    return section


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = streaming
