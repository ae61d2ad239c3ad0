r"""The search for the setting nearest the defaults under which every claim holds.

Over the 14 values of :data:`jaxreasons.paper._space.SPACE` (range-scaled distance
:func:`distance <jaxreasons.paper._space.distance>`), in stages, each deterministic for a
seed:

1. **Dense map** (:func:`dense_stage`): Latin-hypercube samples (``scipy.stats.qmc``) in the
   whole box and in boxes of half-width 0.5, 0.25 and 0.1 of each range around the defaults,
   evaluated exactly in vmapped batches (the kernels once per setting, the claims on the
   ``(4, 3)`` matrices).
2. **Gradients through the kernels** (:func:`gradient_stage`): from the dense map's best
   settings, Adam on $\lVert\mathbf u - \mathbf u_0\rVert^2 + \lambda\sum_c
   \mathrm{relu}(\delta - m_c)^2$ (a growing $\lambda$) over the eight reason parameters and the
   threshold, with the margins $m_c$ of the relaxed kernels (sigmoid gates of temperature
   :data:`TEMPERATURE`, a relaxed trigger) and the generator's values held (they enter through
   a bisection and have no useful gradient). Every 25th iterate is re-evaluated exactly.
3. **Pull toward the defaults** (:func:`pull_stage`): from the nearest distinct passing
   settings (:attr:`Budget.pulls` of them), each value in turn (all 14, the generator's too)
   and the whole setting moved toward the defaults on a grid of steps, exactly, keeping the
   move that shortens the distance most while the setting still passes; repeated until no
   move helps. Then **local steps** (:func:`local_stage`): seeded random steps of shrinking
   spread around the nearest, keeping any nearer passing setting (and pulling once more).

A setting *passes* when it is valid (feasible candidates, a trigger) and each point claim's
exact margin is at least :data:`MARGIN` and T2's is at least 0 (T2's region empty). The result
names the stage that found the first passing setting the answer descends from, and the stages
that moved it. It also records the nearest passing setting of the first two stages that is
:func:`robust` (every claim survives a 1 % move of any one value). When no setting passes,
the largest subsets of claims that hold together and the pairs that never do are reported
instead.
"""

from __future__ import annotations

import functools
import itertools
import time
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons.paper import _space as sp

#: Exact margin (in $S_w$) each point claim must have in a passing setting.
MARGIN = 5e-4
#: The margin the gradient stage aims at (above :data:`MARGIN`, for the relaxation's error).
TARGET = 2e-3
#: Temperature of the relaxed gates in the gradient stage, m.
TEMPERATURE = 0.25
#: Box half-widths (share of each range) of the dense map's Latin hypercubes.
SCALES = (1.0, 0.5, 0.25, 0.1)
#: Spreads (share of each range) of the local stage's random steps.
LOCAL_SPREADS = (0.05, 0.02, 0.01)
#: One-at-a-time move (share of each range) a *robust* setting survives (:func:`robust`).
ROBUST_STEP = 0.01
#: At most this many passing settings are checked for robustness.
ROBUST_CHECKED = 64
#: Indices of the values the gradient stage moves (reasons and threshold).
SMOOTH = np.array([sp.NAMES.index(k) for k in (*sp.REASON_NAMES, "threshold")])


@dataclass(frozen=True)
class Budget:
    """How much each stage does: ``dense`` samples per box, ``starts`` and ``steps`` of the
    gradient stage, ``rounds`` and ``grid`` of the pull stage, ``batch`` (one compiled shape)."""

    dense: int = 2048
    starts: int = 8
    steps: int = 200
    rounds: int = 20
    grid: int = 8
    local: int = 3
    pulls: int = 4
    batch: int = 256


#: The budget of ``python -m jaxreasons.paper.search`` and the tests' tiny one.
FULL = Budget()
TINY = Budget(dense=32, starts=2, steps=10, rounds=1, grid=2, local=1, pulls=1, batch=32)


