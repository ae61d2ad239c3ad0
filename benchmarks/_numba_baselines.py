r"""Numba baselines: the plain loops a user would write instead of the engine, compiled.

Two kernels, each in a single-threaded form (``@njit``) and a parallel one
(``@njit(parallel=True)`` with ``prange`` over the independent outer axis):

- :func:`numba_sweep`: the dense weight map. For each of W weight points, the K balanced
  scores $B(\mathbf w)\sum_i w_i S_{ai}$ (uniform $\mathbf w^*$, eq. 6 as printed), the
  winner (strictly greater replaces the best: lowest index on exact ties), the margin (best
  minus second best) and the best score. ``prange`` over the points.
- :func:`numba_agent_scores`: the paper's three reasons over K candidates of T steps, with the
  geometry ($d_{veh}$ from the heading-aware footprint to the divider, first and last segments
  extended; $d_{vc}$ to the cyclist) and the two counters as the loop a user writes (value at
  $t_l$, then $t_{l+1} = t_l + \Delta t$ while close). ``prange`` over the candidates.

The arithmetic is that of :mod:`benchmarks._baselines` (the same formulas in scalar form), so
the engine check of the NumPy baseline carries over; the workloads assert agreement with the
engine before timing. numba is an optional extra (``pip install jaxreasons[benchmark]``):
without it :func:`missing` says why, and the workloads print ``-`` in the Numba columns.
Compile time is measured apart from the steady time by :func:`time_numba`.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ._harness import Timing, repeat_timer


def missing() -> str | None:
    """``None`` when numba can be imported, else one line saying why the columns are empty."""
    try:
        import numba  # noqa: F401
    except ImportError as error:
        return (
            f"numba is not installed ({error}); install the benchmark extra "
            "(`pip install -e .[benchmark]`) for the Numba columns"
        )
    return None


def threads() -> int:
    """Threads the ``prange`` kernels use (numba's default: the usable cores)."""
    import numba

    return int(numba.get_num_threads())


@functools.cache
def _kernels() -> dict[str, Callable[..., Any]]:
    """Compile-on-first-call kernels, built once (numba is imported here, not at import)."""
    import numba
    from numba import njit, prange

    @njit(cache=False, inline="always")
    def sweep_point(S, w, p, inv_norm, scores, winner, margin, best, balance):
        K, n = S.shape
        ws = 1.0 / n
        dev2 = 0.0
        smallest = w[p, 0]
        for i in range(n):
            d = w[p, i] - ws
            dev2 += d * d
            if w[p, i] < smallest:
                smallest = w[p, i]
        b = (1.0 - math.sqrt(dev2 / n) * inv_norm) * (smallest / ws)
        balance[p] = b
        top = -math.inf
        second = -math.inf
        arg = 0
        for k in range(K):
            s = 0.0
            for i in range(n):
                s += w[p, i] * S[k, i]
            s *= b
            scores[p, k] = s
            if s > top:
                second = top
                top = s
                arg = k
            elif s > second:
                second = s
        winner[p] = arg
        best[p] = top
        margin[p] = top - second if K > 1 else math.inf

    def make_sweep(parallel):
        loop = prange if parallel else range

        @njit(parallel=parallel, cache=False)
        def sweep(S, w, scores, winner, margin, best, balance):
            n = S.shape[1]
            # 1 / sqrt(n |w*|^2) of eq. 6 with uniform w* (the "formula" variant).
            inv_norm = 1.0 / math.sqrt(n * (1.0 / n) ** 2)
            for p in loop(w.shape[0]):
                sweep_point(S, w, p, inv_norm, scores, winner, margin, best, balance)

        return sweep

    @njit(cache=False, inline="always")
    def signed_lateral(px, py, divider):
        best = math.inf
        best_abs = math.inf
        last = divider.shape[0] - 2
        for s in range(last + 1):
            ax, ay = divider[s, 0], divider[s, 1]
            dx, dy = divider[s + 1, 0] - ax, divider[s + 1, 1] - ay
            rx, ry = px - ax, py - ay
            seg2 = dx * dx + dy * dy
            t = (rx * dx + ry * dy) / seg2
            tc = t
            if s > 0 and tc < 0.0:
                tc = 0.0
            if s < last and tc > 1.0:
                tc = 1.0
            cross = dx * ry - dy * rx
            if tc != t:
                ox, oy = rx - tc * dx, ry - tc * dy
                value = math.sqrt(ox * ox + oy * oy)
                if cross > 0:
                    value = -value
            else:
                value = -cross / math.sqrt(seg2)
            if abs(value) < best_abs:
                best, best_abs = value, abs(value)
        return best

    @njit(cache=False, inline="always")
    def candidate(k, x, y, h, cx, cy, divider, p, out):
        # p: half_l, half_w, dt, t_elapsed, t_follow, k1, k2, k3, k4, d_th, t_th, d_drv, t_drv
        half_l, half_w, dt = p[0], p[1], p[2]
        t_elapsed, t_follow = p[3], p[4]
        k1, k2, k3, k4, d_th, t_th, d_drv, t_drv = p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12]
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        steps = x.shape[1]
        for step in range(steps):
            xs, ys, hs = x[k, step], y[k, step], h[k, step]
            c, s = math.cos(hs), math.sin(hs)
            d_veh = math.inf
            for corner in range(4):
                lx = half_l if corner < 2 else -half_l
                ly = half_w if corner == 0 or corner == 3 else -half_w
                d = signed_lateral(xs + c * lx - s * ly, ys + s * lx + c * ly, divider)
                if d < d_veh:
                    d_veh = d
            ddx, ddy = xs - cx[step], ys - cy[step]
            d_vc = math.sqrt(ddx * ddx + ddy * ddy)
            s1 += 1.0 if d_veh > 0 else math.exp(k1 * d_veh)
            if t_elapsed < t_drv or d_vc > d_drv:
                s2 += 1.0
            else:
                s2 += math.exp(-k2 * (t_elapsed - t_drv))
            if d_vc <= d_drv:
                t_elapsed += dt
            r_sa = 1.0 if d_vc > d_th else math.exp(-k3 * (d_th - d_vc))
            if t_follow < t_th or d_vc > d_th:
                r_cp = 1.0
            else:
                r_cp = math.exp(-k4 * (t_follow - t_th))
            if d_vc <= d_th:
                t_follow += dt
            s3 += r_sa * r_cp
        out[k, 0] = s1 / steps
        out[k, 1] = s2 / steps
        out[k, 2] = s3 / steps

    def make_reasons(parallel):
        loop = prange if parallel else range

        @njit(parallel=parallel, cache=False)
        def reasons(x, y, h, cx, cy, divider, p, out):
            for k in loop(x.shape[0]):
                candidate(k, x, y, h, cx, cy, divider, p, out)

        return reasons

    del numba
    return {
        "sweep": make_sweep(False),
        "sweep_parallel": make_sweep(True),
        "reasons": make_reasons(False),
        "reasons_parallel": make_reasons(True),
    }


