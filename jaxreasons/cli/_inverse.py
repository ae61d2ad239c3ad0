"""``jaxreasons inverse``: which weights are consistent with an observed choice.

Examples::

    jaxreasons inverse jaxreasons/data/example.json --observed T4 --out out/
    jaxreasons inverse --scores scores.csv --observed T2 --threshold 0.7 --reference 0.2,0.6,0.2
    jaxreasons inverse a.json b.json --observed T1 --observed T3 --order cyclist>=driver --json
    jaxreasons inverse steps/*.json --likelihood-only --level 0.9 --folds 5 --out out/

Score files are read by the package's one score-matrix reader (CSV or JSON; see
docs/inverse.md). ``--observed`` may be left out for a scenario file that names its observed
choice. Sizes are checked before any work (``--resolution``), thresholds and bounds must lie
in [0, 1] with low <= high, and ``--out`` is checked before anything is computed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxreasons import _checks
from jaxreasons._errors import InputError
from jaxreasons.cli._evaluate import _number as _float


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "inverse",
        help="weights consistent with observed choices (inverse interpretability)",
        description="Find every agent weight under which the observed candidate wins (for one "
        "scene or several), the consistent weight nearest a reference (minimal shift), the most "
        "balanced consistent weight, and, for conflicting observations, the least-violating "
        "weight and the conflicting ones. Gradient-based (optax), verified by exact "
        "evaluation, with the exact polytope where the problem is linear.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    p.add_argument(
        "scenarios", nargs="*", metavar="SCENARIO.json", help="scenario file(s), one scene each"
    )
    p.add_argument(
        "--scores",
        action="append",
        default=[],
        metavar="FILE",
        help="a (K, n) agent-score matrix as CSV or JSON (repeatable, one scene each)",
    )
    p.add_argument(
        "--observed",
        action="append",
        default=[],
        metavar="NAME_OR_INDEX",
        help="the chosen candidate, one per scene in order (scenarios, then scores); "
        "default: the scenario file's observed choice",
    )
    p.add_argument(
        "--threshold",
        default=None,
        metavar="THETA",
        help="the chosen score B*S_w must also be >= this, in [0, 1] (e.g. 0.7)",
    )
    p.add_argument(
        "--reference",
        default=None,
        metavar="W1,W2,...",
        help="reference weight for the minimal shift (default equal weights)",
    )
    p.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="AGENT=LO:HI",
        help="prior bound on one weight, e.g. cyclist=0.2:0.6 (a side may be empty)",
    )
    p.add_argument(
        "--order",
        action="append",
        default=[],
        metavar="A>=B",
        help="prior ordering of two weights, e.g. cyclist>=driver",
    )
    p.add_argument("--balance-variant", choices=("formula", "reported"), default="formula")
    p.add_argument(
        "--likelihood",
        action="store_true",
        help="also fit the logit choice model (noisy observations; it uses "
        "the choices only, not --threshold or the priors)",
    )
    p.add_argument(
        "--beta", default=None, help="fixed logit beta for --likelihood (default: fitted)"
    )
    p.add_argument(
        "--likelihood-only",
        action="store_true",
        help="fit only the logit model (skip the consistent region and the point queries: "
        "the answer for noisy, inconsistent data)",
    )
    p.add_argument("--level", default="0.95", help="level of the likelihood intervals and region")
    p.add_argument(
        "--folds",
        default="5",
        help="folds of the held-out check by scene (contiguous, in input order; 0: skip)",
    )
    p.add_argument(
        "--random-folds", action="store_true", help="random folds (--seed) instead of contiguous"
    )
    p.add_argument(
        "--criteria",
        choices=("reasons", "planner-costs"),
        default="reasons",
        help="what the likelihood fits: the agents' reason scores (default) or the planner's "
        "logged cost terms of converted planner steps, each mapped to [0, 1] by a recorded "
        "affine map (weights map back to multipliers of the logged terms)",
    )
    p.add_argument(
        "--compare",
        action="append",
        default=[],
        metavar="NAME=A,B",
        help="a reason set to compare by AIC/BIC, held-out log-loss and likelihood-ratio "
        "tests (repeatable; agents by name), e.g. no-driver=policymaker,cyclist",
    )
    p.add_argument("--seed", default="0", help="random seed of the searches (integer >= 0)")
    p.add_argument(
        "--resolution",
        default="200",
        help="raster divisions (n = 3), checked against memory and time first",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write inverse.json, inverse.md and inverse.png here",
    )
    p.add_argument("--no-figure", action="store_true", help="skip the figure")
    p.add_argument("--json", action="store_true", help="print the JSON result on stdout")
    p.set_defaults(func=run)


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
        field = f"--bound {name.strip()}"
        low = (
            None
            if not lo.strip()
            else _checks.number(_float(lo, field), field, minimum=0.0, maximum=1.0)
        )
        high = (
            None
            if not hi.strip()
            else _checks.number(_float(hi, field), field, minimum=0.0, maximum=1.0)
        )
        _checks.interval(low, high, field)
        bounds[name.strip()] = (low, high)
    return bounds or None


def _parse_orders(items: list[str]):
    pairs = []
    for item in items:
        a, sep, b = item.partition(">=")
        if not sep or not a.strip() or not b.strip():
            raise InputError("--order", "A>=B, e.g. cyclist>=driver", repr(item))
        pairs.append((a.strip(), b.strip()))
    return pairs or None


def _parse_sets(items: list[str]) -> dict[str, list[str]] | None:
    sets: dict[str, list[str]] = {}
    for item in items:
        name, sep, agents = item.partition("=")
        members = [a.strip() for a in agents.split(",") if a.strip()]
        if not sep or not name.strip() or not members:
            raise InputError(
                "--compare", "NAME=AGENT,AGENT,..., e.g. two=driver,cyclist", repr(item)
            )
        if name.strip() in sets:
            raise InputError("--compare", "each set name once", repr(name.strip()))
        sets[name.strip()] = members
    return sets or None


def _likelihood(args, scenes, agent_names, beta, seed):
    """The logit fit, its held-out check and reason-set comparison for the report."""
    from jaxreasons.engine._types import Scenario
    from jaxreasons.inverse import compare_reasons, cost_criteria, held_out, max_likelihood
    from jaxreasons.inverse._costs import logged_totals

    scenarios = [s.scores for s in scenes if isinstance(s.scores, Scenario)]
    crit = None
    if args.criteria == "planner-costs":
        if len(scenarios) != len(scenes):
            raise InputError(
                "--criteria planner-costs", "scenario files of converted planner steps", "--scores"
            )
        crit = cost_criteria(scenarios, [s.observed for s in scenes])
        scenes, agent_names = list(crit.scenes), crit.terms
    costs = (
        list(crit.costs)
        if crit is not None
        else (logged_totals(scenarios) if len(scenarios) == len(scenes) else None)
    )
    level = _float(args.level, "--level")
    if not 0.0 < level < 1.0:
        raise InputError("--level", "a probability in (0, 1), e.g. 0.95", repr(args.level))
    folds = _integer(args.folds, "--folds", 0)
    if folds == 1:
        raise InputError("--folds", "0 (skip) or an integer >= 2", "1")
    fit = max_likelihood(
        scenes=scenes,
        agent_names=agent_names,
        beta=beta,
        balance_variant=args.balance_variant,
        seed=seed,
        level=level,
    )
    ho, note = None, None
    k = min(folds, len(scenes))
    if folds == 0:
        note = "skipped (--folds 0)"
    elif k < 2:
        note = "needs at least 2 scenes"
    else:
        ho = held_out(
            scenes=scenes,
            agent_names=agent_names,
            folds=k,
            contiguous=not args.random_folds,
            seed=seed,
            costs=costs,
        )
    sets = _parse_sets(args.compare)
    cmp = None
    if sets is not None:
        cmp = compare_reasons(
            sets,
            scenes=scenes,
            agent_names=agent_names,
            folds=max(k, 2) if len(scenes) >= 2 else 2,
            contiguous=not args.random_folds,
            seed=seed,
        )
    return fit, ho, note, cmp, crit


def _print_likelihood(fit, ho, note, cmp, w, crit=None) -> None:
    line = f"max likelihood: {w(fit.weight)}, beta = {fit.beta:.4g}"
    if fit.beta_se is not None:
        line += f" (se {fit.beta_se:.3g})"
    if fit.beta_at_bound:
        line += " (at its upper bound: separable data)"
    elif fit.separable:
        line += " (the observations are separable: beta is not determined)"
    print(line + f", log-likelihood {fit.log_likelihood:.4f} ({fit.method})")
    if crit is not None:
        lam = crit.to_planner(fit.weight)
        print(
            "  multipliers of the logged cost terms (1 each: the planner's own sum): "
            + ", ".join(f"{t} {v:.3g}" for t, v in zip(crit.terms, lam))
            + (f"; constant, dropped: {', '.join(crit.dropped)}" if crit.dropped else "")
        )
    if fit.intervals is not None:
        print(
            f"  {fit.level:.0%} intervals: "
            + ", ".join(
                f"{a} [{lo:.4f}, {hi:.4f}]" for a, (lo, hi) in zip(fit.agent_names, fit.intervals)
            )
        )
    if ho is not None:
        print("  " + ho.summary())
        for b in ho.baselines:
            print(
                f"    baseline {b.name}: log-loss {b.log_loss:.4f}, top-1 {b.top1:.1%}, "
                f"top-5 {b.top5:.1%}"
            )
    elif note:
        print(f"  held out: {note}")
    if cmp is not None:
        for r in cmp.sets:
            print(
                f"  reason set {r.name} ({', '.join(r.agents)}): log-likelihood "
                f"{r.log_likelihood:.4f}, AIC {r.aic:.3f}, BIC {r.bic:.3f}, held-out log-loss "
                f"{r.held_out.log_loss:.4f}"
            )
        for t in cmp.tests:
            print(
                f"  likelihood ratio {t.small} inside {t.big}: {t.statistic:.4g} on {t.df} df, "
                f"p = {t.p_value:.3g}"
            )


def _integer(text: str, field: str, minimum: int) -> int:
    text = text.strip()
    if not text.lstrip("+").isdigit():
        raise InputError(field, f"an integer >= {minimum}", repr(text))
    return _checks.integer(int(text), field, minimum=minimum)


def _inputs(args):
    """The scenes of the command, as ``inverse.Scene`` objects, and the agent names."""
    from jaxreasons.inverse import Scene
    from jaxreasons.io._scenario_file import load_scenario
    from jaxreasons.io._scores import read_scores

    sources, agent_names = [], None
    for path in args.scenarios:
        scen = load_scenario(path)
        sources.append((scen, None, getattr(scen, "observed", None)))
        agent_names = agent_names or tuple(scen.agent_names)
    for path in args.scores:
        table = read_scores(path)
        if table.agents is not None:
            if agent_names is not None and table.agents != agent_names:
                raise InputError(
                    f"{path}: agents",
                    f"the agents {', '.join(agent_names)}",
                    ", ".join(table.agents),
                )
            agent_names = agent_names or table.agents
        sources.append((table.scores, table.candidate_names(), None))
    if not sources:
        raise InputError("input", "a scenario file or --scores FILE", "none")
    observed = list(args.observed)
    if not observed and all(default is not None for _, _, default in sources):
        observed = [default for _, _, default in sources]
    if len(observed) != len(sources):
        raise InputError(
            "--observed",
            f"one per scene ({len(sources)}; a scenario file's own "
            "observed choice is used when every scene has one)",
            f"{len(observed)}",
        )
    scenes = [Scene(scores, obs, names) for (scores, names, _), obs in zip(sources, observed)]
    return scenes, agent_names


def _write_pages(args, report, fit=None) -> None:
    """The interactive page of each scenario file (docs/view.md), with the consistent region
    of all the observations outlined (and the logit fit's credible region, for three agents),
    where the view extra is installed."""
    from jaxreasons.io._scenario_file import load_scenario
    from jaxreasons.view import write_view_if_available

    vertices = report.region.exact_vertices
    several = len(args.scenarios) > 1
    label = "consistent with " + ("every observation" if several else "the observation")
    credible = None if fit is None else fit.region()
    regions = (
        [(f"{credible.level:.0%} region (logit fit)", credible.polygon)]
        if credible is not None and credible.polygon is not None and len(credible.polygon)
        else ()
    )
    for i, path in enumerate(args.scenarios):
        name = f"view_{i + 1}.html" if several else "view.html"
        scenario = load_scenario(path)
        observed = args.observed[i] if i < len(args.observed) else None
        if observed is not None and observed not in scenario.candidate_names:
            observed = scenario.candidate_names[int(observed)]  # an index, checked by the inverse
        page = write_view_if_available(
            Path(args.out) / name,
            scenario,
            consistent=vertices if vertices is not None and len(vertices) else None,
            consistent_label=label,
            observed=observed,
            regions=regions,
            balance_variant=args.balance_variant,
            title=f"inverse: {Path(path).name}",
        )
        if page is None:
            return
        report.paths[name.removesuffix(".html").replace("_", " ")] = page


def run(args) -> int:
    from jaxreasons.io._atomic import check_output_dir

    if args.out is not None:
        check_output_dir(args.out)
    threshold = (
        None
        if args.threshold is None
        else _checks.number(
            _float(args.threshold, "--threshold"), "--threshold", minimum=0.0, maximum=1.0
        )
    )
    beta = (
        None
        if args.beta is None
        else _checks.number(_float(args.beta, "--beta"), "--beta", positive=True)
    )
    seed = _integer(args.seed, "--seed", 0)
    resolution = _integer(args.resolution, "--resolution", 1)
    scenes, agent_names = _inputs(args)
    from jaxreasons.inverse import inverse_report

    likelihood = args.likelihood or args.likelihood_only
    fit = ho = note = cmp = crit = None
    if likelihood:
        # first: it is fast and checks the scenes for the model (constant columns, ...)
        fit, ho, note, cmp, crit = _likelihood(args, scenes, agent_names, beta, seed)
    if crit is not None and not args.likelihood_only:
        raise InputError(
            "--criteria planner-costs", "--likelihood-only (the cost terms are no agents)", "none"
        )
    if args.likelihood_only and fit is not None:
        from jaxreasons.inverse._report import likelihood_report

        try:
            data, _, paths = likelihood_report(
                fit,
                out_dir=args.out,
                held_out=ho,
                comparison=cmp,
                held_out_note=note,
                figure=not args.no_figure,
                criteria=crit,
            )
        except InputError as err:
            if err.field == "out_dir":
                raise InputError("--out", err.expected, err.got) from None
            raise
        if args.json:
            from jaxreasons.io._json import dumps_json

            sys.stdout.write(dumps_json(data, indent=2) + "\n")
            return 0

        names = fit.agent_names

        def wl(x):
            return "(" + ", ".join(f"{a}={float(v):.4f}" for a, v in zip(names, x)) + ")"

        print(f"observations: {len(fit.observations)} scenes")
        _print_likelihood(fit, ho, note, cmp, wl, crit)
        for kind, path in paths.items():
            print(f"wrote {kind}: {path}")
        return 0
    try:
        report = inverse_report(
            scenes=scenes,
            out_dir=args.out,
            reference=_parse_reference(args.reference),
            threshold=threshold,
            bounds=_parse_bounds(args.bound),
            orderings=_parse_orders(args.order),
            balance_variant=args.balance_variant,
            agent_names=agent_names,
            seed=seed,
            resolution=resolution,
            figure=not args.no_figure,
            likelihood=fit,
            held_out=ho,
            comparison=cmp,
            held_out_note=note,
        )
    except InputError as err:
        if err.field in ("resolution", "out_dir", "seed"):
            raise InputError(
                f"--{err.field.replace('_', '-').replace('out-dir', 'out')}", err.expected, err.got
            ) from None
        raise
    if args.out is not None and not args.no_figure and args.scenarios:
        _write_pages(args, report, fit)
    data = report.data
    if args.json:
        from jaxreasons.io._json import dumps_json

        sys.stdout.write(dumps_json(data, indent=2) + "\n")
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
        print(
            f"minimal shift from {w(sh.reference)}: {w(sh.weight)}, distance "
            f"{sh.distance:.6f}{exact}"
        )
        if sh.note:
            print(f"  the minimal shift {sh.note}")
        for variant, mb in report.balanced.items():
            print(
                f"most balanced ({variant}): {w(mb.weight)}, B = {mb.balance:.4f}"
                + (f" ({mb.note})" if mb.note else "")
            )
        if reg.note:
            print(f"  {reg.note}")
    elif reg.status == "unresolvable":
        print(f"{reg.note}")
        print(f"within the tie band at: {w(reg.unresolved_weight)}")
    else:
        inc = reg.inconsistency
        print("inconsistent: no weight explains every observation")
        print(
            f"least-violating weight: {w(inc.least_violating)}; not explained there: "
            f"{', '.join(inc.violated)}"
        )
        print(f"conflicting observations: {', '.join(inc.conflicts)}")
    if fit is not None:
        _print_likelihood(fit, ho, note, cmp, w)
    for kind, path in report.paths.items():
        print(f"wrote {kind}: {path}")
    return 0
