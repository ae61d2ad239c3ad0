"""``python -m jaxreasons.paper.search``: rerun the search behind the ``claims-fitted`` preset.

Runs :func:`jaxreasons.paper._search.search` (seed 0, the full budget: about a minute on two
cores), the fragility table and the area sensitivities at the setting found, and writes them
to ``jaxreasons/paper/claims_fitted.json`` (the values the preset reads), or to ``--out``.
``--budget tiny`` is the tests' budget (seconds; it may find nothing).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

FITTED_PATH = Path(__file__).with_name("claims_fitted.json")
COMMAND = "python -m jaxreasons.paper.search"


def run_search(budget: str = "full", seed: int = 0) -> dict[str, Any]:
    """The search, fragility and sensitivity as the JSON document the preset reads."""
    import jax

    from jaxreasons.paper import _fragility, _search
    from jaxreasons.paper import _space as sp

    b = _search.FULL if budget == "full" else _search.TINY
    ev = sp.Evaluator(batch=b.batch)
    result = _search.search(b, seed=seed, ev=ev)
    doc: dict[str, Any] = {
        "format": 1,
        "command": f"{COMMAND} --seed {seed}" + ("" if budget == "full" else f" --budget {budget}"),
        "dtype": str(ev.dtype),
        "jax": jax.__version__,
        "space": [
            {
                "name": r.name,
                "low": r.low,
                "high": r.high,
                "default": r.default,
                "unit": r.unit,
                "group": r.group,
                "why": r.why,
            }
            for r in sp.SPACE
        ],
        "claims": dict(sp.CLAIM_WORDS),
        "search": result.to_dict(),
    }
    if result.theta is not None:
        doc["fragility"] = _fragility.fragility(ev, result.theta)
        doc["sensitivity"] = _fragility.sensitivity(ev, result.theta)
        doc["sensitivity_default"] = _fragility.sensitivity(ev, sp.DEFAULT)
    return doc


def main(argv: list[str] | None = None) -> int:
    from jaxreasons import _checks as check
    from jaxreasons._errors import InputError
    from jaxreasons.io import _atomic as files

    p = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0, help="seed of every random stage (default 0)")
    p.add_argument("--budget", choices=("full", "tiny"), default="full")
    p.add_argument(
        "--out", metavar="FILE", default=str(FITTED_PATH), help="JSON file to write (atomically)"
    )
    args = p.parse_args(argv)
    try:
        check.integer(args.seed, "--seed", 0)
        out = files.check_output_file(args.out)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    doc = run_search(args.budget, args.seed)
    files.write_json(out, doc, indent=1)
    s = doc["search"]
    if s["found"]:
        print(
            f"found by {s['found_by']} ({' + '.join(s['chain'])}): distance {s['distance']:.4f} "
            f"in {s['elapsed_s']:.1f} s, {s['evaluated']} settings evaluated"
        )
    else:
        print(f"no setting passes; largest subsets: {s['subsets']}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
