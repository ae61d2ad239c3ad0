r"""The parameter space the paper leaves open, and the claims as margins over it.

A *setting* is a vector $\boldsymbol\theta$ of the 14 values below, each in a documented
range (:data:`SPACE`): the eight reason parameters, the trigger threshold, and the free values
of the candidate generator (the three clearances, the peak acceleration, the manoeuvre
duration). Everything else is the ``"paper"`` preset's (lane widths, sizes, speeds, the 8 m
following distance, ``front_margin``, ``return_gap``, the 10 s horizon).

Distance from the defaults: each value scaled by its range,
$u_j = (\theta_j - \theta_{0,j}) / (\mathrm{hi}_j - \mathrm{lo}_j)$, and
$d(\boldsymbol\theta) = \lVert \mathbf u \rVert_2$ (:func:`distance`).

:class:`Evaluator` computes, for a batch of settings, the agent-score matrices ``(N, K, n)``
and a *margin* per claim (:data:`CLAIMS`) in units of the unbalanced score $S_w$ (B > 0 scales
every candidate alike inside the triangle, so it never changes a sign): a claim holds exactly
when its margin is > 0. The kernels run once per setting: the history and its trigger
(:func:`jaxreasons.per_step_values` on the following phase), then the candidates
(:func:`jaxreasons.agent_scores`), both vmapped over the batch; the claims are weight-space
work on the small ``(K, n)`` matrices. With ``temperature`` set, the distance gates and the
trigger are relaxed to sigmoids (for gradients); with ``None`` everything is exact.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons.engine._types import PARAMETER_DEFAULTS

REASON_NAMES: tuple[str, ...] = ("k1", "k2", "k3", "k4", "d_th", "t_th", "d_driver", "t_driver")
GENERATOR_NAMES: tuple[str, ...] = ("c1", "c2", "c3", "acceleration", "manoeuvre_duration")


@dataclass(frozen=True)
class Range:
    """One searched value: its name, range, default, unit, group and why the range."""

    name: str
    low: float
    high: float
    default: float
    unit: str
    group: str
    why: str

    @property
    def span(self) -> float:
        return self.high - self.low


#: The 14 searched values, in order (the vector layout of every setting).
SPACE: tuple[Range, ...] = (
    Range("k1", 0.05, 1.0, 0.2, "1/m", "reason", "policymaker penalty rate; 4x either side of 0.2"),
    Range("k2", 0.05, 1.0, 0.2, "1/s", "reason", "driver impatience rate; as k1"),
    Range("k3", 0.05, 1.0, 0.2, "1/m", "reason", "cyclist safety rate; as k1"),
    Range("k4", 0.05, 1.0, 0.2, "1/s", "reason", "cyclist comfort rate; as k1"),
    Range("d_th", 6.0, 15.0, 10.0, "m", "reason", "cyclist's comfort distance; authors 8 m + 2 m"),
    Range("t_th", 2.0, 10.0, 5.0, "s", "reason", "cyclist's patience while followed"),
    Range("d_driver", 8.0, 20.0, 12.0, "m", "reason", "driver's 'stuck behind' distance"),
    Range("t_driver", 4.0, 15.0, 8.0, "s", "reason", "driver's patience"),
    Range("threshold", 0.5, 0.9, 0.7, "1", "trigger", "supervision trigger on the score"),
    Range("c1", 0.7, 1.2, 1.0, "m", "generator", "T1 clearance; 1 m rule (France, Belgium)"),
    Range("c2", 1.3, 1.7, 1.5, "m", "generator", "T2 clearance; 1.5 m rule (Germany, UK)"),
    Range("c3", 1.8, 2.5, 2.0, "m", "generator", "T3 clearance; 2 m rule (Germany, rural)"),
    Range("acceleration", 1.0, 2.4, 2.0, "m/s^2", "generator", "peak acceleration; comfort bound"),
    Range("manoeuvre_duration", 2.0, 5.0, 3.0, "s", "generator", "move out / move back"),
)
NAMES: tuple[str, ...] = tuple(r.name for r in SPACE)
LOW = np.array([r.low for r in SPACE])
HIGH = np.array([r.high for r in SPACE])
DEFAULT = np.array([r.default for r in SPACE])
SPAN = HIGH - LOW

#: The claims, in the order of every margin vector (see docs/overtaking.md).
CLAIMS: tuple[str, ...] = (
    "equal-best",
    "equal-worst",
    "strong-driver",
    "strong-cyclist",
    "strong-policymaker",
    "t2-nowhere",
)
CLAIM_WORDS: dict[str, str] = {
    "equal-best": "T1 scores highest at equal weights",
    "equal-worst": "T4 scores lowest at equal weights",
    "strong-driver": "T1 wins under strong driver weight (0.1, 0.8, 0.1)",
    "strong-cyclist": "T3 wins under strong cyclist weight (0.1, 0.1, 0.8)",
    "strong-policymaker": "T4 wins under strong policymaker weight (0.8, 0.1, 0.1)",
    "t2-nowhere": "T2 wins nowhere (its exact region is empty)",
}
#: Weights (policymaker, driver, cyclist) of the point claims (0.8 and 0.1: the rule of
#: :mod:`jaxreasons.paper._claims`).
_EQUAL = (1 / 3, 1 / 3, 1 / 3)
_DRIVER = (0.1, 0.8, 0.1)
_CYCLIST = (0.1, 0.1, 0.8)
_POLICY = (0.8, 0.1, 0.1)


def distance(theta: Any) -> np.ndarray:
    """Range-scaled Euclidean distance of settings ``(..., 14)`` from the defaults."""
    u = (np.asarray(theta, float) - DEFAULT) / SPAN
    return np.sqrt(np.sum(u * u, axis=-1))


def to_unit(theta: Any) -> np.ndarray:
    """Settings in the unit box: 0 at each range's low end, 1 at its high end."""
    return (np.asarray(theta, float) - LOW) / SPAN


