"""Scene collections: a folder of scene files or a JSON-lines file, read one scene at a time.

Each scene keeps its name, its time and its observed choice. A line of a JSON-lines file is
either a scene object itself or an envelope ``{"name": ..., "time": ..., "observed": ...,
"scene": {...}}``. Without an envelope the three come from the scene's own top-level keys
(format 2) or its ``metadata`` (format 1; ``metadata.decision_time`` of a converted planner
log is a time too); the default name is the file's stem, or ``FILE:LINE`` for a line.
Nothing is held beyond the scene being read.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jaxreasons._errors import InputError
from jaxreasons.io._json import parse_json

_ENVELOPE_KEYS = {"name", "time", "observed", "scene"}
JSONL_SUFFIXES = (".jsonl", ".ndjson")
PACKED_SUFFIXES = (".parquet",)


@dataclass(frozen=True)
class SceneRecord:
    """One scene of a collection before it is built into a :class:`jaxreasons.Scenario`.

    - ``index``: position in the collection (0-based); the output tables are in this order.
    - ``name``: unique within the collection; ``source``: the file (and line) it came from.
    - ``time``: the scene's time stamp (s), or ``None``; ``observed``: the chosen candidate
      (name or index), or ``None``.
    - ``data``: the parsed scene object, or ``None`` when ``error`` says why it could not be read.
    """

    index: int
    name: str
    source: str
    time: float | None
    observed: str | int | None
    data: Mapping[str, Any] | None
    error: str | None = None


def parse_scene(text: str, source: str) -> Any:
    """:func:`jaxreasons.io._json.parse_json` of ``text`` (the C decoder's floats, the strict
    reader's errors)."""
    return parse_json(text, source)


def _time(value: Any, source: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{source}: time", "a finite number (s)", repr(value))
    return float(value)


def _observed(value: Any, source: str) -> str | int | None:
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    raise InputError(f"{source}: observed", "a candidate name or index", repr(value))


def _record(index: int, default_name: str, source: str, obj: Any) -> SceneRecord:
    """Split a parsed object into the scene and its name, time and observed choice."""
    if not isinstance(obj, Mapping):
        raise InputError(source, "a JSON object (a scene)", type(obj).__name__)
    if "scene" in obj:
        unknown = set(obj) - _ENVELOPE_KEYS
        if unknown:
            raise InputError(
                f"{source}: {sorted(unknown)[0]}",
                f"one of {', '.join(sorted(_ENVELOPE_KEYS))}",
                "an unknown key",
            )
        scene, outer = obj["scene"], obj
    else:
        scene, outer = obj, {}
    if not isinstance(scene, Mapping):
        raise InputError(f"{source}: scene", "a JSON object", type(scene).__name__)
    found = scene.get("metadata")
    meta: Mapping[str, Any] = found if isinstance(found, Mapping) else {}

    def pick(key: str) -> Any:
        for place in (outer, scene, meta):
            if key in place:
                return place[key]
        return None

    name = pick("name")
    if name is None:
        name = default_name
    if not isinstance(name, str) or not name:
        raise InputError(f"{source}: name", "a non-empty string", repr(name))
    when = pick("time")
    if when is None:  # the per-step scenes of `jaxreasons convert --planner-log`
        when = meta.get("decision_time")
    return SceneRecord(
        index, name, source, _time(when, source), _observed(pick("observed"), source), scene
    )


def _failed(index: int, name: str, source: str, err: Exception) -> SceneRecord:
    return SceneRecord(index, name, source, None, None, None, _message(err))


def _message(err: Exception) -> str:
    if isinstance(err, InputError):
        return str(err)
    return f"{type(err).__name__}: {err}"


class Collection:
    """The scenes of ``path``: a folder of ``*.json`` scene files (sorted by name), a
    JSON-lines file (``.jsonl``/``.ndjson``, one scene per non-empty line) or a packed
    collection (``.parquet``, written by ``jaxreasons batch pack``; see
    :mod:`jaxreasons.batch._columnar`).

    Iterating yields :class:`SceneRecord` one at a time; a scene that cannot be read is
    yielded with its ``error`` set, never raised, so a batch can report it and go on. Scene
    names must be unique: a repeated name is an error record too.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(2, "No such file or directory", str(self.path))
        if self.path.is_dir():
            self.kind = "folder"
        elif self.path.suffix.lower() in JSONL_SUFFIXES:
            self.kind = "jsonl"
        elif self.path.suffix.lower() in PACKED_SUFFIXES:
            self.kind = "packed"
        else:
            raise InputError(
                str(self.path),
                "a folder of scene files, a .jsonl file or a packed .parquet collection",
                f"a {self.path.suffix or 'suffix-less'} file",
            )

    def _files(self) -> list[Path]:
        return sorted(p for p in self.path.iterdir() if p.suffix.lower() == ".json" and p.is_file())

    def __len__(self) -> int:
        """The number of scenes (files, or non-empty lines), counted without parsing."""
        if self.kind == "folder":
            return len(self._files())
        if self.kind == "packed":
            from jaxreasons.batch._columnar import count

            return count(self.path)
        with open(self.path, "rb") as handle:
            return sum(1 for line in handle if line.strip())

    def __iter__(self) -> Iterator[SceneRecord]:
        seen: set[str] = set()
        for record in self._records():
            if record.error is None and record.name in seen:
                record = SceneRecord(
                    record.index,
                    record.name,
                    record.source,
                    None,
                    None,
                    None,
                    f"{record.source}: name: expected a name not used by an "
                    f"earlier scene, got {record.name!r}",
                )
            elif record.error is None:
                seen.add(record.name)
            yield record

    def _records(self) -> Iterator[SceneRecord]:
        if self.kind == "packed":
            from jaxreasons.batch._columnar import records

            yield from records(self.path)
            return
        if self.kind == "folder":
            for index, file in enumerate(self._files()):
                source = str(file)
                try:
                    text = file.read_text(encoding="utf-8")
                    yield _record(index, file.stem, source, parse_scene(text, source))
                except (InputError, OSError, UnicodeDecodeError) as err:
                    yield _failed(index, file.stem, source, err)
            return
        index = 0
        with open(self.path, encoding="utf-8", errors="strict") as handle:
            line_no = 0
            while True:
                try:
                    line = handle.readline()
                except UnicodeDecodeError as err:
                    line_no += 1
                    source = f"{self.path}:{line_no}"
                    yield _failed(index, f"{self.path.stem}:{line_no}", source, err)
                    return
                if not line:
                    return
                line_no += 1
                if not line.strip():
                    continue
                source = f"{self.path}:{line_no}"
                default = f"{self.path.stem}:{line_no}"
                try:
                    yield _record(index, default, source, parse_scene(line, source))
                except InputError as err:
                    yield _failed(index, default, source, err)
                index += 1
