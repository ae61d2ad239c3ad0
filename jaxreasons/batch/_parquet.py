"""The Parquet results of a batch: one row per scene, parts per block, one atomic merge.

A run writes each finished block of scenes as a part file in ``OUT.parts/`` (atomically), so
a killed run keeps what it finished; the rerun skips the scenes already in a part (or in
``OUT``) and the final merge writes ``OUT`` atomically in collection order, then removes the
parts. The options a table was made with are stored in its schema metadata; a rerun with
other options is refused rather than mixed in.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from jaxreasons._errors import InputError
from jaxreasons.io import _atomic
from jaxreasons.io._json import dumps_json

META_KEY = b"jaxreasons.batch"
_PART = re.compile(r"^part-(\d{9})-(\d{9})\.parquet$")


def pyarrow():
    """``(pyarrow, pyarrow.parquet)``, or an :class:`InputError` naming the package."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise InputError(
            "pyarrow",
            "the pyarrow package for Parquet tables (pip install pyarrow)",
            "not installed",
        ) from None
    return pa, pq


def evaluate_schema():
    """The columns of ``jaxreasons batch evaluate`` (see docs/batch.md)."""
    pa, _ = pyarrow()
    floats = pa.list_(pa.float64())
    return pa.schema(
        [
            ("index", pa.int64()),
            ("scene", pa.string()),
            ("source", pa.string()),
            ("time", pa.float64()),
            ("num_candidates", pa.int32()),
            ("num_steps", pa.int32()),
            ("agent_names", pa.list_(pa.string())),
            ("candidate_names", pa.list_(pa.string())),
            ("weights", floats),
            ("agent_scores", pa.list_(floats)),
            ("weighted", floats),
            ("scores", floats),
            ("balance", pa.float64()),
            ("selected", pa.int32()),
            ("selected_name", pa.string()),
            ("margin", pa.float64()),
            ("tie", pa.bool_()),
            ("stability_radius", pa.float64()),
            ("across", pa.string()),
            ("observed", pa.string()),
            ("observed_index", pa.int32()),
            ("observed_selected", pa.bool_()),
        ]
    )


def table(rows: list[dict[str, Any]], schema, options: Mapping[str, Any]):
    """A pyarrow table of ``rows`` (dicts keyed by column) with ``options`` as metadata."""
    pa, _ = pyarrow()
    columns = {name: [row[name] for row in rows] for name in schema.names}
    meta = {META_KEY: dumps_json(dict(options), indent=None, sort_keys=True).encode()}
    return pa.table(columns, schema=schema.with_metadata(meta))


def _options_of(schema) -> dict | None:
    meta = schema.metadata or {}
    if META_KEY not in meta:
        return None
    return json.loads(meta[META_KEY].decode())


class Parts:
    """The part files of output ``out`` and the resume bookkeeping around them."""

    def __init__(self, out: str | os.PathLike, options: Mapping[str, Any]):
        self.out = Path(out)
        self.dir = self.out.with_name(self.out.name + ".parts")
        self.options = json.loads(dumps_json(dict(options), indent=None, sort_keys=True))

    def _check(self, schema, where: Path) -> None:
        found = _options_of(schema)
        if found != self.options:
            raise InputError(
                str(self.out),
                f"a table written with the same options (remove it, and {self.dir}, to start over)",
                f"{where.name} made with {dumps_json(found, indent=None, sort_keys=True)}",
            )

    def files(self) -> list[Path]:
        if not self.dir.is_dir():
            return []
        return sorted(p for p in self.dir.iterdir() if _PART.match(p.name))

    def done(self) -> set[str]:
        """The names of the scenes already written (in parts or in ``out``)."""
        _, pq = pyarrow()
        names: set[str] = set()
        for path in [*self.files(), *([self.out] if self.out.exists() else [])]:
            file = pq.ParquetFile(path)
            self._check(file.schema_arrow, path)
            names.update(file.read(columns=["scene"]).column("scene").to_pylist())
        return names

    def write(self, part) -> Path:
        """Write one block's table as a part (atomically); its name holds its index range."""
        _, pq = pyarrow()
        index = part.column("index").to_pylist()
        path = self.dir / f"part-{min(index):09d}-{max(index):09d}.parquet"
        self.dir.mkdir(parents=True, exist_ok=True)
        _atomic.write_with(path, lambda tmp: pq.write_table(part, tmp))
        return path

    def _sources(self) -> list[tuple[int, int, Any]]:
        """``(first index, last index, load)`` of every part and every row group of a
        previous ``out``; ``load()`` reads that piece."""
        _, pq = pyarrow()
        sources: list[tuple[int, int, Any]] = []
        for path in self.files():
            # files() keeps only names that _PART matches
            first, last = _PART.sub(r"\1 \2", path.name).split()
            sources.append((int(first), int(last), lambda path=path: pq.read_table(path)))
        if self.out.exists():
            file = pq.ParquetFile(self.out)
            for group in range(file.num_row_groups):
                index = file.read_row_group(group, columns=["index"]).column("index")
                if len(index):
                    sources.append(
                        (
                            min(index.to_pylist()),
                            max(index.to_pylist()),
                            lambda group=group: pq.ParquetFile(self.out).read_row_group(group),
                        )
                    )
        return sorted(sources, key=lambda s: (s[0], s[1]))

    def merge(self, schema, rows_per_group: int = 256) -> int:
        """Write ``out`` from the previous ``out`` and every part, in index order, atomically;
        then remove the parts. Returns the number of rows written.

        Streams: one piece (a part, or a row group of the previous output) is held at a
        time, except pieces whose index ranges overlap, which are read and sorted together.
        """
        pa, pq = pyarrow()
        groups: list[list[tuple[int, int, Any]]] = []
        for source in self._sources():
            if groups and source[0] <= max(s[1] for s in groups[-1]):
                groups[-1].append(source)
            else:
                groups.append([source])
        meta = {META_KEY: dumps_json(self.options, indent=None, sort_keys=True).encode()}
        count = 0

        def write(tmp: Path) -> None:
            nonlocal count
            with pq.ParquetWriter(tmp, schema.with_metadata(meta)) as writer:
                for group in groups:
                    tables = [load().replace_schema_metadata(None) for _, _, load in group]
                    piece = pa.concat_tables(tables).sort_by("index").cast(schema)
                    count += piece.num_rows
                    writer.write_table(
                        piece.replace_schema_metadata(meta), row_group_size=rows_per_group
                    )

        _atomic.write_with(self.out, write)
        shutil.rmtree(self.dir, ignore_errors=True)
        return count
