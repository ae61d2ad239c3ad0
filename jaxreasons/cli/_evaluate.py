"""``jaxreasons evaluate``: score the candidates of one scenario file."""

from __future__ import annotations

import argparse
import math
import re
import sys
import warnings
from pathlib import Path

from jaxreasons._errors import InputError

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")

AGENT_ORDER = ("policymaker", "driver", "cyclist")


def parse_weights(text: str, names: tuple[str, ...] = AGENT_ORDER, field: str = "--weights"):
    """``"0.2,0.6,0.2"`` (agent order) or ``"driver=0.6,policymaker=0.2,cyclist=0.2"``."""
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if parts and all("=" in p for p in parts):
        out = {}
        for part in parts:
            key, _, value = part.partition("=")
            key = key.strip()
            if key in out:
                raise InputError(field, "each agent once", f"{key!r} twice")
            out[key] = _number(value, f"{field} {key}")
        return out
    if any("=" in p for p in parts):
        raise InputError(field, "either all NAME=VALUE or all plain numbers")
    if len(parts) != len(names):
        raise InputError(
            field, f"{len(names)} comma-separated weights ({','.join(names)})", repr(text)
        )
    return [_number(p, field) for p in parts]


def _number(text: str, field: str) -> float:
    """A command-line number: finite, written as a decimal (no ``nan``, ``inf``, ``1_0``)."""
    text = text.strip()
    if _NUMBER.fullmatch(text) is None:
        raise InputError(field, "a finite number", repr(text))
    value = float(text)
    if not math.isfinite(value):
        raise InputError(field, "a number a float64 can hold", repr(text))
    return value


def _table(report: dict) -> str:
    agents = list(report["weights"])
    header = ["candidate", *agents, "S_w", "S"]
    rows = []
    for name, entry in report["candidates"].items():
        mark = " *" if name == report["selected"] else ""
        rows.append(
            [
                name + mark,
                *(f"{entry[a]:.4f}" for a in agents),
                f"{entry['weighted']:.4f}",
                f"{entry['score']:.4f}",
            ]
        )
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(c.ljust(wd) for c, wd in zip(header, widths, strict=True))]
    lines += ["  ".join(c.ljust(wd) for c, wd in zip(r, widths, strict=True)) for r in rows]
    w = ", ".join(f"{a} {v:.4g}" for a, v in report["weights"].items())
    lines.append(
        f"weights: {w}; balance B = {report['balance']:.5f} "
        f"({report['balance_variant']}); selected: {report['selected']} (*)"
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from jaxreasons import _checks as check
    from jaxreasons.engine._evaluate import UninformativeReasonWarning, evaluate
    from jaxreasons.io import _atomic as _files
    from jaxreasons.io._json import dumps_json
    from jaxreasons.io._scenario_file import load_scenario

    if args.out:
        _files.check_output_file(args.out, "--out")
        _files.check_not_input([Path(args.out)], [Path(args.scenario)])
    scenario = load_scenario(args.scenario)
    weights = None
    if args.weights is not None:
        weights = check.simplex_weights(
            parse_weights(args.weights, scenario.agent_names), scenario.agent_names, "--weights"
        )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UninformativeReasonWarning)
        result = evaluate(scenario, weights, phi=args.phi, balance_variant=args.balance_variant)
    for w in caught:
        if issubclass(w.category, UninformativeReasonWarning):
            print(f"jaxreasons evaluate: warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    report = result.to_dict()
    bad = [
        name
        for name, entry in report["candidates"].items()
        if not all(math.isfinite(v) for k, v in entry.items() if k != "reasons")
    ]
    if bad:
        raise InputError(
            str(args.scenario),
            "values the compute dtype can hold",
            f"non-finite scores for {', '.join(bad)}",
        )
    report["scenario"] = str(args.scenario)
    text = dumps_json(report) if args.json else _table(report)
    if args.out:
        _files.write_json(args.out, report)
    sys.stdout.write(text + "\n")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="score the candidates of a scenario file",
        description="Score every candidate trajectory of SCENARIO (JSON, format 1 or 2) against "
        "the agents' reasons and select the best-aligned one.",
        epilog="example: jaxreasons evaluate jaxreasons/data/example.json --weights 0.2,0.6,0.2",
    )
    p.add_argument("scenario", help="scenario JSON file (docs/scenario-format.md)")
    p.add_argument(
        "--weights",
        metavar="P,D,C",
        help="agent weights in agent order, or NAME=VALUE pairs (default: the file's)",
    )
    p.add_argument(
        "--phi",
        default="mean",
        choices=["mean", "min", "discounted", "trapezoid"],
        help="temporal aggregation (default: mean, the paper's)",
    )
    p.add_argument(
        "--balance-variant",
        default="formula",
        choices=["formula", "reported"],
        help="balance function: the printed formula or the variant matching the "
        "paper's reported 0.487 (default: formula)",
    )
    p.add_argument("--json", action="store_true", help="print the JSON report instead of a table")
    p.add_argument("--out", metavar="FILE", help="also write the JSON report to FILE")
    p.set_defaults(func=run)