def from_unit(u: Any) -> np.ndarray:
    return LOW + np.asarray(u, float) * SPAN


def as_dict(theta: Any) -> dict[str, float]:
    return {k: float(v) for k, v in zip(NAMES, np.asarray(theta, float), strict=True)}


def overrides(theta: Any) -> dict[str, Any]:
    """The :func:`jaxreasons.scenarios.overtaking` keywords of one setting."""
    d = as_dict(theta)
    return {
        "parameters": {k: d[k] for k in REASON_NAMES},
        "threshold": d["threshold"],
        "clearances": (d["c1"], d["c2"], d["c3"]),
        "acceleration": d["acceleration"],
        "manoeuvre_duration": d["manoeuvre_duration"],
    }


# ---------------------------------------------------------------------------- weight space
def claim_margins(S: jax.Array) -> jax.Array:
    r"""The margin of each claim (:data:`CLAIMS`) from one ``(4, 3)`` agent-score matrix.

    Point claims: the claimed candidate's $S_w$ minus the best other's (``equal-worst``: the
    lowest other's minus T4's). ``t2-nowhere``: minus the largest value over the closed
    triangle of $h(\mathbf w) = \min_{b \ne 2} (S_2 - S_b)\cdot\mathbf w$; $h$ is concave and
    piecewise linear, so its maximum lies on a vertex of the triangle, where a tie line
    $(S_b - S_c)\cdot\mathbf w = 0$ meets an edge, or where all three others tie; T2's region
    has positive area exactly when that maximum is > 0.
    """
    dtype = S.dtype

    def at(w):
        return S @ jnp.asarray(w, dtype)

    def lead(s, k):
        others = jnp.delete(s, k, assume_unique_indices=True)
        return s[k] - jnp.max(others)

    eq = at(_EQUAL)
    m = [
        lead(eq, 0),
        jnp.min(eq[:3]) - eq[3],
        lead(at(_DRIVER), 0),
        lead(at(_CYCLIST), 2),
        lead(at(_POLICY), 3),
        -_t2_best(S),
    ]
    return jnp.stack(m)


