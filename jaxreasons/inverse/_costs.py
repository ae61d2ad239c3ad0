r"""A planner's logged cost terms as the criteria of the logit inverse.

A converted planner step (``jaxreasons convert ... --planner-log``) keeps each candidate's
logged cost terms in ``candidates.NAME.metadata.cost`` (planner units; Frenetix logs them
already multiplied by its configured weights). :func:`cost_criteria` turns each term $j$ into
a score in [0, 1] by one recorded affine map over every candidate of every scene,

$$s_j = \frac{h_j - c_j}{h_j - l_j}, \qquad l_j = \min c_j,\ h_j = \max c_j,$$

so that a lower cost is a higher score. A logit fit on those scores has utility
$\sum_j u_j s_j = \text{const} - \sum_j \lambda_j c_j$ with $\lambda_j = u_j / (h_j - l_j)$: the
recovered weights map back to multipliers of the logged terms (:meth:`CostCriteria.to_planner`).
For terms logged already weighted, a planner that minimises their sum has every
$\lambda_j$ equal, i.e. :meth:`~CostCriteria.to_planner` gives 1 for each term. Terms that are
constant over every candidate of every scene carry no information and are dropped (named in
``dropped``); a term missing for some candidate is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.inverse._scenes import Scene, resolve_observed

#: The total a Frenetix log carries beside its terms (the planner's own ranking).
TOTAL = "cumulative_weighted"


@dataclass(frozen=True, eq=False)
class CostCriteria:
    """The scenes with cost-term scores, and the affine map of each term.

    - ``terms``: the kept cost terms (the agent names of the scenes); ``low``, ``high``:
      their smallest and largest logged value (planner units); ``dropped``: constant terms.
    - ``scenes``: one :class:`jaxreasons.inverse.Scene` per planner step (scores ``(K, J)``).
    - ``costs``: per scene, the planner's total logged cost of each candidate (``TOTAL``
      where logged, else the sum of the kept terms): the ``planner cost`` baseline of
      :func:`jaxreasons.inverse.held_out`.
    """

    terms: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    dropped: tuple[str, ...]
    scenes: tuple[Scene, ...]
    costs: tuple[np.ndarray, ...]

    def scores(self, costs: Any) -> np.ndarray:
        """The recorded map applied to costs ``(..., J)`` in term order."""
        c = np.asarray(costs, np.float64)
        return (self.high - c) / (self.high - self.low)

    def to_planner(self, weight: Any, beta: float | None = None) -> np.ndarray:
        r"""Multipliers $\lambda_j \propto w_j / (h_j - l_j)$ of the logged terms: scaled to
        mean 1 (1 each: the planner's own sum), or, given $\beta$, in 1/cost units
        ($\lambda_j = \beta w_j / (h_j - l_j)$)."""
        w = np.asarray(weight, np.float64)
        lam = w / (self.high - self.low)
        if beta is not None:
            return float(beta) * lam
        return lam / lam.mean()

    def to_dict(self) -> dict:
        return {
            "terms": list(self.terms),
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "dropped": list(self.dropped),
            "map": "score = (high - cost) / (high - low)",
        }


def _candidate_costs(scenario: Any, where: str) -> tuple[tuple[str, ...], list[dict]]:
    names = tuple(scenario.candidate_names)
    meta = scenario.candidate_metadata
    rows = []
    for name in names:
        cost = meta[name].get("cost") if name in meta else None
        if not isinstance(cost, dict) or not cost:
            raise InputError(
                f"{where}: candidates.{name}.metadata.cost",
                "the planner's logged cost terms (convert --planner-log keeps them)",
                "none",
            )
        rows.append(dict(cost))
    return names, rows


def cost_criteria(
    scenarios: Sequence[Any],
    observed: Sequence[Any] | None = None,
    *,
    terms: Sequence[str] | None = None,
) -> CostCriteria:
    """Cost-term criteria of planner steps (module docstring).

    ``scenarios``: :class:`jaxreasons.Scenario` objects of converted planner steps (their
    candidates' ``metadata.cost``), or a planner log read by
    :func:`jaxreasons.adapters.planner_log.read_planner_log` (every step, in time order, the
    executed candidate observed: :func:`~jaxreasons.adapters.planner_log.match_executed`; no
    map needed); ``observed``: one choice per scene (default each scenario's own
    ``observed``); ``terms``: the cost terms to use (default every term logged for every
    candidate, without the total).
    """
    per_scene: list[tuple[tuple[str, ...], list[dict], int]] = []
    if hasattr(scenarios, "steps") and hasattr(scenarios, "history"):
        from jaxreasons.adapters.planner_log import match_executed

        for k in sorted(scenarios.steps):
            step = scenarios.steps[k]
            names = tuple(step.candidates)
            rows = [dict(c["metadata"]["cost"]) for c in step.candidates.values()]
            obs = match_executed(step)[0] if observed is None else observed[len(per_scene)]
            per_scene.append((names, rows, resolve_observed(obs, names, f"step {k}: observed")))
    else:
        if not scenarios:
            raise InputError("scenarios", "a non-empty list of planner steps", "none")
        for s, scen in enumerate(scenarios):
            names, rows = _candidate_costs(scen, f"scene {s}")
            obs = observed[s] if observed is not None else getattr(scen, "observed", None)
            index = resolve_observed(obs, names, f"scenes[{s}].observed")
            per_scene.append((names, rows, index))
    if not per_scene:
        raise InputError("scenarios", "a non-empty list of planner steps", "none")
    common = set.intersection(*(set(r) for _, rows, _ in per_scene for r in rows))
    if terms is None:
        chosen = sorted(common - {TOTAL})
    else:
        chosen = [str(t) for t in terms]
        for t in chosen:
            if t not in common:
                raise InputError(
                    "terms",
                    f"cost terms logged for every candidate ({', '.join(sorted(common))})",
                    repr(t),
                )
    if not chosen:
        raise InputError("terms", "at least one cost term", "none logged for every candidate")
    mats = [
        np.asarray([[float(r[t]) for t in chosen] for r in rows], np.float64)
        for _, rows, _ in per_scene
    ]
    if not all(np.all(np.isfinite(m)) for m in mats):
        raise InputError("metadata.cost", "finite cost terms", "NaN or infinite values")
    low = np.min([m.min(axis=0) for m in mats], axis=0)
    high = np.max([m.max(axis=0) for m in mats], axis=0)
    spread = np.max([np.ptp(m, axis=0) for m in mats], axis=0)
    keep = spread > 1e-12 * np.maximum(1.0, np.abs(high))
    if not keep.any():
        raise InputError(
            "terms", "a cost term that differs between candidates", "every term constant"
        )
    kept = tuple(t for t, k in zip(chosen, keep) if k)
    dropped = tuple(t for t, k in zip(chosen, keep) if not k)
    low, high = low[keep], high[keep]
    scenes, costs = [], []
    for (names, rows, index), m in zip(per_scene, mats):
        scores = (high - m[:, keep]) / (high - low)
        scenes.append(Scene(np.clip(scores, 0.0, 1.0), index, names))
        if all(TOTAL in r for r in rows):
            costs.append(np.asarray([float(r[TOTAL]) for r in rows]))
        else:
            costs.append(m[:, keep].sum(axis=1))
    return CostCriteria(kept, low, high, dropped, tuple(scenes), tuple(costs))


def logged_totals(scenarios: Sequence[Any]) -> list[np.ndarray] | None:
    """Per scenario, each candidate's logged total cost (``metadata.cost.cumulative_weighted``),
    or ``None`` unless every candidate of every scenario carries one."""
    out = []
    for scen in scenarios:
        meta = getattr(scen, "candidate_metadata", None)
        if meta is None:
            return None
        row = []
        for name in scen.candidate_names:
            cost = meta[name].get("cost") if name in meta else None
            if not isinstance(cost, dict) or TOTAL not in cost:
                return None
            row.append(float(cost[TOTAL]))
        out.append(np.asarray(row))
    return out
