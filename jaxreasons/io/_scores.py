"""The one reader of agent-score matrix files (CSV or JSON), used by ``sweep`` and ``inverse``.

A score file holds a ``(K, n)`` matrix $S_{ai}$: one row per candidate, one column per agent,
every entry a finite number in [0, 1] (dimensionless; agent scores lie there). Layouts:

- **CSV** (any suffix but ``.json``): K rows of n numbers. An optional header row names the
  agents (it is a header when a cell after its first is not a number); an optional first column
  names the candidates (it is one when the first cell of the first data row is not a number).
  With both, the header's first cell labels the name column and is ignored. Blank lines are
  skipped.
- **JSON** (``.json``): a list of K rows; or ``{"scores": [[...]], "candidates": [...],
  "agents": [...]}`` (names optional, no other keys); or the report that ``jaxreasons evaluate
  --json`` prints, ``{"candidates": {NAME: {AGENT: score, ...}, ...}, "weights": {AGENT: ...}}``
  (agent order from ``weights``, else from the first candidate; other keys ignored).

Refused, with one :class:`jaxreasons.InputError` whose field starts with the user's path: bytes
that are not UTF-8, malformed JSON (through :func:`jaxreasons.io._json.read_json`), a cell that is
not a number (strings and booleans are not numbers), NaN or infinite values, values outside
[0, 1], ragged rows, an empty file, fewer than 2 agents, and a candidate (or agent) named twice:
the error names both rows.
"""

from __future__ import annotations

import csv
import io
import os
import re
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.io._json import decode_utf8, read_input_bytes, read_json

_NUMBER = re.compile(
    r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.IGNORECASE
)


class ScoreTable(NamedTuple):
    """A checked score matrix and the names its file gave (``None`` where it gave none).

    - ``scores``: ``(K, n)`` float64 NumPy array, finite, in [0, 1].
    - ``candidates``: K distinct names, or ``None``.
    - ``agents``: n distinct names, or ``None``.
    """

    scores: np.ndarray
    candidates: tuple[str, ...] | None
    agents: tuple[str, ...] | None

    def candidate_names(self) -> tuple[str, ...]:
        """The file's candidate names, else ``T1 .. TK``."""
        k = self.scores.shape[0]
        return self.candidates or tuple(f"T{a + 1}" for a in range(k))

    def agent_names(self) -> tuple[str, ...]:
        """The file's agent names, else ``agent1 .. agentn``."""
        n = self.scores.shape[1]
        return self.agents or tuple(f"agent{i + 1}" for i in range(n))


def _is_number(cell: str) -> bool:
    return _NUMBER.fullmatch(cell.strip()) is not None


def _distinct(values: list[str], places: list[str], field: str, what: str) -> None:
    seen: dict[str, int] = {}
    for j, name in enumerate(values):
        if not name:
            raise InputError(f"{field}: {places[j]}", f"a non-empty {what} name", "an empty one")
        if name in seen:
            raise InputError(
                f"{field}: {places[j]}",
                f"distinct {what} names",
                f"{name!r} again (first at {places[seen[name]]})",
            )
        seen[name] = j


