r"""The two baselines every JAX figure is compared with, written independently of the engine.

(a) **The authors' approach** (their published simulation code): for each weight point,
    re-evaluate every candidate's per-step reasons in plain Python loops over time steps, with
    Python floats and ``math``; uniform mean over time; $S = B(\mathbf w)\sum_i w_i S_i$; argmax.
(b) **A careful NumPy user**: geometry vectorised over candidates and steps, one Python loop
    over time steps for the two follow-time counters (vectorised over candidates), reasons
    computed once, then the sweep as one ``(W, n) @ (n, K)`` product, $B$ and argmax.

Both use the engine's definitions so that their numbers can be checked against it:
$d_{veh}$ is the signed lateral distance from the divider polyline to the nearest corner of
the heading-aware footprint (the first and last segments extended), $d_{vc}$ the distance
between the ego's centre and the cyclist; counters in the paper's order (value at $t_l$, then
$t_{l+1} = t_l + \Delta t$ while $d_{vc} \le d$). The authors' own code used the reference
point minus half the width and ignored the heading; the cost per step is the same order.

Inputs are the plain arrays of :func:`scenario_arrays`, so neither baseline touches JAX.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def scenario_arrays(scenario: Any) -> dict[str, Any]:
    """The NumPy arrays and floats of a :class:`jaxreasons.Scenario` that the baselines read.

    Keys: ``x``, ``y``, ``heading`` ``(K, T)``; ``cx``, ``cy`` ``(T,)`` (the cyclist);
    ``divider`` ``(V, 2)``; ``length``, ``width``, ``dt``, ``t_elapsed``, ``t_follow`` and the
    eight parameters as Python floats.
    """
    cand = scenario.candidates
    ent = scenario.entities
    out: dict[str, Any] = {
        "x": np.asarray(cand.x),
        "y": np.asarray(cand.y),
        "heading": np.asarray(cand.heading),
        "cx": np.asarray(ent.x)[scenario.cyclist],
        "cy": np.asarray(ent.y)[scenario.cyclist],
        "divider": np.asarray(scenario.road.divider),
        "length": float(cand.length),
        "width": float(cand.width),
        "dt": float(scenario.dt),
        "t_elapsed": float(scenario.initial.t_elapsed),
        "t_follow": float(scenario.initial.t_follow),
    }
    out.update(scenario.params.as_dict())
    return out


# ---------------------------------------------------------------------------------------------
# (a) the authors' approach: plain Python
# ---------------------------------------------------------------------------------------------


class PythonScene:
    """The scenario as Python lists and floats (converted once, outside any timing)."""

    def __init__(self, arrays: dict[str, Any]):
        self.x = arrays["x"].tolist()
        self.y = arrays["y"].tolist()
        self.heading = arrays["heading"].tolist()
        self.cx = arrays["cx"].tolist()
        self.cy = arrays["cy"].tolist()
        self.divider = [tuple(v) for v in arrays["divider"].tolist()]
        self.p = {
            k: arrays[k]
            for k in (
                "length",
                "width",
                "dt",
                "t_elapsed",
                "t_follow",
                "k1",
                "k2",
                "k3",
                "k4",
                "d_th",
                "t_th",
                "d_driver",
                "t_driver",
            )
        }

    @property
    def num_candidates(self) -> int:
        return len(self.x)


def _py_signed_lateral(px: float, py: float, divider: list[tuple[float, float]]) -> float:
    """Signed distance from the divider to (px, py), positive on its right (nearest segment)."""
    best = math.inf
    best_abs = math.inf
    last = len(divider) - 2
    for s in range(last + 1):
        ax, ay = divider[s]
        bx, by = divider[s + 1]
        dx, dy = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        seg2 = dx * dx + dy * dy
        t = (rx * dx + ry * dy) / seg2
        lo = -math.inf if s == 0 else 0.0
        hi = math.inf if s == last else 1.0
        tc = min(max(t, lo), hi)
        cross = dx * ry - dy * rx
        if tc != t:
            ox, oy = rx - tc * dx, ry - tc * dy
            side = -1.0 if cross > 0 else 1.0
            value = side * math.sqrt(ox * ox + oy * oy)
        else:
            value = -cross / math.sqrt(seg2)
        if abs(value) < best_abs:
            best, best_abs = value, abs(value)
    return best


def python_candidate_values(scene: PythonScene, k: int) -> tuple[float, float, float]:
    r"""$(F_1, F_2, F_3)$ of candidate ``k``: per-step reasons in Python loops, uniform mean."""
    p = scene.p
    half_l, half_w = 0.5 * p["length"], 0.5 * p["width"]
    corners = ((half_l, half_w), (half_l, -half_w), (-half_l, -half_w), (-half_l, half_w))
    dt = p["dt"]
    k1, k2, k3, k4 = p["k1"], p["k2"], p["k3"], p["k4"]
    d_th, t_th, d_driver, t_driver = p["d_th"], p["t_th"], p["d_driver"], p["t_driver"]
    t_elapsed, t_follow = p["t_elapsed"], p["t_follow"]
    xs, ys, hs = scene.x[k], scene.y[k], scene.heading[k]
    cxs, cys = scene.cx, scene.cy
    divider = scene.divider
    s1 = s2 = s3 = 0.0
    steps = len(xs)
    for step in range(steps):
        x, y, h = xs[step], ys[step], hs[step]
        c, s = math.cos(h), math.sin(h)
        d_veh = math.inf
        for lx, ly in corners:
            d = _py_signed_lateral(x + c * lx - s * ly, y + s * lx + c * ly, divider)
            if d < d_veh:
                d_veh = d
        ddx, ddy = x - cxs[step], y - cys[step]
        d_vc = math.sqrt(ddx * ddx + ddy * ddy)
        # f1, policymaker: lane compliance
        f1 = 1.0 if d_veh > 0 else math.exp(k1 * d_veh)
        # f2, driver: time efficiency with counter t_elapsed
        if t_elapsed < t_driver or d_vc > d_driver:
            f2 = 1.0
        else:
            f2 = math.exp(-k2 * (t_elapsed - t_driver))
        if d_vc <= d_driver:
            t_elapsed += dt
        # f3, cyclist: safety x comfort with counter t_follow
        r_sa = 1.0 if d_vc > d_th else math.exp(-k3 * (d_th - d_vc))
        if t_follow < t_th or d_vc > d_th:
            r_cp = 1.0
        else:
            r_cp = math.exp(-k4 * (t_follow - t_th))
        if d_vc <= d_th:
            t_follow += dt
        s1 += f1
        s2 += f2
        s3 += r_sa * r_cp
    return s1 / steps, s2 / steps, s3 / steps


def python_balance(
    w: list[float], w_star: list[float] | None = None, reported: bool = False
) -> float:
    r"""$B(\mathbf w, \mathbf w^*)$, the paper's eq. (6) (``reported`` drops the division)."""
    n = len(w)
    if w_star is None:
        w_star = [1.0 / n] * n
    rms = math.sqrt(sum((a - b) ** 2 for a, b in zip(w, w_star)) / n)
    if not reported:
        rms /= math.sqrt(sum(b * b for b in w_star))
    return (1.0 - rms) * min(a / b for a, b in zip(w, w_star))