def _t2_best(S: jax.Array) -> jax.Array:
    """$\\max_{\\mathbf w \\in \\Delta} \\min_{b \\ne 2}(S_2 - S_b)\\cdot\\mathbf w$, exactly."""
    dtype = S.dtype
    g = S[1][None, :] - S[jnp.asarray([0, 2, 3])]  # (3 others, 3 agents)
    eye = jnp.eye(3, dtype=dtype)
    points = [eye]
    pairs = ((0, 1), (0, 2), (1, 2))
    edges = ((0, 1), (0, 2), (1, 2))
    valid = [jnp.ones(3, bool)]
    for b, c in pairs:
        a = g[b] - g[c]
        for i, j in edges:
            den = a[i] - a[j]
            safe = jnp.where(den == 0, jnp.asarray(1.0, dtype), den)
            t = a[i] / safe
            ok = (den != 0) & (t >= 0) & (t <= 1)
            tc = jnp.clip(t, 0.0, 1.0)
            points.append(((1 - tc) * eye[i] + tc * eye[j])[None, :])
            valid.append(ok[None])
    # the triple point: g0.w = g1.w = g2.w, sum w = 1
    A = jnp.stack([g[0] - g[1], g[0] - g[2], jnp.ones(3, dtype)])
    det = jnp.linalg.det(A)
    ok3 = jnp.abs(det) > 1e-12
    A_safe = jnp.where(ok3, A, jnp.eye(3, dtype=dtype))
    w3 = jnp.linalg.solve(A_safe, jnp.asarray([0.0, 0.0, 1.0], dtype))
    ok3 = ok3 & jnp.all(w3 >= 0)
    points.append(jnp.clip(w3, 0.0, 1.0)[None, :])
    valid.append(ok3[None])
    W = jnp.concatenate(points)  # (13, 3)
    ok = jnp.concatenate(valid)
    h = jnp.min(W @ g.T, axis=1)
    return jnp.max(jnp.where(ok, h, -jnp.inf))


# ---------------------------------------------------------------------------- the kernels
@dataclass(frozen=True)
class Batch:
    """Evaluated settings: ``theta (N, 14)``, ``valid (N,)`` (feasible candidates and a
    trigger within the history), ``scores (N, 4, 3)``, ``margins (N, 6)`` and the trigger's
    ``t_elapsed``, ``t_follow`` (s) per setting."""

    theta: np.ndarray
    valid: np.ndarray
    scores: np.ndarray
    margins: np.ndarray
    t_elapsed: np.ndarray
    t_follow: np.ndarray

    @property
    def holds(self) -> np.ndarray:
        """``(N, 6)`` whether each claim holds (margin > 0, valid settings only)."""
        return (self.margins > 0) & self.valid[:, None]

    @property
    def all_hold(self) -> np.ndarray:
        return np.all(self.holds, axis=1)