def scores_from_csv(text: str, source: str) -> ScoreTable:
    """Parse CSV text (module docstring); ``source`` names the file in every error."""
    reader = csv.reader(io.StringIO(text))
    rows: list[tuple[int, list[str]]] = []
    try:
        for row in reader:
            if row and any(c.strip() for c in row):
                rows.append((reader.line_num, [c.strip() for c in row]))
    except csv.Error as err:
        raise InputError(f"{source}: line {reader.line_num}", "valid CSV", str(err)) from None
    if not rows:
        raise InputError(source, "a CSV file with a (K, n) score matrix", "an empty file")
    agents = None
    header_line = None
    if not all(_is_number(c) for c in rows[0][1][1:]):
        header_line, agents = rows[0]
        rows = rows[1:]
        if not rows:
            raise InputError(source, "at least one candidate row under the header", "none")
    named = not _is_number(rows[0][1][0])
    candidates = None
    if named:
        candidates = [r[0] for _, r in rows]
        _distinct(candidates, [f"line {line}" for line, _ in rows], source, "candidate")
        rows = [(line, r[1:]) for line, r in rows]
        if agents is not None:
            agents = agents[1:]
    width = len(rows[0][1])
    if agents is not None:
        if len(agents) != width:
            raise InputError(
                f"{source}: line {header_line}",
                f"{width} agent names (one per score column)",
                f"{len(agents)}",
            )
        _distinct(
            agents,
            [f"line {header_line} column {j + 1 + named}" for j in range(width)],
            source,
            "agent",
        )
    values = np.empty((len(rows), width))
    for a, (line, row) in enumerate(rows):
        if len(row) != width:
            raise InputError(
                f"{source}: line {line}", f"{width} scores, as on line {rows[0][0]}", f"{len(row)}"
            )
        for i, cell in enumerate(row):
            where = f"{source}: line {line} column {i + 1 + named}"
            if not _is_number(cell):
                raise InputError(where, "a number", repr(cell) if cell else "an empty cell")
            x = float(cell)
            if not 0.0 <= x <= 1.0:
                raise InputError(where, "a finite score in [0, 1]", check.plain(x))
            values[a, i] = x
    if width < 2:
        raise InputError(source, "at least 2 agents (score columns)", f"{width}")
    return ScoreTable(
        values,
        None if candidates is None else tuple(candidates),
        None if agents is None else tuple(agents),
    )


def _report_table(data: dict, source: str) -> ScoreTable:
    table = data["candidates"]
    names = list(table)
    if not names:
        raise InputError(f"{source}: candidates", "at least one candidate", "none")
    weights = data.get("weights")
    if isinstance(weights, dict):
        agents = list(weights)
    else:
        first = check.mapping(table[names[0]], f"{source}: candidates.{names[0]}")
        agents = [k for k in first if k not in ("score", "weighted")]
    rows = []
    for name in names:
        entry = check.mapping(table[name], f"{source}: candidates.{name}")
        row = []
        for agent in agents:
            if agent not in entry:
                raise InputError(
                    f"{source}: candidates.{name}.{agent}", "a score for every agent", "nothing"
                )
            row.append(check.number(entry[agent], f"{source}: candidates.{name}.{agent}"))
        rows.append(row)
    scores = check.score_matrix(rows, f"{source}: scores")
    return ScoreTable(scores, tuple(names), check.names(agents, f"{source}: agents"))


def scores_from_json(data: Any, source: str) -> ScoreTable:
    """A parsed JSON document (module docstring) as a :class:`ScoreTable`."""
    if isinstance(data, list):
        return ScoreTable(check.score_matrix(data, f"{source}: scores"), None, None)
    if not isinstance(data, dict):
        raise InputError(
            source, 'a list of rows, {"scores": ...} or {"candidates": {...}}', check._kind(data)
        )
    if "scores" not in data and isinstance(data.get("candidates"), dict):
        return _report_table(data, source)
    unknown = sorted(set(data) - {"scores", "candidates", "agents"})
    if unknown:
        raise InputError(
            f"{source}: {unknown[0]}",
            "one of the keys scores, candidates, agents",
            "an unknown key",
        )
    if "scores" not in data:
        raise InputError(f"{source}: scores", "the (K, n) score matrix", "nothing")
    scores = check.score_matrix(data["scores"], f"{source}: scores")
    k, n = scores.shape
    cands = data.get("candidates")
    agents = data.get("agents")
    return ScoreTable(
        scores,
        None if cands is None else check.names(cands, f"{source}: candidates", k),
        None if agents is None else check.names(agents, f"{source}: agents", n),
    )


def read_scores(path: str | os.PathLike, source: str | None = None) -> ScoreTable:
    """Read a score file (CSV, or JSON by its ``.json`` suffix); errors name ``source``/the path.

    Raises ``FileNotFoundError`` for a missing file (the CLI reports it in one line) and
    :class:`jaxreasons.InputError` for anything malformed.
    """
    path = Path(path)
    source = str(path) if source is None else source
    if path.suffix.lower() == ".json":
        return scores_from_json(read_json(path, source), source)
    return scores_from_csv(decode_utf8(read_input_bytes(path, source), source), source)
