"""``python -m benchmarks [--quick] [--out PATH]``: run every workload and write RESULTS.md and
the log-log scaling plot beside it (``scaling.png``).

Run from the repository root. The full run writes benchmarks/RESULTS.md (a few minutes on 2
cores). ``--quick`` uses tiny sizes (the test suite runs it so the harness cannot rot); its
timings mean nothing, so without ``--out`` it writes into a new temporary folder and leaves the
committed results alone. The workloads are listed in :data:`benchmarks.workloads.WORKLOADS`.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .workloads import WORKLOADS

DEFAULT_OUT = Path(__file__).resolve().parent / "RESULTS.md"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description="CPU benchmarks of jaxreasons against the authors' per-point loop and a "
        "vectorised NumPy baseline, with the machine's ceilings.",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="tiny sizes, few repeats (for the test suite; timings meaningless)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="Markdown results file (default benchmarks/RESULTS.md, or a new "
        "temporary folder with --quick); the plot goes beside it as "
        "scaling.png",
    )
    parser.add_argument(
        "--dtype",
        choices=("float32", "float64"),
        default="float32",
        help="float dtype of engine and NumPy baseline (default float32, JAX's default)",
    )
    parser.add_argument(
        "--only",
        nargs="+",
        metavar="WORKLOAD",
        default=None,
        help="run only these workloads (" + " ".join(WORKLOADS) + ")",
    )
    parser.add_argument("--no-plot", action="store_true", help="skip scaling.png")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.dtype == "float64":
        import jax

        jax.config.update("jax_enable_x64", True)

    from . import _harness as h
    from . import workloads as wl

    config = wl.Config.small(args.dtype) if args.quick else wl.Config.full(args.dtype)
    if args.only:
        unknown = sorted(set(args.only) - set(WORKLOADS))
        if unknown:
            print(
                f"python -m benchmarks: error: --only: expected some of "
                f"{', '.join(WORKLOADS)}, got {', '.join(unknown)}",
                file=sys.stderr,
            )
            return 2
    if args.out is not None:
        out = Path(args.out)
    elif args.quick:
        out = Path(tempfile.mkdtemp(prefix="jaxreasons-bench-quick-")) / "RESULTS.md"
    else:
        out = DEFAULT_OUT
    started = time.perf_counter()
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    machine = h.machine_info()
    ceilings = h.measure_ceilings(
        nbytes=(32 if args.quick else 256) * 2**20, repeat=2 if args.quick else 5
    )
    sections = []
    for name in WORKLOADS:
        if args.only and name not in args.only:
            continue
        run = wl.load(name)
        t0, c0 = time.perf_counter(), time.process_time()
        print(f"[benchmarks] {name} ...", file=sys.stderr, flush=True)
        section = run(config, ceilings)
        sections.append(section)
        print(
            f"[benchmarks] {name} done in {time.perf_counter() - t0:.1f} s "
            f"({time.process_time() - c0:.1f} s CPU in this process)",
            file=sys.stderr,
            flush=True,
        )
    elapsed = time.perf_counter() - started
    plot_path = out.with_name("scaling.png")
    plotted = False
    if not args.no_plot:
        plotted = plot_scaling(sections, plot_path, config)
    text = render(
        sections,
        machine,
        ceilings,
        config,
        stamp,
        elapsed,
        args,
        plot_path.name if plotted else None,
    )
    from jaxreasons.io._atomic import write_text

    write_text(out, text)
    print(f"[benchmarks] wrote {out} ({elapsed:.0f} s)", file=sys.stderr)
    return 0


# ---------------------------------------------------------------------------------------------
# Rendering
# ---------------------------------------------------------------------------------------------


def _status(met: bool | None) -> str:
    return {True: "met", False: "**missed**", None: "not measured"}[met]


def _timing_cell(t) -> str:
    from ._harness import fmt_time

    if t is None:
        return "-"
    text = fmt_time(t.steady)
    if t.extrapolated_from is not None:
        text += f" (extrapolated from {t.extrapolated_from:.2g})"
    return text


def render(sections, machine, ceilings, config, stamp, elapsed, args, plot_name) -> str:
    from ._harness import fmt_bytes, fmt_ratio, fmt_time, markdown_table

    command = "python -m benchmarks" + (" --quick" if config.quick else "")
    if config.dtype != "float32":
        command += f" --dtype {config.dtype}"
    if args.only:
        command += " --only " + " ".join(args.only)
    lines = [
        "# jaxreasons CPU benchmarks",
        "",
        f"Generated by `{command}` from the repository root on {stamp}; the run took "
        f"{elapsed:.0f} s. Do not edit by hand: rerun the command.",
        "",
    ]
    if config.quick:
        lines += [
            "**Quick mode: tiny sizes, few repeats. These timings mean nothing; run "
            "without --quick for real figures.**",
            "",
        ]
    lines += [
        "Steady-state times are the minimum over repeated calls after a warm-up call, each "
        "ended with `jax.block_until_ready`; compile times are measured separately "
        "(`jit(f).lower(...).compile()` for single jitted functions, first call minus steady "
        "time for Python-level entry points such as `sweep`; about 0 there means the kernel was "
        "already compiled for that shape earlier in the run). Ratios are baseline time / "
        f"engine time in this run. Dtype: {config.dtype} for the engine and the NumPy "
        "baseline; the authors' loop uses Python floats.",
        "",
        "## Machine",
        "",
        markdown_table(["", ""], list(machine.items())),
        "",
        "## Ceilings measured in this run",
        "",
        markdown_table(
            ["ceiling", "value"],
            [
                [
                    "memory copy bandwidth (numpy.copyto, read + write)",
                    f"{ceilings.copy_bandwidth / 1e9:.3g} GB/s over {fmt_bytes(ceilings.bytes)}",
                ],
                [
                    "memory write bandwidth (ndarray.fill)",
                    f"{ceilings.write_bandwidth / 1e9:.3g} GB/s",
                ],
                ["bare jitted float32 exp", f"{ceilings.exp_rate / 1e9:.3g} G values/s"],
            ],
        ),
        "",
        "Each row's *floor* is its minimum memory traffic at the copy bandwidth; its *bare "
        "kernel* is a jitted kernel of the same size that does only the core arithmetic (the "
        "matmul for sweeps, one `exp` per reason and step for the reason kernels). "
        "*limit / engine* is the slower of the two divided by the engine's time: 100 % would "
        "be running at the machine's ceiling.",
        "",
        "## Targets",
        "",
    ]
    target_rows = []
    for section in sections:
        for target in section.targets:
            target_rows.append(
                [target.goal, target.measured, _status(target.met), target.why or ""]
            )
    lines += [
        markdown_table(["target", "measured", "status", "why / what would reach it"], target_rows),
        "",
    ]
    lines += ["## Summary", ""]
    summary = []
    for section in sections:
        for row in section.rows:
            summary.append(_summary_row(section, row))
    lines += [
        markdown_table(
            [
                "workload",
                "size",
                "engine",
                "NumPy",
                "engine vs NumPy",
                "authors' loop",
                "engine vs loop",
                "limit / engine",
            ],
            summary,
        ),
        "",
    ]
    if plot_name:
        lines += [
            f"![scaling]({plot_name})",
            "",
            f"`{plot_name}`: log-log time against size for the dense maps and the "
            "planner-scale reason kernels (engine, NumPy, the authors' loop, the "
            "machine's floor).",
            "",
        ]
    for section in sections:
        lines += [f"## {section.title}", "", section.what, ""]
        if section.rows:
            header = [
                "size",
                "engine",
                "compile",
                "NumPy",
                "vs NumPy",
                "authors' loop",
                "vs loop",
                "floor",
                "bare kernel",
                "limit / engine",
                *section.extra_columns,
            ]
            rows = []
            for row in section.rows:
                limit = row.limit
                rows.append(
                    [
                        row.label,
                        fmt_time(row.jax.steady),
                        fmt_time(row.jax.compile),
                        _timing_cell(row.numpy),
                        fmt_ratio(row.speedup(row.numpy)),
                        _timing_cell(row.python),
                        fmt_ratio(row.speedup(row.python)),
                        fmt_time(row.floor),
                        _timing_cell(row.bare),
                        f"{100 * limit / row.jax.steady:.3g} %" if limit else "-",
                        *[row.extra.get(c, "-") for c in section.extra_columns],
                    ]
                )
            lines += [markdown_table(header, rows), ""]
        for table in section.tables:
            lines += [table, ""]
        for note in section.notes:
            lines += [f"- {note}"]
        if section.notes:
            lines.append("")
    lines += [
        "## How to read this",
        "",
        "- *engine vs NumPy* above 1 means the JAX engine is faster than the vectorised NumPy "
        "code a careful user would write; *engine vs loop* compares with the authors' "
        "approach (every candidate's reasons re-evaluated in Python at every weight point). "
        "Loop times marked *extrapolated* ran on the stated fraction of the work and were "
        "scaled linearly.",
        "- Baselines are checked against the engine before they are timed (scores to "
        f"{config.atol:g}, winners wherever the engine's margin exceeds 1e-4); a mismatch "
        "stops the run.",
        "- The machine is shared and has 2 cores: compare ratios within one run, not times "
        "across runs. See docs/benchmarks.md.",
        "",
    ]
    return "\n".join(lines)


def _summary_row(section, row) -> list[str]:
    from ._harness import fmt_ratio, fmt_time

    limit = row.limit
    return [
        section.short,
        row.label,
        fmt_time(row.jax.steady),
        _timing_cell(row.numpy),
        fmt_ratio(row.speedup(row.numpy)),
        _timing_cell(row.python),
        fmt_ratio(row.speedup(row.python)),
        f"{100 * limit / row.jax.steady:.3g} %" if limit else "-",
    ]


# ---------------------------------------------------------------------------------------------
# Plot
# ---------------------------------------------------------------------------------------------


def plot_scaling(sections, path: Path, config) -> bool:
    """Two log-log panels: dense maps (time vs W) and reason kernels (time vs K T)."""
    by_key = {s.key: s for s in sections}
    panels = [k for k in ("dense", "planner") if k in by_key and by_key[k].rows]
    if not panels:
        return False
    if not os.environ.get("MPLBACKEND"):
        import matplotlib

        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxreasons.io._atomic import save_figure

    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 4.5), squeeze=False)
    titles = {
        "dense": ("Dense weight maps (K = 4)", "weight points W"),
        "planner": ("Reason kernels at planner scale", "candidate-steps K x T"),
    }
    markers = "osD^v<>"
    for ax, key in zip(axes[0], panels, strict=True):
        rows = sorted(by_key[key].rows, key=lambda r: r.size)
        groups = list(dict.fromkeys(r.group for r in rows))
        for g, group in enumerate(groups):
            members = [r for r in rows if r.group == group]
            x = [r.size for r in members]
            suffix = f", {group}" if group else ""
            mark = markers[g % len(markers)]
            series = [
                ("JAX engine" + suffix, [r.jax.steady for r in members], "-", "C0"),
                (
                    "NumPy baseline" + suffix,
                    [r.numpy.steady if r.numpy else None for r in members],
                    "-",
                    "C1",
                ),
                (
                    "authors' loop (extrapolated)" + suffix,
                    [r.python.steady if r.python else None for r in members],
                    "--",
                    "C3",
                ),
            ]
            for label, ys, style, colour in series:
                pts = [(a, b) for a, b in zip(x, ys, strict=True) if b]
                if pts:
                    ax.plot(
                        *zip(*pts, strict=True),
                        style,
                        marker=mark,
                        color=colour,
                        label=label,
                        alpha=1.0 if g == 0 else 0.75,
                    )
        # The machine's limits depend on the size only: one line each.
        by_size: dict[float, Any] = {}
        for r in rows:
            by_size.setdefault(r.size, r)
        sizes = sorted(by_size)
        for label, get, style, colour in (
            ("bare kernel", lambda r: r.bare.steady if r.bare else None, "x:", "C2"),
            ("bandwidth floor", lambda r: r.floor, ".:", "0.5"),
        ):
            pts = [(x0, get(by_size[x0])) for x0 in sizes if get(by_size[x0])]
            if pts:
                ax.plot(*zip(*pts, strict=True), style, color=colour, label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(titles[key][0])
        ax.set_xlabel(titles[key][1])
        ax.set_ylabel("time per call (s)")
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=7, ncol=1 if len(groups) <= 1 else 2)
    fig.suptitle(
        "jaxreasons CPU scaling" + (" (--quick: meaningless sizes)" if config.quick else "")
    )
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return True


if __name__ == "__main__":
    sys.exit(main())
