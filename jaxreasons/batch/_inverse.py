r"""The pooled inverse of a collection, as map-reduce.

Map (per block, on any worker): each scene with an observed choice is evaluated and reduced
to its hull constraints, the rows $(S_o - S_b)\cdot\mathbf w \ge 0$ of the candidates $b$
that can win somewhere (:func:`jaxreasons.weights.prune`); the others are implied. Reduce
(here): the reduced scenes, in collection order, go to :func:`jaxreasons.inverse.consistent_region`,
:func:`~jaxreasons.inverse.minimal_shift` and :func:`~jaxreasons.inverse.most_balanced` as one
multi-scene query, whose diagnosis names the scenes that conflict. The map output does not
depend on where a block ran, and the reducer sorts it, so one process or many give the same
answer.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.batch._collection import Collection
from jaxreasons.batch._driver import (
    DEFAULT_BLOCK,
    BatchSummary,
    check_block_size,
    dtype_name,
    options,
    run_to_parts,
)
from jaxreasons.batch._evaluate import Settings
from jaxreasons.batch._parquet import Parts, pyarrow
from jaxreasons.batch._tasks import reduce_block
from jaxreasons.io import _atomic


def constraints_schema():
    """The columns of ``DIR/constraints.parquet``: each scene's hull constraints."""
    pa, _ = pyarrow()
    return pa.schema(
        [
            ("index", pa.int64()),
            ("scene", pa.string()),
            ("source", pa.string()),
            ("time", pa.float64()),
            ("num_candidates", pa.int32()),
            ("agent_names", pa.list_(pa.string())),
            ("kept_names", pa.list_(pa.string())),
            ("kept_scores", pa.list_(pa.list_(pa.float64()))),
            ("observed", pa.string()),
            ("observed_kept", pa.int32()),
        ]
    )


@dataclass(frozen=True)
class PooledInverse:
    """The answer of :func:`inverse_collection`.

    - ``region``, ``minimal_shift``, ``most_balanced``: the
      :class:`jaxreasons.inverse.ConsistentRegion` and the two
      :class:`jaxreasons.inverse.PointAnswer` of all observed choices together.
    - ``scenes``: the names of the pooled scenes (collection order); ``conflicts``: a minimal
      set of them that no weight explains together (empty when consistent); ``violated``:
      the scenes the least-violating weight does not explain.
    - ``constraints``: the number of hull constraints pooled (of ``candidates`` rows in all).
    - ``summary``: the run's :class:`jaxreasons.batch.BatchSummary`; ``unobserved``: scenes
      without an observed choice (not pooled).
    """

    region: Any
    minimal_shift: Any
    most_balanced: Any
    scenes: tuple[str, ...]
    conflicts: tuple[str, ...]
    violated: tuple[str, ...]
    constraints: int
    candidates: int
    summary: BatchSummary
    unobserved: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        s = self.summary
        return {
            "scenes": len(self.scenes),
            "consistent": bool(self.region.consistent),
            "conflicts": list(self.conflicts),
            "violated": list(self.violated),
            "hull_constraints": self.constraints,
            "candidate_rows": self.candidates,
            "region": self.region.to_dict(),
            "minimal_shift": self.minimal_shift.to_dict(),
            "most_balanced": self.most_balanced.to_dict(),
            "collection": {
                "total": s.total,
                "pooled": len(self.scenes),
                "unobserved": list(self.unobserved),
                "failed": [{"scene": n, "error": m} for n, m in s.failed],
            },
        }


