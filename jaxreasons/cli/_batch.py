"""``jaxreasons batch``: evaluate a collection of scenes, or pool their observed choices.

Exit status: 0 when every scene was used; 1 when the run finished but some scenes were bad
(each named on stderr, then a count); 2 on bad input, under ``--strict`` at the first bad
scene, or when ``--workers``/``--scheduler`` is asked for without the cluster extra.
"""

from __future__ import annotations

import argparse
import sys
import time

from jaxreasons._errors import InputError


class _Rate:
    """The project's progress bar, labelled with the scenes per second so far."""

    def __init__(self, label: str):
        from jaxreasons.cli._progress import ProgressBar

        self.label = label
        self.bar = ProgressBar(label)
        self.start = time.perf_counter()
        self.first: int | None = None

    def __call__(self, done: int, total: int | None) -> None:
        if self.first is None:
            self.first = done
        elapsed = max(time.perf_counter() - self.start, 1e-9)
        self.bar.label = f"{self.label} {(done - self.first) / elapsed:,.1f} scenes/s"
        self.bar(done, total)

    def close(self) -> None:
        self.bar.close()


def _settings(args: argparse.Namespace, weights: bool):
    from jaxreasons.batch import Settings

    parsed = None
    if weights and args.weights is not None:
        parsed = tuple(float(v) for v in _weights(args.weights))
    w_star = (
        None if args.w_star is None else tuple(float(v) for v in _weights(args.w_star, "--w-star"))
    )
    return Settings(
        weights=parsed,
        phi=args.phi,
        discount=args.discount,
        balance_variant=args.balance_variant,
        w_star=w_star,
        radius=not getattr(args, "no_radius", False),
    ).checked()


def _weights(text: str, field: str = "--weights") -> list[float]:
    """Comma-separated weights in agent order."""
    values = []
    for part in text.split(","):
        try:
            values.append(float(part))
        except ValueError:
            raise InputError(field, "comma-separated numbers in agent order", repr(text)) from None
    return values


def _report(summary, out: str, what: str) -> int:
    failed = len(summary.failed)
    rate = summary.evaluated / summary.seconds if summary.seconds > 0 else 0.0
    line = (
        f"{summary.total:,} scenes: {summary.evaluated:,} {what} in {summary.seconds:.1f} s "
        f"({rate:,.1f} scenes/s), {summary.already:,} already done, {failed:,} skipped "
        f"as bad; {summary.rows:,} rows in {out}"
    )
    sys.stdout.write(line + "\n")
    if failed:
        sys.stderr.write(
            f"jaxreasons batch: {failed} bad scene(s) skipped (see above); "
            "rerun after fixing them to add them\n"
        )
        return 1
    return 0


def _on_error(name: str, message: str) -> None:
    sys.stderr.write(f"jaxreasons batch: skipped scene {name}: {message}\n")


def _common(args: argparse.Namespace) -> dict:
    return {
        "dtype": args.dtype,
        "strict": args.strict,
        "workers": args.workers,
        "scheduler": args.scheduler,
        "block_size": args.block_size,
        "on_error": _on_error,
    }


def run_evaluate(args: argparse.Namespace) -> int:
    from jaxreasons.batch import evaluate_collection
    from jaxreasons.io import _atomic

    _atomic.check_output_file(args.out, "--out")
    if args.index is not None:  # the index page (docs/view.md): checked before any work
        from jaxreasons.view._page import require_plotly

        _atomic.check_output_dir(args.index, "--index")
        require_plotly()
    settings = _settings(args, weights=True)
    bar = _Rate("batch evaluate")
    try:
        summary = evaluate_collection(
            args.scenes, args.out, settings=settings, progress=bar, **_common(args)
        )
    finally:
        bar.close()
    status = _report(summary, args.out, "evaluated")
    if args.index is not None:
        from jaxreasons.view._index import write_index

        done = write_index(args.scenes, args.out, args.index, count=args.index_count)
        sys.stdout.write(f"wrote {done['index']} and {len(done['pages'])} scene pages\n")
    return status


