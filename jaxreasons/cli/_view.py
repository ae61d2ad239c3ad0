"""``jaxreasons view``: one self-contained interactive HTML page of a scene (docs/view.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxreasons._errors import InputError

DEFAULT_OUT = "view.html"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help="write an interactive HTML page of a scene and its weight space",
        description="Write one self-contained HTML file (it opens offline, no server) showing "
        "SCENARIO from above, the ternary weight map with the exact winner regions (for more "
        "than three agents a 3-agent slice and sliders for the others), and a per-candidate "
        "panel; clicking the map moves the weights and re-colours the candidates. Needs the "
        '"view" extra (plotly).',
        epilog="example: jaxreasons view jaxreasons/data/example.json --out view.html",
    )
    p.add_argument("scenario", help="scenario JSON file (docs/scenario-format.md)")
    p.add_argument(
        "--weights",
        metavar="W1,W2,...",
        help="starting weights in agent order, or NAME=VALUE pairs (default: the file's)",
    )
    p.add_argument(
        "--out", metavar="FILE", default=DEFAULT_OUT, help=f"the page (default {DEFAULT_OUT})"
    )
    p.add_argument(
        "--slice",
        metavar="A,B,C",
        help="for more than three agents: the three agents of the map (default the first three)",
    )
    p.add_argument(
        "--region",
        action="append",
        default=[],
        metavar="LABEL=FILE",
        help="an extra polygon to outline on the map: a JSON file of barycentric vertices "
        '[[w1, w2, w3], ...] (or {"vertices": ...}), e.g. a credible region (repeatable)',
    )
    p.add_argument("--phi", default="mean", choices=["mean", "min", "discounted", "trapezoid"])
    p.add_argument("--balance-variant", default="formula", choices=["formula", "reported"])
    p.add_argument("--title", default=None, help="the page's title (default: the file's name)")
    p.set_defaults(func=run)


def read_region(item: str, field: str = "--region"):
    """``LABEL=FILE`` -> ``(label, vertices)``."""
    from jaxreasons.io._json import read_json

    label, sep, path = item.partition("=")
    if not sep or not label.strip() or not path.strip():
        raise InputError(field, "LABEL=FILE, e.g. credible=region.json", repr(item))
    data = read_json(path.strip())
    if isinstance(data, dict):
        if "vertices" not in data:
            raise InputError(f"{path.strip()}", 'a list of vertices or {"vertices": [...]}')
        data = data["vertices"]
    return label.strip(), data


def run(args: argparse.Namespace) -> int:
    from jaxreasons import _checks as check
    from jaxreasons.cli._evaluate import parse_weights
    from jaxreasons.io import _atomic
    from jaxreasons.io._scenario_file import load_scenario
    from jaxreasons.view._page import require_plotly

    out = _atomic.check_output_file(args.out, "--out")
    _atomic.check_not_input([out], [Path(args.scenario)])
    require_plotly()
    regions = [read_region(item) for item in args.region]
    scenario = load_scenario(args.scenario)
    weights = None
    if args.weights is not None:
        weights = check.simplex_weights(
            parse_weights(args.weights, scenario.agent_names), scenario.agent_names, "--weights"
        )
    slice_agents = None
    if args.slice is not None:
        slice_agents = [a.strip() for a in args.slice.split(",")]
        if len(slice_agents) != 3:
            raise InputError("--slice", "three comma-separated agent names", repr(args.slice))
    from jaxreasons.view import view_data
    from jaxreasons.view._page import write_page

    try:
        data = view_data(
            scenario,
            weights,
            regions=regions,
            slice_agents=slice_agents,
            phi=args.phi,
            balance_variant=args.balance_variant,
            title=args.title or Path(args.scenario).name,
        )
    except InputError as err:
        if err.field in ("slice_agents", "regions") or err.field.startswith("regions["):
            name = "--slice" if err.field == "slice_agents" else "--region"
            raise InputError(name, err.expected, err.got) from None
        raise
    write_page(out, data)
    size = out.stat().st_size
    sys.stdout.write(
        f"wrote {out} ({size / 1e6:.2f} MB): {len(data['candidates'])} candidates, "
        f"{data['steps']} steps, {len(data['regions'])} winner regions; open it in a browser\n"
    )
    return 0
