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
    p.add_argument(
        "--out",
        metavar="DIR",
        default=DEFAULT_OUT,
        help=f"output folder (default ./{DEFAULT_OUT}); must be empty or new unless --force",
    )
    p.add_argument(
        "--preset",
        choices=("paper", "authors-code", "claims-fitted"),
        default="paper",
        help="scenario values: the paper's (default), the authors' code's, or claims-fitted: "
        "the setting nearest the defaults under which every parameter-dependent claim holds, "
        "from python -m jaxreasons.paper.search (docs/overtaking.md)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="write into DIR even if it is not empty (files of the same name are replaced)",
    )
    p.add_argument(
        "--divisions",
        type=int,
        default=300,
        metavar="N",
        help="weight lattice resolution, spacing 1/N, 2 to 1000 (default 300: 45,451 points)",
    )
    p.add_argument(
        "--dpi",
        type=int,
        default=300,
        help="resolution of the PNG figures, 10 to 1200 (default 300)",
    )
    p.add_argument("--no-figures", action="store_true", help="write only the report files")
    p.set_defaults(func=run)


#: Largest lattice resolution accepted: 1,000 divisions is 501,501 points, about a minute.
MAX_DIVISIONS = 1000
#: Largest figure resolution (dots per inch).
MAX_DPI = 1200


def run(args: argparse.Namespace) -> int:
    from jaxreasons import _checks as check
    from jaxreasons.io import _atomic as _files

    out = Path(args.out)
    _files.check_output_dir(out, "--out", allow_nonempty=args.force)
    check.integer(args.divisions, "--divisions", 2, MAX_DIVISIONS)
    check.integer(args.dpi, "--dpi", 10, MAX_DPI)
    points = (args.divisions + 1) * (args.divisions + 2) // 2
    check.fits_memory("--divisions", args.divisions, points * 400)
    start = time.perf_counter()
    from jaxreasons.paper._reproduce import reproduce, write_report

    rep = reproduce(args.preset, divisions=args.divisions)
    written = write_report(rep, out, figures=not args.no_figures, dpi=args.dpi)
    if not args.no_figures:  # the interactive page (docs/view.md), where the view extra is
        from jaxreasons.view import write_view_if_available

        page = write_view_if_available(
            out / "view.html", rep.case.scenario, title=f"reproduce ({args.preset} preset)"
        )
        written = [*written, page] if page is not None else written
    print(rep.summary_text())
    print()
    print(
        f"wrote {len(written)} files to {out}/ in {time.perf_counter() - start:.1f} s: "
        + ", ".join(p.name for p in written)
    )
    return 0