def run_likelihood(args: argparse.Namespace) -> int:
    from jaxreasons.batch import likelihood_collection
    from jaxreasons.io import _atomic

    _atomic.check_output_dir(args.out, "--out")
    settings = _settings(args, weights=False)
    try:
        level = float(args.level)
    except ValueError:
        level = float("nan")
    if not 0.0 < level < 1.0:
        raise InputError("--level", "a probability in (0, 1), e.g. 0.95", repr(args.level))
    bar = _Rate("batch inverse --likelihood")
    try:
        result = likelihood_collection(
            args.scenes, args.out, settings=settings, progress=bar, level=level, **_common(args)
        )
    finally:
        bar.close()
    agents = result.agent_names

    def fmt(w) -> str:
        return ", ".join(f"{a} {float(v):.4f}" for a, v in zip(agents, w, strict=True))

    beta = f"beta {result.beta:.4g}"
    if result.beta_se is not None:
        beta += f" (se {result.beta_se:.3g})"
    if result.beta_at_bound:
        beta += " (at its upper bound: separable data)"
    lines = [
        f"pooled {len(result.scenes):,} observed scenes ({result.candidates:,} candidate rows) "
        f"in {result.blocks} blocks: logit fit by Newton, {result.iterations} iterations"
        + ("" if result.converged else " (NOT converged)"),
        f"max likelihood: {fmt(result.weight)}, {beta}, log-likelihood {result.log_likelihood:.4f}",
        f"{result.level:.0%} intervals: "
        + ", ".join(f"{a} [{lo:.4f}, {hi:.4f}]" for a, (lo, hi) in zip(agents, result.intervals)),
    ]
    sys.stdout.write("\n".join(lines) + "\n")
    return _report(result.summary, f"{args.out}/scores.parquet", "scored")


def run_pack(args: argparse.Namespace) -> int:
    from jaxreasons.batch import pack_collection

    count = pack_collection(args.scenes, args.out)
    sys.stdout.write(f"{args.out}: {count:,} scenes packed\n")
    return 0


def run_inverse(args: argparse.Namespace) -> int:
    from jaxreasons.batch import inverse_collection
    from jaxreasons.io import _atomic

    if args.likelihood:
        return run_likelihood(args)
    _atomic.check_output_dir(args.out, "--out")
    settings = _settings(args, weights=False)
    reference = None if args.reference is None else _weights(args.reference, "--reference")
    bar = _Rate("batch inverse")
    try:
        result = inverse_collection(
            args.scenes,
            args.out,
            settings=settings,
            reference=reference,
            progress=bar,
            **_common(args),
        )
    finally:
        bar.close()
    agents = result.region.agent_names

    def fmt(w) -> str:
        return ", ".join(f"{a} {float(v):.4f}" for a, v in zip(agents, w, strict=True))

    lines = [
        f"pooled {len(result.scenes):,} observed scenes: {result.constraints:,} hull "
        f"constraints of {result.candidates:,} candidate rows"
    ]
    if result.region.consistent:
        area = (
            result.region.exact_area
            if result.region.exact_area is not None
            else (result.region.area)
        )
        lines.append(f"consistent: a region of {100 * area:.3g}% of the simplex")
        lines.append(
            f"minimal shift from {fmt(result.minimal_shift.reference)}: "
            f"{fmt(result.minimal_shift.weight)} "
            f"(distance {result.minimal_shift.distance:.4f})"
        )
        lines.append(
            f"most balanced: {fmt(result.most_balanced.weight)} "
            f"(B = {result.most_balanced.balance:.4f})"
        )
        if result.region.note:
            lines.append(result.region.note)
    elif result.region.status == "unresolvable":
        lines.append(result.region.note)
    else:
        lines.append("inconsistent: no weight explains every observed choice")
        lines.append(f"conflicting scenes: {', '.join(result.conflicts)}")
        lines.append(
            f"least-violating weight: {fmt(result.region.inconsistency.least_violating)}"
            f" (explains {100 * result.region.inconsistency.explained_fraction:.1f}%)"
        )
    sys.stdout.write("\n".join(lines) + "\n")
    return _report(result.summary, f"{args.out}/constraints.parquet", "reduced")