def python_sweep(
    scene: PythonScene, weights: list[list[float]]
) -> tuple[list[list[float]], list[int]]:
    """The authors' per-point loop over three agents: scores ``(W, K)`` and winners ``(W,)``.

    For each weight point every candidate's per-step reasons are re-evaluated (as in the
    authors' code), then $S = B \\sum_i w_i S_i$ and the argmax (lowest index on ties).
    """
    all_scores: list[list[float]] = []
    winners: list[int] = []
    for w in weights:
        b = python_balance(w)
        scores = []
        for k in range(scene.num_candidates):
            values = python_candidate_values(scene, k)
            scores.append(b * sum(wi * si for wi, si in zip(w, values)))
        best = 0
        for k in range(1, len(scores)):
            if scores[k] > scores[best]:
                best = k
        all_scores.append(scores)
        winners.append(best)
    return all_scores, winners


def python_sweep_matrix(
    agent_scores: list[list[float]], weights: list[list[float]]
) -> tuple[list[list[float]], list[int]]:
    """The per-point loop on a given ``(K, n)`` agent-score matrix (any number of agents)."""
    all_scores: list[list[float]] = []
    winners: list[int] = []
    for w in weights:
        b = python_balance(w)
        scores = [b * sum(wi * si for wi, si in zip(w, row)) for row in agent_scores]
        best = 0
        for k in range(1, len(scores)):
            if scores[k] > scores[best]:
                best = k
        all_scores.append(scores)
        winners.append(best)
    return all_scores, winners


