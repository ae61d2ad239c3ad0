"""``jaxreasons bench``: run the CPU benchmark harness of a source checkout.

The harness (``benchmarks/``) is not part of the installed package: it needs the repository's
baselines and writes ``benchmarks/RESULTS.md``. This command finds a checkout (the folder
above an editable install's package, or the current folder and its parents) and runs
``python -m benchmarks`` there; without a checkout it says where to get one and exits 2.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

_HINT = (
    "the benchmarks ship with the source repository, not the installed package: clone "
    "it and run `python -m benchmarks` (or `jaxreasons bench`) from its root; see "
    "docs/benchmarks.md"
)


def find_checkout(start: Path | None = None) -> Path | None:
    """The repository root holding ``benchmarks/__main__.py`` beside ``jaxreasons/``, if any.

    Looked for above the imported package first (an editable install or a run from the
    checkout), then in ``start`` (default: the current folder) and its parents.
    """
    package = Path(__file__).resolve().parent.parent
    candidates = [package.parent]
    here = (start or Path.cwd()).resolve()
    candidates += [here, *here.parents]
    for root in candidates:
        if (root / "benchmarks" / "__main__.py").is_file() and (root / "jaxreasons").is_dir():
            return root
    return None


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bench",
        help="run the CPU benchmarks (needs a source checkout)",
        description="Run the CPU benchmark harness of a jaxreasons source checkout "
        "(`python -m benchmarks` in its root) and write RESULTS.md and "
        "scaling.png. " + _HINT[0].upper() + _HINT[1:] + ".",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="tiny sizes, few repeats (checks the harness; timings meaningless)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="results file (default: benchmarks/RESULTS.md in the checkout)",
    )
    p.add_argument(
        "--dtype",
        choices=("float32", "float64"),
        default=None,
        help="float dtype of engine and NumPy baseline (default float32)",
    )
    p.add_argument(
        "--only",
        nargs="+",
        metavar="WORKLOAD",
        default=None,
        help="run only some workloads (paper dense planner agents inverse stream cold)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from jaxreasons.io._atomic import check_output_file

    if args.out is not None:
        check_output_file(args.out, "--out")
    root = find_checkout()
    if root is None:
        print(f"jaxreasons bench: error: no source checkout found; {_HINT}", file=sys.stderr)
        return 2
    argv = [sys.executable, "-m", "benchmarks"]
    if args.quick:
        argv.append("--quick")
    if args.out is not None:
        argv += ["--out", str(Path(args.out).resolve())]
    if args.dtype is not None:
        argv += ["--dtype", args.dtype]
    if args.only:
        argv += ["--only", *args.only]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    print(f"jaxreasons bench: running the harness of {root}", file=sys.stderr)
    return subprocess.call(argv, cwd=root, env=env)
