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


def _num(v: float) -> str:
    return f"{v:.3g}"


def tables_markdown(doc: dict[str, Any]) -> str:
    """The docs' tables (docs/overtaking.md) from a stored document: the setting, the
    fragility, and the one-sided area sensitivities."""
    lines = [
        "| value | range | default | fitted | can move down | can move up |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in doc["fragility"]:
        unit = "" if r["unit"] == "1" else f" {r['unit']}"

        def move(v: float | None, claim: str | None, room: float) -> str:
            if v is None:
                return f"to the end ({_num(room)})"
            return f"{_num(v)} ({claim})"

        lines.append(
            f"| `{r['name']}` | {r['low']:g}-{r['high']:g}{unit} | {r['default']:g} "
            f"| {r['value']:.4g} | {move(r['down'], r['down_claim'], r['value'] - r['low'])} "
            f"| {move(r['up'], r['up_claim'], r['high'] - r['value'])} |"
        )
    sens = doc["sensitivity"]
    names = ("T1", "T2", "T3", "T4")
    lines += [
        "",
        "| value | " + " | ".join(f"{k} down / up" for k in names) + " |",
        "| --- | " + " | ".join("---" for _ in names) + " |",
    ]
    for r in doc["fragility"]:
        down, up = sens["d_area_du_down"][r["name"]], sens["d_area_du_up"][r["name"]]
        lines.append(
            f"| `{r['name']}` | "
            + " | ".join(f"{down[k]:+.2f} / {up[k]:+.2f}" for k in names)
            + " |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from jaxreasons import _checks as check
    from jaxreasons._errors import InputError
    from jaxreasons.io import _atomic as files

    p = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0, help="seed of every random stage (default 0)")
    p.add_argument("--budget", choices=("full", "tiny"), default="full")
    p.add_argument(
        "--out",
        metavar="FILE",
        default=None,
        help="JSON file to write (atomically); default the preset's file, with the full "
        "budget only",
    )
    p.add_argument(
        "--tables",
        action="store_true",
        help="print the docs' markdown tables from the stored document and exit (no search)",
    )
    args = p.parse_args(argv)
    if args.tables:
        import json

        print(tables_markdown(json.loads(FITTED_PATH.read_text())))
        return 0
    try:
        check.integer(args.seed, "--seed", 0)
        if args.out is None and args.budget != "full":
            raise InputError(
                "--out", "a file path (only the full budget replaces the stored preset)", "none"
            )
        out = files.check_output_file(FITTED_PATH if args.out is None else args.out)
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
