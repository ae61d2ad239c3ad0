"""Packed scene collections: many scenes in one Parquet file, the candidates as columns.

One row per scene. The candidates' trajectories, the bulk of a planner step, are columns:
``candidate_names`` and, for each of ``x``, ``y``, ``heading``, ``v``, ``a``, all ``K x T``
values of the scene in one float64 list (candidate-major), with ``num_steps`` ``T``. The
rest of the scene (road, road users, agents, settings) is its format-2 (or format-1) JSON
object without the candidates, in the ``scene`` column; a scene whose candidates are not
ordinary (not every trajectory the same keys, lists of numbers of one length; or candidate
metadata, or an integer among the values, which the JSON text gives back as an integer) is
kept whole in ``scene``, with null array columns. ``name``, ``time`` and
``observed`` are the scene's (see :class:`jaxreasons.batch.Collection`).

Reading a row gives the scene object back with its candidates as a
:class:`CandidateColumns` mapping: it reads as the ``{name: {"x": [...], ...}}`` object it
was packed from (the round trip is exact: the same names, keys and float64 values), and
the scene builder takes its ``(K, T)`` arrays as they are, without Python lists.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.batch._parquet import pyarrow
from jaxreasons.engine._columns import CandidateColumns
from jaxreasons.io import _atomic
from jaxreasons.io._json import parse_json

#: Schema metadata key marking a packed scene collection (and its layout version).
META_KEY = b"jaxreasons.scenes"
LAYOUT = 1
ARRAY_KEYS = ("x", "y", "heading", "v", "a")
#: Scenes per row group (the unit read at a time).
ROWS_PER_GROUP = 64
WINDOW = "search_window"
"""The column of the road search's window, sized when packing; absent in older files."""


def arrays_of(candidates: Any) -> dict[str, np.ndarray] | None:
    """The ``(K, T)`` arrays of packed candidates, or ``None`` for any other mapping."""
    return candidates.arrays if isinstance(candidates, CandidateColumns) else None


def _columns(candidates: Any) -> tuple[tuple[str, ...], dict[str, np.ndarray]] | None:
    """Names and ``(K, T)`` arrays of ordinary candidates (see the module), else ``None``."""
    if isinstance(candidates, CandidateColumns):
        return candidates.names, candidates.arrays
    if not isinstance(candidates, Mapping) or not candidates:
        return None
    trajectories = list(candidates.values())
    if not all(type(t) is dict for t in trajectories):
        return None
    keys = {frozenset(t) for t in trajectories}
    key = next(iter(keys))
    if len(keys) != 1 or not {"x", "y"} <= key <= set(ARRAY_KEYS):
        return None
    arrays = {}
    for name in ARRAY_KEYS:
        if name not in key:
            continue
        rows = [t[name] for t in trajectories]
        if not all(type(r) is list for r in rows) or len({len(r) for r in rows}) != 1:
            return None
        if not rows[0] or not all(type(v) is float for r in rows for v in r):
            return None  # an integer (written back as one) keeps the scene whole
        arrays[name] = np.array(rows, np.float64)
    return tuple(str(n) for n in candidates), arrays


def schema():
    pa, _ = pyarrow()
    floats = pa.list_(pa.float64())
    return pa.schema(
        [
            ("name", pa.string()),
            ("time", pa.float64()),
            ("observed", pa.string()),
            ("observed_index", pa.int64()),
            ("scene", pa.string()),
            ("candidate_names", pa.list_(pa.string())),
            ("num_steps", pa.int32()),
            *[(key, floats) for key in ARRAY_KEYS],
            (WINDOW, pa.int32()),
        ],
        metadata={META_KEY: json.dumps({"layout": LAYOUT}).encode()},
    )


def _row(record) -> dict[str, Any]:
    scene = dict(record.data)
    observed = record.observed
    row: dict[str, Any] = {
        "name": record.name,
        "time": record.time,
        "observed": observed if isinstance(observed, str) else None,
        "observed_index": observed if isinstance(observed, int) else None,
        "candidate_names": None,
        "num_steps": None,
        **dict.fromkeys(ARRAY_KEYS),
        WINDOW: None,
    }
    found = _columns(scene.get("candidates"))
    if found is not None:
        names, arrays = found
        row[WINDOW] = _sized_window({**scene, "candidates": CandidateColumns(names, arrays)})
        scene["candidates"] = {}
        row["candidate_names"] = list(names)
        row["num_steps"] = int(next(iter(arrays.values())).shape[1])
        for key, values in arrays.items():
            row[key] = values.reshape(-1)
    elif isinstance(scene.get("candidates"), CandidateColumns):
        scene["candidates"] = scene["candidates"].to_json()
    row["scene"] = json.dumps(scene, allow_nan=False, separators=(",", ":"))
    return row


