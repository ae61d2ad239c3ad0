r"""How fragile a setting's verdict is: how far each value can move before a claim flips, and
how each winner region's area responds to each value.

- :func:`fragility`: for each of the 14 values of :data:`jaxreasons.paper._space.SPACE` and
  each direction, with the other 13 held, the largest move (in the value's unit) over which
  every claim keeps its verdict at the setting (exact evaluation): a grid to the end of the
  range, then bisection between the last point that keeps every verdict and the first that
  does not. ``None``: no flip before the range ends.
- :func:`sensitivity`: central and one-sided differences of the exact winner-region areas
  (share of the triangle, :func:`jaxreasons.weights.winner_regions`' areas for ``n = 3``) with
  a step of :data:`STEP` of each range: ``dA/du``, the change in area share per unit of the
  range-scaled value, i.e. percentage points of the triangle per 1 % of the range. The areas
  are not differentiable everywhere (a region that appears on one side only, a distance gate
  or the trigger step that jumps), so the one-sided differences are kept beside the central.

Both evaluate every trial setting in one batched call of :class:`Evaluator
<jaxreasons.paper._space.Evaluator>`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jaxreasons.paper import _space as sp

#: Step of the central differences, as a share of each range.
STEP = 0.01


def verdicts(batch: sp.Batch) -> np.ndarray:
    """``(N, 6)`` each claim's verdict: point claims margin > 0, T2 margin >= 0."""
    m = batch.margins
    return np.concatenate([m[:, :5] > 0, m[:, 5:] >= 0], axis=1) & batch.valid[:, None]


def fragility(
    ev: sp.Evaluator, theta: np.ndarray, *, grid: int = 24, bisect: int = 14
) -> list[dict[str, Any]]:
    """Per value: ``down`` and ``up``, the largest move keeping every verdict (``None``: to
    the range's end), the claim that flips first (``down_claim``, ``up_claim``)."""
    theta = np.asarray(theta, float)
    base = verdicts(ev.evaluate(theta[None]))[0]
    k = len(sp.SPACE)
    ends = np.concatenate([sp.LOW - theta, sp.HIGH - theta])  # (2k,) signed room
    fractions = np.arange(1, grid + 1) / grid

    def trial(moves: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows = np.repeat(theta[None], moves.size, axis=0)
        which = np.repeat(np.arange(2 * k) % k, moves.shape[1])
        rows[np.arange(moves.size), which] += moves.ravel()
        b = ev.evaluate(rows)
        v = verdicts(b)
        kept = np.all(v == base, axis=1) & b.valid
        valid = b.valid.reshape(moves.shape)
        return kept.reshape(moves.shape), v.reshape(*moves.shape, -1), valid

    moves = ends[:, None] * fractions[None, :]
    kept, v, valid = trial(moves)
    first_bad = np.where(kept.all(axis=1), -1, np.argmin(kept, axis=1))
    lo = np.where(first_bad > 0, moves[np.arange(2 * k), np.maximum(first_bad - 1, 0)], 0.0)
    hi = moves[np.arange(2 * k), np.maximum(first_bad, 0)]
    flipped = [
        _flipped(base, v[i, first_bad[i]], valid[i, first_bad[i]]) if first_bad[i] >= 0 else None
        for i in range(2 * k)
    ]
    active = first_bad >= 0
    for _ in range(bisect):
        if not active.any():
            break
        mid = 0.5 * (lo + hi)
        ok_mid, v_mid, valid_mid = trial(mid[:, None])
        ok_mid, v_mid, valid_mid = ok_mid[:, 0], v_mid[:, 0], valid_mid[:, 0]
        for i in np.nonzero(active)[0]:
            if ok_mid[i]:
                lo[i] = mid[i]
            else:
                hi[i] = mid[i]
                flipped[i] = _flipped(base, v_mid[i], valid_mid[i])
    rows_out = []
    for j, r in enumerate(sp.SPACE):
        d, u = j, j + k
        rows_out.append(
            {
                "name": r.name,
                "unit": r.unit,
                "value": float(theta[j]),
                "default": r.default,
                "low": r.low,
                "high": r.high,
                "down": None if first_bad[d] < 0 else float(-lo[d]),
                "down_claim": flipped[d],
                "up": None if first_bad[u] < 0 else float(lo[u]),
                "up_claim": flipped[u],
            }
        )
    return rows_out


def _flipped(base: np.ndarray, v: np.ndarray, valid: bool = True) -> str:
    if not valid:
        return "no setting (infeasible candidates or no trigger)"
    return ", ".join(c for c, a, b in zip(sp.CLAIMS, base, v, strict=True) if a != b)


def region_areas(scores: np.ndarray) -> np.ndarray:
    """``(N, 4)`` exact winner-region areas of ``(N, 4, 3)`` agent-score matrices."""
    from jaxreasons.weights._regions import region_areas_3

    return np.array([region_areas_3(s)[0] for s in np.asarray(scores, float)])


def sensitivity(ev: sp.Evaluator, theta: np.ndarray, step: float = STEP) -> dict[str, Any]:
    """Areas at ``theta`` and ``dA/du`` per value and region: central (``d_area_du``) and
    one-sided (``d_area_du_up``, ``d_area_du_down``) differences (see above)."""
    theta = np.asarray(theta, float)
    k = len(sp.SPACE)
    h = step * sp.SPAN
    rows = np.repeat(theta[None], 2 * k + 1, axis=0)
    rows[np.arange(k), np.arange(k)] += h
    rows[k + np.arange(k), np.arange(k)] -= h
    b = ev.evaluate(rows)
    areas = region_areas(b.scores)
    names = ("T1", "T2", "T3", "T4")

    def table(d: np.ndarray) -> dict[str, dict[str, float]]:
        return {
            r.name: dict(zip(names, map(float, d[j]), strict=True)) for j, r in enumerate(sp.SPACE)
        }

    return {
        "step": step,
        "areas": dict(zip(names, map(float, areas[-1]), strict=True)),
        "d_area_du": table((areas[:k] - areas[k : 2 * k]) / (2 * step)),
        "d_area_du_up": table((areas[:k] - areas[-1]) / step),
        "d_area_du_down": table((areas[-1] - areas[k : 2 * k]) / step),
        "valid": bool(np.all(b.valid)),
    }