def _shared(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenes",
        help="a folder of scene JSON files or a .jsonl file, one scene a line (docs/batch.md)",
    )
    p.add_argument(
        "--phi",
        default="mean",
        choices=["mean", "min", "discounted", "trapezoid"],
        help="temporal aggregation (default: mean, the paper's)",
    )
    p.add_argument(
        "--discount",
        type=float,
        default=0.95,
        help="per-step factor of --phi discounted (default 0.95)",
    )
    p.add_argument(
        "--balance-variant",
        default="formula",
        choices=["formula", "reported"],
        help="balance function (default: formula)",
    )
    p.add_argument("--w-star", metavar="P,D,C", help="ideal weights w* (default uniform)")
    p.add_argument(
        "--dtype",
        default=None,
        choices=["float32", "float64"],
        help="compute dtype (default: JAX's default float, float32)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="stop at the first bad scene (exit 2) instead of skipping it",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="run on a local Dask cluster of N worker processes (needs jaxreasons[cluster])",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster at ADDRESS, e.g. tcp://10.0.0.5:8786 "
        "(needs jaxreasons[cluster])",
    )
    p.add_argument(
        "--block-size",
        type=int,
        default=256,
        metavar="N",
        help="scenes per task and per part file (default 256)",
    )


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "batch",
        help="evaluate many scenes, or pool their observed choices",
        description="Batch work over a collection of scenes, in this process or on a Dask "
        "cluster. Exit status: 0 every scene used; 1 some bad scenes skipped (named on "
        "stderr); 2 bad input or --strict.",
    )
    sub = p.add_subparsers(dest="batch_command", metavar="ACTION", required=True)
    e = sub.add_parser(
        "evaluate",
        help="per-scene scores, winners, margins and stability radii to Parquet",
        description="Evaluate every scene of SCENES and write one row per scene to a Parquet "
        "table. A rerun with the same --out resumes: scenes already written are skipped.",
        epilog="example: jaxreasons batch evaluate scenes/ --out results.parquet "
        "--weights 0.2,0.6,0.2",
    )
    _shared(e)
    e.add_argument("--out", required=True, metavar="FILE", help="the Parquet table to write")
    e.add_argument(
        "--weights",
        metavar="P,D,C",
        help="agent weights in agent order for every scene (default: each scene's)",
    )
    e.add_argument(
        "--index",
        metavar="DIR",
        help="also write DIR/index.html linking the worst-margin and most contested scenes, "
        "each to its own interactive page (needs jaxreasons[view]; docs/view.md)",
    )
    e.add_argument(
        "--index-count",
        type=int,
        default=10,
        metavar="N",
        help="scenes in each list of --index (default 10)",
    )
    e.add_argument(
        "--no-radius",
        action="store_true",
        help="leave out the stability radius (the column is null)",
    )
    e.set_defaults(func=run_evaluate)
    i = sub.add_parser(
        "inverse",
        help="the weights consistent with every observed choice of SCENES",
        description="Pool the observed choices of SCENES: the consistent region, the minimal "
        "shift, the most balanced weight and, if none exists, the scenes that conflict.",
        epilog="example: jaxreasons batch inverse drive/ --out drive-inverse",
    )
    _shared(i)
    i.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="folder for constraints.parquet and inverse.json",
    )
    i.add_argument(
        "--reference",
        metavar="P,D,C",
        help="the point the minimal shift is measured from (default uniform)",
    )
    i.add_argument(
        "--likelihood",
        action="store_true",
        help="fit the logit (noisy-choice) model instead, as map-reduce over blocks: "
        "writes scores.parquet (resumable) and likelihood.json",
    )
    i.add_argument(
        "--level", default="0.95", help="level of the --likelihood intervals (default 0.95)"
    )
    i.set_defaults(func=run_inverse)
    pk = sub.add_parser(
        "pack",
        help="pack a folder or JSON-lines file of scenes into one Parquet collection",
        description="Write the scenes of SCENES (a folder of scene files, a JSON-lines file) "
        "into one packed collection, the candidates as columns (docs/batch.md); batch "
        "evaluate and batch inverse read it as they read the folder, faster.",
        epilog="example: jaxreasons batch pack steps/ --out steps.parquet",
    )
    pk.add_argument("scenes", help="a folder of scene files or a .jsonl file")
    pk.add_argument("--out", required=True, metavar="FILE", help="the .parquet file to write")
    pk.set_defaults(func=run_pack)
