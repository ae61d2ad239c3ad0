"""The result of :func:`reproduce <jaxreasons.paper.reproduce>`: its table, printout and JSON."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from jaxreasons.paper._claims import AUTHORS_SELECTED, AUTHORS_TABLE, AUTHORS_TRIGGER_TIME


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
        rule = rule_words(c.trigger, c.running, c.threshold)
        forced = " (forced by trigger_at)" if h.forced else ""
        lines = [f"overtaking experiment, preset {self.preset!r}"]
        lines += fitted_lines(self.preset)
        lines += [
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
            **fitted_record(self.preset),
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


def rule_words(trigger: str, running: str, threshold: float) -> str:
    """The trigger rule in words (the printout's and report.md's)."""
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


def fitted_lines(preset: str) -> list[str]:
    """For the ``claims-fitted`` preset: the values that differ from the defaults, the distance
    and the stage of the search that found them (empty for the other presets)."""
    if preset != "claims-fitted":
        return []
    from jaxreasons.paper import _space as sp
    from jaxreasons.paper._reproduce import fitted_document

    s = fitted_document()["search"]
    moved = ", ".join(
        f"{r.name} {s['values'][r.name]:.4g} (default {r.default:g})"
        for r in sp.SPACE
        if abs(s["values"][r.name] - r.default) > 1e-9 * max(1.0, abs(r.default))
    )
    return [
        f"fitted values (python -m jaxreasons.paper.search, seed {s['seed']}; found by the "
        f"{s['found_by']} stage, then {', '.join(s['chain'][1:]) or 'nothing'}): {moved}",
        f"range-scaled distance from the defaults {s['distance']:.3f}",
    ]


def fitted_record(preset: str) -> dict[str, Any]:
    """``{"fitted": ...}`` for report.json of the ``claims-fitted`` preset: the values, the
    distance, the finding stage and the command that computed them (empty otherwise)."""
    if preset != "claims-fitted":
        return {}
    from jaxreasons.paper._reproduce import fitted_document

    doc = fitted_document()
    s = doc["search"]
    keys = ("values", "distance", "found_by", "chain", "margins", "seed")
    return {"fitted": {"command": doc["command"], **{k: s[k] for k in keys}}}