def passes(batch: sp.Batch) -> np.ndarray:
    """``(N,)`` whether each setting passes (see the module docstring)."""
    m = batch.margins
    return batch.valid & np.all(m[:, :5] >= MARGIN, axis=1) & (m[:, 5] >= 0)


@dataclass(frozen=True)
class SearchResult:
    """What :func:`search` found.

    - ``theta``: the setting (``None`` when none passes); ``distance`` its distance;
      ``found_by``: the stage that found the first passing setting it descends from
      (``"dense map"`` or ``"gradient"``); ``chain``: the stages that moved it, in order;
      ``margins`` its exact margins.
    - ``stages``: per stage, the nearest passing distance (``None``: none) and its count.
    - ``subsets``: the largest sets of claims that hold together anywhere searched, with the
      nearest distance; ``conflicts``: pairs of claims that never hold together.
    - ``evaluated``: settings evaluated; ``seed``; ``budget``; ``elapsed_s``.
    - ``robust``: the nearest of the dense map's and gradient stage's passing settings whose
      verdicts survive moves of :data:`ROBUST_STEP` of each range (:func:`robust`), and
      whether the returned setting does.
    """

    theta: np.ndarray | None
    distance: float | None
    found_by: str | None
    margins: np.ndarray | None
    stages: dict[str, Any]
    subsets: list[dict[str, Any]]
    conflicts: list[list[str]]
    evaluated: int
    seed: int
    budget: Budget
    elapsed_s: float
    chain: list[str] = field(default_factory=list)
    robust: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "found": self.theta is not None,
            "values": None if self.theta is None else sp.as_dict(self.theta),
            "distance": self.distance,
            "found_by": self.found_by,
            "chain": self.chain,
            "robust": self.robust,
            "margins": None
            if self.margins is None
            else dict(zip(sp.CLAIMS, map(float, self.margins), strict=True)),
            "stages": self.stages,
            "subsets": self.subsets,
            "conflicts": self.conflicts,
            "evaluated": self.evaluated,
            "seed": self.seed,
            "budget": self.budget.__dict__,
            "elapsed_s": self.elapsed_s,
            "margin": MARGIN,
            "temperature": TEMPERATURE,
        }


# ---------------------------------------------------------------------------- stages
def dense_stage(ev: sp.Evaluator, budget: Budget, seed: int) -> sp.Batch:
    """Latin hypercubes in the whole box and in shrinking boxes around the defaults."""
    from scipy.stats import qmc

    u0 = sp.to_unit(sp.DEFAULT)
    parts = []
    for i, scale in enumerate(SCALES):
        lhs = qmc.LatinHypercube(d=len(sp.SPACE), seed=np.random.default_rng([seed, i]))
        u = lhs.random(budget.dense)
        lo, hi = np.clip(u0 - scale, 0, 1), np.clip(u0 + scale, 0, 1)
        parts.append(sp.from_unit(lo + u * (hi - lo)))
    return ev.evaluate(np.concatenate([sp.DEFAULT[None], *parts]))


