"""The work of one block of scenes, run in-process or on a Dask worker.

A block is a list of :class:`SceneRecord` (parsed JSON, not yet scenarios). Its task builds
the scenarios, groups them by shape bucket, evaluates each bucket chunk by chunk and returns
plain rows and the scenes that failed, so nothing here depends on where it runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.batch import _buckets
from jaxreasons.batch._build import build
from jaxreasons.batch._collection import SceneRecord, _message
from jaxreasons.batch._evaluate import (
    SceneResult,
    Settings,
    _scene_weights,
    evaluate_bucket,
    winnable_rows,
)


@dataclass
class BlockResult:
    """What a task returns: ``rows`` (one dict per scene, collection order), ``failed``
    (``(index, name, message)``), ``unobserved`` (names of scenes without a choice; inverse)."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    failed: list[tuple[int, str, str]] = field(default_factory=list)
    unobserved: list[str] = field(default_factory=list)


def _use_dtype(dtype: str) -> Any:
    """The JAX dtype, turning on 64-bit mode in this process where float64 is asked for
    (a Dask worker starts with JAX's default of 32 bits)."""
    import jax

    if dtype == "float64" and not jax.config.read("jax_enable_x64"):
        jax.config.update("jax_enable_x64", True)
    return np.dtype(dtype)


def _observed_index(observed: Any, names: tuple[str, ...], source: str) -> int | None:
    if observed is None:
        return None
    if isinstance(observed, int):
        if 0 <= observed < len(names):
            return observed
        raise InputError(
            f"{source}: observed", f"a candidate index in 0..{len(names) - 1}", str(observed)
        )
    if observed in names:
        return names.index(observed)
    raise InputError(
        f"{source}: observed", f"one of the candidates {', '.join(names)}", repr(observed)
    )


def _build(records: list[SceneRecord], dtype: Any, settings: Settings, result: BlockResult):
    """``[(record, scenario, observed index)]`` of the readable scenes, grouped by bucket."""
    groups: dict[_buckets.Bucket, list[tuple[SceneRecord, Any, Any, int | None]]] = {}
    for record in records:
        if record.error is not None:
            result.failed.append((record.index, record.name, record.error))
            continue
        try:
            scenario = build(record.data, record.source, dtype)
            observed = record.observed
            if observed is None:
                observed = getattr(scenario, "observed", None)
            index = _observed_index(observed, tuple(scenario.candidate_names), record.source)
            _scene_weights(scenario, settings)
            if settings.w_star is not None and len(settings.w_star) != len(scenario.agents):
                raise InputError(
                    "w_star",
                    f"{len(scenario.agents)} ideal weights in agent order",
                    f"{len(settings.w_star)}",
                )
            bucket, bare = _buckets.bucket_of(scenario)
        except (InputError, ValueError, TypeError) as err:
            result.failed.append((record.index, record.name, _message(err)))
            continue
        groups.setdefault(bucket, []).append((record, scenario, bare, index))
    return groups


def _evaluated(records, dtype, settings, result):
    """Yield ``(record, scenario, observed index, SceneResult)`` of every scene that
    evaluates to finite scores; the others go to ``result.failed``."""
    for bucket, members in _build(records, dtype, settings, result).items():
        for start in range(0, len(members), bucket.chunk):
            part = members[start : start + bucket.chunk]
            outcomes = evaluate_bucket(bucket, [bare for _, _, bare, _ in part], settings)
            for (record, scenario, _, index), outcome in zip(part, outcomes, strict=True):
                if not np.all(np.isfinite(outcome.agent_scores)):
                    result.failed.append(
                        (
                            record.index,
                            record.name,
                            f"{record.source}: agent scores: expected finite "
                            "values, got NaN or infinite values",
                        )
                    )
                    continue
                yield record, scenario, index, outcome


def _row(record: SceneRecord, scenario, index: int | None, r: SceneResult) -> dict[str, Any]:
    names = tuple(scenario.candidate_names)
    return {
        "index": record.index,
        "scene": record.name,
        "source": record.source,
        "time": record.time,
        "num_candidates": len(names),
        "num_steps": scenario.num_steps,
        "agent_names": list(scenario.agent_names),
        "candidate_names": list(names),
        "weights": r.weights.astype(np.float64).tolist(),
        "agent_scores": r.agent_scores.astype(np.float64).tolist(),
        "weighted": r.weighted.astype(np.float64).tolist(),
        "scores": r.scores.astype(np.float64).tolist(),
        "balance": r.balance,
        "selected": r.selected,
        "selected_name": names[r.selected],
        "margin": r.margin,
        "tie": r.tie,
        "stability_radius": None if np.isnan(r.radius) else r.radius,
        "across": names[r.across] if r.across >= 0 else None,
        "observed": None if index is None else names[index],
        "observed_index": index,
        "observed_selected": None if index is None else bool(index == r.selected),
    }


def evaluate_block(records: list[SceneRecord], settings: Settings, dtype: str) -> BlockResult:
    """Rows of ``jaxreasons batch evaluate`` for one block (sorted by collection index)."""
    result = BlockResult()
    for record, scenario, index, outcome in _evaluated(
        records, _use_dtype(dtype), settings, result
    ):
        result.rows.append(_row(record, scenario, index, outcome))
    result.rows.sort(key=lambda row: row["index"])
    result.failed.sort()
    return result


def reduce_block(records: list[SceneRecord], settings: Settings, dtype: str) -> BlockResult:
    r"""The map step of the pooled inverse: each observed scene reduced to the candidates
    that can win (:func:`jaxreasons.weights.prune`) plus the observed one.

    The rows ``(S_o - S_b)\cdot\mathbf w \ge 0`` of the dropped candidates are implied by
    the kept ones (the upper envelope of the rows is that of the winnable rows), so the
    scene's consistent region is unchanged.
    """
    import dataclasses

    result = BlockResult()
    settings = dataclasses.replace(settings, radius=False)
    for record, scenario, index, outcome in _evaluated(
        records, _use_dtype(dtype), settings, result
    ):
        if index is None:
            result.unobserved.append(record.name)
            continue
        scores = outcome.agent_scores.astype(np.float64)
        kept = np.union1d(winnable_rows(scores), [index]).astype(np.int64)
        names = tuple(scenario.candidate_names)
        result.rows.append(
            {
                "index": record.index,
                "scene": record.name,
                "source": record.source,
                "time": record.time,
                "num_candidates": len(names),
                "agent_names": list(scenario.agent_names),
                "kept_names": [names[k] for k in kept],
                "kept_scores": scores[kept].tolist(),
                "observed": names[index],
                "observed_kept": int(np.searchsorted(kept, index)),
            }
        )
    result.rows.sort(key=lambda row: row["index"])
    result.failed.sort()
    return result
