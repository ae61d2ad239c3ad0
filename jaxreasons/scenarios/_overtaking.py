r"""The paper's overtaking scenario: a builder with every value a documented parameter.

Road frame: $x$ along the road (m), $y$ lateral (m, positive to the left). The dividing
(no-passing) line is the line $y = 0$ running in $+x$; the ego's own lane is on its right,
$-w_{lane} \le y \le 0$, the (empty) oncoming lane is $0 \le y \le w_{lane}$. At $t = 0$ the
ego's centre is at $x = 0$, in the middle of its lane, following the cyclist at its speed.

The experiment, as :func:`overtaking` runs it:

1. **History** (:mod:`._history`): the ego follows the cyclist from $t = 0$; the per-step
   and running values of each agent and the running score at equal weights are computed
   with the engine's own reasons.
2. **Trigger**: the first step where the chosen running value drops below the threshold
   (0.7); the follow-time counters at that step become the candidates' ``Initial``.
3. **Candidates** from the trigger state (:mod:`._candidates`): T1, T2, T3 overtakes with
   small, medium, large lateral clearance and T4 conservative following.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from jaxreasons._checks import check_parameters, number
from jaxreasons._errors import InputError
from jaxreasons.engine._types import PARAMETER_DEFAULTS, PARAMETER_NAMES, Scenario
from jaxreasons.scenarios._candidates import (
    ComfortLimits,
    Geometry,
    ManoeuvreStart,
    Trajectories,
    concatenate,
)
from jaxreasons.scenarios._candidates import following as _following
from jaxreasons.scenarios._candidates import overtakes as _overtakes

PRESETS: tuple[str, ...] = ("paper", "authors-code")
TRIGGERS: tuple[str, ...] = ("score", "any-reason")
RUNNING: tuple[str, ...] = ("step", "mean")
CANDIDATE_NAMES: tuple[str, ...] = ("T1", "T2", "T3", "T4")


@dataclass(frozen=True)
class OvertakingConfig:
    r"""Every value of the overtaking experiment (defaults: the ``"paper"`` preset).

    Road and traffic:

    - ``lane_width`` = 3.5 m per lane, two lanes (paper: 7 m road, 3.5 m lanes).
    - ``speed_limit`` = 30 km/h = 8.333 m/s (paper).
    - ``cyclist_speed`` = 5 km/h = 1.389 m/s (paper).
    - ``cyclist_edge_offset`` = 0.75 m: the cyclist's centre is 0.75 m left of the right edge
      of the lane, i.e. at $y = -2.75$ m (a typical riding line 0.5-1 m from the edge; the
      paper says only "ahead", the value is ours).
    - ``cyclist_width`` = 0.6 m (handlebar width) and ``cyclist_length`` = 1.8 m (a bicycle):
      the cyclist's envelope for the clearance and the overlap test (ours).
    - ``ego_length`` = 4.5 m (a mid-size car; the paper gives none, the authors' code 3.5 m),
      ``ego_width`` = 2.0 m (paper).
    - ``follow_distance`` = 8.0 m: centre-to-centre distance while following (a 4.85 m
      bumper-to-wheel gap with the sizes above); the authors' follower's reference distance
      was 8 m (the authors' code: $d_{th}$ = 8 m reference + 2 m buffer).
    - ``dt`` = 0.1 s (authors' code).

    History and trigger:

    - ``trigger`` = ``"score"``: fire at the first step where the running score at equal
      weights, $B(\mathbf w_{eq})\sum_i w_i\,v_i$, is below ``threshold``; ``"any-reason"``
      (the authors' code): fire where any single reason's running value is below it.
    - ``running`` = ``"step"``: the running value $v$ at step $l$ is the per-step value
      $f_l$ of that step; ``"mean"``: the mean $\frac1{l+1}\sum_{j\le l} f_j$ of the history
      so far (the paper's $\Phi$ applied to the history).
    - ``threshold`` = 0.7 (paper). ``history_max`` = 60 s: the longest history searched.
    - ``trigger_at`` = ``None``; a time in s forces the trigger there instead.

    Candidates (built by :func:`following` and :func:`overtakes`):

    - ``clearances`` = (1.0, 1.5, 2.0) m for T1, T2, T3: the lateral gap between the car's
      right side and the cyclist's left side while alongside: 1 m (France/Belgium in town),
      1.5 m (Germany in built-up areas, UK at up to 30 mph), 2 m (Germany outside built-up
      areas).
    - ``acceleration`` = 2.0 m/s² peak longitudinal acceleration (within the 2.40 comfort
      bound); ``manoeuvre_duration`` = 3.0 s for the move out and for the move back.
    - ``front_margin`` = 0 m, ``return_gap`` = 2.0 m (when the move out ends / back starts).
    - ``horizon`` = 10.0 s (101 samples): long enough for every overtake to be back in its
      lane, straight, before the end (the authors' code used about 4.4 s).
    - ``comfort``: overrides of the comfort bounds (``accel_max`` 2.40, ``decel_max`` 4.05 m/s²,
      ``lateral_accel_max`` 4.89 m/s², ``jerk_max`` 8.37 m/s³, ``yaw_rate_max`` 0.95 rad/s);
      ``limits`` is the resulting :class:`ComfortLimits` with the speed limit above.

    Reasons: ``parameters`` (any of k1..k4, d_th, t_th, d_driver, t_driver; default the core's
    k = 0.2, d_th = 10 m, t_th = 5 s, d_driver = 12 m, t_driver = 8 s).
    """

    preset: str = "paper"
    lane_width: float = 3.5
    speed_limit: float = 30.0 / 3.6
    cyclist_speed: float = 5.0 / 3.6
    cyclist_edge_offset: float = 0.75
    cyclist_width: float = 0.6
    cyclist_length: float = 1.8
    ego_length: float = 4.5
    ego_width: float = 2.0
    follow_distance: float = 8.0
    dt: float = 0.1
    trigger: str = "score"
    running: str = "step"
    threshold: float = 0.7
    history_max: float = 60.0
    trigger_at: float | None = None
    clearances: tuple[float, float, float] = (1.0, 1.5, 2.0)
    acceleration: float = 2.0
    manoeuvre_duration: float = 3.0
    front_margin: float = 0.0
    return_gap: float = 2.0
    horizon: float = 10.0
    comfort: dict[str, float] = field(default_factory=dict)
    parameters: dict[str, float] = field(default_factory=dict)

    # ---- derived quantities -------------------------------------------------------------
    @property
    def cyclist_y(self) -> float:
        """Lateral position of the cyclist's centre, m (negative: in the own lane)."""
        return -self.lane_width + self.cyclist_edge_offset

    @property
    def lane_centre(self) -> float:
        """Lateral position of the own lane's centre line, m."""
        return -0.5 * self.lane_width

    @property
    def geometry(self) -> Geometry:
        return Geometry(
            self.ego_length,
            self.ego_width,
            self.cyclist_length,
            self.cyclist_width,
            self.lane_width,
        )

    @property
    def limits(self) -> ComfortLimits:
        return ComfortLimits(speed_limit=self.speed_limit, **self.comfort)

    @property
    def reason_parameters(self) -> dict[str, float]:
        """All eight reason parameters (defaults with this config's overrides)."""
        return {**PARAMETER_DEFAULTS, **self.parameters}

    def replace(self, **changes: Any) -> OvertakingConfig:
        return validate(dataclasses.replace(self, **changes))

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["clearances"] = list(self.clearances)
        d["parameters"] = self.reason_parameters
        d["limits"] = dataclasses.asdict(self.limits)
        d["cyclist_y"] = self.cyclist_y
        d["lane_centre"] = self.lane_centre
        return d


_PRESET_VALUES: dict[str, dict[str, Any]] = {
    "paper": {},
    # The values of the authors' published code: 3 m lanes, a
    # 2.0 x 3.5 m car, the trigger rule "any reason below 0.7" and its trigger time 6.7 s
    # (forced: with our steady follower at 8 m the cyclist's value is below 0.7 from t = 0,
    # so the rule alone would fire at once). The cyclist keeps our riding line (0.75 m from
    # the edge) and the candidates keep our generator and horizon.
    "authors-code": {
        "lane_width": 3.0,
        "ego_length": 3.5,
        "ego_width": 2.0,
        "trigger": "any-reason",
        "trigger_at": 6.7,
    },
}


def validate(config: OvertakingConfig) -> OvertakingConfig:
    """Check every value; raise :class:`jaxreasons.InputError` naming the field."""
    if config.preset not in PRESETS:
        raise InputError("preset", f"one of {', '.join(PRESETS)}", repr(config.preset))
    for name in (
        "lane_width",
        "speed_limit",
        "cyclist_width",
        "cyclist_length",
        "ego_length",
        "ego_width",
        "follow_distance",
        "dt",
        "history_max",
        "acceleration",
        "manoeuvre_duration",
        "horizon",
        "cyclist_edge_offset",
    ):
        number(getattr(config, name), name, positive=True)
    for name in ("cyclist_speed", "front_margin", "return_gap"):
        number(getattr(config, name), name, nonnegative=True)
    number(config.threshold, "threshold")
    if not 0.0 < config.threshold <= 1.0:
        raise InputError("threshold", "a value in (0, 1]", f"{config.threshold:g}")
    if config.trigger not in TRIGGERS:
        raise InputError("trigger", f"one of {', '.join(TRIGGERS)}", repr(config.trigger))
    if config.running not in RUNNING:
        raise InputError("running", f"one of {', '.join(RUNNING)}", repr(config.running))
    if config.trigger_at is not None:
        number(config.trigger_at, "trigger_at", nonnegative=True)
        if config.trigger_at > config.history_max:
            raise InputError(
                "trigger_at",
                f"a time <= history_max ({config.history_max:g} s)",
                f"{config.trigger_at:g} s",
            )
    if config.cyclist_speed >= config.speed_limit:
        raise InputError(
            "cyclist_speed",
            f"a speed below the speed limit ({config.speed_limit:g} m/s)",
            f"{config.cyclist_speed:g} m/s",
        )
    if config.ego_width >= config.lane_width:
        raise InputError(
            "ego_width",
            f"narrower than a lane ({config.lane_width:g} m)",
            f"{config.ego_width:g} m",
        )
    if (
        config.cyclist_edge_offset < 0.5 * config.cyclist_width
        or config.cyclist_edge_offset > config.lane_width - 0.5 * config.cyclist_width
    ):
        raise InputError(
            "cyclist_edge_offset",
            "a cyclist centre inside its lane "
            f"(between {0.5 * config.cyclist_width:g} and "
            f"{config.lane_width - 0.5 * config.cyclist_width:g} m from the edge)",
            f"{config.cyclist_edge_offset:g} m",
        )
    if config.follow_distance < 0.5 * (config.ego_length + config.cyclist_length):
        raise InputError(
            "follow_distance",
            "a gap that keeps the car behind the cyclist "
            f"(>= {0.5 * (config.ego_length + config.cyclist_length):g} m "
            "centre to centre)",
            f"{config.follow_distance:g} m",
        )
    steps = config.horizon / config.dt
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        raise InputError(
            "horizon",
            f"a whole number (>= 1) of time steps of {config.dt:g} s",
            f"{config.horizon:g} s",
        )
    clearances = tuple(config.clearances)
    if len(clearances) != 3:
        raise InputError("clearances", "three clearances (T1, T2, T3), m", f"{len(clearances)}")
    # widest clearance that keeps the car's left side on the road
    room = config.lane_width - config.cyclist_y - 0.5 * config.cyclist_width - config.ego_width
    for i, c in enumerate(clearances):
        number(c, f"clearances[{i}]", positive=True)
        if c > room:
            raise InputError(
                f"clearances[{i}]",
                f"a clearance the road leaves room for "
                f"(<= {room:.3g} m with {2 * config.lane_width:g} m of road)",
                f"{c:g} m",
            )
    if not all(a < b for a, b in zip(clearances, clearances[1:], strict=False)):
        raise InputError(
            "clearances", "increasing values (small, medium, large gap)", repr(clearances)
        )
    comfort_fields = ("accel_max", "decel_max", "lateral_accel_max", "jerk_max", "yaw_rate_max")
    for key, value in dict(config.comfort).items():
        if key not in comfort_fields:
            raise InputError(
                f"comfort.{key}", f"one of {', '.join(comfort_fields)}", "an unknown bound"
            )
        number(value, f"comfort.{key}", positive=True)
    check_parameters(config.parameters, "parameters")
    unknown = set(config.parameters) - set(PARAMETER_NAMES)
    if unknown:
        raise InputError(f"parameters.{sorted(unknown)[0]}", "a reason parameter")
    return dataclasses.replace(
        config,
        clearances=cast(tuple[float, float, float], tuple(float(c) for c in clearances)),
        parameters=dict(config.parameters),
        comfort={k: float(v) for k, v in dict(config.comfort).items()},
    )


def overtaking_config(preset: str = "paper", **overrides: Any) -> OvertakingConfig:
    """The checked :class:`OvertakingConfig` of ``preset`` with ``overrides`` applied."""
    if preset not in PRESETS:
        raise InputError("preset", f"one of {', '.join(PRESETS)}", repr(preset))
    fields = {f.name for f in dataclasses.fields(OvertakingConfig)}
    for key in overrides:
        if key not in fields or key == "preset":
            raise InputError(
                key,
                f"a field of OvertakingConfig ({', '.join(sorted(fields - {'preset'}))})",
                "an unknown name",
            )
    values = {**_PRESET_VALUES[preset], **overrides}
    if "clearances" in values:
        try:
            values["clearances"] = tuple(values["clearances"])
        except TypeError:
            raise InputError(
                "clearances", "a sequence of three clearances, m", repr(values["clearances"])
            ) from None
    for key in ("parameters", "comfort"):
        if values.get(key) is None:
            values[key] = {}
        elif not isinstance(values[key], dict):
            raise InputError(key, "a dict of named values", repr(values[key])[:40])
    return validate(OvertakingConfig(preset=preset, **values))


@dataclass(frozen=True)
class Overtaking:
    r"""The built experiment.

    - ``config``: :class:`OvertakingConfig`.
    - ``history``: :class:`jaxreasons.scenarios.History` (the following phase, the trigger).
    - ``start``: :class:`ManoeuvreStart`, the state at the trigger.
    - ``trajectories``: :class:`Trajectories` T1-T4 with their kinematics.
    - ``scenario``: the :class:`jaxreasons.Scenario` of the candidates from the trigger state,
      counters carried over, equal weights; its time 0 is the trigger time.
    """

    config: OvertakingConfig
    history: Any
    start: ManoeuvreStart
    trajectories: Trajectories
    scenario: Scenario

    @property
    def trigger_time(self) -> float:
        """$t$ at the trigger, s (absolute time since the start of the history)."""
        return self.history.trigger_time

    def with_candidates(
        self, trajectories: Trajectories, *, feasible_only: bool = False
    ) -> Scenario:
        r"""The scenario with other candidates from the same trigger state (e.g. a
        :func:`jaxreasons.scenarios.lattice` from ``self.start``), counters, cyclist and
        parameters unchanged. They must have this scenario's $\Delta t$ and number of steps.
        ``feasible_only`` keeps only the candidates that meet every kinematic bound.
        """
        import dataclasses as dc

        import jax.numpy as jnp

        from jaxreasons.engine._types import Candidates

        keep = np.asarray(
            trajectories.feasible if feasible_only else np.ones(len(trajectories.names), bool)
        )
        if not keep.any():
            raise InputError("trajectories", "at least one (feasible) candidate", "none")
        steps = self.scenario.num_steps
        if trajectories.x.shape[1] != steps or abs(trajectories.dt - self.config.dt) > 1e-12:
            raise InputError(
                "trajectories",
                f"{steps} steps of {self.config.dt:g} s (this scenario's horizon)",
                f"{trajectories.x.shape[1]} steps of {trajectories.dt:g} s",
            )
        names = tuple(n for n, k in zip(trajectories.names, keep, strict=True) if k)
        if len(set(names)) != len(names):
            raise InputError("trajectories.names", "unique candidate names")
        old = self.scenario.candidates
        dtype = old.x.dtype
        cand = Candidates(
            jnp.asarray(trajectories.x[keep], dtype),
            jnp.asarray(trajectories.y[keep], dtype),
            jnp.asarray(trajectories.heading[keep], dtype),
            old.length,
            old.width,
            names,
        )
        divider = road_divider(
            self.config, np.concatenate([trajectories.x[keep].ravel(), np.asarray(old.x).ravel()])
        )
        road = dc.replace(self.scenario.road, divider=jnp.asarray(divider, dtype))
        return self.scenario.replace(candidates=cand, road=road)

    def cyclist_path(self) -> tuple[np.ndarray, np.ndarray]:
        """The cyclist's (x, y) over the candidates' horizon, m."""
        e = self.scenario.entities
        return np.asarray(e.x[0], float), np.asarray(e.y[0], float)


def candidate_trajectories(config: OvertakingConfig, start: ManoeuvreStart) -> Trajectories:
    """T1-T3 overtakes and T4 following from ``start``; raises if any breaks a bound."""
    geom, limits = config.geometry, config.limits
    over = _overtakes(
        start,
        geom,
        clearance=np.asarray(config.clearances),
        acceleration=config.acceleration,
        duration=config.manoeuvre_duration,
        horizon=config.horizon,
        dt=config.dt,
        limits=limits,
        front_margin=config.front_margin,
        return_gap=config.return_gap,
        names=CANDIDATE_NAMES[:3],
    )
    follow = _following(
        start, geom, horizon=config.horizon, dt=config.dt, limits=limits, name=CANDIDATE_NAMES[3]
    )
    trajectories = concatenate([over, follow])
    for k, name in enumerate(trajectories.names):
        problems = trajectories.violations(limits, k)
        if k < 3 and not bool(trajectories.feasible[k]) and not problems:
            problems = ["not back in its lane by the end of the horizon"]
        if problems:
            field_name = (
                "horizon"
                if "horizon" in problems[0]
                else (f"clearances[{k}]" if k < 3 else "follow_distance")
            )
            raise InputError(
                field_name,
                f"values for which {name} is kinematically feasible",
                "; ".join(problems),
            )
    return trajectories


def overtaking(preset: str = "paper", **overrides: Any) -> Overtaking:
    r"""Build the paper's overtaking experiment: history, trigger, candidates T1-T4.

    **Arguments:**

    - ``preset``: ``"paper"`` (the paper's road: 3.5 m lanes, trigger on the score) or
      ``"authors-code"`` (the authors' code: 3 m lanes, a 2.0 x 3.5 m car, the rule
      "any reason below 0.7" and the code's trigger time 6.7 s).
    - ``overrides``: any field of :class:`OvertakingConfig` (units there), e.g.
      ``follow_distance=9.0``, ``clearances=(1.0, 1.5, 2.5)``, ``parameters={"k1": 0.3}``,
      ``trigger="any-reason"``, ``running="mean"``.

    **Returns:** :class:`Overtaking`; ``.scenario`` is ready for :func:`jaxreasons.evaluate`.
    Raises :class:`jaxreasons.InputError` naming the field for bad values.
    """
    from jaxreasons.engine._construct import make_scenario
    from jaxreasons.scenarios._history import follow_history

    config = overtaking_config(preset, **overrides)
    history = follow_history(config)
    t0 = history.trigger_time
    start = ManoeuvreStart(
        ego_x=config.cyclist_speed * t0,
        ego_y=config.lane_centre,
        ego_speed=config.cyclist_speed,
        cyclist_x=config.follow_distance + config.cyclist_speed * t0,
        cyclist_y=config.cyclist_y,
        cyclist_speed=config.cyclist_speed,
    )
    trajectories = candidate_trajectories(config, start)
    t = np.arange(trajectories.x.shape[1]) * config.dt
    scenario = make_scenario(
        dt=config.dt,
        divider=road_divider(config, trajectories.x),
        lane_width=config.lane_width,
        candidates=trajectories.as_candidates(),
        entities={
            "cyclist": {
                "x": start.cyclist_x + config.cyclist_speed * t,
                "y": np.full(t.shape, config.cyclist_y),
            }
        },
        ego_length=config.ego_length,
        ego_width=config.ego_width,
        initial={"t_elapsed": history.trigger_t_elapsed, "t_follow": history.trigger_t_follow},
        parameters=config.reason_parameters,
    )
    return Overtaking(config, history, start, trajectories, scenario)


def road_divider(config: OvertakingConfig, x: np.ndarray) -> np.ndarray:
    """The dividing line $y = 0$ from 20 m behind to 20 m beyond the given x values, m."""
    lo = math.floor(float(np.min(x)) - 20.0)
    hi = math.ceil(float(np.max(x)) + 20.0)
    return np.array([[lo, 0.0], [hi, 0.0]])
