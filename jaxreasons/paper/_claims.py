"""The paper's claims, the authors' printed values, and the rule each claim is tested by.

Every rule is fixed in advance, not tuned to a result: a "strong weight" for an agent is
:data:`STRONG_WEIGHT` for that agent and the rest shared equally (:func:`strong_point`), and
:func:`paper_claims` checks each claim of the paper against a :func:`reproduce
<jaxreasons.paper.reproduce>` run's evaluation, lattice sweep, balance values and regions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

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
B_REPORTED_PAPER = 0.487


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


def strong_point(agent_index: int, n: int, level: float) -> np.ndarray:
    """The weights with ``level`` for agent ``agent_index`` and the rest shared equally."""
    w = np.full(n, (1.0 - level) / (n - 1))
    w[agent_index] = level
    return w


def paper_claims(ev, weights, result, points, bv, regions, agents, names, n) -> list[Claim]:
    """Test each of the paper's claims on one run (the arguments as :func:`reproduce` has them)."""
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
