r"""Shape buckets: scenes of different sizes padded to a few shapes, so a collection compiles a
handful of kernels instead of one per scene.

The candidate count $K$ and the step count $T$ are rounded up to the next size of the ladder
8, 12, 16, 24, 32, 48, 64, ... (powers of two and their midpoints: at most a third is padding).
Padded candidates repeat the last real one and padded steps repeat the last real state; the
evaluation masks both out. Steps are padded only where every reason is causal (padding after
the last real step leaves the real steps' values unchanged, :func:`_causal_steps`); a scene
with another reason keeps its exact $T$. Everything else about a scene (its road lines, its
road users' count and types, its agents) must match exactly within a bucket and is part of
the bucket's key; names are not, unless a reason picks road users by name.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import numpy as np

from jaxreasons.engine import Scenario

#: The smallest padded size of an axis.
MIN_SIZE = 8
#: Target number of (scene, candidate, step) cells in one padded chunk; bounds the memory
#: of one kernel call (about 12 bytes a cell for the three reasons in float32).
CHUNK_CELLS = 1 << 20
#: The most scenes in one padded chunk.
MAX_CHUNK = 64


def padded_size(size: int) -> int:
    """The next size of the ladder 8, 12, 16, 24, 32, 48, ... that is at least ``size``."""
    if size <= MIN_SIZE:
        return MIN_SIZE
    power = 1 << (size - 1).bit_length()
    half = power // 2 + power // 4
    return half if size <= half else power


def chunk_size(num_candidates: int, num_steps: int) -> int:
    """Scenes per padded chunk of a bucket ``(K, T)``: a power of two, at most
    :data:`MAX_CHUNK`, keeping the chunk near :data:`CHUNK_CELLS` cells."""
    fit = max(1, CHUNK_CELLS // (num_candidates * num_steps))
    return min(MAX_CHUNK, 1 << (fit.bit_length() - 1))


def _strip_names(scenario: Scenario) -> Scenario:
    """The scenario without what only names or locates it: candidate names, the observed
    choice, the re-centring origin, road-user names unless a reason picks road users by
    name, and their types unless one picks them by type. These are static, so they would
    otherwise split buckets."""
    changes: dict = {}
    candidates = scenario.candidates
    if candidates.names:
        changes["candidates"] = dataclasses.replace(candidates, names=())
    selectors = [r.entities for agent in scenario.agents for r in agent.reasons]
    entities = scenario.entities
    # the kernels pick road users by the selectors: by name only for a names selector,
    # by type for a type selector; without either, neither matters
    keys = [] if any(s is not None and s[0] == "names" for s in selectors) else ["names"]
    if all(s is None for s in selectors):
        keys.append("types")
    strip: dict[str, Any] = {key: () for key in keys if getattr(entities, key, ())}
    if strip:
        changes["entities"] = dataclasses.replace(entities, **strip)
    for key, plain in (("observed", None), ("origin", (0.0, 0.0))):
        if getattr(scenario, key, plain) != plain:
            changes[key] = plain
    return dataclasses.replace(scenario, **changes) if changes else scenario


def _axes(path: tuple, leaf: Any, k: int, t: int) -> tuple[bool, bool]:
    """Whether ``leaf`` has a candidate axis (first) and a time axis (last)."""
    names = [getattr(p, "name", None) for p in path]
    shape = np.shape(leaf)
    if names and names[0] == "candidates":
        has_k = len(shape) >= 1 and shape[0] == k
        return has_k, has_k and len(shape) >= 2 and shape[-1] == t
    if names and names[0] == "entities":
        return False, len(shape) >= 2 and shape[-1] == t
    return False, False


class Bucket(NamedTuple):
    """A bucket key: padded sizes, the chunk size, and the exact rest of the structure."""

    num_candidates: int
    num_steps: int
    chunk: int
    treedef: Any
    fixed: tuple


@functools.cache
def _causal_steps() -> tuple:
    """The step functions of the reasons whose value at a step reads that step's state and
    the counters carried from earlier steps only: the paper's three and, of format 2's
    library, ``lane_compliance``, ``time_efficiency``, ``safety_comfort`` (every combine
    rule and distance) and ``road_edge_compliance``. The others read the ego's speed or its
    derivatives (``speed_compliance``, ``headway``, ``comfort``), which the kernels take by
    differences over the neighbouring steps, so padding after the last real step would
    change their last values; ``progress`` is left out too (not shown causal)."""
    from jaxreasons.engine import PAPER_AGENTS
    from jaxreasons.engine._library import (
        COMBINE_RULES,
        DISTANCE_MODES,
        _safety_comfort,
        lane_compliance,
        road_edge_compliance,
        time_efficiency_entities,
    )

    library = [lane_compliance, road_edge_compliance, time_efficiency_entities]
    library += [_safety_comfort(c, m) for c in COMBINE_RULES for m in DISTANCE_MODES]
    paper = [r for agent in PAPER_AGENTS for r in agent.reasons]
    return tuple(r.step for r in paper + library)


def pads_time(scenario: Scenario) -> bool:
    """Whether the steps of ``scenario`` may be padded: every reason is causal."""
    causal = _causal_steps()
    return all(any(r.step is c for c in causal) for a in scenario.agents for r in a.reasons)


def bucket_of(scenario: Scenario) -> tuple[Bucket, Scenario]:
    """The bucket of ``scenario`` and the scenario stripped of its names (what is padded).

    $T$ is padded only where :func:`pads_time`; otherwise scenes share a bucket only with
    scenes of the same step count."""
    bare = _strip_names(scenario)
    k, t = int(bare.candidates.x.shape[0]), bare.num_steps
    kb, tb = padded_size(k), padded_size(t) if pads_time(bare) else t
    flat, treedef = jax.tree_util.tree_flatten_with_path(bare)
    fixed = []
    for path, leaf in flat:
        has_k, has_t = _axes(path, leaf, k, t)
        shape = list(np.shape(leaf))
        if has_k:
            shape[0] = kb
        if has_t:
            shape[-1] = tb
        fixed.append((tuple(shape), np.dtype(leaf.dtype).str))
    return Bucket(kb, tb, chunk_size(kb, tb), treedef, tuple(fixed)), bare


def pad(scenario: Scenario, bucket: Bucket) -> list[np.ndarray]:
    """The leaves of ``scenario`` (names stripped) padded to ``bucket`` (edge values)."""
    k, t = int(scenario.candidates.x.shape[0]), scenario.num_steps
    flat, _ = jax.tree_util.tree_flatten_with_path(scenario)
    out = []
    for path, leaf in flat:
        leaf = np.asarray(leaf)
        has_k, has_t = _axes(path, leaf, k, t)
        widths = [(0, 0)] * leaf.ndim
        if has_k:
            widths[0] = (0, bucket.num_candidates - k)
        if has_t:
            widths[-1] = (0, bucket.num_steps - t)
        out.append(np.pad(leaf, widths, mode="edge") if has_k or has_t else leaf)
    return out


def stack(bucket: Bucket, padded: list[list[np.ndarray]]) -> Scenario:
    """One batched scenario (leading axis: scenes) from padded leaves, filled up to the
    bucket's chunk size with copies of the first scene (their results are dropped), so every
    chunk of a bucket has one shape."""
    rows = padded + [padded[0]] * (bucket.chunk - len(padded))
    leaves = [np.stack(column) for column in zip(*rows, strict=True)]
    return jax.tree_util.tree_unflatten(bucket.treedef, leaves)
