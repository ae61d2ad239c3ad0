"""The inverse report: every query for one set of observations, as Markdown, JSON and a figure.

Files (all written atomically through :mod:`jaxreasons.io._atomic`):

- ``inverse.json``: the full machine-readable answer;
- ``inverse.md``: the same for people, stating for each answer whether it is exact or
  gradient-based and how it was verified;
- ``inverse.png`` (``n = 3`` only): ternary figure with the verified consistent region (raster
  cells), the exact polytope outline (linear problems), the gradient hull, the minimal-shift
  and most-balanced points and the reference weight.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons.engine._aggregate import BalanceVariant
from jaxreasons.inverse._minimal_shift import minimal_shift
from jaxreasons.inverse._most_balanced import most_balanced
from jaxreasons.inverse._region import consistent_region
from jaxreasons.io import _atomic as _files


@dataclass(frozen=True)
class InverseReport:
    """All answers of :func:`inverse_report` and the files written (``paths``)."""

    region: Any
    shift: Any
    balanced: dict
    data: dict
    markdown: str
    paths: dict

    def to_dict(self) -> dict:
        return self.data


def _fmt_w(w, agents) -> str:
    if w is None:
        return "n/a"
    return "(" + ", ".join(f"{a} {float(x):.4f}" for a, x in zip(agents, np.asarray(w))) + ")"


def _fmt(x, spec=".6g") -> str:
    return "n/a" if x is None else format(float(x), spec)


def build_markdown(data: dict) -> str:
    agents = data["region"]["agent_names"]
    reg = data["region"]
    lines = ["# Inverse interpretability report", ""]
    lines.append("Observations: " + "; ".join(reg["observations"]) + ".")
    if data.get("threshold") is not None:
        lines.append(
            f"Chosen score must clear the threshold S >= {data['threshold']} "
            "(B matters; the region is not convex)."
        )
    lines += ["", "## Consistent region", ""]
    if reg.get("status") == "unresolvable":
        lines += [
            f"**Unresolvable in {reg['resolution']}**: {reg['note']}.",
            "",
            f"- within the tie band at: {_fmt_w(reg['unresolved_weight'], agents)}",
            f"- unresolved: {', '.join(reg['unresolved'])}",
            "",
        ]
    elif not reg["consistent"]:
        inc = reg["inconsistency"]
        lines += [
            "**No weight explains every observation.**",
            "",
            f"- least-violating weight: {_fmt_w(inc['least_violating'], agents)} "
            f"(explains {inc['explained_fraction']:.0%} of the observations)",
            f"- not explained there: {', '.join(inc['violated']) or 'none'}",
            f"- a minimal conflicting set: {', '.join(inc['conflicts'])}",
            "",
        ]
    if reg["consistent"] and reg.get("note"):
        lines += [f"- {reg['note']}."]
    lines.append(
        f"- area: {reg['area']:.6f} of the simplex ({reg['area_method']}, every cell "
        "classified by exact forward evaluation"
        + (f", standard error {reg['area_se']:.2g}" if reg["area_se"] else "")
        + ")"
    )
    if reg["linear"] and reg.get("exact_skipped"):
        lines.append(
            "- exact polytope: skipped (its estimated size exceeds 1,000,000 vertices); "
            "the area above is the Monte Carlo estimate"
        )
    elif reg["linear"]:
        lines.append(
            f"- exact polytope area: {_fmt(reg['exact_area'])} (Qhull half-space intersection)"
        )
        if reg["iou_gradient_vs_exact"] is not None:
            lines.append(
                f"- gradient-recovered region (hull of {reg['num_points']} verified "
                f"points from {reg['num_starts']} starts) vs exact polytope: IoU "
                f"{reg['iou_gradient_vs_exact']:.5f}"
            )
        if reg["exact_vertices"]:
            lines.append(
                "- exact vertices: " + "; ".join(_fmt_w(v, agents) for v in reg["exact_vertices"])
            )
    lines += [
        "",
        "## Point answers",
        "",
        "| query | weight | distance to reference | B | exact counterpart | verified |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    sh = data["minimal_shift"]
    exact = (
        ("exact distance " + _fmt(sh["exact_distance"]))
        if sh["exact_distance"] is not None
        else "none (non-convex)"
    )
    lines.append(
        f"| minimal shift | {_fmt_w(sh['weight'], agents)} | {sh['distance']:.6f} | "
        f"{sh['balance']:.4f} | {exact} | {sh['verified']} |"
    )
    for variant, mb in data["most_balanced"].items():
        exact = (
            ("lattice max B " + _fmt(mb["exact_balance"]))
            if mb["exact_balance"] is not None
            else "none"
        )
        lines.append(
            f"| most balanced ({variant}) | {_fmt_w(mb['weight'], agents)} | "
            f"{mb['distance']:.6f} | {mb['balance']:.4f} | {exact} | {mb['verified']} |"
        )
    notes = [
        f"- {label} {answer['note']}."
        for label, answer in [("The minimal shift", sh)]
        + [(f"The most balanced weight ({v})", mb) for v, mb in data["most_balanced"].items()]
        if answer.get("note")
    ]
    lines += [""] + notes if notes else []
    lines += [
        "",
        f"Reference weight: {_fmt_w(sh['reference'], agents)}.",
        "",
        "Method: gradient searches with optax (many starts vmapped in one jit; projection "
        "onto the simplex); every reported weight is checked by exact forward evaluation "
        "(argmax of B * S_w, the threshold, the priors). Exact counterparts: the polytope "
        "by vertex enumeration, the minimal shift by face enumeration of the projection.",
        "",
    ]
    if data.get("figure"):
        lines += [f"![consistent region]({data['figure']})", ""]
    return "\n".join(lines)


def plot_region(region, shift=None, balanced=None, *, ax=None, title: str | None = None):
    """Ternary figure of a :class:`ConsistentRegion` (``n = 3``) with the point answers;
    returns the figure (drawn by :func:`jaxreasons.plot.region_figure`)."""
    from jaxreasons.plot import region_figure

    return region_figure(region, shift, balanced, ax=ax, title=title)


def inverse_report(
    agent_scores: Any = None,
    observed: Any = None,
    *,
    scenes: Any = None,
    out_dir: str | os.PathLike | None = None,
    reference: Any = None,
    threshold: Any = None,
    bounds: Any = None,
    orderings: Any = None,
    balance_variant: BalanceVariant = "formula",
    names: Any = None,
    agent_names: Sequence[str] | None = None,
    seed: int = 0,
    resolution: int = 200,
    figure: bool = True,
    dtype: Any = None,
    **region_kwargs: Any,
) -> InverseReport:
    """Run every query and (if ``out_dir``) write ``inverse.json``, ``inverse.md``, ``inverse.png``.

    **Main arguments:** the scenes (``agent_scores`` and ``observed``, or ``scenes``),
    ``out_dir`` (checked before any computation), ``reference``, ``threshold``, ``bounds``,
    ``orderings``, as for :func:`consistent_region` and :func:`minimal_shift`.

    **Other arguments (keyword-only):** ``balance_variant``, ``names``, ``agent_names``,
    ``seed``, ``resolution``, ``dtype``, ``figure`` (write ``inverse.png`` for $n = 3$) and
    further keywords of :func:`consistent_region`.

    The minimal shift and the region use ``balance_variant``; the most balanced weight is
    reported for both variants.
    """
    if out_dir is not None:
        _files.check_output_dir(out_dir, "out_dir")
    common = dict(
        scenes=scenes,
        names=names,
        agent_names=agent_names,
        threshold=threshold,
        bounds=bounds,
        orderings=orderings,
        seed=seed,
        dtype=dtype,
    )
    region = consistent_region(
        agent_scores,
        observed,
        balance_variant=balance_variant,
        resolution=resolution,
        **common,
        **region_kwargs,
    )
    shift = minimal_shift(
        agent_scores, observed, reference, balance_variant=balance_variant, **common
    )
    balanced = {
        v: most_balanced(agent_scores, observed, reference=reference, balance_variant=v, **common)
        for v in ("formula", "reported")
    }
    data = {
        "threshold": threshold,
        "balance_variant": balance_variant,
        "region": region.to_dict(),
        "minimal_shift": shift.to_dict(),
        "most_balanced": {v: b.to_dict() for v, b in balanced.items()},
        "figure": None,
    }
    paths: dict[str, Path] = {}
    if out_dir is not None:
        out = Path(out_dir)
        if figure and len(region.agent_names) == 3:
            fig = plot_region(region, shift, balanced, title="; ".join(region.observations))
            paths["figure"] = _files.save_figure(
                fig, out / "inverse.png", dpi=150, bbox_inches="tight"
            )
            import matplotlib.pyplot as plt

            plt.close(fig)
            data["figure"] = "inverse.png"
    markdown = build_markdown(data)
    if out_dir is not None:
        out = Path(out_dir)
        paths["json"] = _files.write_json(out / "inverse.json", data, indent=2)
        paths["markdown"] = _files.write_text(out / "inverse.md", markdown)
    return InverseReport(region, shift, balanced, data, markdown, paths)
