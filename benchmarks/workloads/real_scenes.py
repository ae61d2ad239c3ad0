"""Real scenes (format 2): `agent_scores` with Q road users and a road line of V vertices,
against a NumPy baseline; how the cost grows with the entities and the line's vertices."""

from __future__ import annotations

import numpy as np

from .._harness import Ceilings, fmt_count, time_jax, time_python
from ._common import Config, Row, Section, Target, assert_close

_DT = 0.1


def _line(vertices: int) -> np.ndarray:
    """The no-passing line: straight (2 vertices) or a gentle curve of ``vertices``."""
    x = np.linspace(-60.0, 1200.0, vertices)
    return np.stack([x, 0.00004 * (x + 60.0) ** 2], axis=1)


def _lateral(line: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.interp(x, line[:, 0], line[:, 1])


def lanelet_bound(vertices: int, seed: int = 3) -> np.ndarray:
    """A lanelet bound as CommonRoad files have them: 40 m straight, then a 50 m radius
    left curve (150 m in all, a 126 degree turn), its vertices unevenly spaced (gaps drawn
    log-normal, a factor of about 30 between the densest and the sparsest); 2 vertices: the
    chord between its ends."""
    rng = np.random.default_rng(seed)
    gaps = rng.lognormal(0.0, 0.8, 200)
    arc = np.concatenate([[0.0], np.cumsum(gaps)]) / gaps.sum() * 150.0
    fine = _on_curve(np.interp(np.linspace(0, 200, 201), np.arange(201), arc))
    if vertices == 2:
        return fine[[0, -1]]
    pick = np.linspace(0, 200, vertices).round().astype(int)
    return fine[pick]


def _on_curve(s: np.ndarray, d: np.ndarray | float = 0.0) -> np.ndarray:
    """Points at arc length ``s`` along lanelet_bound's curve, ``d`` m to its left."""
    s = np.asarray(s, float)
    bend = np.maximum(s - 40.0, 0.0) / 50.0
    x = np.where(s < 40.0, s, 40.0 + 50.0 * np.sin(bend))
    y = np.where(s < 40.0, 0.0, 50.0 * (1.0 - np.cos(bend)))
    return np.stack([x - d * np.sin(bend), y + d * np.cos(bend)], axis=-1)


def real_scene(K: int, T: int, Q: int, vertices: int, dtype: str, geometry: str = "gentle"):
    """A seeded scene: K overtaking-like candidates, Q cyclists ahead (a third of them
    entering the window late), one no-passing line of ``vertices`` vertices.

    ``geometry="lanelet"``: the line is :func:`lanelet_bound` (a real lanelet's uneven
    vertex spacing on a curve; 2 vertices: its chord, the same candidates) and the candidates
    spread across both lanes, like a planner's step (ego lane centre 1.75 m right of the
    line, lateral targets from 1.5 m further right to 5 m left)."""
    import jaxreasons as jr

    rng = np.random.default_rng(11)
    t = np.arange(T) * _DT
    if geometry == "lanelet":
        line = lanelet_bound(vertices)
        v = rng.uniform(6.0, 14.0, K)[:, None]
        s = 20.0 + rng.uniform(-1.0, 1.0, K)[:, None] + v * t
        target = rng.uniform(-1.5, 5.0, K)[:, None]
        d = -1.75 + target * np.minimum(t / max(t[-1], _DT), 1.0)
        xy = _on_curve(s, d)
        x, y = xy[..., 0], xy[..., 1]
        es = rng.uniform(28.0, 60.0, Q)[:, None] + rng.uniform(3.0, 6.0, Q)[:, None] * t
        exy = _on_curve(es, -2.6)
        ex, ey = exy[..., 0], exy[..., 1]
    else:
        line = _line(vertices)
        v = rng.uniform(6.0, 14.0, K)[:, None]
        x = rng.uniform(-3.0, 3.0, K)[:, None] + v * t
        swing = rng.uniform(0.0, 3.5, K)[:, None] * np.sin(np.pi * t / t[-1]) ** 2
        y = _lateral(line, x) - 1.75 + swing
        ex = rng.uniform(8.0, 60.0, Q)[:, None] + rng.uniform(3.0, 6.0, Q)[:, None] * t
        ey = _lateral(line, ex) - 2.6
    late = np.arange(Q) % 3 == 2
    valid = np.where(late[:, None], t[None, :] >= 0.3 * t[-1], True)
    entities = {
        f"bike{q}": {
            "type": "cyclist",
            "length": 1.8,
            "width": 0.6,
            "x": ex[q],
            "y": ey[q],
            "heading": np.zeros(T),
            "valid": valid[q].tolist(),
        }
        for q in range(Q)
    }
    agents = (
        jr.Agent("policymaker", (jr.make_reason("lane_compliance"),)),
        jr.Agent("driver", (jr.make_reason("time_efficiency"),)),
        jr.Agent("cyclists", (jr.make_reason("safety_comfort"),)),
    )
    candidates = {f"C{k}": {"x": x[k], "y": y[k]} for k in range(K)}
    return jr.make_scenario(
        dt=_DT,
        lines=[{"kind": "no_passing", "points": line.tolist()}],
        candidates=candidates,
        entities=entities,
        agents=agents,
        initial={"t_elapsed": 6.0},
        dtype=dtype,
    )


def _numpy_margin(x, y, h, length, width, line):
    """The centre's nearest-segment distance less the footprint's half extent along that
    segment's normal (docs/reasons.md), exhaustive over segments; inf beyond an end."""
    best = np.full(x.shape, np.inf)
    signed_best = np.zeros(x.shape)
    beyond_best = np.zeros(x.shape, bool)
    theta_best = np.zeros(x.shape)
    n = len(line) - 1
    for j in range(n):
        ax, ay = line[j]
        dx, dy = line[j + 1] - line[j]
        seg2 = dx * dx + dy * dy
        rx, ry = x - ax, y - ay
        t = (rx * dx + ry * dy) / seg2
        tc = np.clip(t, 0.0, 1.0)
        cross = dx * ry - dy * rx
        dist = np.hypot(rx - tc * dx, ry - tc * dy)
        signed = np.where(tc != t, np.where(cross > 0, -dist, dist), -cross / np.sqrt(seg2))
        beyond = ((j == 0) & (t < 0)) | ((j == n - 1) & (t > 1))
        better = np.abs(signed) < best
        best = np.where(better, np.abs(signed), best)
        signed_best = np.where(better, signed, signed_best)
        beyond_best = np.where(better, beyond, beyond_best)
        theta_best = np.where(better, np.arctan2(dy, dx), theta_best)
    margin = (
        signed_best
        - 0.5 * length * np.abs(np.sin(h - theta_best))
        - 0.5 * width * np.abs(np.cos(h - theta_best))
    )
    return np.where(beyond_best, np.inf, margin)


def numpy_scores(arrays: dict, dtype) -> np.ndarray:
    """The three agents' mean scores with NumPy: geometry over (K, T), a loop over T for the
    counters, entities as a (K, Q) batch per step."""
    x, y, h = arrays["x"], arrays["y"], arrays["h"]
    p = arrays["p"]
    d_veh = _numpy_margin(x, y, h, arrays["length"], arrays["width"], arrays["line"])
    f1 = np.exp(p["k1"] * np.minimum(d_veh, 0.0))
    K, T = x.shape
    ex, ey, valid = arrays["ex"], arrays["ey"], arrays["valid"]
    t_follow = np.zeros((K, ex.shape[0]))
    t_elapsed = np.full(K, 6.0)
    f2 = np.empty((K, T))
    f3 = np.empty((K, T))
    for step in range(T):
        d = np.hypot(
            x[:, step : step + 1] - ex[None, :, step], y[:, step : step + 1] - ey[None, :, step]
        )
        ok = valid[None, :, step]
        close_c = (d <= p["d_th"]) * ok
        value = np.exp(
            -(
                p["k3"] * np.maximum(p["d_th"] - d, 0.0)
                + p["k4"] * close_c * np.maximum(t_follow - p["t_th"], 0.0)
            )
        )
        f3[:, step] = np.min(np.where(ok, value, 1.0), axis=1)
        t_follow = t_follow + _DT * close_c
        close_d = np.max((d <= p["d_driver"]) * ok, axis=1)
        f2[:, step] = np.exp(-p["k2"] * close_d * np.maximum(t_elapsed - p["t_driver"], 0.0))
        t_elapsed = t_elapsed + _DT * close_d
    return np.stack([f1.mean(1), f2.mean(1), f3.mean(1)], axis=1).astype(dtype)


def _arrays(scenario) -> dict:
    c, e = scenario.candidates, scenario.entities
    return {
        "x": np.asarray(c.x, float),
        "y": np.asarray(c.y, float),
        "h": np.asarray(c.heading, float),
        "length": float(c.length),
        "width": float(c.width),
        "line": np.asarray(scenario.road.lines[0], float),
        "ex": np.asarray(e.x, float),
        "ey": np.asarray(e.y, float),
        "valid": np.asarray(e.valid) > 0,
        "p": scenario.params.as_dict(),
    }


def real_scenes(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons import agent_scores

    if config.quick:
        sizes = [(K, T, Q, V) for K in (100,) for T in (20,) for Q in (1, 10) for V in (2, 200)]
    else:
        sizes = [
            (K, T, Q, V)
            for T in (30, 100)
            for K in (10**3, 10**4)
            for Q in (1, 10, 50)
            for V in (2, 200)
        ]
    section = Section(
        "real_scenes",
        "real scenes",
        "Real scenes: road users and curved road lines",
        "`agent_scores` of format-2 scenes (`real_scene` in benchmarks/workloads/real_scenes.py):"
        " K candidates of T steps, Q cyclists (a third enter the window late, so every entity "
        "carries a validity mask), one no-passing line of V vertices (2: straight; 200: a "
        "gentle curve), agents lane_compliance, time_efficiency and safety_comfort over all "
        "cyclists. NumPy: exhaustive segment search over (K, T), a loop over T for the "
        "counters with (K, Q) per step.",
    )
    numpy_cap = 4 * 10**8
    times: dict[tuple[int, int, int, int], float] = {}
    for K, T, Q, V in sizes:
        scenario = real_scene(K, T, Q, V, config.dtype)
        arrays = _arrays(scenario)
        work = K * T * max(Q, V - 1)
        reference = numpy_scores(arrays, config.np_dtype) if work <= numpy_cap else None

        def check(engine, reference=reference, label=f"K={K} T={T} Q={Q} V={V}"):
            if reference is not None:
                assert_close(f"real scenes {label}, NumPy", engine, reference, config.atol)

        jax_t = time_jax(
            lambda s: agent_scores(s),
            scenario,
            repeat=config.repeat,
            budget_s=config.budget_s,
            check=check,
        )
        numpy_t = None
        if reference is not None:
            numpy_t = time_python(
                lambda arrays=arrays: numpy_scores(arrays, config.np_dtype),
                repeat=1 if work > 10**8 else 3,
                budget_s=config.budget_s,
            )
        times[(K, T, Q, V)] = jax_t.steady
        section.rows.append(
            Row(
                f"K={fmt_count(K)}, T={T}, Q={Q}, V={V}",
                K * T,
                jax_t,
                numpy_t,
                extra={"window": str(scenario.road.window)},
                group=f"T={T}, K={fmt_count(K)}",
            )
        )
        del scenario, arrays
    # a planner's step on a real lanelet bound: uneven vertex spacing, a curve, candidates
    # across both lanes (the geometry where a window sized in segments grew to 16-32)
    K, T = (100, 20) if config.quick else (755, 31)
    lanelet: dict[int, float] = {}
    for V in (2, 201):
        scenario = real_scene(K, T, 1, V, config.dtype, geometry="lanelet")
        arrays = _arrays(scenario)
        reference = numpy_scores(arrays, config.np_dtype)

        def check_lanelet(engine, reference=reference, label=f"lanelet K={K} T={T} V={V}"):
            assert_close(f"real scenes {label}, NumPy", engine, reference, config.atol)

        jax_t = time_jax(
            lambda s: agent_scores(s),
            scenario,
            repeat=config.repeat,
            budget_s=config.budget_s,
            check=check_lanelet,
        )
        numpy_t = time_python(
            lambda arrays=arrays: numpy_scores(arrays, config.np_dtype),
            repeat=3,
            budget_s=config.budget_s,
        )
        lanelet[V] = jax_t.steady
        section.rows.append(
            Row(
                f"lanelet bound, K={fmt_count(K)}, T={T}, Q=1, V={V}",
                K * T,
                jax_t,
                numpy_t,
                extra={"window": str(scenario.road.window)},
                group="lanelet bound",
            )
        )
        del scenario, arrays
    section.extra_columns = ("window",)
    ratio = lanelet[201] / lanelet[2]
    section.targets.append(
        Target(
            "a real lanelet bound (201 unevenly spaced vertices, candidates across both lanes) "
            "costs at most 3x its 2-point chord",
            f"ratio {ratio:.2f}x",
            ratio <= 3.0,
            "bucketed search placed by arc length, answers proven by boxes in each window's "
            "frame (lanelet_bound in benchmarks/workloads/real_scenes.py)",
        )
    )
    ratios_v = [
        times[(K, T, Q, 200)] / times[(K, T, Q, 2)]
        for K, T, Q, V in sizes
        if V == 200 and (K, T, Q, 2) in times
    ]
    worst_v = max(ratios_v)
    section.targets.append(
        Target(
            "a 200-vertex line costs at most 2x a straight one",
            f"worst ratio {worst_v:.2f}x",
            worst_v <= 2.0,
            "bucketed nearest-segment search, each answer proven (Road.window)",
        )
    )
    q_hi = max(Q for _, _, Q, _ in sizes)
    ratios_q = [
        times[(K, T, q_hi, V)] / times[(K, T, 1, V)]
        for K, T, Q, V in sizes
        if Q == q_hi and (K, T, 1, V) in times
    ]
    section.targets.append(
        Target(
            f"Q = {q_hi} road users vs one",
            f"worst ratio {max(ratios_q):.2f}x",
            None,
            "reported, not a target: per-entity work grows with Q",
        )
    )
    section.notes.append(
        "The window column is the static half-width w of the bucketed search (2 w + 1"
        " segments per state, docs/reasons.md, Scale); 0 means an exhaustive search (a"
        " straight line has one segment)."
    )
    if any(K * T * max(Q, V - 1) > numpy_cap for K, T, Q, V in sizes):
        section.notes.append(
            "NumPy not run where K T max(Q, V - 1) > "
            f"{fmt_count(numpy_cap)} (its exhaustive segment search alone "
            "takes tens of seconds there)."
        )
    return section


#: The entry point the harness calls (see benchmarks.workloads.WORKLOADS).
run = real_scenes
