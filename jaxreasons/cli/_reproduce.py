"""``jaxreasons reproduce``: the paper's overtaking experiment, every figure and the report."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

DEFAULT_OUT = "jaxreasons-reproduce"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="run the paper's overtaking experiment: figures, table, claims",
        description="Build the overtaking scenario, run the history up to the 0.7 trigger, "
        "generate T1-T4 from the trigger state, evaluate them at equal weights, sweep the "
        "weight simplex with exact winner regions, and check the paper's claims. Writes "
        "scenario, timeline, balance and weight_map figures (PNG and PDF), report.md and "
        "report.json into DIR and prints the results table.",
    )
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT,
                   help=f"output folder (default ./{DEFAULT_OUT}); must be empty or new "
                   "unless --force")
    p.add_argument("--preset", choices=("paper", "authors-code"), default="paper",
                   help="scenario values: the paper's (default) or the authors' code's")
    p.add_argument("--force", action="store_true",
                   help="write into DIR even if it is not empty (files of the same name are "
                   "replaced)")
    p.add_argument("--divisions", type=int, default=300, metavar="N",
                   help="weight lattice resolution, spacing 1/N (default 300: 45,451 points)")
    p.add_argument("--dpi", type=int, default=300, help="resolution of the PNG figures "
                   "(default 300)")
    p.add_argument("--no-figures", action="store_true", help="write only the report files")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from jaxreasons._errors import InputError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", "a folder", f"{out} is a file")
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise InputError("--out", "an empty or new folder (or --force to write into it)",
                         f"{out} is not empty")
    if args.divisions < 2:
        raise InputError("--divisions", "an integer >= 2", str(args.divisions))
    if args.dpi < 10:
        raise InputError("--dpi", "an integer >= 10", str(args.dpi))
    start = time.perf_counter()
    from jaxreasons.paper._reproduce import reproduce, write_report

    rep = reproduce(args.preset, divisions=args.divisions)
    written = write_report(rep, out, figures=not args.no_figures, dpi=args.dpi)
    print(rep.summary_text())
    print()
    print(f"wrote {len(written)} files to {out}/ in {time.perf_counter() - start:.1f} s: "
          + ", ".join(p.name for p in written))
    return 0