def numba_sweep(
    agent_scores: np.ndarray, weights: np.ndarray, parallel: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scores ``(W, K)``, winner, margin, best and B ``(W,)``, in the dtype of ``weights``."""
    w = np.ascontiguousarray(weights)
    S = np.ascontiguousarray(agent_scores, dtype=w.dtype)
    W, K = w.shape[0], S.shape[0]
    scores = np.empty((W, K), w.dtype)
    winner = np.empty(W, np.int32)
    margin = np.empty(W, w.dtype)
    best = np.empty(W, w.dtype)
    balance = np.empty(W, w.dtype)
    kernel = _kernels()["sweep_parallel" if parallel else "sweep"]
    kernel(S, w, scores, winner, margin, best, balance)
    return scores, winner, margin, best, balance


def reason_inputs(arrays: dict[str, Any], dtype: Any = np.float64) -> tuple[Any, ...]:
    """The contiguous arrays of :func:`numba_agent_scores` (built once, outside any timing)."""
    cast = lambda a: np.ascontiguousarray(a, dtype=dtype)  # noqa: E731
    params = [0.5 * arrays["length"], 0.5 * arrays["width"]]
    params += [arrays[k] for k in ("dt", "t_elapsed", "t_follow", "k1", "k2", "k3", "k4")]
    params += [arrays[k] for k in ("d_th", "t_th", "d_driver", "t_driver")]
    return (
        cast(arrays["x"]),
        cast(arrays["y"]),
        cast(arrays["heading"]),
        cast(arrays["cx"]),
        cast(arrays["cy"]),
        cast(arrays["divider"]),
        np.asarray(params, np.float64),
    )


def numba_agent_scores(inputs: tuple[Any, ...], parallel: bool = False) -> np.ndarray:
    """Agent scores ``(K, 3)`` from :func:`reason_inputs`: per candidate and step in a loop."""
    x = inputs[0]
    out = np.empty((x.shape[0], 3), x.dtype)
    _kernels()["reasons_parallel" if parallel else "reasons"](*inputs, out)
    return out


def time_numba(
    call: Callable[[], Any],
    *,
    repeat: int,
    budget_s: float | None,
    check: Callable[[Any], Any] | None = None,
) -> Timing:
    """Time a Numba call as :func:`benchmarks._harness.time_jax` times a jitted one.

    The first call compiles; ``check(output)`` sees its output before anything is timed; then
    the minimum over ``repeat`` timed calls. ``compile`` is the first call minus a steady one
    (zero once the kernel was compiled for these argument types by an earlier call).
    """
    start = time.perf_counter()
    output = call()
    first = time.perf_counter() - start
    if check is not None:
        check(output)
    del output
    steady, median, count = repeat_timer(call, repeat=repeat, warmup=0, budget_s=budget_s)
    return Timing(steady=steady, median=median, compile=max(first - steady, 0.0), repeat=count)
