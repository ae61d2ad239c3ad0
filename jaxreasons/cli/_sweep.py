"""``jaxreasons sweep FILE.toml [--out DIR]``: run a declarative sweep (docs/sweep-format.md).

The definition is read and checked by :mod:`jaxreasons.io._sweep_def` and its sizes by
:mod:`jaxreasons.io._sweep_plan`; this module checks the output folder, runs that preflight,
calls the library and writes the files.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons.cli._progress import ProgressBar
from jaxreasons.io import _atomic as _files
from jaxreasons.io import _sweep_def as sweep_def
from jaxreasons.io import _sweep_plan as sweep_plan

OUTPUT_NAMES = (
    "sweep.npz",
    "points.csv",
    "regions.csv",
    "acceptability.csv",
    "summary.json",
    "winner_map.png",
    "balance_map.png",
    "acceptability.png",
    "parameter_map.npz",
    "parameter_map.csv",
    "parameter_map.png",
)
FIGURE_MAX_POINTS = 80_000
#: Uniform weights of the Monte Carlo regions (``--oversize monte-carlo``).
REGION_SAMPLES = 1_000_000
FIGURE_DIVISIONS = 200


def _csv_text(header: list[str], rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buf.getvalue()


def _join_rows(block) -> np.ndarray:
    buf = io.StringIO()
    np.savetxt(buf, block, delimiter=",", fmt="%.9g")
    return np.array(buf.getvalue().splitlines())


def _cell(text: str) -> str:
    """A CSV cell: quoted when the name holds a comma, a quote or a line break."""
    if any(c in text for c in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _points_csv(path: Path, weights, result, agents, cands) -> None:
    cols = [np.asarray(weights, np.float64)]
    names = [f"w_{a}" for a in agents]
    cols += [
        np.asarray(result.margin, np.float64)[:, None],
        np.asarray(result.best, np.float64)[:, None],
    ]
    names += ["margin", "best"]
    if result.balance is not None:
        cols.append(np.asarray(result.balance, np.float64)[:, None])
        names.append("balance")
    if result.scores is not None:
        cols.append(np.asarray(result.scores, np.float64))
        names += [f"score_{c}" for c in cands]
    table = np.concatenate(cols, axis=1)
    label = np.array([_cell(c) for c in cands] + ["tie"])
    winner = np.asarray(result.winner)

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(",".join(_cell(c) for c in ["winner", *names]) + "\n")
            step = 100_000
            for s in range(0, table.shape[0], step):
                body = np.char.add(
                    np.char.add(label[winner[s : s + step]], ","), _join_rows(table[s : s + step])
                )
                fh.write("\n".join(body.tolist()) + "\n")

    _files.write_with(path, write)


def _sweep_points(defn, plan, scores, n, chunk, opts, bar):
    """Per-point sweep (``SweepResult``, weights) or streamed counts (``SweepSummary``, None)."""
    import jax

    from jaxreasons.weights._simplex import (
        dirichlet_blocks,
        dirichlet_samples,
        simplex_grid,
        simplex_grid_blocks,
    )
    from jaxreasons.weights._sweep import sweep, sweep_summary

    spec = defn.weights
    if plan.streamed:
        if spec.divisions is not None:
            blocks = simplex_grid_blocks(
                n, spec.divisions, sweep_plan.STREAM_BLOCK, dtype=scores.dtype
            )
        else:
            blocks = dirichlet_blocks(
                spec.seed, n, spec.samples, sweep_plan.STREAM_BLOCK, dtype=scores.dtype
            )
        summary = sweep_summary(
            scores,
            blocks,
            chunk_size=chunk,
            progress=lambda done, _: bar(done, plan.points),
            **opts,
        )
        return summary, None
    if spec.divisions is not None:
        weights = simplex_grid(n, spec.divisions, dtype=scores.dtype)
    else:
        weights = dirichlet_samples(spec.seed, n, spec.samples, dtype=scores.dtype)
    result = sweep(
        scores, weights, chunk_size=chunk, keep_scores=plan.keep_scores, progress=bar, **opts
    )
    jax.block_until_ready(result.winner)
    return result, weights


def _run_weights(defn, loaded, out: Path, log, oversize: str = "raise") -> dict:
    import jax.numpy as jnp

    from jaxreasons.weights import rank_acceptability
    from jaxreasons.weights._simplex import dirichlet_samples, simplex_grid
    from jaxreasons.weights._sweep import sweep

    spec, output = defn.weights, defn.output
    scores = jnp.asarray(loaded.scores, dtype=jnp.result_type(float))
    cands, agents = loaded.candidates, loaded.agents
    k, n = scores.shape
    opts = sweep_def.resolve_options(defn, n)
    plan = sweep_plan.plan_weights(defn, k, n, scores.dtype.itemsize)
    num = plan.points
    if spec.divisions is not None:
        point_kind = f"lattice, divisions {spec.divisions}"
    else:
        point_kind = f"{num} Dirichlet(1) samples, seed {spec.seed}"
    if plan.streamed:
        log(
            f"streaming {num:,} points: per-point outputs (about "
            f"{num * plan.point_bytes / 2**30:.3g} GB) exceed the memory limit of "
            f"{check.memory_limit() / 2**30:.3g} GB, so only win counts are kept"
        )
    # before the sweep, so that a size refused up front costs nothing
    regions = _regions(np.asarray(scores), cands, oversize) if spec.regions else None
    bar = ProgressBar("sweep")
    t0 = time.perf_counter()
    try:
        result, weights = _sweep_points(defn, plan, scores, n, spec.chunk_size, opts, bar)
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    if plan.streamed:
        counts = np.concatenate([[result.ties], result.counts])
    else:
        counts = np.bincount(np.asarray(result.winner) + 1, minlength=k + 1)
    acc = None
    if spec.acceptability_samples:
        acc = rank_acceptability(
            scores,
            dirichlet_samples(spec.seed + 1, n, spec.acceptability_samples, dtype=scores.dtype),
        )
    arrays: dict[str, Any] = {
        "agent_scores": np.asarray(scores),
        "candidates": np.array(cands),
        "agents": np.array(agents),
    }
    if plan.streamed:
        arrays.update(
            points_won=result.counts,
            ties=np.int64(result.ties),
            fraction_won=result.fraction,
            standard_error=result.standard_error,
        )
    else:
        arrays.update(
            weights=np.asarray(weights),
            winner=np.asarray(result.winner),
            margin=np.asarray(result.margin),
            best=np.asarray(result.best),
        )
        if result.scores is not None:
            arrays["scores"] = np.asarray(result.scores)
            arrays["balance"] = np.asarray(result.balance)
    if regions is not None:
        arrays["region_area"] = np.array([r.area for r in regions])
        arrays["region_centroid"] = np.array([r.centroid for r in regions])
        arrays["region_standard_error"] = np.array([r.standard_error for r in regions])
    if acc is not None:
        arrays["rank_acceptability"] = acc.rank
        arrays["pairwise_winning"] = acc.pairwise
        arrays["central_weights"] = acc.central_weights
    written = [_files.save_npz(out / "sweep.npz", **arrays)]
    if output.points_csv and not plan.streamed:
        path = out / "points.csv"
        _points_csv(path, weights, result, agents, cands)
        written.append(path)
    rows = []
    for a in range(k):
        row = [cands[a], counts[a + 1], f"{counts[a + 1] / num:.6g}"]
        if regions is not None:
            r = regions[a]
            row += [
                f"{r.area:.9g}",
                str(r.can_win).lower(),
                *(f"{x:.6g}" for x in (r.centroid if r.can_win else [math.nan] * n)),
                " ".join(";".join(f"{x:.6g}" for x in v) for v in r.vertices),
                r.method,
                f"{r.standard_error:.6g}",
            ]
        rows.append(row)
    header = ["candidate", "points_won", "fraction_won"]
    if regions is not None:
        header += ["exact_area", "can_win", *(f"centroid_{a}" for a in agents), "vertices"]
        header += ["area_method", "area_standard_error"]
    written.append(_files.write_text(out / "regions.csv", _csv_text(header, rows)))
    if acc is not None:
        header = [
            "candidate",
            *(f"rank_{r + 1}" for r in range(k)),
            *(f"se_rank_{r + 1}" for r in range(k)),
            *(f"beats_{c}" for c in cands),
            *(f"central_{a}" for a in agents),
        ]
        rows = [
            [
                cands[a],
                *(f"{x:.6g}" for x in acc.rank[a]),
                *(f"{x:.3g}" for x in acc.standard_error[a]),
                *(f"{x:.6g}" for x in acc.pairwise[a]),
                *(f"{x:.6g}" for x in acc.central_weights[a]),
            ]
            for a in range(k)
        ]
        written.append(_files.write_text(out / "acceptability.csv", _csv_text(header, rows)))
    if output.figures:
        from jaxreasons.plot._figures import acceptability_figure, field_figure, winner_map_figure

        figs = []
        if n == 3:
            # A figure cannot show more than ~100k lattice cells: beyond that (or for samples,
            # or a streamed run) draw a 0.005 lattice; the exact region edges go over it.
            fw, fres = weights, result
            if spec.divisions is None or plan.streamed or num > FIGURE_MAX_POINTS:
                fw = simplex_grid(3, FIGURE_DIVISIONS, dtype=scores.dtype)
                fres = sweep(scores, fw, chunk_size=spec.chunk_size, **opts)
            figs.append(
                (
                    "winner_map.png",
                    winner_map_figure(
                        fw,
                        fres.winner,
                        agents,
                        cands,
                        regions=regions,
                        best=fres.best,
                        title=defn.title,
                    ),
                )
            )
            figs.append(
                (
                    "balance_map.png",
                    field_figure(
                        fw,
                        fres.balance,
                        agents,
                        label="balance B",
                        contours=[0.2, 0.4, 0.6, 0.8],
                        title=f"agent balance B(w) ({opts['balance_variant']})",
                    ),
                )
            )
        figs.append(
            (
                "acceptability.png",
                acceptability_figure(
                    cands,
                    None if acc is None else acc.rank,
                    None if regions is None else [r.area for r in regions],
                    None if acc is None else acc.standard_error,
                ),
            )
        )
        import matplotlib.pyplot as plt

        for name, fig in figs:
            written.append(_files.save_figure(fig, out / name, dpi=output.dpi))
            plt.close(fig)
    log(
        f"{num:,} weight points ({point_kind}) x {k} candidates in {elapsed:.2f} s; "
        f"ties: {counts[0]:,}"
    )
    width = max(12, *(len(c) + 2 for c in cands))
    title = f"{'candidate':<{width}}{'grid share':>11}"
    estimated = regions is not None and regions[0].method == "monte_carlo"
    if regions is not None:
        title += f"{'MC area' if estimated else 'exact area':>12}  centroid ({', '.join(agents)})"
    if regions is not None and estimated:
        se = max(r.standard_error for r in regions)
        log(f"winner regions by Monte Carlo: {REGION_SAMPLES:,} weights, largest SE {se:.2g}")
    log(title)
    for a in range(k):
        line = f"{cands[a]:<{width}}{counts[a + 1] / num:>11.4f}"
        if regions is not None:
            r = regions[a]
            cen = ", ".join(f"{x:.3f}" for x in r.centroid) if r.can_win else "cannot win"
            line += f"{r.area:>12.4f}  {cen}"
        log(line)
    return {
        "kind": "weights",
        "regions": None if regions is None else ("monte_carlo" if estimated else "exact"),
        "points": num,
        "streamed": plan.streamed,
        "seconds": elapsed,
        "files": [str(p) for p in written],
    }


def _regions(scores: np.ndarray, cands, oversize: str):
    """Exact winner regions, or Monte Carlo ones over the vertex bound (``--oversize``)."""
    from jaxreasons._errors import InputError
    from jaxreasons.weights import winner_regions
    from jaxreasons.weights._regions import MAX_VERTICES

    try:
        return winner_regions(
            scores,
            cands,
            method="auto" if oversize == "monte-carlo" else "exact",
            num_samples=REGION_SAMPLES,
        )
    except InputError as err:
        if err.field != "agent_scores" or "max_vertices" not in err.expected:
            raise
        raise InputError(
            "weights.regions",
            f"exact winner regions of at most {MAX_VERTICES:,} vertices (upper bound theorem); "
            "pass --oversize monte-carlo for a Monte Carlo estimate with its standard error, "
            "or set regions = false",
            err.got,
        ) from None


def _run_parameters(defn, loaded, out: Path, log) -> dict:
    from jaxreasons.weights._parameter_maps import parameter_map

    spec, output = defn.parameters, defn.output
    cands, agents, scenario = loaded.candidates, loaded.agents, loaded.scenario
    k, n = loaded.scores.shape
    opts = sweep_def.resolve_options(defn, n)
    weights = sweep_def.parameter_weights(defn, agents)
    steps = int(np.shape(scenario.candidates.x)[-1])
    sweep_plan.plan_parameters(defn, k, n, steps, np.dtype(scenario.dt.dtype).itemsize)
    axes = {axis.name: axis.values() for axis in spec.axes}
    t0 = time.perf_counter()
    pm = parameter_map(scenario, axes, weights, regions=spec.regions, **opts, **loaded.score_kwargs)
    elapsed = time.perf_counter() - t0
    winner = np.asarray(pm.winner)
    arrays: dict[str, Any] = {
        f"values_{name}": v for name, v in zip(pm.names, pm.values, strict=True)
    }
    arrays.update(
        parameters=np.array(pm.names),
        agent_scores=np.asarray(pm.agent_scores),
        scores=np.asarray(pm.scores),
        winner=winner,
        margin=np.asarray(pm.margin),
        weights=np.asarray(pm.weights),
        candidates=np.array(cands),
        agents=np.array(agents),
    )
    if pm.areas is not None:
        arrays["region_area"] = pm.areas
        arrays["region_centroid"] = pm.centroids
    written = [_files.save_npz(out / "parameter_map.npz", **arrays)]
    grids = np.meshgrid(*pm.values, indexing="ij")
    flat = [g.reshape(-1) for g in grids]
    label = list(cands) + ["tie"]
    scores = np.asarray(pm.scores).reshape(-1, len(cands))
    areas = None if pm.areas is None else pm.areas.reshape(-1, len(cands))
    margin = np.asarray(pm.margin).reshape(-1)
    header = [*pm.names, "winner", "margin", *(f"score_{c}" for c in cands)]
    if areas is not None:
        header += [f"area_{c}" for c in cands]
    rows = []
    for g in range(flat[0].size):
        row = [f"{f[g]:.6g}" for f in flat] + [label[winner.reshape(-1)[g]], f"{margin[g]:.6g}"]
        row += [f"{x:.6g}" for x in scores[g]]
        if areas is not None:
            row += [f"{x:.6g}" for x in areas[g]]
        rows.append(row)
    written.append(_files.write_text(out / "parameter_map.csv", _csv_text(header, rows)))
    if output.figures:
        import matplotlib.pyplot as plt

        from jaxreasons.plot._figures import parameter_map_figure

        fig = parameter_map_figure(pm, title=defn.title)
        written.append(_files.save_figure(fig, out / "parameter_map.png", dpi=output.dpi))
        plt.close(fig)
    shape = " x ".join(f"{name} ({len(v)})" for name, v in zip(pm.names, pm.values, strict=True))
    log(
        f"parameter map {shape}: {flat[0].size} grid points in {elapsed:.2f} s, "
        f"w = ({', '.join(f'{x:.3g}' for x in np.asarray(pm.weights))})"
    )
    counts = np.bincount(winner.reshape(-1) + 1, minlength=len(cands) + 1)
    width = max(12, *(len(c) for c in cands))
    for a, c in enumerate(cands):
        line = f"{c:<{width}} wins at {counts[a + 1]:>6} grid points"
        if areas is not None:
            line += f"; region area {areas[:, a].min():.3f} .. {areas[:, a].max():.3f}"
        log(line)
    if counts[0]:
        log(f"{'tie':<{width}} at {counts[0]:>6} grid points")
    return {
        "kind": "parameters",
        "points": int(flat[0].size),
        "seconds": elapsed,
        "files": [str(p) for p in written],
    }


def run(args: argparse.Namespace) -> int:
    path = Path(args.file)
    defn = sweep_def.read_sweep_definition(path)
    if args.out is not None:
        _files.check_output_dir(args.out, "--out")
    out = Path(args.out) if args.out is not None else Path("sweep-out") / path.stem
    _files.check_output_dir(out, "--out" if args.out is not None else "output folder")
    inputs = [path]
    if defn.scores.file is not None:
        inputs.append(defn.base / defn.scores.file)
    if defn.scores.scenario is not None:
        inputs.append(sweep_def.scenario_path(defn))
    _files.check_not_input([out / name for name in OUTPUT_NAMES], inputs)
    loaded = sweep_def.load_scores(defn)
    if loaded.scenario is not None:
        check.score_matrix(loaded.scores, f"{sweep_def.scenario_path(defn)}: agent scores")

    def log(text: str) -> None:
        print(text)

    if defn.title:
        log(defn.title)
    if defn.kind == "weights":
        summary = _run_weights(defn, loaded, out, log, args.oversize)
    else:
        summary = _run_parameters(defn, loaded, out, log)
    summary.update(
        definition=str(path),
        title=defn.title,
        candidates=list(loaded.candidates),
        agents=list(loaded.agents),
    )
    summary["files"].append(str(out / "summary.json"))
    _files.write_json(out / "summary.json", summary)
    print(f"wrote {len(summary['files'])} files to {out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a declarative sweep definition (TOML)",
        description="Run the weight map or parameter map defined in FILE.toml "
        "(docs/sweep-format.md): write NPZ and CSV data and PNG figures to DIR and print "
        "the winner areas.",
        epilog="example: jaxreasons sweep sweeps/paper_weights.toml --out out/paper",
    )
    p.add_argument("file", help="sweep definition (TOML)")
    p.add_argument(
        "--out", metavar="DIR", default=None, help="output folder (default: sweep-out/<FILE stem>)"
    )
    p.add_argument(
        "--oversize",
        choices=("raise", "monte-carlo"),
        default="raise",
        help="when exact winner regions would exceed the vertex bound (n >= 4): refuse in "
        "one line (raise, the default) or estimate them by Monte Carlo with standard errors",
    )
    p.set_defaults(func=run)