def _sized_window(data: dict[str, Any]) -> int | None:
    """The search window the batch's builder gives the scene, or ``None`` where it refuses
    the scene (the batch names why when it reads it)."""
    from jaxreasons.batch._build import build

    try:
        return build(data, "", np.float64).road.window
    except Exception:  # noqa: BLE001 - the batch names what is wrong when it reads the scene
        return None


def _table(rows: list[dict[str, Any]]):
    pa, _ = pyarrow()
    sch = schema()
    columns = {}
    for field in sch:
        values = [row[field.name] for row in rows]
        if field.name in ARRAY_KEYS:
            columns[field.name] = _float_lists(values)
        else:
            columns[field.name] = pa.array(values, type=field.type)
    return pa.table(columns, schema=sch)


def _float_lists(values: list[np.ndarray | None]):
    """A list<float64> array from flat NumPy rows (``None``: a null row) without lists."""
    pa, _ = pyarrow()
    sizes = np.array([0 if v is None else v.size for v in values], np.int32)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int32)
    flat = [v for v in values if v is not None]
    data = np.concatenate(flat) if flat else np.zeros(0)
    mask = np.array([v is None for v in values])
    return pa.ListArray.from_arrays(
        pa.array(offsets), pa.array(data, pa.float64()), mask=pa.array(mask)
    )


def pack(records: Iterable[Any], out: str | os.PathLike, rows_per_group: int = ROWS_PER_GROUP):
    """Write the scenes of ``records`` (:class:`SceneRecord` s, e.g. a
    :class:`jaxreasons.batch.Collection`) into the packed collection ``out``, atomically.

    A record that could not be read stops the packing with its error (one line naming the
    scene and the field). Returns the number of scenes written."""
    _, pq = pyarrow()
    count = 0
    seen: set[str] = set()

    def write(tmp: Path) -> None:
        nonlocal count
        with pq.ParquetWriter(tmp, schema()) as writer:
            block: list[dict[str, Any]] = []
            for record in records:
                if record.error is not None:
                    raise InputError(f"scene {record.name}", "a readable scene", record.error)
                if record.name in seen:
                    raise InputError(
                        f"{record.source}: name",
                        "a name not used by an earlier scene",
                        repr(record.name),
                    )
                seen.add(record.name)
                block.append(_row(record))
                if len(block) == rows_per_group:
                    writer.write_table(_table(block))
                    count += len(block)
                    block = []
            if block:
                writer.write_table(_table(block))
                count += len(block)

    _atomic.write_with(Path(out), write)
    return count


def is_packed(path: Path) -> bool:
    """Whether ``path`` is a packed scene collection (by its schema's metadata)."""
    _, pq = pyarrow()
    try:
        meta = pq.read_schema(path).metadata or {}
    except Exception:  # noqa: BLE001 - not a Parquet file at all
        return False
    return META_KEY in meta


def _check_schema(path: Path, file) -> None:
    found = file.schema_arrow
    meta = found.metadata or {}
    if META_KEY not in meta:
        raise InputError(
            str(path),
            "a packed scene collection (jaxreasons batch pack)",
            "a Parquet file without its metadata",
        )
    layout = json.loads(meta[META_KEY].decode()).get("layout")
    if layout != LAYOUT:
        raise InputError(str(path), f"scene collection layout {LAYOUT}", f"layout {layout!r}")
    expected = schema()
    for field in expected:
        index = found.get_field_index(field.name)
        if index < 0 and field.name == WINDOW:
            continue  # packed before the column existed: sized when built
        if index < 0 or found.field(index).type != field.type:
            what = "nothing" if index < 0 else str(found.field(index).type)
            raise InputError(f"{path}: column {field.name}", str(field.type), what)


def count(path: str | os.PathLike) -> int:
    _, pq = pyarrow()
    return pq.ParquetFile(path).metadata.num_rows