# ---------------------------------------------------------------------------------------------
# (b) a careful NumPy user
# ---------------------------------------------------------------------------------------------


def numpy_signed_lateral(px: np.ndarray, py: np.ndarray, divider: np.ndarray) -> np.ndarray:
    """Vectorised signed lateral distance of points ``(...)`` to the divider polyline."""
    a = divider[:-1]
    d = divider[1:] - divider[:-1]
    seg2 = np.sum(d * d, axis=-1)
    rx = px[..., None] - a[:, 0]
    ry = py[..., None] - a[:, 1]
    t = (rx * d[:, 0] + ry * d[:, 1]) / seg2
    lo = np.zeros(len(d))
    lo[0] = -np.inf
    hi = np.ones(len(d))
    hi[-1] = np.inf
    tc = np.clip(t, lo, hi)
    cross = d[:, 0] * ry - d[:, 1] * rx
    ox = rx - tc * d[:, 0]
    oy = ry - tc * d[:, 1]
    side = np.where(cross > 0, -1.0, 1.0)
    signed = np.where(tc != t, side * np.sqrt(ox * ox + oy * oy), -cross / np.sqrt(seg2))
    if signed.shape[-1] == 1:
        return signed[..., 0]
    nearest = np.argmin(np.abs(signed), axis=-1)
    return np.take_along_axis(signed, nearest[..., None], axis=-1)[..., 0]


def numpy_per_step(arrays: dict[str, Any], dtype: Any = np.float64) -> np.ndarray:
    """Per-step values ``(K, 3, T)`` of the three paper reasons, vectorised over candidates."""
    x = arrays["x"].astype(dtype, copy=False)
    y = arrays["y"].astype(dtype, copy=False)
    h = arrays["heading"].astype(dtype, copy=False)
    divider = arrays["divider"].astype(dtype, copy=False)
    cx = arrays["cx"].astype(dtype, copy=False)
    cy = arrays["cy"].astype(dtype, copy=False)
    cast = np.dtype(dtype).type
    half_l, half_w = cast(0.5 * arrays["length"]), cast(0.5 * arrays["width"])
    c, s = np.cos(h), np.sin(h)
    d_veh = None
    for lx, ly in ((half_l, half_w), (half_l, -half_w), (-half_l, -half_w), (-half_l, half_w)):
        d = numpy_signed_lateral(x + c * lx - s * ly, y + s * lx + c * ly, divider)
        d_veh = d if d_veh is None else np.minimum(d_veh, d)
    d_vc = np.sqrt((x - cx) ** 2 + (y - cy) ** 2)
    k1, k2, k3, k4 = (cast(arrays[k]) for k in ("k1", "k2", "k3", "k4"))
    d_th, t_th = cast(arrays["d_th"]), cast(arrays["t_th"])
    d_driver, t_driver = cast(arrays["d_driver"]), cast(arrays["t_driver"])
    dt = cast(arrays["dt"])

    K, T = x.shape
    out = np.empty((K, 3, T), dtype=dtype)
    out[:, 0, :] = np.exp(k1 * np.minimum(d_veh, 0))
    out[:, 2, :] = np.exp(-k3 * np.maximum(d_th - d_vc, 0))  # R_sa, times R_cp below
    close_driver = d_vc <= d_driver
    close_cyclist = d_vc <= d_th
    t_elapsed = np.full(K, arrays["t_elapsed"], dtype=dtype)
    t_follow = np.full(K, arrays["t_follow"], dtype=dtype)
    for step in range(T):
        cd = close_driver[:, step]
        out[:, 1, step] = np.where(cd, np.exp(-k2 * np.maximum(t_elapsed - t_driver, 0)), 1)
        t_elapsed += dt * cd
        cc = close_cyclist[:, step]
        out[:, 2, step] *= np.where(cc, np.exp(-k4 * np.maximum(t_follow - t_th, 0)), 1)
        t_follow += dt * cc
    return out


