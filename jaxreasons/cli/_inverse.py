"""``jaxreasons inverse``: which weights are consistent with an observed choice.

Examples::

    jaxreasons inverse jaxreasons/data/example.json --observed T4 --out out/
    jaxreasons inverse --scores scores.csv --observed T2 --threshold 0.7 --reference 0.2,0.6,0.2
    jaxreasons inverse a.json b.json --observed T1 --observed T3 --order cyclist>=driver --json

A scores file is a CSV with a header row (first cell ignored, then the agent names) and one row
per candidate (its name, then its agent scores), or JSON: ``{"agents": [...], "candidates":
[...], "scores": [[...], ...]}`` or ``{"candidates": {NAME: {AGENT: score, ...}, ...}}`` (the
shape ``jaxreasons evaluate --json`` prints).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from jaxreasons._errors import InputError
from jaxreasons.cli._evaluate import _number as _float


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "inverse", help="weights consistent with observed choices (inverse interpretability)",
        description="Find every agent weight under which the observed candidate wins (for one "
        "scene or several), the consistent weight nearest a reference (minimal shift), the most "
        "balanced consistent weight, and, for conflicting observations, the least-violating "
        "weight and the conflicting ones. Gradient-based (optax), verified by exact "
        "evaluation, with the exact polytope where the problem is linear.",
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO.json",
                   help="scenario file(s), one scene each")
    p.add_argument("--scores", action="append", default=[], metavar="FILE",
                   help="a (K, n) agent-score matrix as CSV or JSON (repeatable, one scene each)")
    p.add_argument("--observed", action="append", required=True, metavar="NAME_OR_INDEX",
                   help="the chosen candidate, one per scene in order (scenarios, then scores)")
    p.add_argument("--threshold", type=float, default=None,
                   help="the chosen score B*S_w must also be >= this (e.g. 0.7)")
    p.add_argument("--reference", default=None, metavar="W1,W2,...",
                   help="reference weight for the minimal shift (default equal weights)")
    p.add_argument("--bound", action="append", default=[], metavar="AGENT=LO:HI",
                   help="prior bound on one weight, e.g. cyclist=0.2:0.6 (a side may be empty)")
    p.add_argument("--order", action="append", default=[], metavar="A>=B",
                   help="prior ordering of two weights, e.g. cyclist>=driver")
    p.add_argument("--balance-variant", choices=("formula", "reported"), default="formula")
    p.add_argument("--likelihood", action="store_true",
                   help="also fit the logit choice model (noisy observations; it uses "
                   "the choices only, not --threshold or the priors)")
    p.add_argument("--beta", type=float, default=None,
                   help="fixed logit beta for --likelihood (default: fitted)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resolution", type=int, default=200, help="raster divisions (n = 3)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write inverse.json, inverse.md and inverse.png here")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    p.add_argument("--json", action="store_true", help="print the JSON result on stdout")
    p.set_defaults(func=run)


def load_scores(path: str) -> tuple[list[list[float]], list[str], list[str]]:
    """Read a score matrix file: ``(scores (K, n), candidate names, agent names)``."""
    file = Path(path)
    text = file.read_text(encoding="utf-8")
    if file.suffix.lower() == ".json":
        data = json.loads(text)
        if isinstance(data, dict) and "scores" in data:
            scores = data["scores"]
            agents = data.get("agents")
            cands = data.get("candidates")
            if not isinstance(scores, list) or not scores or not all(
                    isinstance(r, list) for r in scores):
                raise InputError(f"{path}: scores", "a non-empty list of rows", repr(scores)[:40])
            n = len(scores[0])
            agents = agents or [f"agent{i + 1}" for i in range(n)]
            cands = cands or [f"T{a + 1}" for a in range(len(scores))]
        elif isinstance(data, dict) and isinstance(data.get("candidates"), dict):
            table = data["candidates"]
            cands = list(table)
            if not cands:
                raise InputError(f"{path}: candidates", "at least one candidate", "none")
            first = table[cands[0]]
            if not isinstance(first, dict):
                raise InputError(f"{path}: candidates.{cands[0]}", "a mapping agent -> score",
                                 type(first).__name__)
            if isinstance(data.get("weights"), dict):
                agents = list(data["weights"])  # the agent order of `evaluate --json`
            else:
                agents = [k for k, v in first.items() if k not in ("score", "weighted")
                          and isinstance(v, (int, float)) and not isinstance(v, bool)]
            try:
                scores = [[table[c][a] for a in agents] for c in cands]
            except (KeyError, TypeError) as err:
                raise InputError(f"{path}: candidates", "the same agents for every candidate",
                                 f"missing {err}") from None
        else:
            raise InputError(path, 'JSON with "scores" (and "agents", "candidates") or a '
                             '"candidates" table', "another layout")
        rows = []
        for a, row in enumerate(scores):
            if not isinstance(row, list) or len(row) != len(agents):
                raise InputError(f"{path}: scores[{a}]", f"{len(agents)} numbers", repr(row)[:40])
            rows.append([_float(str(x), f"{path}: scores[{a}]") for x in row])
        return rows, [str(c) for c in cands], [str(x) for x in agents]
    reader = list(csv.reader(text.splitlines()))
    reader = [r for r in reader if r and any(c.strip() for c in r)]
    if len(reader) < 2 or len(reader[0]) < 3:
        raise InputError(path, "a CSV header (first cell, then >= 2 agent names) and one row "
                         "per candidate", f"{len(reader)} rows")
    agents = [c.strip() for c in reader[0][1:]]
    rows, cands = [], []
    for i, r in enumerate(reader[1:], start=2):
        if len(r) != len(agents) + 1:
            raise InputError(f"{path}: line {i}", f"a name and {len(agents)} scores",
                             f"{len(r)} cells")
        cands.append(r[0].strip())
        rows.append([_float(c.strip(), f"{path}: line {i}") for c in r[1:]])
    return rows, cands, agents


def _parse_reference(text: str | None):
    if text is None:
        return None
    return [_float(x, "--reference") for x in text.split(",")]


def _parse_bounds(items: list[str]):
    bounds = {}
    for item in items:
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        if not sep or not sep2 or not name.strip():
            raise InputError("--bound", "AGENT=LO:HI, e.g. cyclist=0.2:0.6", repr(item))
        bounds[name.strip()] = (None if not lo.strip() else _float(lo, "--bound"),
                                None if not hi.strip() else _float(hi, "--bound"))
    return bounds or None


def _parse_orders(items: list[str]):
    pairs = []
    for item in items:
        a, sep, b = item.partition(">=")
        if not sep or not a.strip() or not b.strip():
            raise InputError("--order", "A>=B, e.g. cyclist>=driver", repr(item))
        pairs.append((a.strip(), b.strip()))
    return pairs or None


def run(args) -> int:
    from jaxreasons.io._scenario_file import load_scenario

    scenes, cand_names, agent_names = [], [], None
    for path in args.scenarios:
        scen = load_scenario(path)
        scenes.append(scen)
        cand_names.append(tuple(scen.candidate_names))
        agent_names = agent_names or tuple(scen.agent_names)
    for path in args.scores:
        rows, cands, agents = load_scores(path)
        if agent_names is not None and tuple(agents) != tuple(agent_names) and not (
                all(a.startswith("agent") for a in agents)):
            raise InputError(f"{path}: agents", f"the agents {', '.join(agent_names)}",
                             ", ".join(agents))
        scenes.append(rows)
        cand_names.append(tuple(cands))
        if agent_names is None and not all(a.startswith("agent") for a in agents):
            agent_names = tuple(agents)
    if not scenes:
        raise InputError("input", "a scenario file or --scores FILE", "none")
    if len(args.observed) != len(scenes):
        raise InputError("--observed", f"one per scene ({len(scenes)})", f"{len(args.observed)}")
    from jaxreasons.inverse._report import inverse_report

    if len(scenes) == 1:
        scores, observed, names = scenes[0], args.observed[0], cand_names[0]
    else:
        scores, observed, names = scenes, list(args.observed), cand_names
    report = inverse_report(
        scores, observed, out_dir=args.out, reference=_parse_reference(args.reference),
        threshold=args.threshold, bounds=_parse_bounds(args.bound),
        orderings=_parse_orders(args.order), balance_variant=args.balance_variant, names=names,
        agent_names=agent_names, seed=args.seed, resolution=args.resolution,
        figure=not args.no_figure)
    data = report.data
    if args.likelihood:
        from jaxreasons.inverse._likelihood import max_likelihood

        fit = max_likelihood(scores if len(scenes) > 1 else [scores],
                             observed if len(scenes) > 1 else [observed],
                             names=names if len(scenes) > 1 else [names],
                             agent_names=agent_names, beta=args.beta,
                             balance_variant=args.balance_variant, seed=args.seed)
        data["max_likelihood"] = fit.to_dict()
        if args.out is not None:
            from jaxreasons.io import _atomic as _files

            _files.write_text(Path(args.out) / "inverse.json", json.dumps(data, indent=2) + "\n")
    if args.json:
        json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    reg, sh = report.region, report.shift
    agents = reg.agent_names

    def w(x):
        return "(" + ", ".join(f"{a}={float(v):.4f}" for a, v in zip(agents, x)) + ")"

    print("observations: " + "; ".join(reg.observations))
    if reg.consistent:
        line = f"consistent region: area {reg.area:.6f} of the simplex ({reg.area_method})"
        if reg.exact_area is not None:
            line += f", exact {reg.exact_area:.6f}"
        if reg.iou is not None:
            line += f", gradient-vs-exact IoU {reg.iou:.4f}"
        print(line)
        exact = "" if sh.exact_distance is None else f" (exact {sh.exact_distance:.6f})"
        print(f"minimal shift from {w(sh.reference)}: {w(sh.weight)}, distance "
              f"{sh.distance:.6f}{exact}")
        for variant, mb in report.balanced.items():
            print(f"most balanced ({variant}): {w(mb.weight)}, B = {mb.balance:.4f}")
    else:
        inc = reg.inconsistency
        print("inconsistent: no weight explains every observation")
        print(f"least-violating weight: {w(inc.least_violating)}; not explained there: "
              f"{', '.join(inc.violated)}")
        print(f"conflicting observations: {', '.join(inc.conflicts)}")
    if args.likelihood:
        fit = data["max_likelihood"]
        print(f"max likelihood: {w(fit['weight'])}, beta = {fit['beta']:.4g}"
              + (" (at its upper bound: separable data)" if fit["beta_at_bound"] else ""))
    for kind, path in report.paths.items():
        print(f"wrote {kind}: {path}")
    return 0
