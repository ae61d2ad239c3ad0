r"""Batch evaluation: one jitted kernel per shape bucket, vmapped over the scenes of a chunk.

Per scene it gives what :func:`jaxreasons.evaluate` gives: agent scores $S_i$ ``(K, n)``,
$S_w$, $B$, $S = B\,S_w$ and the selected candidate (lowest index on exact ties), plus the
margin (best minus second-best $S$) and the stability radius of the weights
(:func:`jaxreasons.stability_radius`, on the scene's candidates). Padded candidates never
win and never set a margin; padded steps are left out of $\Phi$. The scores come from
evaluate's own plan (``trajectory_scores`` with the scene's step count), so they equal
evaluate's to rounding: XLA vectorises a chunk of scenes differently from one scene, which
can move the last bit of a per-step value.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons._stored_programs import stored
from jaxreasons.batch import _buckets
from jaxreasons.engine import Scenario, balance
from jaxreasons.engine._aggregate import PHI_NAMES, select, weighted_score
from jaxreasons.engine._kernels import prepare, trajectory_scores
from jaxreasons.weights._ties import decide


@dataclass(frozen=True)
class Settings:
    r"""How every scene of a batch is evaluated (the options of :func:`jaxreasons.evaluate`).

    ``weights``: $\mathbf w$ in agent order for every scene, or ``None`` for each scene's own.
    """

    weights: tuple[float, ...] | None = None
    phi: str = "mean"
    discount: float = 0.95
    balance_variant: str = "formula"
    w_star: tuple[float, ...] | None = None
    radius: bool = True

    def checked(self) -> Settings:
        if self.phi not in PHI_NAMES:
            raise InputError("phi", f"one of {', '.join(PHI_NAMES)}", repr(self.phi))
        check.balance_variant(self.balance_variant)
        discount = check.number(self.discount, "discount", positive=True)
        if discount > 1:
            raise InputError("discount", "a per-step factor in (0, 1]", repr(discount))
        for name in ("weights", "w_star"):
            value = getattr(self, name)
            if value is None:
                continue
            w = check.array(value, name, ndim=1, min_length=2)
            check.simplex_array(w, name, w.shape[0], ndim=(1,))
            if name == "w_star" and np.any(w <= 0):
                raise InputError(name, "every ideal weight > 0", repr(list(value)))
        return self


@dataclass(frozen=True)
class SceneResult:
    r"""One scene's evaluation (host arrays, the scene's own ``K``).

    ``agent_scores`` $S_i$ ``(K, n)``; ``weighted`` $S_w$ ``(K,)``; ``scores`` $S$ ``(K,)``;
    ``balance`` $B$; ``selected`` the index of $T^*$; ``margin`` best minus second-best $S$
    (``inf`` for ``K = 1``); ``radius``/``across`` from :func:`jaxreasons.stability_radius`
    (NaN / ``-1`` when not computed); ``weights`` $\mathbf w$ used; ``tie`` whether the
    selection is a tie under the one decision of weight space (as :attr:`Evaluation.tie`).
    """

    agent_scores: np.ndarray
    weighted: np.ndarray
    scores: np.ndarray
    balance: float
    selected: int
    margin: float
    radius: float
    across: int
    weights: np.ndarray
    tie: bool = False


@functools.partial(jax.jit, static_argnames=("phi", "variant"))
def _chunk_kernel(batch, num_candidates, num_steps, weights, w_star, discount, phi, variant):
    """Scores of a padded chunk: ``(S_i (C, K, n), S_w (C, K), S (C, K), B (C,), selected
    (C,), margin (C,), tie (C,))``."""

    def one(scenario, k, t, w):
        # evaluate's one evaluation plan, with the padded steps left out (same bits)
        anon, selection, overrides = prepare(scenario)
        _, s_i = trajectory_scores(
            anon, selection, overrides, None, phi, discount, None, None, num_steps=t
        )
        w = w.astype(s_i.dtype)
        s_w = weighted_score(s_i, w)
        b = balance(w, w_star, variant)
        scores = b * s_w
        position = jnp.arange(scores.shape[0], dtype=k.dtype)
        real = position < k
        # evaluate's selection (first index of the best, NaN never chosen) on the real rows
        selected = select(jnp.where(real, scores, -jnp.inf)).astype(k.dtype)
        ranked = jnp.where(real & ~jnp.isnan(scores), scores, -jnp.inf)
        best = ranked[selected]
        second = jnp.max(jnp.where(position == selected, -jnp.inf, ranked))
        margin = jnp.where(k > 1, best - second, jnp.inf)
        tie = decide(s_i, w, candidates=real) < 0  # the one decision (docs/sensitivity.md)
        return s_i, s_w, scores, b, selected, margin, tie

    args = (batch, num_candidates, num_steps, weights)
    if batch.road.window == 0:  # no bucketed road search (static): all scenes at once
        return jax.vmap(one)(*args)
    # one scene after another, each vectorised over its candidates: under vmap the road
    # search's conditionals would run both branches, the exhaustive search for every point
    return jax.lax.map(lambda a: one(*a), args)


def _scene_weights(scenario: Scenario, settings: Settings) -> np.ndarray:
    if settings.weights is None:
        return np.asarray(scenario.weights)
    return check.simplex_weights(list(settings.weights), scenario.agent_names, "weights")


def _w_star(settings: Settings, agents: tuple, dtype) -> Any:
    if settings.w_star is None:
        return None
    names = tuple(a.name for a in agents)
    w_star = check.simplex_weights(list(settings.w_star), names, "w_star")
    if np.any(w_star <= 0):
        raise InputError("w_star", "every ideal weight > 0", "a zero weight")
    return jnp.asarray(w_star, dtype)


def winnable_rows(agent_scores: np.ndarray) -> np.ndarray:
    """Indices (ascending) of the candidates that can win somewhere on the simplex: only
    their rows shape any winner region (:func:`jaxreasons.weights.prune`)."""
    from jaxreasons.weights._hull import prune

    kept, _ = prune(np.asarray(agent_scores, np.float64))
    return np.sort(np.asarray(kept, np.int64))


def _radius(s_i: np.ndarray, w: np.ndarray) -> tuple[float, int]:
    """Stability radius of ``w`` and the candidate across the boundary (no hull pass first: the
    radius bounds rule out the rows that cannot be nearest)."""
    from jaxreasons.weights import stability_radius

    result = stability_radius(s_i, w)
    return float(result.radius), int(result.across)


_chunk_program = stored(_chunk_kernel, ("phi", "variant"))


def evaluate_bucket(
    bucket: _buckets.Bucket, scenarios: Sequence[Scenario], settings: Settings
) -> list[SceneResult]:
    """Evaluate scenes of one bucket (at most ``bucket.chunk``; names already stripped)."""
    first = scenarios[0]
    dtype = first.candidates.x.dtype
    leaves = [_buckets.pad(s, bucket) for s in scenarios]
    batch = _buckets.stack(bucket, leaves)
    count = len(scenarios)
    fill = bucket.chunk - count
    ks = np.array([s.candidates.x.shape[0] for s in scenarios] + [1] * fill, np.int32)
    ts = np.array([s.num_steps for s in scenarios] + [1] * fill, np.int32)
    ws = np.stack([_scene_weights(s, settings) for s in scenarios])
    ws = np.concatenate([ws, np.repeat(ws[:1], fill, axis=0)])
    out = _chunk_program(
        batch,
        jnp.asarray(ks),
        jnp.asarray(ts),
        jnp.asarray(ws, dtype),
        _w_star(settings, first.agents, dtype),
        jnp.asarray(settings.discount, dtype),
        settings.phi,
        settings.balance_variant,
    )
    s_i, s_w, scores, b, selected, margin, tie = (np.asarray(x) for x in out)
    results = []
    for j in range(count):
        k = int(ks[j])
        w = ws[j].astype(np.float64)
        if settings.radius:
            radius, across = _radius(s_i[j, :k].astype(np.float64), w)
        else:
            radius, across = float("nan"), -1
        results.append(
            SceneResult(
                s_i[j, :k],
                s_w[j, :k],
                scores[j, :k],
                float(b[j]),
                int(selected[j]),
                float(margin[j]),
                radius,
                across,
                ws[j].astype(np.asarray(s_i).dtype),
                bool(tie[j]),
            )
        )
    return results


def evaluate_scenarios(
    scenarios: Iterable[Scenario], settings: Settings | None = None
) -> list[SceneResult]:
    """Evaluate in-memory scenes, bucketed and chunked; results in input order."""
    settings = (settings or Settings()).checked()
    scenes = list(scenarios)
    groups: dict[_buckets.Bucket, list[tuple[int, Scenario]]] = {}
    for i, scenario in enumerate(scenes):
        bucket, bare = _buckets.bucket_of(scenario)
        groups.setdefault(bucket, []).append((i, bare))
    results: list[SceneResult | None] = [None] * len(scenes)
    for bucket, members in groups.items():
        for start in range(0, len(members), bucket.chunk):
            part = members[start : start + bucket.chunk]
            for (i, _), result in zip(
                part, evaluate_bucket(bucket, [s for _, s in part], settings), strict=True
            ):
                results[i] = result
    return [r for r in results if r is not None]
