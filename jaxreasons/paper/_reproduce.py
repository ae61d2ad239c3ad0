r"""The paper's overtaking experiment end to end, and its report.

:func:`reproduce` builds the scenario (:func:`jaxreasons.scenarios.overtaking`), runs the
history and the 0.7 trigger, generates T1-T4 from the trigger state, evaluates them at equal
weights, sweeps a dense simplex lattice, computes the exact winner regions, and checks each of
the paper's claims. :func:`write_report` writes ``report.md``, ``report.json`` and every
figure (PNG and PDF) into a folder.

Nothing here is tuned to a claim: the scenario's values are the documented defaults of
:class:`jaxreasons.scenarios.OvertakingConfig`, and each claim is tested by a rule fixed in
advance (see :data:`STRONG_WEIGHT`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons.io import _atomic as _files

#: The authors' printed table (values printed by their published code): P, D, C, S at equal weights.
AUTHORS_TABLE: dict[str, tuple[float, float, float, float]] = {
    "T1": (0.95, 0.920, 0.490, 0.788),
    "T2": (0.95, 0.920, 0.491, 0.785),
    "T3": (0.90, 0.920, 0.496, 0.773),
    "T4": (1.00, 0.835, 0.467, 0.767),
}
AUTHORS_SELECTED = "T1"
AUTHORS_TRIGGER_TIME = 6.7

#: "Strong weight" for an agent, fixed before looking at results: that agent 0.8, the others 0.1.
STRONG_WEIGHT = 0.8
#: Further intensities reported alongside (context, not the test).
OTHER_INTENSITIES = (0.6, 0.98)
#: The claimed winner under strong weight of each agent (paper, Results section).
CLAIMED_STRONG = {"driver": "T1", "cyclist": "T3", "policymaker": "T4"}
#: The paper's B values at (0.2, 0.6, 0.2): formula (eq. 6) and the reported number.
B_POINT = (0.2, 0.6, 0.2)
B_FORMULA_EXPECTED = 0.40404
B_REPORTED_PAPER = 0.487

DEFAULT_DIVISIONS = 300
FIGURE_NAMES = ("scenario", "timeline", "balance", "weight_map")


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims: a short key, the statement, whether it holds, the evidence."""

    key: str
    statement: str
    holds: bool
    detail: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "statement": self.statement,
            "holds": bool(self.holds),
            "detail": self.detail,
        }


