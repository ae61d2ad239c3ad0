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
    lines += likelihood_markdown(data)
    if data.get("figure"):
        lines += [f"![consistent region]({data['figure']})", ""]
    return "\n".join(lines)


def likelihood_markdown(data: dict) -> list[str]:
    """The noisy-choice section of the report: the fit (``data["max_likelihood"]``), its
    intervals and region, the held-out check and the reason-set comparison where present."""
    fit = data.get("max_likelihood")
    if fit is None:
        return []
    agents = fit["agent_names"]
    lines = ["## Noisy-choice (logit) fit", ""]
    beta = f"beta = {fit['beta']:.6g}"
    if fit.get("beta_se") is not None:
        beta += f" (standard error {fit['beta_se']:.3g})"
    if not fit["beta_fitted"]:
        beta += " (given)"
    elif fit["beta_at_bound"]:
        beta += " (at its upper bound: the observations are separable)"
    elif fit.get("separable"):
        beta += " (the observations are separable: every one has probability 1 to 1e-6)"
    lines += [
        f"- maximum-likelihood weight: {_fmt_w(fit['weight'], agents)}, {beta}",
        f"- log-likelihood {fit['log_likelihood']:.6f} nats over "
        f"{len(fit['observations'])} scenes; {fit['num_parameters']} parameters; "
        f"argmax explains {sum(fit['explained'])} of {len(fit['explained'])} observations",
        f"- method: {fit['method']}"
        + (
            f" (damped Newton, exact Hessian, {fit['iterations']} iterations, "
            f"{'converged' if fit['converged'] else 'NOT converged'})"
            if fit["method"] == "newton"
            else " (the balance model differs from the convex one here: projected Adam, "
            "warm-started from the Newton solution; no Laplace region)"
        ),
    ]
    if fit.get("intervals"):
        level = fit["level"]
        lines += ["", f"| agent | weight | {level:.0%} interval |", "| --- | --- | --- |"]
        for a, wi in zip(agents, fit["weight"]):
            lo, hi = fit["intervals"][a]
            lines.append(f"| {a} | {wi:.4f} | [{lo:.4f}, {hi:.4f}] |")
        lines += [
            "",
            f"Intervals and region: Wald (Laplace) from the observed information, mapped to "
            f"the simplex by the delta method; the {level:.0%} region is the ellipse "
            f"(w - w_hat)' Cov^+ (w - w_hat) <= {fit['region']['quantile']:.4g} "
            f"(chi2 with {len(agents) - 1} degrees of freedom)"
            + (", drawn on the figure" if data.get("figure") and len(agents) == 3 else "")
            + ".",
        ]
    ho = data.get("held_out")
    if ho is not None:
        lines += [
            "",
            "### Held out",
            "",
            ho["summary"] + ".",
            "",
            "| model | log-loss (nats/scene) | top-1 | top-5 |",
            "| --- | --- | --- | --- |",
        ]
        for row in [ho["model"]] + ho["baselines"]:
            name = "the reasons (fitted w, beta)" if row["name"] == "model" else row["name"]
            lines.append(
                f"| {name} | {row['log_loss']:.4f} | {row['top1']:.1%} | {row['top5']:.1%} |"
            )
    elif data.get("held_out_note"):
        lines += ["", f"Held out: {data['held_out_note']}."]
    cmp = data.get("comparison")
    if cmp is not None:
        lines += [
            "",
            "### Reason sets",
            "",
            "| set | agents | log-likelihood | k | AIC | BIC | held-out log-loss |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in cmp["sets"]:
            lines.append(
                f"| {r['name']} | {', '.join(r['agents'])} | {r['log_likelihood']:.4f} | "
                f"{r['num_parameters']} | {r['aic']:.3f} | {r['bic']:.3f} | "
                f"{r['held_out']['log_loss']:.4f} |"
            )
        for t in cmp["tests"]:
            lines.append(
                f"- likelihood ratio {t['small']} inside {t['big']}: statistic "
                f"{t['statistic']:.4g}, {t['df']} df, p = {t['p_value']:.3g}"
            )
        lines.append(
            f"- best by held-out log-loss: {cmp['best_held_out']}; by BIC: {cmp['best_bic']}"
        )
    return lines + [""]


def plot_region(
    region, shift=None, balanced=None, *, ax=None, title: str | None = None, likelihood=None
):
    """Ternary figure of a :class:`ConsistentRegion` (``n = 3``) with the point answers (and
    a :class:`LikelihoodFit`'s estimate and region); returns the figure (drawn by
    :func:`jaxreasons.plot.region_figure`)."""
    from jaxreasons.plot import region_figure

    return region_figure(region, shift, balanced, ax=ax, title=title, likelihood=likelihood)


def likelihood_report(
    fit: Any,
    *,
    out_dir: str | os.PathLike | None = None,
    held_out: Any = None,
    comparison: Any = None,
    held_out_note: str | None = None,
    figure: bool = True,
    criteria: Any = None,
) -> tuple[dict, str, dict]:
    """The noisy-choice report alone (no consistent region): ``(data, markdown, paths)``,
    written as ``inverse.json``, ``inverse.md`` and (``n = 3``) ``inverse.png`` under
    ``out_dir``."""
    if out_dir is not None:
        _files.check_output_dir(out_dir, "out_dir")
    data: dict[str, Any] = {
        "max_likelihood": fit.to_dict(),
        "held_out": None if held_out is None else held_out.to_dict(),
        "comparison": None if comparison is None else comparison.to_dict(),
        "held_out_note": held_out_note,
        "figure": None,
    }
    if criteria is not None:
        data["criteria"] = criteria.to_dict()
        data["criteria"]["planner_multipliers"] = criteria.to_planner(fit.weight).tolist()
        if fit.beta_fitted:
            data["criteria"]["planner_multipliers_per_cost"] = criteria.to_planner(
                fit.weight, fit.beta
            ).tolist()
    paths: dict[str, Path] = {}
    if out_dir is not None and figure and len(fit.agent_names) == 3:
        from jaxreasons.plot import likelihood_figure

        fig = likelihood_figure(fit, title="maximum likelihood")
        paths["figure"] = _files.save_figure(
            fig, Path(out_dir) / "inverse.png", dpi=150, bbox_inches="tight"
        )
        import matplotlib.pyplot as plt

        plt.close(fig)
        data["figure"] = "inverse.png"
    lines = ["# Inverse interpretability report (noisy choices)", ""]
    if criteria is not None:
        lam = data["criteria"]["planner_multipliers"]
        lines += [
            "Criteria: the planner's logged cost terms, each mapped to a score by "
            "score = (high - cost) / (high - low) over every candidate of every scene. "
            "Multipliers of the logged terms (1 each: the planner's own sum): "
            + ", ".join(f"{t} {v:.4g}" for t, v in zip(criteria.terms, lam))
            + (
                f". Constant terms dropped: {', '.join(criteria.dropped)}"
                if criteria.dropped
                else ""
            )
            + ".",
            "",
        ]
    lines += likelihood_markdown(data)
    if data["figure"]:
        lines += [f"![likelihood region]({data['figure']})", ""]
    markdown = "\n".join(lines)
    if out_dir is not None:
        paths["json"] = _files.write_json(Path(out_dir) / "inverse.json", data, indent=2)
        paths["markdown"] = _files.write_text(Path(out_dir) / "inverse.md", markdown)
    return data, markdown, paths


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
    likelihood: Any = None,
    held_out: Any = None,
    comparison: Any = None,
    held_out_note: str | None = None,
    **region_kwargs: Any,
) -> InverseReport:
    """Run every query and (if ``out_dir``) write ``inverse.json``, ``inverse.md``, ``inverse.png``.

    **Main arguments:** the scenes (``agent_scores`` and ``observed``, or ``scenes``),
    ``out_dir`` (checked before any computation), ``reference``, ``threshold``, ``bounds``,
    ``orderings``, as for :func:`consistent_region` and :func:`minimal_shift`.

    **Other arguments (keyword-only):** ``balance_variant``, ``names``, ``agent_names``,
    ``seed``, ``resolution``, ``dtype``, ``figure`` (write ``inverse.png`` for $n = 3$) and
    further keywords of :func:`consistent_region`; ``likelihood`` (a :class:`LikelihoodFit`),
    ``held_out`` (a :class:`HeldOut`), ``comparison`` (a :class:`Comparison`) add the
    noisy-choice section (and the likelihood region on the figure).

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
    if likelihood is not None:
        data["max_likelihood"] = likelihood.to_dict()
        data["held_out"] = None if held_out is None else held_out.to_dict()
        data["comparison"] = None if comparison is None else comparison.to_dict()
        data["held_out_note"] = held_out_note
    paths: dict[str, Path] = {}
    if out_dir is not None:
        out = Path(out_dir)
        if figure and len(region.agent_names) == 3:
            fig = plot_region(
                region,
                shift,
                balanced,
                title="; ".join(region.observations),
                likelihood=likelihood,
            )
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
