"""The scenarios the workloads run on: the paper's four candidates and seeded synthetic
overtaking candidates at planner scale."""

from __future__ import annotations

from importlib import resources
from typing import Any

import numpy as np

from ._common import Config, jnp_dtype

_PAPER_CACHE: dict[tuple[str, bool], tuple[Any, str]] = {}


def paper_scenario(config: Config) -> tuple[Any, str]:
    """The paper's four candidates: the overtaking builder's scenario, else the example file.

    ``--quick`` uses the example file (the builder compiles its generators, ~20 s cold).
    Built once per run and dtype.
    """
    key = (config.dtype, config.paper_builder)
    if key in _PAPER_CACHE:
        return _PAPER_CACHE[key]
    import jax
    import jax.numpy as jnp

    scenario = None
    if config.paper_builder:
        try:
            from jaxreasons.scenarios import overtaking  # type: ignore[attr-defined]

            scenario = overtaking("paper").scenario
            source = "`jaxreasons.scenarios.overtaking('paper').scenario`"
        except ImportError:
            source = "`jaxreasons/data/example.json` (the overtaking builder was not importable)"
    else:
        source = "`jaxreasons/data/example.json` (--quick)"
    if scenario is None:
        from jaxreasons.io import load_scenario

        example = resources.files("jaxreasons") / "data" / "example.json"
        with resources.as_file(example) as path:
            scenario = load_scenario(path)
    dtype = jnp_dtype(config)
    cast = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), scenario)
    _PAPER_CACHE[key] = (cast, source)
    return _PAPER_CACHE[key]


def synthetic_scenario(num_candidates: int, num_steps: int, config: Config, seed: int = 0):
    """``K`` seeded overtaking-like candidates of ``T`` steps behind a 5 km/h cyclist.

    Each candidate drives at 4-9 m/s and swerves by 0-4 m to the left (across the divider at
    y = 0) for 1.5-4 s at a random time, with the heading of its path; the cyclist rides at
    1.39 m/s, 8 m ahead, 2.5 m right of the divider. Counters start at t_elapsed = 6 s,
    t_follow = 4 s (as after a following phase), so both time thresholds are crossed.
    Built with the dataclasses directly (no per-candidate Python checks).
    """
    import jax.numpy as jnp

    from jaxreasons import PAPER_AGENTS, Candidates, Entities, Initial, Params, Road, Scenario

    dtype = jnp_dtype(config)
    rng = np.random.default_rng(seed)
    dt = 0.1
    t = np.arange(num_steps) * dt
    speed = rng.uniform(4.0, 9.0, size=(num_candidates, 1))
    swerve = rng.uniform(0.0, 4.0, size=(num_candidates, 1))
    onset = rng.uniform(0.5, 0.3 * num_steps * dt + 0.5, size=(num_candidates, 1))
    duration = rng.uniform(1.5, 4.0, size=(num_candidates, 1))
    rise = 1.0 / (1.0 + np.exp(-(t - onset) * 6.0 / duration))
    fall = 1.0 / (1.0 + np.exp((t - onset - duration) * 6.0 / duration))
    x = speed * t
    y = -1.75 + swerve * rise * fall
    heading = np.arctan2(np.gradient(y, dt, axis=1), np.broadcast_to(speed, y.shape))
    cx = 8.0 + 1.39 * t
    cy = np.full(num_steps, -2.5)
    arr = lambda v: jnp.asarray(v, dtype)  # noqa: E731
    end = float(x.max()) + 50.0
    return Scenario(
        dt=arr(dt),
        road=Road(arr([[-50.0, 0.0], [end, 0.0]]), arr(3.5)),
        candidates=Candidates(
            arr(x),
            arr(y),
            arr(heading),
            arr(4.5),
            arr(2.0),
            tuple(f"c{k}" for k in range(num_candidates)),
        ),
        entities=Entities(arr(cx[None]), arr(cy[None]), ("cyclist",)),
        initial=Initial(arr(6.0), arr(4.0)),
        params=Params.default(dtype),
        weights=arr(np.full(3, 1.0 / 3.0)),
        cyclist=0,
        agents=PAPER_AGENTS,
    )


def first_candidates(scenario: Any, count: int) -> Any:
    """The first ``count`` candidates of a scenario (for the Python baseline's timed subset)."""
    from jaxreasons import Candidates

    c = scenario.candidates
    return scenario.replace(
        candidates=Candidates(
            c.x[:count], c.y[:count], c.heading[:count], c.length, c.width, c.names[:count]
        )
    )
