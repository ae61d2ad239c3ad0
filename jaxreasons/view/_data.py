r"""What the page embeds: one scene's geometry, scores and weight-space regions as plain JSON.

Axis order: candidates ``K``, reasons ``R``, agents ``n``, time steps ``T``. Everything is
computed here in Python (NumPy, and the package's own functions: :func:`jaxreasons.evaluate`,
:func:`jaxreasons.weights.winner_regions`); the page only computes $S\cdot\mathbf w$, the
balance, the winner, the margin and the stability radius at a weight, and the winner regions
of an $n > 3$ slice after a slider moves.

- ``S``: the ``(K, n)`` agent scores, each the exact double of the compute dtype's value, so
  the page's winner at a weight is the one :func:`jaxreasons.weights.winners_at` gives.
- ``regions``: for $n = 3$ the exact winner regions of every candidate that can win (vertices
  in barycentric agent order); for $n > 3$ those of the slice through the three ``slice``
  agents with the other agents' weights held at the page's starting weights.
- ``overlays``: polygons drawn on the map as outlines, ``{label, kind, vertices}``: the
  consistent region of the scene's observed choice (``kind = "consistent"``) and any extra
  ``regions=[(label, vertices)]`` a caller passes (``kind = "extra"``, e.g. the credible region
  of a probabilistic inverse); vertices ``(V, 3)`` barycentric in agent order, $n = 3$ only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError

#: Decimals of the embedded positions (m) and per-step values.
POSITION_DECIMALS = 3
VALUE_DECIMALS = 5


def _rounded(values: Any, decimals: int) -> list:
    a = np.round(np.asarray(values, dtype=np.float64), decimals)
    return a.tolist()


def _exact(values: Any) -> list:
    """Each value as the double nearest it (a float32 value is exact in a double)."""
    return np.asarray(values, dtype=np.float64).tolist()


def _road(scenario) -> list[dict]:
    road = scenario.road
    out = []
    if road.divider is not None:
        d = np.asarray(road.divider, dtype=np.float64)
        out.append({"kind": "no_passing", "x": _rounded(d[:, 0], 3), "y": _rounded(d[:, 1], 3)})
    for line, kind in zip(road.lines, road.kinds, strict=True):
        p = np.asarray(line, dtype=np.float64)
        out.append({"kind": kind, "x": _rounded(p[:, 0], 3), "y": _rounded(p[:, 1], 3)})
    return out


def _d_th(scenario) -> float:
    """The cyclist distance threshold of ``safety_comfort`` (its own override, else the
    scenario's)."""
    from jaxreasons.engine._reasons import flat_reasons

    reasons, _ = flat_reasons(scenario.agents)
    for reason in reasons:
        if reason.name == "safety_comfort":
            own = dict(reason.parameters)
            if "d_th" in own:
                return float(own["d_th"])
    return float(scenario.params.d_th)


def _entities(scenario) -> list[dict]:
    ent = scenario.entities
    x = np.asarray(ent.x, dtype=np.float64)
    y = np.asarray(ent.y, dtype=np.float64)
    q, t = x.shape
    heading = np.zeros((q, t)) if ent.heading is None else np.asarray(ent.heading, np.float64)
    valid = np.ones((q, t), bool) if ent.valid is None else np.asarray(ent.valid) > 0.5
    length = None if ent.length is None else np.asarray(ent.length, np.float64)
    width = None if ent.width is None else np.asarray(ent.width, np.float64)
    types = ent.types or ("cyclist",) * q
    out = []
    for i, name in enumerate(ent.names):
        # a point entity (format 1: no footprint) is drawn as a 1.8 m x 0.6 m rider
        point = length is None or width is None or not (length[i] > 0 and width[i] > 0)
        out.append(
            {
                "name": name,
                "type": types[i],
                "length": 1.8 if point or length is None else float(length[i]),
                "width": 0.6 if point or width is None else float(width[i]),
                "point": bool(point),
                "x": _rounded(x[i], POSITION_DECIMALS),
                "y": _rounded(y[i], POSITION_DECIMALS),
                "heading": _rounded(heading[i], 4),
                "valid": valid[i].tolist(),
            }
        )
    return out


def _polygon3(vertices: Any, field: str) -> np.ndarray:
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
        raise InputError(field, "(V, 3) barycentric vertices with V >= 3", f"shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(field, "finite vertices", "NaN or inf")
    if np.any(v < -1e-9) or np.any(np.abs(v.sum(axis=1) - 1.0) > 1e-6):
        raise InputError(field, "points of the simplex (each >= 0, summing to 1)", "others")
    return v


def slice_scores(S: np.ndarray, agents: Sequence[int], w: np.ndarray) -> np.ndarray:
    r"""The ``(K, 3)`` matrix $S'$ of the slice through ``agents`` at the other weights of
    ``w``: on the slice $\mathbf w = ((1 - s)\,\mathbf u, \mathbf w_o)$ with $\mathbf u$ on the
    2-simplex and $s = \sum \mathbf w_o$, and $S\cdot\mathbf w = S'\cdot\mathbf u$ with
    $S' = (1 - s)\,S_{:,agents} + (S_{:,o}\cdot\mathbf w_o)\,\mathbf 1$."""
    idx = list(agents)
    others = [i for i in range(S.shape[1]) if i not in idx]
    rest = S[:, others] @ w[others]
    return (1.0 - float(w[others].sum())) * S[:, idx] + rest[:, None]


def _regions(S3: np.ndarray, names: tuple[str, ...]) -> list[dict]:
    from jaxreasons.weights import winner_regions

    out = []
    for r in winner_regions(S3, names):
        if r.can_win:
            out.append(
                {
                    "index": int(r.index),
                    "name": r.name,
                    "vertices": _exact(r.vertices),
                    "centroid": _exact(r.centroid),
                    "area": float(r.area),
                }
            )
    return out


def view_data(
    scenario,
    weights: Any = None,
    *,
    regions: Sequence[tuple[str, Any]] = (),
    consistent: Any = "auto",
    consistent_label: str | None = None,
    observed: str | None = None,
    slice_agents: Sequence[str] | None = None,
    phi: str = "mean",
    balance_variant: str = "formula",
    title: str | None = None,
) -> dict[str, Any]:
    r"""The page's data for ``scenario`` (a :class:`jaxreasons.Scenario`).

    - ``weights``: the starting weights (by agent name or in agent order; default the
      scenario's).
    - ``regions``: extra polygons ``[(label, vertices)]``, vertices ``(V, 3)`` barycentric in
      agent order (``n = 3`` only), drawn as outlines (e.g. a credible region).
    - ``consistent``: the consistent region's vertices ``(V, 3)`` (e.g. from
      :func:`jaxreasons.inverse.consistent_region`'s ``exact_vertices``), ``None`` for none,
      or ``"auto"``: for a scene with an observed choice, the observed candidate's exact winner
      region, which is the closure of the set of weights consistent with that one choice
      (what ``consistent_region(S, observed).exact_vertices`` gives, without its searches).
    - ``consistent_label``: its label on the map (default "consistent with OBSERVED").
    - ``observed``: the observed candidate's name (default the scenario's own), drawn dotted.
    - ``slice_agents``: for ``n > 3``, the three agents of the map (default the first three).
    - ``phi``, ``balance_variant``: as for :func:`jaxreasons.evaluate`.
    """
    from jaxreasons.engine._evaluate import evaluate
    from jaxreasons.engine._reasons import flat_reasons
    from jaxreasons.weights._ties import tie_tolerance

    names = scenario.agent_names
    n = len(names)
    if n < 3:
        raise InputError("scenario", "at least three agents for the weight map", f"{n}")
    ev = evaluate(scenario, weights, phi=phi, balance_variant=balance_variant)
    w = np.asarray(ev.weights, dtype=np.float64)
    S = np.asarray(ev.agent_scores, dtype=np.float64)
    if not np.all(np.isfinite(S)):
        raise InputError("scenario", "finite agent scores for every candidate", "NaN or inf")
    if slice_agents is None:
        idx = [0, 1, 2]
    else:
        chosen = check.names(slice_agents, "slice_agents", 3)
        unknown = [a for a in chosen if a not in names]
        if unknown:
            raise InputError(
                "slice_agents", f"agents of the scene ({', '.join(names)})", unknown[0]
            )
        idx = [names.index(a) for a in chosen]
        if len(set(idx)) != 3:
            raise InputError("slice_agents", "three different agents", ", ".join(chosen))
    if n == 3 and idx != [0, 1, 2]:
        idx = [0, 1, 2]  # the whole simplex: the slice is the map
    cand = scenario.candidate_names
    S3 = S if n == 3 else slice_scores(S, idx, w)
    overlays: list[dict] = []
    if observed is None:
        observed = scenario.observed
    elif observed not in cand:
        raise InputError("observed", "a candidate of the scene", repr(observed))
    if isinstance(consistent, str) and consistent == "auto":
        consistent = None
        if observed is not None and n == 3:
            from jaxreasons.weights import winner_regions

            region = winner_regions(S, cand)[cand.index(observed)]
            consistent = region.vertices if region.can_win else np.zeros((0, 3))
    if consistent is not None and n == 3:
        v = np.asarray(consistent, dtype=np.float64)
        label = consistent_label or (
            f"consistent with {observed}" if observed else "consistent region"
        )
        if v.size == 0:
            overlays.append({"label": label, "kind": "consistent", "vertices": []})
        else:
            overlays.append(
                {
                    "label": label,
                    "kind": "consistent",
                    "vertices": _exact(_polygon3(v, "consistent")),
                }
            )
    for j, item in enumerate(regions):
        if n != 3:
            raise InputError("regions", "extra regions for a scene of three agents", f"n = {n}")
        try:
            label, vertices = item
        except (TypeError, ValueError):
            raise InputError(f"regions[{j}]", "a (label, vertices) pair", repr(item)) from None
        overlays.append(
            {
                "label": str(label),
                "kind": "extra",
                "vertices": _exact(_polygon3(vertices, f"regions[{j}]")),
            }
        )
    reasons, owner = flat_reasons(scenario.agents)
    cx = np.asarray(scenario.candidates.x, dtype=np.float64)
    cy = np.asarray(scenario.candidates.y, dtype=np.float64)
    ch = np.asarray(scenario.candidates.heading, dtype=np.float64)
    per_step = np.asarray(ev.per_step, dtype=np.float64)
    return {
        "format": 1,
        "title": title or "jaxreasons view",
        "dt": float(scenario.dt),
        "steps": int(cx.shape[1]),
        "origin": [float(v) for v in scenario.origin],
        "agents": list(names),
        "reasons": [{"name": r.name, "agent": int(a)} for r, a in zip(reasons, owner, strict=True)],
        "candidates": list(cand),
        "S": _exact(S),
        "F": _rounded(ev.reason_values, VALUE_DECIMALS),
        "f": _rounded(per_step, VALUE_DECIMALS),
        "x": _rounded(cx, POSITION_DECIMALS),
        "y": _rounded(cy, POSITION_DECIMALS),
        "heading": _rounded(ch, 4),
        "ego": {
            "length": float(scenario.candidates.length),
            "width": float(scenario.candidates.width),
        },
        "road": _road(scenario),
        "entities": _entities(scenario),
        "d_th": _d_th(scenario),
        "weights": _exact(w),
        "balance_variant": balance_variant,
        "phi": phi,
        "tie_tol": tie_tolerance(np.asarray(ev.agent_scores).dtype),
        "slice": idx,
        "regions": _regions(S3, cand),
        "overlays": overlays,
        "observed": None if observed is None else cand.index(observed),
    }


def finite_json(data: Any) -> bool:
    """Whether every number in ``data`` is finite (the page's JSON has no NaN)."""
    if isinstance(data, float):
        return math.isfinite(data)
    if isinstance(data, dict):
        return all(finite_json(v) for v in data.values())
    if isinstance(data, list):
        return all(finite_json(v) for v in data)
    return True