def pool(
    rows: list[dict[str, Any]],
    *,
    balance_variant: str = "formula",
    w_star: Any = None,
    reference: Any = None,
    dtype: Any = None,
    search: Mapping[str, Any] | None = None,
    points: bool = True,
) -> tuple:
    """The reduce step on reduced scenes (rows of ``constraints.parquet``, any order):
    ``(region, minimal_shift, most_balanced, scene names)``.

    ``search``: keyword arguments for the searches of :func:`jaxreasons.inverse.consistent_region`
    (``num_starts``, ``lattice``, ``steps``, ``resolution``, ``num_samples``, ``seed``); those
    the point queries also take (``num_starts``, ``steps``, ``seed``) go to them too.
    ``points=False`` leaves out the two point queries (``None`` in their places)."""
    from jaxreasons import inverse

    if not rows:
        raise InputError(
            "scenes",
            "at least one scene with an observed choice",
            "none (give 'observed' per scene; see docs/batch.md)",
        )
    rows = sorted(rows, key=lambda r: r["index"])
    agents = tuple(rows[0]["agent_names"])
    for r in rows:
        if tuple(r["agent_names"]) != agents:
            raise InputError(
                f"scene {r['scene']}",
                f"the agents {', '.join(agents)} of the first scene",
                ", ".join(r["agent_names"]),
            )
    scenes = [
        inverse.Scene(
            np.asarray(r["kept_scores"], np.float64),
            int(r["observed_kept"]),
            tuple(r["kept_names"]),
            r["scene"],
        )
        for r in rows
    ]
    scene_names = [r["scene"] for r in rows]
    common = {
        "scenes": scenes,
        "agent_names": agents,
        "balance_variant": balance_variant,
        "w_star": w_star,
        "dtype": dtype,
    }
    search = dict(search or {})
    point = {k: v for k, v in search.items() if k in ("num_starts", "steps", "seed")}
    region = inverse.consistent_region(**common, **search)
    if not points:
        return region, None, None, tuple(scene_names)
    shift = inverse.minimal_shift(reference=reference, **common, **point)
    balanced = inverse.most_balanced(reference=reference, **common, **point)
    return region, shift, balanced, tuple(scene_names)


def _scene_names(labels, region, scenes: tuple[str, ...]) -> tuple[str, ...]:
    """Observation labels of the inverse (one per scene, then priors) back to scene names."""
    position = {label: i for i, label in enumerate(region.observations)}
    out = []
    for label in labels:
        i = position.get(label)
        out.append(scenes[i] if i is not None and i < len(scenes) else label)
    return tuple(out)


def inverse_collection(
    scenes: str | os.PathLike,
    out: str | os.PathLike,
    *,
    settings: Settings | None = None,
    reference: Any = None,
    dtype: Any = None,
    strict: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    block_size: int = DEFAULT_BLOCK,
    on_error: Callable[[str, str], None] | None = None,
    progress: Callable[[int, int | None], None] | None = None,
    search: Mapping[str, Any] | None = None,
) -> PooledInverse:
    """The pooled consistent region of every observed choice in the collection ``scenes``.

    Writes into the folder ``out``: ``constraints.parquet`` (each scene's hull constraints,
    the map output; resumable like :func:`jaxreasons.batch.evaluate_collection`) and
    ``inverse.json`` (:meth:`PooledInverse.to_dict`). ``settings`` give $\\Phi$, the balance
    variant and $\\mathbf w^*$ (its ``weights`` are not used); ``reference`` is the point of
    the minimal shift (default equal weights). Other arguments as for
    :func:`jaxreasons.batch.evaluate_collection`; ``search`` as for :func:`pool`.
    """
    import time

    start = time.perf_counter()
    settings = (settings or Settings()).checked()
    dtype = dtype_name(dtype)
    size = check_block_size(block_size)
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError(str(folder), "a folder for the inverse results", "a file")
    collection = Collection(scenes)
    opts = options(settings, dtype)
    opts.pop("weights")
    opts["stability_radius"] = False
    parts = Parts(folder / "constraints.parquet", opts)
    unobserved: list[str] = []
    summary = run_to_parts(
        reduce_block,
        collection,
        parts,
        constraints_schema(),
        settings,
        dtype,
        block_size=size,
        workers=workers,
        scheduler=scheduler,
        strict=strict,
        on_error=on_error,
        progress=progress,
        on_block=lambda result: unobserved.extend(result.unobserved),
    )
    _, pq = pyarrow()
    rows = pq.read_table(parts.out).to_pylist()
    summary.rows = len(rows)
    summary.seconds = time.perf_counter() - start
    region, shift, balanced, names = pool(
        rows,
        balance_variant=settings.balance_variant,
        w_star=None if settings.w_star is None else np.asarray(settings.w_star),
        reference=reference,
        dtype=dtype,
        search=search,
    )
    conflicts: tuple[str, ...] = ()
    violated: tuple[str, ...] = ()
    if region.inconsistency is not None:
        conflicts = _scene_names(region.inconsistency.conflicts, region, names)
        violated = _scene_names(region.inconsistency.violated, region, names)
    result = PooledInverse(
        region,
        shift,
        balanced,
        names,
        conflicts,
        violated,
        constraints=int(sum(len(r["kept_names"]) - 1 for r in rows)),
        candidates=int(sum(r["num_candidates"] - 1 for r in rows)),
        summary=summary,
        unobserved=tuple(unobserved),
    )
    _atomic.write_json(folder / "inverse.json", result.to_dict(), indent=1)
    return result
