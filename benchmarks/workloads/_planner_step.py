"""A seeded planner step as a format-2 scene: K sampled candidates of T steps (x, y, heading, v,
a), Q road users of two types (cyclists and vehicles, some entering late), a curved
no-passing line of V vertices and a road edge, and five reasons in four agents.

The default size is that of one real Frenetix planner step (755 candidates x 31 steps, a
201-vertex divider): what the loading, online-call and collection rows measure."""

from __future__ import annotations

from typing import Any

import numpy as np

DT = 0.1


def _line(vertices: int, offset: float = 0.0) -> np.ndarray:
    x = np.linspace(-60.0, 400.0, vertices)
    return np.stack([x, 0.0002 * (x + 60.0) ** 2 + offset], axis=1)


def planner_step_dict(
    seed: int = 0, K: int = 755, T: int = 31, Q: int = 5, vertices: int = 201
) -> dict[str, Any]:
    """The format-2 object (plain floats, rounded to 1 mm as a planner log writes them)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * DT
    line = _line(vertices)
    edge = _line(vertices, -5.5)
    v0 = rng.uniform(5.0, 12.0)
    accel = rng.uniform(-2.0, 1.5, K)[:, None]
    v = np.maximum(v0 + accel * t, 0.5)
    x = rng.uniform(-0.5, 0.5) + np.cumsum(v * DT, axis=1) - v[:, :1] * DT
    lateral = rng.uniform(-1.5, 3.0, K)[:, None] * (1 - np.cos(np.pi * t / t[-1])) / 2
    y = np.interp(x, line[:, 0], line[:, 1]) - 1.75 + lateral
    heading = np.arctan2(np.gradient(y, axis=1), np.gradient(x, axis=1))
    a = np.gradient(v, DT, axis=1)
    r = lambda values: np.round(values, 3).tolist()  # noqa: E731
    candidates = {
        f"s{k:04d}": {
            "x": r(x[k]),
            "y": r(y[k]),
            "heading": r(heading[k]),
            "v": r(v[k]),
            "a": r(a[k]),
        }
        for k in range(K)
    }
    entities = {}
    for q in range(Q):
        kind = "cyclist" if q % 2 == 0 else "vehicle"
        speed = rng.uniform(2.0, 5.0) if kind == "cyclist" else rng.uniform(8.0, 13.0)
        ex = rng.uniform(8.0, 60.0) + speed * t
        side = -2.6 if kind == "cyclist" else 1.75
        ey = np.interp(ex, line[:, 0], line[:, 1]) + side
        valid = (t >= 0.3 * t[-1]) if q % 3 == 2 else np.ones(T, bool)
        entities[f"{kind}{q}"] = {
            "type": kind,
            "length": 1.8 if kind == "cyclist" else 4.5,
            "width": 0.6 if kind == "cyclist" else 1.8,
            "x": [float(round(v_, 3)) if ok else None for v_, ok in zip(ex, valid, strict=True)],
            "y": [float(round(v_, 3)) if ok else None for v_, ok in zip(ey, valid, strict=True)],
            "heading": [0.0 if ok else None for ok in valid],
            "valid": valid.tolist(),
        }
    return {
        "format": 2,
        "dt": DT,
        "road": {
            "lines": [
                {"kind": "no_passing", "points": r(line)},
                {"kind": "road_edge", "points": r(edge), "road_on": "left"},
            ],
            "lane_width": 3.5,
            "speed_limit": 13.9,
        },
        "ego": {"length": 4.5, "width": 1.8},
        "candidates": candidates,
        "entities": entities,
        "initial": {"t_elapsed": 2.0},
        "agents": [
            {"name": "policymaker", "reasons": [{"reason": "lane_compliance"}]},
            {
                "name": "driver",
                "reasons": [{"reason": "time_efficiency"}, {"reason": "speed_compliance"}],
            },
            {
                "name": "cyclists",
                "reasons": [{"reason": "safety_comfort", "entities": {"type": "cyclist"}}],
            },
            {"name": "road", "reasons": [{"reason": "road_edge_compliance"}]},
        ],
    }