class Evaluator:
    """Batched claim margins over settings of :data:`SPACE` (see the module docstring).

    Built once (two templates: the following history and the candidates' scenario, from
    :func:`jaxreasons.scenarios.overtaking` with the ``"paper"`` preset); then
    :meth:`evaluate` takes any number of settings in batches of ``batch`` (one compiled
    shape).
    """

    def __init__(self, batch: int = 512, dtype: Any = None):
        from jaxreasons.engine._construct import make_scenario
        from jaxreasons.scenarios import overtaking

        self.batch = int(batch)
        case = overtaking("paper")
        self.case = case
        cfg = case.config
        self.config = cfg
        dtype = dtype or case.scenario.params.k1.dtype
        self.dtype = dtype
        dt = cfg.dt
        num = int(round(cfg.history_max / dt)) + 1
        t = np.arange(num) * dt
        ego_x = cfg.cyclist_speed * t
        cyc_x = cfg.follow_distance + cfg.cyclist_speed * t
        # the following phase, built as jaxreasons.scenarios.follow_history builds it
        self.history = make_scenario(
            dt=dt,
            divider=np.array([[-50.0, 0.0], [float(cyc_x[-1]) + 50.0, 0.0]]),
            lane_width=cfg.lane_width,
            candidates={
                "history": {
                    "x": ego_x,
                    "y": np.full(num, cfg.lane_centre),
                    "heading": np.zeros(num),
                }
            },
            entities={"cyclist": {"x": cyc_x, "y": np.full(num, cfg.cyclist_y)}},
            ego_length=cfg.ego_length,
            ego_width=cfg.ego_width,
            dtype=dtype,
        )
        # the candidates' scenario at the defaults' trigger state; every setting's
        # candidates start from this state (the following is steady, so the trigger time
        # moves the scene along x only) and carry that setting's counters.
        scen = case.scenario
        divider = np.asarray(scen.road.divider, float)
        wide = np.array([[divider[0, 0] - 200.0, 0.0], [400.0, 0.0]])
        road = dataclasses.replace(scen.road, divider=jnp.asarray(wide, dtype))
        cand = dataclasses.replace(scen.candidates, v=None, a=None)
        self.template = scen.replace(road=road, candidates=cand)
        self.start = case.start
        self.steps = scen.num_steps

    # -- candidates ------------------------------------------------------------------------
    def trajectories(self, theta: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(N, 4, T)`` x, y, heading of T1-T4 and ``(N,)`` feasibility for settings."""
        from jaxreasons.scenarios import following, overtakes

        cfg = self.config
        idx = {k: NAMES.index(k) for k in GENERATOR_NAMES}
        theta = np.asarray(theta, float)
        n = theta.shape[0]
        c = theta[:, [idx["c1"], idx["c2"], idx["c3"]]].ravel()
        a = np.repeat(theta[:, idx["acceleration"]], 3)
        d = np.repeat(theta[:, idx["manoeuvre_duration"]], 3)
        over = overtakes(
            self.start,
            cfg.geometry,
            clearance=c,
            acceleration=a,
            duration=d,
            horizon=cfg.horizon,
            dt=cfg.dt,
            limits=cfg.limits,
            front_margin=cfg.front_margin,
            return_gap=cfg.return_gap,
            names=[f"o{i}" for i in range(c.size)],
            dtype=self.dtype,
        )
        follow = following(self.start, cfg.geometry, horizon=cfg.horizon, dt=cfg.dt)
        T = over.x.shape[1]

        def stack(o, f):
            return np.concatenate(
                [o.reshape(n, 3, T), np.broadcast_to(f[None, :, :], (n, 1, T))], axis=1
            )

        x = stack(over.x, follow.x)
        y = stack(over.y, follow.y)
        h = stack(over.heading, follow.heading)
        ok = np.asarray(over.feasible).reshape(n, 3).all(axis=1)
        ordered = np.all(np.diff(theta[:, [idx["c1"], idx["c2"], idx["c3"]]], axis=1) > 0, axis=1)
        return x, y, h, ok & ordered

    # -- evaluation ------------------------------------------------------------------------
    def evaluate(self, theta: Any, temperature: float | None = None) -> Batch:
        """Exact (``temperature=None``) or relaxed margins of settings ``(N, 14)``."""
        theta = np.atleast_2d(np.asarray(theta, float))
        n = theta.shape[0]
        out: dict[str, list[np.ndarray]] = {k: [] for k in ("S", "m", "te", "tf", "trig")}
        for lo in range(0, n, self.batch):
            part = theta[lo : lo + self.batch]
            pad = self.batch - part.shape[0]
            full = np.concatenate([part, np.repeat(DEFAULT[None], pad, axis=0)]) if pad else part
            x, y, h, ok = self.trajectories(full)
            S, m, te, tf, trig = _evaluate_jit(
                self._traced(full, x, y, h), self.history, self.template, temperature
            )
            keep = slice(0, part.shape[0])
            for key, val in zip(("S", "m", "te", "tf", "trig"), (S, m, te, tf, trig), strict=True):
                out[key].append(np.asarray(val)[keep])
            out.setdefault("ok", []).append(ok[keep])
        S = np.concatenate(out["S"]).astype(float)
        m = np.concatenate(out["m"]).astype(float)
        valid = (
            np.concatenate(out["ok"]) & np.concatenate(out["trig"]) & np.all(np.isfinite(m), axis=1)
        )
        return Batch(
            theta,
            valid,
            S,
            m,
            np.concatenate(out["te"]).astype(float),
            np.concatenate(out["tf"]).astype(float),
        )

    def _traced(self, theta, x, y, h) -> dict[str, jax.Array]:
        f = functools.partial(jnp.asarray, dtype=self.dtype)
        origin = self.template.origin
        return {
            "theta": f(theta),
            "x": f(x - origin[0]),
            "y": f(y - origin[1]),
            "heading": f(h),
        }


@functools.partial(jax.jit, static_argnames=("temperature",))
def _evaluate_jit(arrays, history, template, temperature):
    return jax.vmap(lambda a: point_scores(a, history, template, temperature))(arrays)


def params_of(theta: jax.Array, base) -> Any:
    """``base`` (a :class:`jaxreasons.Params`) with the reason values of a setting."""
    return base.replace(**{k: theta[NAMES.index(k)] for k in REASON_NAMES})


def point_scores(a, history, template, temperature):
    """One setting: ``(S (4, 3), margins (6,), t_elapsed, t_follow, triggered)``.

    The trigger is the first history step where the running score at equal weights (per-step
    values, ``B = 1`` there) is below the threshold, as :func:`follow_history` finds it; the
    counters there are $\\Delta t$ times the number of earlier steps within $d_{driver}$ and
    $d_{th}$. Relaxed (``temperature``, m), the step count is the sum of sigmoids of the
    score's excess over the threshold (the history's score never rises: its counters only
    grow), and the gates are sigmoids of the distance's excess.
    """
    from jaxreasons.engine._aggregate import balance
    from jaxreasons.engine._kernels import agent_scores, per_step_values
    from jaxreasons.engine._types import Initial

    theta = a["theta"]
    dtype = theta.dtype
    params = params_of(theta, template.params)
    thr = theta[NAMES.index("threshold")]
    f = per_step_values(history, params, temperature)[0]  # (3 reasons, L)
    n = f.shape[0]
    w_eq = jnp.full((n,), 1.0 / n, dtype)
    score = balance(w_eq) * jnp.mean(f, axis=0)  # one reason per agent, equal weights
    L = score.shape[0]
    dt = history.dt.astype(dtype)
    steps = jnp.arange(L)
    gap = _history_gap(history)
    if temperature is None:
        below = score < thr
        triggered = jnp.any(below)
        l_star = jnp.argmax(below)
        earlier = steps < l_star
        close_d = (gap <= params.d_driver).astype(dtype)
        close_c = (gap <= params.d_th).astype(dtype)
        t_el = dt * jnp.sum(jnp.where(earlier, close_d, 0.0))
        t_fo = dt * jnp.sum(jnp.where(earlier, close_c, 0.0))
    else:
        tau = jnp.asarray(temperature, dtype)
        above = jax.nn.sigmoid((score - thr) / (0.01 * tau))  # score units: 0.01 per metre
        triggered = jnp.asarray(True)
        close_d = jax.nn.sigmoid((params.d_driver - gap) / tau)
        close_c = jax.nn.sigmoid((params.d_th - gap) / tau)
        # steps before the trigger: the score never rises, so count the steps above it
        alive = jnp.cumprod(above)
        t_el = dt * jnp.sum(alive * close_d)
        t_fo = dt * jnp.sum(alive * close_c)
    scen = template.replace(
        candidates=dataclasses.replace(
            template.candidates, x=a["x"], y=a["y"], heading=a["heading"]
        ),
        initial=Initial(t_el.astype(dtype), t_fo.astype(dtype)),
    )
    S = agent_scores(scen, params, temperature=temperature)
    return S, claim_margins(S), t_el, t_fo, triggered


def _history_gap(history) -> jax.Array:
    """Centre-to-centre distance at every history step (the engine's $d_{vc}$), m."""
    c, e = history.candidates, history.entities
    return jnp.hypot(c.x[0] - e.x[0], c.y[0] - e.y[0])


def reason_defaults() -> dict[str, float]:
    return {k: PARAMETER_DEFAULTS[k] for k in REASON_NAMES}