def numpy_agent_scores(arrays: dict[str, Any], dtype: Any = np.float64) -> np.ndarray:
    """Agent scores ``(K, 3)``: the uniform mean of :func:`numpy_per_step` over time."""
    return numpy_per_step(arrays, dtype).mean(axis=-1)


def numpy_balance(weights: np.ndarray) -> np.ndarray:
    """$B$ of eq. (6) with uniform $\\mathbf w^*$, batched: ``(W, n) -> (W,)``."""
    n = weights.shape[-1]
    w_star = 1.0 / n
    rms = np.sqrt(np.mean((weights - w_star) ** 2, axis=-1))
    return (1 - rms / math.sqrt(n * w_star * w_star)) * (weights.min(axis=-1) / w_star)


def numpy_sweep(
    agent_scores: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scores ``(W, K) = B(w) * (w @ S.T)``, winners (argmax, lowest index), margins, best.

    The same outputs as the engine's sweep (the engine also flags near-ties as ``-1``).
    """
    scores = (weights @ agent_scores.T.astype(weights.dtype)) * numpy_balance(weights)[:, None]
    winner = np.argmax(scores, axis=-1)
    if scores.shape[1] >= 2:
        top2 = np.partition(scores, scores.shape[1] - 2, axis=-1)[:, -2:]
        best = top2[:, 1]
        margin = top2[:, 1] - top2[:, 0]
    else:
        best = scores[:, 0]
        margin = np.full(scores.shape[0], np.inf, scores.dtype)
    return scores, winner, margin, best


def numpy_lattice_blocks(divisions: int, block_size: int, dtype: Any = np.float64):
    """The 3-agent simplex lattice ``(i, j, N - i - j) / N`` in blocks of ``block_size`` rows.

    Lexicographic in ``(i, j)``, the order of ``jaxreasons.simplex_grid``; one block (plus one
    slab of at most ``N + 1`` rows) in memory at a time. NumPy only.
    """
    pending: list[np.ndarray] = []
    count = 0
    for i in range(divisions + 1):
        j = np.arange(divisions - i + 1)
        slab = np.empty((j.size, 3), dtype=np.float64)
        slab[:, 0] = i
        slab[:, 1] = j
        slab[:, 2] = divisions - i - j
        pending.append(slab)
        count += j.size
        if count >= block_size:
            joined = np.concatenate(pending)
            while joined.shape[0] >= block_size:
                yield (joined[:block_size] / divisions).astype(dtype)
                joined = joined[block_size:]
            pending, count = [joined], joined.shape[0]
    if count:
        yield (np.concatenate(pending) / divisions).astype(dtype)


def numpy_stream_counts(agent_scores: np.ndarray, blocks: Any) -> tuple[np.ndarray, int]:
    """Win counts over an iterable of weight blocks, one block in memory at a time."""
    counts = np.zeros(agent_scores.shape[0], np.int64)
    total = 0
    for block in blocks:
        _, winner, _, _ = numpy_sweep(agent_scores, block)
        counts += np.bincount(winner, minlength=agent_scores.shape[0])
        total += block.shape[0]
    return counts, total


def numpy_end_to_end(arrays: dict[str, Any], weights: np.ndarray) -> tuple[np.ndarray, ...]:
    """Reasons once, then the sweep: what a careful NumPy user runs for a weight map."""
    return numpy_sweep(numpy_agent_scores(arrays, weights.dtype), weights)
