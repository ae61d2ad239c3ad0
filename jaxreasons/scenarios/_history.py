r"""The history phase before the candidates: following the cyclist, and the supervision trigger.

From $t = 0$ the ego follows the cyclist at the cyclist's speed at ``follow_distance``
(centre to centre), in the middle of its lane. The engine's own reasons (with counters
starting at 0) give the per-step values $f_{ib,l}$ at every step; from them:

- per-agent values $v_{i,l} = \sum_b \alpha_{ib}\,f_{ib,l}$ (``running="step"``), or their
  running means $\bar v_{i,l} = \frac{1}{l+1}\sum_{j \le l} v_{i,j}$ (``running="mean"``);
- the running score at equal weights $S_l = B(\mathbf w_{eq}, \mathbf w^*)\sum_i w_i v_{i,l}$
  ($B = 1$ there);
- the follow-time counters $t_{elapsed,l}$, $t_{follow,l}$ in the engine's order (the value at
  step $l$ uses the counter $t_l$, which then moves: $t_l = \Delta t\,\#\{j < l: d_{vc,j} \le d\}$).

**Trigger** at the first step $l^*$ where

- ``trigger="score"``: $S_{l} < 0.7$ (the paper: "once the score drops below 0.7"), or
- ``trigger="any-reason"``: some reason's value (per step or running mean, as ``running``)
  is below 0.7 (the authors' code, where the cyclist's value fell first).

The candidates start at $t^* = l^*\Delta t$ from the ego's state at $l^*$; their initial
counters are $t_{elapsed,l^*}$ and $t_{follow,l^*}$, so step $l^*$ is evaluated once, as the
candidates' step 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import balance
from jaxreasons.engine._model import agent_model


@dataclass(frozen=True)
class History:
    r"""The following phase up to ``history_max`` and its trigger.

    - ``t``: ``(L,)`` time, s. ``ego_x``, ``ego_y``, ``cyclist_x``, ``cyclist_y``: ``(L,)`` m.
    - ``d_vc``: ``(L,)`` m. ``per_step``: ``(R, L)`` reason values $f$.
    - ``agent_step``: ``(n, L)`` per-step agent values; ``agent_mean``: ``(n, L)`` running means.
    - ``score_step``, ``score_mean``: ``(L,)`` running scores at equal weights.
    - ``t_elapsed``, ``t_follow``: ``(L,)`` the counters at each step, s.
    - ``trigger``, ``running``, ``threshold``: the rule used; ``trigger_step`` $l^*$,
      ``trigger_time`` $t^*$ (s); ``forced``: ``True`` when ``trigger_at`` set the time.
    - ``trigger_times``: the trigger time under every rule (``None`` = never within the
      history), keys ``"score/step"``, ``"score/mean"``, ``"any-reason/step"``, ...
    - ``agent_names``, ``reason_names``.
    """

    t: np.ndarray
    ego_x: np.ndarray
    ego_y: np.ndarray
    cyclist_x: np.ndarray
    cyclist_y: np.ndarray
    d_vc: np.ndarray
    per_step: np.ndarray
    agent_step: np.ndarray
    agent_mean: np.ndarray
    score_step: np.ndarray
    score_mean: np.ndarray
    t_elapsed: np.ndarray
    t_follow: np.ndarray
    trigger: str
    running: str
    threshold: float
    trigger_step: int
    forced: bool
    trigger_times: dict
    agent_names: tuple[str, ...]
    reason_names: tuple[str, ...]

    @property
    def trigger_time(self) -> float:
        return float(self.t[self.trigger_step])

    @property
    def trigger_t_elapsed(self) -> float:
        return float(self.t_elapsed[self.trigger_step])

    @property
    def trigger_t_follow(self) -> float:
        return float(self.t_follow[self.trigger_step])

    def value(self, trigger: str | None = None, running: str | None = None) -> np.ndarray:
        """The ``(L,)`` series the trigger compares with the threshold under a rule."""
        trigger = trigger or self.trigger
        running = running or self.running
        if trigger == "score":
            return self.score_step if running == "step" else self.score_mean
        reasons = self.per_step if running == "step" else _running_mean(self.per_step)
        return np.min(reasons, axis=0)


def _running_mean(values: np.ndarray) -> np.ndarray:
    return np.cumsum(values, axis=-1) / np.arange(1, values.shape[-1] + 1)


def _first_below(series: np.ndarray, threshold: float) -> int | None:
    below = np.nonzero(series < threshold)[0]
    return int(below[0]) if below.size else None


def follow_history(config) -> History:
    """Run the history phase of ``config`` (an :class:`OvertakingConfig`) and find the trigger."""
    from jaxreasons.engine._construct import make_scenario
    from jaxreasons.engine._geometry import distance
    from jaxreasons.engine._kernels import per_step_values

    dt = config.dt
    num = int(round(config.history_max / dt)) + 1
    t = np.arange(num) * dt
    ego_x = config.cyclist_speed * t
    ego_y = np.full(num, config.lane_centre)
    cyc_x = config.follow_distance + config.cyclist_speed * t
    cyc_y = np.full(num, config.cyclist_y)
    scen = make_scenario(
        dt=dt,
        divider=np.array([[-50.0, 0.0], [float(cyc_x[-1]) + 50.0, 0.0]]),
        lane_width=config.lane_width,
        candidates={"history": {"x": ego_x, "y": ego_y, "heading": np.zeros(num)}},
        entities={"cyclist": {"x": cyc_x, "y": cyc_y}},
        ego_length=config.ego_length,
        ego_width=config.ego_width,
        parameters=config.reason_parameters,
    )
    per_step = np.asarray(per_step_values(scen)[0], dtype=float)  # (R, L)
    # d_vc exactly as the engine's step_inputs computes it (the same function, on the
    # cyclist's entity), without the footprint geometry the counters do not need
    c, e = scen.candidates, scen.entities
    d_vc = np.asarray(distance(c.x[0], c.y[0], e.x[scen.cyclist], e.y[scen.cyclist]), dtype=float)
    model = agent_model(scen.agents)
    reasons = model.reasons
    n = len(scen.agents)
    membership = model.membership()
    agent_step = membership.T @ per_step
    agent_mean = _running_mean(agent_step)
    w = np.full(n, 1.0 / n)
    b = float(balance(jnp.asarray(w)))
    score_step = b * (w @ agent_step)
    score_mean = b * (w @ agent_mean)

    p = config.reason_parameters
    close_driver = (d_vc <= p["d_driver"]).astype(float)
    close_cyclist = (d_vc <= p["d_th"]).astype(float)
    t_elapsed = dt * np.concatenate([[0.0], np.cumsum(close_driver)[:-1]])
    t_follow = dt * np.concatenate([[0.0], np.cumsum(close_cyclist)[:-1]])

    def step_of(trigger, running):
        if trigger == "score":
            series = score_step if running == "step" else score_mean
        else:
            values = per_step if running == "step" else _running_mean(per_step)
            series = np.min(values, axis=0)
        return _first_below(series, config.threshold)

    times = {}
    for trig in ("score", "any-reason"):
        for run in ("step", "mean"):
            s = step_of(trig, run)
            times[f"{trig}/{run}"] = None if s is None else float(t[s])
    if config.trigger_at is not None:
        step, forced = int(round(config.trigger_at / dt)), True
    else:
        step, forced = step_of(config.trigger, config.running), False
        if step is None:
            raise InputError(
                "history_max",
                f"a history in which the {config.trigger} "
                f"({config.running}) value drops below {config.threshold:g}",
                f"none within {config.history_max:g} s; set trigger_at or history_max",
            )
    return History(
        t,
        ego_x,
        ego_y,
        cyc_x,
        cyc_y,
        d_vc,
        per_step,
        agent_step,
        agent_mean,
        score_step,
        score_mean,
        t_elapsed,
        t_follow,
        config.trigger,
        config.running,
        float(config.threshold),
        step,
        forced,
        times,
        scen.agent_names,
        tuple(r.name for r in reasons),
    )