def _starts(batch: sp.Batch, count: int) -> np.ndarray:
    """The nearest passing settings, then the least violating valid ones, ``count`` in all."""
    ok = passes(batch)
    dist = sp.distance(batch.theta)
    first = np.nonzero(ok)[0][np.argsort(dist[ok], kind="stable")][: (count + 1) // 2]
    short = np.concatenate([MARGIN - batch.margins[:, :5], -batch.margins[:, 5:]], axis=1)
    violation = np.where(batch.valid, np.sum(np.maximum(short, 0) ** 2, axis=1), np.inf)
    rest = [i for i in np.argsort(violation + 1e-6 * dist, kind="stable") if i not in set(first)]
    pick = np.concatenate([first, rest[: count - first.size]]).astype(int)
    return batch.theta[pick]


def gradient_stage(ev: sp.Evaluator, starts: np.ndarray, budget: Budget) -> sp.Batch:
    """Adam through the relaxed kernels from ``starts``; every 25th iterate checked exactly."""
    u_starts = sp.to_unit(starts)
    x, y, h, _ = ev.trajectories(starts)
    arrays = ev._traced(starts, x, y, h)
    dtype = ev.dtype
    record = max(1, min(25, budget.steps))
    path = _descend(
        jnp.asarray(u_starts, dtype),
        {k: arrays[k] for k in ("x", "y", "heading")},
        ev.history,
        ev.template,
        jnp.asarray(sp.to_unit(sp.DEFAULT), dtype),
        jnp.asarray(sp.LOW, dtype),
        jnp.asarray(sp.SPAN, dtype),
        budget.steps,
        record,
    )
    u = np.asarray(path, float).reshape(-1, len(sp.SPACE))  # (starts * records, 14)
    return ev.evaluate(np.clip(sp.from_unit(u), sp.LOW, sp.HIGH))


@functools.partial(jax.jit, static_argnames=("steps", "record"))
def _descend(u_start, tracks, history, template, u0, low, span, steps, record):
    import optax

    dtype = u_start.dtype
    mask = jnp.zeros(u_start.shape[-1], bool).at[jnp.asarray(SMOOTH)].set(True)
    target = jnp.asarray([TARGET] * 5 + [0.5 * TARGET], dtype)

    def loss(u, lam, track):
        theta = low + jnp.clip(u, 0.0, 1.0) * span
        a = {"theta": theta, **track}
        _, m, _, _, _ = sp.point_scores(a, history, template, TEMPERATURE)
        d = jnp.where(mask, u - u0, 0.0)
        return jnp.sum(d * d) + lam * jnp.sum(jax.nn.relu(target - m) ** 2)

    opt = optax.adam(jnp.asarray(0.01, dtype))

    def one(u_init, track):
        def step(i, carry):
            u, state, out = carry
            lam = jnp.asarray(1e3, dtype) * jnp.asarray(1e3, dtype) ** (
                i.astype(dtype) / max(steps - 1, 1)
            )
            g = jax.grad(loss)(u, lam, track)
            g = jnp.where(mask, g, 0.0)
            with jax.numpy_dtype_promotion("standard"):  # optax mixes its int32 step count
                upd, state = opt.update(g, state, u)
            u = jnp.clip(u + upd.astype(dtype), 0.0, 1.0)
            out = jax.lax.cond(
                (i + 1) % record == 0,
                lambda o: o.at[(i + 1) // record - 1].set(u),
                lambda o: o,
                out,
            )
            return u, state, out

        out = jnp.zeros((steps // record, u_init.shape[0]), dtype)
        _, _, out = jax.lax.fori_loop(0, steps, step, (u_init, opt.init(u_init), out))
        return out

    return jax.vmap(one)(u_start, tracks)


def pull_stage(ev: sp.Evaluator, theta: np.ndarray, budget: Budget) -> tuple[np.ndarray, int]:
    """Move one value at a time toward its default while the setting passes."""
    u = sp.to_unit(theta)
    u0 = sp.to_unit(sp.DEFAULT)
    fractions = np.linspace(1.0, 0.0, budget.grid, endpoint=False)  # share of the way back
    evaluated = 0
    for _ in range(budget.rounds):
        trials = []
        for j in range(len(sp.SPACE)):
            for f in fractions:
                t = u.copy()
                t[j] = u[j] + f * (u0[j] - u[j])
                trials.append(t)
        # and the whole setting toward the defaults
        for f in fractions:
            trials.append(u + f * (u0 - u))
        trials_a = np.asarray(trials)
        b = ev.evaluate(sp.from_unit(trials_a))
        evaluated += len(trials)
        ok = passes(b)
        if not ok.any():
            break
        dist = sp.distance(b.theta)
        best = int(np.nonzero(ok)[0][np.argmin(dist[ok])])
        if dist[best] >= sp.distance(sp.from_unit(u)) - 1e-9:
            break
        u = trials_a[best]
    return sp.from_unit(u), evaluated


def local_stage(
    ev: sp.Evaluator, theta: np.ndarray, budget: Budget, seed: int
) -> tuple[np.ndarray, int]:
    """Random steps around the setting (shrinking spread), keeping the nearest passing one."""
    rng = np.random.default_rng([seed, 99])
    u = sp.to_unit(theta)
    evaluated = 0
    for spread in LOCAL_SPREADS:
        for _ in range(budget.local):
            trials = np.clip(u + spread * rng.standard_normal((budget.batch, u.size)), 0, 1)
            b = ev.evaluate(sp.from_unit(trials))
            evaluated += budget.batch
            ok = passes(b)
            dist = sp.distance(b.theta)
            if ok.any():
                best = int(np.nonzero(ok)[0][np.argmin(dist[ok])])
                if dist[best] < sp.distance(sp.from_unit(u)) - 1e-9:
                    u = trials[best]
    return sp.from_unit(u), evaluated


# ---------------------------------------------------------------------------- the search
def search(budget: Budget = FULL, seed: int = 0, ev: sp.Evaluator | None = None) -> SearchResult:
    """Run the stages; see the module docstring."""
    start = time.perf_counter()
    ev = ev or sp.Evaluator(batch=budget.batch)
    stages: dict[str, Any] = {}
    clock = time.perf_counter()

    def note(name: str, b: sp.Batch) -> tuple[float, np.ndarray] | None:
        nonlocal clock
        ok = passes(b)
        d = sp.distance(b.theta)
        now = time.perf_counter()
        stages[name] = {
            "evaluated": int(b.theta.shape[0]),
            "passing": int(ok.sum()),
            "nearest": float(d[ok].min()) if ok.any() else None,
            "elapsed_s": now - clock,
        }
        clock = now
        if not ok.any():
            return None
        i = int(np.nonzero(ok)[0][np.argmin(d[ok])])
        return float(d[i]), b.theta[i]

    dense = dense_stage(ev, budget, seed)
    found = {"dense map": note("dense map", dense)}
    grad = gradient_stage(ev, _starts(dense, budget.starts), budget)
    found["gradient"] = note("gradient", grad)
    batches = [dense, grad]
    theta: np.ndarray | None = None
    found_by: str | None = None
    margins = dist = None
    chain: list[str] = []
    hits = [(v[0], k, v[1]) for k, v in found.items() if v is not None]
    if hits:
        pool = _concat(batches)
        ok = passes(pool)
        d_pool = sp.distance(pool.theta)
        order = _distinct(pool.theta, np.nonzero(ok)[0][np.argsort(d_pool[ok], kind="stable")])
        order = order[: budget.pulls]
        origin = np.where(np.arange(pool.theta.shape[0]) < dense.theta.shape[0], 0, 1)
        best: tuple[float, str, np.ndarray] | None = None
        n_pull = 0
        for i in order:
            pulled, n = pull_stage(ev, pool.theta[i], budget)
            n_pull += n
            d = float(sp.distance(pulled))
            if best is None or d < best[0]:
                best = (d, ("dense map", "gradient")[origin[i]], pulled)
        assert best is not None
        now = time.perf_counter()
        stages["pull"] = {
            "evaluated": n_pull,
            "starts": int(order.size),
            "from": float(d_pool[order[0]]),
            "nearest": best[0],
            "elapsed_s": now - clock,
        }
        clock = now
        dist, found_by, theta = best
        chain = [found_by, "pull"]
        moved, n_local = local_stage(ev, theta, budget, seed)
        d_local = float(sp.distance(moved))
        now = time.perf_counter()
        stages["local"] = {
            "evaluated": n_local,
            "from": dist,
            "nearest": d_local,
            "elapsed_s": now - clock,
        }
        if d_local < dist - 1e-9:
            theta, dist = moved, d_local
            chain.append("local")
            again, n = pull_stage(ev, theta, budget)
            stages["local"]["evaluated"] += n
            if float(sp.distance(again)) < dist - 1e-9:
                theta, dist = again, float(sp.distance(again))
                stages["local"]["nearest"] = dist
        margins = ev.evaluate(theta[None]).margins[0]
    everything = _concat(batches)
    # the nearest passing settings of the first two stages that survive 1 % moves
    clock = time.perf_counter()
    ok = passes(everything)
    d_all = sp.distance(everything.theta)
    rows = np.nonzero(ok)[0][np.argsort(d_all[ok], kind="stable")][:ROBUST_CHECKED]
    sturdy = robust(ev, everything.theta[rows]) if rows.size else np.zeros(0, bool)
    if theta is not None:
        final_sturdy = bool(robust(ev, theta)[0])
    robust_rec: dict[str, Any] = {
        "step": ROBUST_STEP,
        "checked": int(rows.size),
        "robust": int(sturdy.sum()),
        "nearest": float(d_all[rows[sturdy][0]]) if sturdy.any() else None,
        "values": sp.as_dict(everything.theta[rows[sturdy][0]]) if sturdy.any() else None,
        "found_setting_robust": None if theta is None else final_sturdy,
    }
    stages["robust"] = {
        "evaluated": int(rows.size + (theta is not None)) * 2 * len(sp.SPACE),
        "elapsed_s": time.perf_counter() - clock,
    }
    evaluated = int(everything.theta.shape[0]) + sum(
        int(v["evaluated"]) for k, v in stages.items() if k in ("pull", "local", "robust")
    )
    subsets, conflicts = claim_subsets(everything)
    return SearchResult(
        None if theta is None else np.asarray(theta, float),
        None if dist is None else float(dist),
        found_by,
        margins,
        stages,
        subsets,
        conflicts,
        evaluated,
        int(seed),
        budget,
        time.perf_counter() - start,
        chain,
        robust_rec,
    )


def _distinct(theta: np.ndarray, rows: np.ndarray, apart: float = 0.05) -> np.ndarray:
    """``rows`` (in order) keeping only those at least ``apart`` (unit box) from kept ones."""
    kept: list[int] = []
    u = sp.to_unit(theta)
    for i in rows:
        if all(np.linalg.norm(u[i] - u[j]) >= apart for j in kept):
            kept.append(int(i))
    return np.asarray(kept, int)


def robust(ev: sp.Evaluator, theta: np.ndarray, step: float = ROBUST_STEP) -> np.ndarray:
    """``(N,)`` whether every claim still holds with each value of each setting moved by
    ``step`` of its range (one at a time, either way, clipped to the range)."""
    theta = np.atleast_2d(np.asarray(theta, float))
    k = theta.shape[1]
    moves = np.concatenate([np.eye(k), -np.eye(k)]) * step * sp.SPAN
    rows = np.clip(theta[:, None, :] + moves[None], sp.LOW, sp.HIGH).reshape(-1, k)
    b = ev.evaluate(rows)
    m = b.margins
    holds = b.valid & np.all(m[:, :5] > 0, axis=1) & (m[:, 5] >= 0)
    return holds.reshape(theta.shape[0], 2 * k).all(axis=1)


def _concat(batches: list[sp.Batch]) -> sp.Batch:
    return sp.Batch(
        *(np.concatenate([getattr(b, f) for b in batches]) for f in sp.Batch.__dataclass_fields__)
    )


def claim_subsets(batch: sp.Batch) -> tuple[list[dict[str, Any]], list[list[str]]]:
    """The largest claim sets holding together somewhere in ``batch``, and never-joint pairs."""
    m = batch.margins
    holds = np.concatenate([m[:, :5] >= MARGIN, m[:, 5:] >= 0], axis=1) & batch.valid[:, None]
    dist = sp.distance(batch.theta)
    k = len(sp.CLAIMS)
    best: list[dict[str, Any]] = []
    for size in range(k, 0, -1):
        for combo in itertools.combinations(range(k), size):
            rows = np.all(holds[:, list(combo)], axis=1)
            if rows.any():
                best.append(
                    {
                        "claims": [sp.CLAIMS[i] for i in combo],
                        "settings": int(rows.sum()),
                        "nearest": float(dist[rows].min()),
                    }
                )
        if best:
            break
    conflicts = [
        [sp.CLAIMS[i], sp.CLAIMS[j]]
        for i, j in itertools.combinations(range(k), 2)
        if not np.any(holds[:, i] & holds[:, j])
    ]
    return best, conflicts