@dataclass(frozen=True)
class Reproduction:
    r"""Everything :func:`reproduce` computed.

    - ``preset``; ``case``: the :class:`jaxreasons.scenarios.Overtaking`;
    - ``evaluation``: :class:`jaxreasons.Evaluation` at equal weights;
    - ``weights`` ``(W, 3)``, ``sweep``: the dense sweep's :class:`SweepResult`
      (``divisions`` per edge);
    - ``regions``: the exact winner regions (:func:`jaxreasons.weights.winner_regions`,
      ``area`` as a share of the triangle);
    - ``points``: named weight points with their winners and scores;
    - ``balance_values``: B at equal weights and at (0.2, 0.6, 0.2), both variants;
    - ``claims``: list of :class:`Claim`; ``elapsed_s``: wall time of the computation, s.
    """

    preset: str
    case: Any
    evaluation: Any
    divisions: int
    weights: np.ndarray
    sweep: Any
    regions: list
    points: dict
    balance_values: dict
    claims: list
    elapsed_s: float

    @property
    def candidate_names(self) -> tuple[str, ...]:
        return self.evaluation.candidate_names

    @property
    def agent_names(self) -> tuple[str, ...]:
        return self.evaluation.agent_names

    def table_rows(self) -> list[dict[str, Any]]:
        """One row per candidate: our P, D, C, S and the authors' printed values."""
        ev = self.evaluation.to_dict()
        rows = []
        for name in self.candidate_names:
            c = ev["candidates"][name]
            a = AUTHORS_TABLE.get(name)
            rows.append(
                {
                    "candidate": name,
                    "policymaker": c["policymaker"],
                    "driver": c["driver"],
                    "cyclist": c["cyclist"],
                    "score": c["score"],
                    "selected": name == ev["selected"],
                    "authors": None
                    if a is None
                    else dict(zip(("policymaker", "driver", "cyclist", "score"), a, strict=True)),
                    "authors_selected": name == AUTHORS_SELECTED,
                }
            )
        return rows

    def table_text(self) -> str:
        """The results table as plain text (what the CLI prints)."""
        head = (
            f"{'':4} {'P':>6} {'D':>6} {'C':>6} {'S':>6}   |  authors' code: "
            f"{'P':>5} {'D':>6} {'C':>6} {'S':>6}"
        )
        lines = [head, "-" * len(head)]
        for r in self.table_rows():
            mark = "*" if r["selected"] else " "
            a = r["authors"]
            amark = "*" if r["authors_selected"] else " "
            lines.append(
                f"{r['candidate']:<3}{mark} {r['policymaker']:6.3f} {r['driver']:6.3f} "
                f"{r['cyclist']:6.3f} {r['score']:6.3f}   |  {'':14} "
                f"{a['policymaker']:5.2f} {a['driver']:6.3f} {a['cyclist']:6.3f} "
                f"{a['score']:6.3f}{amark}"
            )
        lines.append(
            "(* selected; P policymaker, D driver, C cyclist, S = B * S_w at equal weights, B = 1)"
        )
        return "\n".join(lines)

    def summary_text(self) -> str:
        """Trigger, table and claims: the CLI's printout."""
        h = self.case.history
        c = self.case.config
        rule = _rule_words(c.trigger, c.running, c.threshold)
        forced = " (forced by trigger_at)" if h.forced else ""
        lines = [
            f"overtaking experiment, preset {self.preset!r}",
            f"trigger: t* = {h.trigger_time:.1f} s{forced}: {rule}",
            f"counters carried over: t_elapsed = {h.trigger_t_elapsed:.1f} s, "
            f"t_follow = {h.trigger_t_follow:.1f} s; horizon {c.horizon:g} s "
            f"(authors' code: trigger at {AUTHORS_TRIGGER_TIME} s)",
            "",
            self.table_text(),
            "",
            "paper's claims:",
        ]
        for cl in self.claims:
            lines.append(f"  [{'holds' if cl.holds else 'FAILS'}] {cl.statement}: {cl.detail}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The JSON report (plain floats and strings)."""
        case = self.case
        h = case.history
        traj = case.trajectories
        kin = {}
        for k, name in enumerate(traj.names):
            kin[name] = {
                f: _num(np.asarray(getattr(traj.kinematics, f))[k]) for f in traj.kinematics._fields
            }
            kin[name].update(
                across_line=_across_line(traj, case.config, k),
                clearance_requested=_num(traj.clearance[k]),
                peak_acceleration=_num(traj.acceleration[k]),
                manoeuvre_duration=_num(traj.duration[k]),
                feasible=bool(traj.feasible[k]),
            )
        winner = np.asarray(self.sweep.winner)
        counts = {name: int(np.sum(winner == k)) for k, name in enumerate(self.candidate_names)}
        return {
            "format": 1,
            "preset": self.preset,
            "config": case.config.as_dict(),
            "trigger": {
                "rule": case.config.trigger,
                "running": case.config.running,
                "threshold": case.config.threshold,
                "forced": h.forced,
                "time_s": round(h.trigger_time, 9),
                "step": h.trigger_step,
                "t_elapsed_s": round(h.trigger_t_elapsed, 9),
                "t_follow_s": round(h.trigger_t_follow, 9),
                "times_by_rule_s": {
                    k: None if v is None else round(v, 9) for k, v in h.trigger_times.items()
                },
                "authors_time_s": AUTHORS_TRIGGER_TIME,
                "agent_values_at_start": dict(
                    zip(h.agent_names, map(float, h.agent_step[:, 0]), strict=True)
                ),
                "agent_values_at_trigger": dict(
                    zip(h.agent_names, map(float, h.agent_step[:, h.trigger_step]), strict=True)
                ),
                "score_at_trigger": float(h.value()[h.trigger_step]),
            },
            "equal_weights": self.evaluation.to_dict(),
            "table": self.table_rows(),
            "kinematics": kin,
            "sweep": {
                "divisions": self.divisions,
                "points": int(winner.shape[0]),
                "wins": counts,
                "ties": int(np.sum(winner < 0)),
                "authors_points": 1326,
            },
            "regions": [_region_dict(r) for r in self.regions],
            "points": self.points,
            "balance": self.balance_values,
            "claims": [c.as_dict() for c in self.claims],
            "elapsed_s": self.elapsed_s,
        }


def _across_line(traj, config, k: int) -> float:
    """How far (m) the footprint reaches across the dividing line y = 0 (0 if never)."""
    hl, hw = 0.5 * config.ego_length, 0.5 * config.ego_width
    h = traj.heading[k][:, None]
    ly = np.array([hw, -hw, -hw, hw])
    lx = np.array([hl, hl, -hl, -hl])
    corner_y = traj.y[k][:, None] + np.sin(h) * lx + np.cos(h) * ly
    return max(float(corner_y.max()), 0.0)


def _num(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def _rule_words(trigger: str, running: str, threshold: float) -> str:
    what = (
        "the running score at equal weights"
        if trigger == "score"
        else "some reason's running value"
    )
    how = "per-step value" if running == "step" else "mean over the history so far"
    return f"first step where {what} ({how}) < {threshold:g}"


def _region_dict(region) -> dict[str, Any]:
    """One exact winner region: area as a share of the triangle, barycentric centroid/vertices."""
    return {
        "candidate": region.name,
        "area": float(region.area),
        "can_win": bool(region.can_win),
        "centroid": [_num(v) for v in np.asarray(region.centroid, dtype=float).ravel()],
        "vertices": np.asarray(region.vertices, dtype=float).round(12).tolist(),
        "neighbours": [int(b) for b in region.neighbours],
    }


def _strong_point(agent_index: int, n: int, level: float) -> np.ndarray:
    w = np.full(n, (1.0 - level) / (n - 1))
    w[agent_index] = level
    return w


def reproduce(
    preset: str = "paper", *, divisions: int = DEFAULT_DIVISIONS, **overrides: Any
) -> Reproduction:
    r"""Run the whole experiment.

    **Arguments:**

    - ``preset``: ``"paper"`` or ``"authors-code"`` (see :func:`jaxreasons.scenarios.overtaking`).
    - ``divisions``: simplex lattice resolution of the dense sweep, $N$ (spacing $1/N$;
      300 gives 45,451 points against the authors' 1,326 at $N = 50$).
    - ``overrides``: fields of :class:`jaxreasons.scenarios.OvertakingConfig`.

    **Returns:** :class:`Reproduction`.
    """
    import jax.numpy as jnp

    from jaxreasons.engine._aggregate import balance
    from jaxreasons.engine._evaluate import evaluate
    from jaxreasons.scenarios import overtaking
    from jaxreasons.weights._regions import winner_regions
    from jaxreasons.weights._simplex import simplex_grid
    from jaxreasons.weights._sweep import sweep

    start = time.perf_counter()
    if isinstance(divisions, bool) or not isinstance(divisions, int | np.integer) or divisions < 2:
        from jaxreasons._errors import InputError

        raise InputError("divisions", "an integer >= 2", repr(divisions))
    case = overtaking(preset, **overrides)
    ev = evaluate(case.scenario)
    names, agents = ev.candidate_names, ev.agent_names
    n = len(agents)
    s_i = ev.agent_scores
    dtype = s_i.dtype
    weights = simplex_grid(n, int(divisions), dtype=dtype)
    result = sweep(s_i, weights)
    regions = list(winner_regions(s_i, names))

    def at(w) -> dict[str, Any]:
        w = np.asarray(w, dtype=float)
        s_w = np.asarray(s_i, dtype=float) @ w
        b = float(balance(jnp.asarray(w)))
        s = b * s_w
        order = np.argsort(-s, kind="stable")
        tie = s.size > 1 and abs(s[order[0]] - s[order[1]]) <= 1e-12
        return {
            "weights": dict(zip(agents, map(float, w), strict=True)),
            "winner": None if tie else names[int(order[0])],
            "balance": b,
            "scores": dict(zip(names, map(float, s), strict=True)),
        }

    points: dict[str, Any] = {"equal": at(np.full(n, 1.0 / n))}
    for i, agent in enumerate(agents):
        for level in (STRONG_WEIGHT, *OTHER_INTENSITIES):
            points[f"{agent}={level:g}"] = at(_strong_point(i, n, level))

    w_eq = jnp.full((n,), 1.0 / n, dtype=dtype)
    balance_values: dict[str, Any] = {
        "equal_formula": float(balance(w_eq)),
        "equal_reported": float(balance(w_eq, variant="reported")),
    }
    if n == 3:
        bp = jnp.asarray(B_POINT, dtype=dtype)
        balance_values.update(
            point=list(B_POINT),
            point_formula=float(balance(bp)),
            point_reported=float(balance(bp, variant="reported")),
            paper_reported=B_REPORTED_PAPER,
        )

    claims = _claims(ev, weights, result, points, balance_values, regions, agents, names, n)
    return Reproduction(
        preset,
        case,
        ev,
        int(divisions),
        np.asarray(weights),
        result,
        regions,
        points,
        balance_values,
        claims,
        time.perf_counter() - start,
    )


def _claims(ev, weights, result, points, bv, regions, agents, names, n) -> list[Claim]:
    claims = []
    s = np.asarray(ev.scores, dtype=float)
    best, worst = names[int(np.argmax(s))], names[int(np.argmin(s))]
    ranking = ", ".join(f"{names[k]} {s[k]:.3f}" for k in np.argsort(-s, kind="stable"))
    if "T1" in names and "T4" in names:
        claims.append(
            Claim(
                "equal-weights",
                "T1 scores highest and T4 lowest at equal weights",
                best == "T1" and worst == "T4",
                f"ranking {ranking}",
            )
        )
    for agent, claimed in CLAIMED_STRONG.items():
        if agent not in agents:
            continue
        key = f"{agent}={STRONG_WEIGHT:g}"
        got = points[key]["winner"]
        context = "; ".join(
            f"{agent} {lvl:g}: {points[f'{agent}={lvl:g}']['winner']}"
            for lvl in (OTHER_INTENSITIES[0], STRONG_WEIGHT, OTHER_INTENSITIES[1])
        )
        claims.append(
            Claim(
                f"strong-{agent}",
                f"{claimed} wins under strong {agent} weight "
                f"({agent} {STRONG_WEIGHT:g}, others "
                f"{(1 - STRONG_WEIGHT) / (n - 1):g})",
                got == claimed,
                f"winner {got} ({context})",
            )
        )
    w = np.asarray(weights)
    edge = np.any(w == 0, axis=1)
    edge_scores = np.asarray(result.scores)[edge]
    edge_winner = np.asarray(result.winner)[edge]
    max_edge = float(np.max(np.abs(edge_scores))) if edge_scores.size else 0.0
    claims.append(
        Claim(
            "edges-zero",
            "every score is 0 on the triangle's edges (B = 0), no trajectory preferred",
            max_edge == 0.0 and bool(np.all(edge_winner == -1)),
            f"{int(edge.sum())} edge points of the lattice, largest |S| = "
            f"{max_edge:g}, all ties: {bool(np.all(edge_winner == -1))}",
        )
    )
    claims.append(
        Claim(
            "balance-equal",
            "B = 1 at equal weights",
            abs(bv["equal_formula"] - 1.0) < 1e-6,
            f"B = {bv['equal_formula']:.6f} (formula), "
            f"{bv['equal_reported']:.6f} (reported variant)",
        )
    )
    if n == 3:
        claims.append(
            Claim(
                "balance-point",
                "B = 0.487 at w = (0.2, 0.6, 0.2) by eq. (6)",
                abs(bv["point_formula"] - B_REPORTED_PAPER) < 5e-4,
                f"eq. (6) as printed gives {bv['point_formula']:.5f}; "
                f"{bv['point_reported']:.5f} comes only without the division by "
                f"||w*||_2 (the 'reported' variant)",
            )
        )
    # B multiplies every candidate alike: it never changes the winner
    interior = ~edge
    s_i = np.asarray(ev.agent_scores, dtype=float)
    unbalanced = np.argmax(w[interior] @ s_i.T, axis=1)
    balanced = np.asarray(result.winner)[interior]
    decided = balanced >= 0
    same = bool(np.all(unbalanced[decided] == balanced[decided]))
    claims.append(
        Claim(
            "balance-winner",
            "B never changes which trajectory wins at a given w "
            "(B scales every candidate alike; the paper's discussion suggests "
            "updating B to change decisions)",
            same,
            f"at all {int(decided.sum())} decided interior lattice points the "
            f"winner of B*S_w equals that of S_w: B only scales the scores",
        )
    )
    areas = {r.name: float(r.area) for r in regions}
    if "T2" in names:
        claims.append(
            Claim(
                "t2-region",
                "T2 wins nowhere (the paper's map shows T1, T3 and "
                "T4 regions only; in the authors' sweep T2 never wins)",
                areas.get("T2", 0.0) == 0.0,
                "exact region areas: " + ", ".join(f"{k} {v:.1%}" for k, v in areas.items()),
            )
        )
    return claims


def report_markdown(rep: Reproduction, figures: list[str]) -> str:
    """``report.md``: trigger, table side by side with the authors', claims, figures."""
    h = rep.case.history
    c = rep.case.config
    d = rep.to_dict()
    lines = [
        f"# Overtaking experiment (preset `{rep.preset}`)",
        "",
        "Generated by `jaxreasons reproduce`. Scenario values: see `report.json` (`config`) and "
        "docs/overtaking.md.",
        "",
        "## Trigger",
        "",
        f"- rule: {_rule_words(c.trigger, c.running, c.threshold)}"
        + (" (time forced by `trigger_at`)" if h.forced else ""),
        f"- trigger time t* = {h.trigger_time:.1f} s (authors' code: {AUTHORS_TRIGGER_TIME} s)",
        f"- counters carried into the candidates: t_elapsed = {h.trigger_t_elapsed:.1f} s, "
        f"t_follow = {h.trigger_t_follow:.1f} s",
        "- values at t = 0 (P, D, C): "
        + ", ".join(f"{v:.3f}" for v in d["trigger"]["agent_values_at_start"].values())
        + "; at the trigger: "
        + ", ".join(f"{v:.3f}" for v in d["trigger"]["agent_values_at_trigger"].values())
        + f" (compared value {d['trigger']['score_at_trigger']:.4f})",
        "- trigger time under each rule: "
        + ", ".join(
            f"{k}: {'never' if v is None else f'{v:.1f} s'}" for k, v in h.trigger_times.items()
        ),
        "",
        "## Results at equal weights (w = 1/3 each, B = 1)",
        "",
        "| | P (ours) | D (ours) | C (ours) | S (ours) | P (authors) | D (authors) "
        "| C (authors) | S (authors) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rep.table_rows():
        a = r["authors"]
        sel = " (selected)" if r["selected"] else ""
        asel = " (selected)" if r["authors_selected"] else ""
        lines.append(
            f"| {r['candidate']} | {r['policymaker']:.3f} | {r['driver']:.3f} | "
            f"{r['cyclist']:.3f} | {r['score']:.3f}{sel} | {a['policymaker']:.2f} | "
            f"{a['driver']:.3f} | {a['cyclist']:.3f} | {a['score']:.3f}{asel} |"
        )
    lines += ["", "## The paper's claims", ""]
    for cl in rep.claims:
        lines.append(f"- **{'holds' if cl.holds else 'fails'}**: {cl.statement}. {cl.detail}.")
    lines += [
        "",
        "## Weight sweep",
        "",
        f"{d['sweep']['points']} lattice points (spacing 1/{rep.divisions}; the authors "
        f"used 1,326). Wins: "
        + ", ".join(f"{k} {v}" for k, v in d["sweep"]["wins"].items())
        + f", ties {d['sweep']['ties']}.",
        "",
        "| weights (P, D, C) | winner | " + " | ".join(rep.candidate_names) + " |",
        "| --- | --- | " + " | ".join("---" for _ in rep.candidate_names) + " |",
    ]
    for p in rep.points.values():
        if p is None:
            continue
        w = ", ".join(f"{v:.3g}" for v in p["weights"].values())
        lines.append(
            f"| ({w}) | {p['winner'] or 'tie'} | "
            + " | ".join(f"{p['scores'][k]:.3f}" for k in rep.candidate_names)
            + " |"
        )
    lines += [
        "",
        "Exact winner regions (share of the triangle): "
        + ", ".join(f"{r['candidate']} {r['area']:.1%}" for r in d["regions"])
        + ".",
        "",
        "## Kinematics of the candidates",
        "",
        "| | clearance asked / got (m) | across the line (m) | max speed (m/s) "
        "| max accel (m/s²) | max lat. accel (m/s²) | max jerk (m/s³) | max yaw rate (rad/s) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, k in d["kinematics"].items():
        asked = "-" if k["clearance_requested"] is None else f"{k['clearance_requested']:.2f}"
        got = "-" if k["clearance"] is None else f"{k['clearance']:.2f}"
        lines.append(
            f"| {name} | {asked} / {got} | {k['across_line']:.2f} "
            f"| {k['max_speed']:.3f} | {k['max_accel']:.3f} "
            f"| {k['max_lateral_accel']:.3f} | {k['max_jerk']:.3f} "
            f"| {k['max_yaw_rate']:.3f} |"
        )
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"- `{f}`" for f in figures]
    lines.append("")
    return "\n".join(lines)


def write_report(
    rep: Reproduction, out_dir: str | Path, *, figures: bool = True, dpi: int = 300
) -> list[Path]:
    """Write ``report.md``, ``report.json`` and (with ``figures``) every figure as PNG and PDF.

    **Returns:** the paths written, in order.
    """
    from jaxreasons.paper import _figures as figs

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    names: list[str] = []
    if figures:
        for stem, fig in figs.all_figures(rep):
            for ext in ("png", "pdf"):
                path = out / f"{stem}.{ext}"
                _files.save_figure(fig, path, dpi=dpi, bbox_inches="tight")
                written.append(path)
                names.append(path.name)
            figs.close(fig)
    d = rep.to_dict()
    d["figures"] = names
    written.append(_files.write_json(out / "report.json", d, indent=2))
    written.append(_files.write_text(out / "report.md", report_markdown(rep, names)))
    return written