def _flat(column) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(offsets, values, null mask)`` of a list<float64> chunked column, as NumPy."""
    array = column.combine_chunks()
    offsets = array.offsets.to_numpy(zero_copy_only=False)
    values = array.values.to_numpy(zero_copy_only=False)
    nulls = array.is_null().to_numpy(zero_copy_only=False)
    return offsets, values, nulls


def records(path: str | os.PathLike, start: int = 0) -> Iterator[Any]:
    """The :class:`SceneRecord` s of the packed collection ``path``, one row group at a time;
    a row that cannot be read is a record with its ``error`` set (named by scene and field)."""
    from jaxreasons.batch._collection import SceneRecord, _message

    _, pq = pyarrow()
    path = Path(path)
    file = pq.ParquetFile(path)
    _check_schema(path, file)
    index = start
    for group in range(file.num_row_groups):
        table = file.read_row_group(group)
        plain = {
            name: table.column(name).to_pylist()
            for name in ("name", "time", "observed", "observed_index", "scene", "num_steps")
        }
        names = table.column("candidate_names").to_pylist()
        flats = {key: _flat(table.column(key)) for key in ARRAY_KEYS}
        has_window = WINDOW in table.column_names
        windows = table.column(WINDOW).to_pylist() if has_window else [None] * table.num_rows
        for j in range(table.num_rows):
            name = plain["name"][j]
            label = name if isinstance(name, str) and name else f"row {index}"
            source = f"{path}[{label}]"
            try:
                if not isinstance(name, str) or not name:
                    raise InputError(f"{source}: name", "a non-empty string", repr(name))
                data = _scene(plain, names, flats, j, source, windows[j])
                observed = plain["observed"][j]
                if observed is None:
                    observed = plain["observed_index"][j]
                time = plain["time"][j]
                if time is not None and not np.isfinite(time):
                    raise InputError(f"{source}: time", "a finite number (s)", repr(time))
                yield SceneRecord(index, name, source, time, observed, data)
            except InputError as err:
                yield SceneRecord(index, label, source, None, None, None, _message(err))
            index += 1


def _scene(plain, names, flats, j: int, source: str, window: int | None) -> dict[str, Any]:
    text = plain["scene"][j]
    if not isinstance(text, str):
        raise InputError(f"{source}: scene", "the scene's JSON object", "nothing")
    scene = parse_json(text, f"{source}: scene")
    if not isinstance(scene, dict):
        raise InputError(f"{source}: scene", "a JSON object", type(scene).__name__)
    cand_names = names[j]
    present = {key: not flats[key][2][j] for key in ARRAY_KEYS}
    if cand_names is None:
        if any(present.values()):
            raise InputError(
                f"{source}: candidate_names", "the names of the packed candidates", "nothing"
            )
        return scene
    if scene.get("candidates", {}) != {}:
        raise InputError(
            f"{source}: scene.candidates", "{} (the candidates are in the columns)", "candidates"
        )
    steps = plain["num_steps"][j]
    k = len(cand_names)
    if k == 0 or len(set(cand_names)) != k or not all(isinstance(n, str) for n in cand_names):
        raise InputError(f"{source}: candidate_names", "distinct names, at least one", repr(k))
    if not isinstance(steps, int) or steps < 1:
        raise InputError(f"{source}: num_steps", "an integer >= 1", repr(steps))
    for key in ("x", "y"):
        if not present[key]:
            raise InputError(f"{source}: candidates.{key}", f"{k} x {steps} values", "null")
    arrays = {}
    for key in ARRAY_KEYS:
        if not present[key]:
            continue
        offsets, values, _ = flats[key]
        size = int(offsets[j + 1] - offsets[j])
        if size != k * steps:
            raise InputError(
                f"{source}: candidates.{key}", f"{k} x {steps} = {k * steps} values", str(size)
            )
        arrays[key] = values[offsets[j] : offsets[j + 1]].reshape(k, steps)
    if window is not None and window < 0:
        raise InputError(f"{source}: {WINDOW}", "an integer >= 0 (or null)", str(window))
    scene["candidates"] = CandidateColumns(tuple(cand_names), arrays, window)
    return scene


def pack_collection(
    scenes: str | os.PathLike, out: str | os.PathLike, rows_per_group: int = ROWS_PER_GROUP
) -> int:
    """Pack the collection ``scenes`` (a folder of scene files, a JSON-lines file, or a
    packed collection) into ``out`` (``.parquet``); returns the number of scenes."""
    from jaxreasons.batch._collection import Collection

    out = Path(out)
    if out.suffix.lower() != ".parquet":
        raise InputError("--out", "a .parquet file", repr(str(out)))
    _atomic.check_output_file(out, "--out")
    _atomic.check_not_input([out], [Path(scenes)])
    return pack(Collection(scenes), out, rows_per_group)
