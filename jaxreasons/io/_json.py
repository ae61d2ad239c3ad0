"""The strict JSON and TOML readers behind every file the project reads.

:func:`read_json` (and :func:`parse_json` for text already in memory) is what scenario files,
score files and any other JSON input go through; :func:`read_toml` does the same for sweep
definitions. Every way a file can be malformed ends in one :class:`jaxreasons.InputError`
whose field is the user's path:

- bytes that are not UTF-8 (the byte and its offset are named); a leading BOM is allowed;
- JSON syntax errors (line and column), nesting deeper than :data:`MAX_DEPTH`;
- a key that appears twice in one object (both places named, by line and column);
- the non-standard literals ``NaN``, ``Infinity``, ``-Infinity``, and number literals that
  no float64 can hold (``1e400``) or that are too long to convert (the first one named by its
  field path, ``candidates.T1.x[3]``, line and column);
- TOML decode errors.

Types inside the parsed document are checked by the accessors of ``jaxreasons._checks``
(``number``, ``integer``, ``boolean``, ``string``, ``array``), which refuse a bool or a
string where a number belongs.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

from jaxreasons._errors import InputError

#: Deepest nesting of arrays and objects accepted (a scenario needs 4).
MAX_DEPTH = 64


class _Duplicate(Exception):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _Duplicate(key)
        out[key] = value
    return out


class _Literal(Exception):
    def __init__(self, text: str):
        super().__init__(text)
        self.text = text


def _constant(name: str) -> Any:
    raise _Literal(name)


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Literal(text)
    return value


#: Largest input file read (bytes): parsed JSON takes about ten times its size in memory, and a
#: scenario of thousands of candidates is a few MB.
MAX_FILE_BYTES = 256 << 20


def read_input_bytes(path: str | os.PathLike, source: str | None = None) -> bytes:
    """The bytes of a regular input file of at most :data:`MAX_FILE_BYTES`.

    A device, FIFO or socket (``/dev/zero``, a pipe) is refused rather than read forever;
    a missing path raises ``FileNotFoundError`` and a folder ``IsADirectoryError``.
    """
    path = Path(path)
    source = str(path) if source is None else source
    info = os.stat(path)
    if stat.S_ISDIR(info.st_mode):
        raise IsADirectoryError(21, "Is a directory", str(path))
    if not stat.S_ISREG(info.st_mode):
        raise InputError(source, "a regular file", "a device, pipe or socket")
    if info.st_size > MAX_FILE_BYTES:
        raise InputError(
            source, f"a file of at most {MAX_FILE_BYTES >> 20} MB", f"{info.st_size / 2**20:.0f} MB"
        )
    return path.read_bytes()


def decode_utf8(data: bytes, source: str) -> str:
    """``data`` as text; :class:`InputError` naming the first byte that is not UTF-8."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(
            source, "UTF-8 text", f"byte 0x{data[err.start]:02x} at offset {err.start}"
        ) from None
    return text[1:] if text.startswith("\ufeff") else text


def _line_col(text: str, pos: int) -> str:
    line = text.count("\n", 0, pos) + 1
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    return f"line {line} column {col}"


_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[{}\[\]:,]')


def _duplicate_places(text: str, key: str) -> tuple[str, str, str] | None:
    """Find the first key that repeats within one object: ``(path, first, second)``."""
    # stack entries: [kind, keys seen {key: pos}, path, key awaiting its value, index]
    stack: list[list[Any]] = []
    last_string: tuple[str, int] | None = None
    for match in _TOKEN.finditer(text):
        tok = match.group()
        if tok[0] == '"':
            last_string = (tok, match.start())
            continue
        if tok == ":" and stack and stack[-1][0] == "{" and last_string is not None:
            name = json.loads(last_string[0])
            frame = stack[-1]
            if name in frame[1]:
                path = f"{frame[2]}.{name}" if frame[2] else name
                return (path, _line_col(text, frame[1][name]), _line_col(text, last_string[1]))
            frame[1][name] = last_string[1]
            frame[3] = name
        elif tok in "{[":
            parent = stack[-1] if stack else None
            if parent is None:
                path = ""
            elif parent[0] == "{":
                path = f"{parent[2]}.{parent[3]}" if parent[2] else str(parent[3])
            else:
                path = f"{parent[2]}[{parent[4]}]"
            stack.append([tok, {}, path, None, 0])
        elif tok in "}]" and stack:
            stack.pop()
        elif tok == "," and stack and stack[-1][0] == "[":
            stack[-1][4] += 1
        last_string = None
    return None


_VALUE_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[{}\[\]:,]|[^\s{}\[\]:,"]+')


def _nonstandard(token: str) -> bool:
    """A bare JSON token that no standard parser takes as a finite number."""
    if token in ("NaN", "Infinity", "-Infinity"):
        return True
    if token[0] not in "-0123456789":
        return False
    try:
        return not math.isfinite(float(token))
    except ValueError:
        return False


def _literal_place(text: str) -> tuple[str, str, str] | None:
    """The first non-standard number literal: ``(field path, token, line and column)``; the
    path as the user wrote it, ``candidates.T1.x[3]`` (empty for a top-level value)."""
    # stack entries: [kind, path, key awaiting its value, index]
    stack: list[list[Any]] = []
    last_string: str | None = None
    for match in _VALUE_TOKEN.finditer(text):
        tok = match.group()
        if tok[0] == '"':
            last_string = tok
            continue
        if tok == ":" and stack and stack[-1][0] == "{" and last_string is not None:
            stack[-1][2] = json.loads(last_string)
        elif tok in "{[" or tok not in "}],:":
            parent = stack[-1] if stack else None
            if parent is None:
                path = ""
            elif parent[0] == "{":
                path = f"{parent[1]}.{parent[2]}" if parent[1] else str(parent[2])
            else:
                path = f"{parent[1]}[{parent[3]}]"
            if tok in "{[":
                stack.append([tok, path, None, 0])
            elif _nonstandard(tok):
                return path, tok, _line_col(text, match.start())
        elif tok in "}]" and stack:
            stack.pop()
        elif tok == "," and stack and stack[-1][0] == "[":
            stack[-1][3] += 1
        last_string = None
    return None


def _check_depth(text: str, source: str) -> None:
    depth = 0
    for match in re.finditer(r'"(?:[^"\\]|\\.)*"|[{}\[\]]', text):
        tok = match.group()
        if tok in "{[":
            depth += 1
            if depth > MAX_DEPTH:
                raise InputError(
                    source,
                    f"JSON nested at most {MAX_DEPTH} levels deep",
                    f"deeper nesting at {_line_col(text, match.start())}",
                )
        elif tok in "}]":
            depth -= 1


_CONTAINERS = (dict, list)


def _plain(value: Any, limit: int) -> bool:
    """Whether ``value`` nests arrays and objects at most ``limit`` levels deep and holds
    no infinite float (the C decoder reads an overflowing literal such as ``1e400`` as one).
    May answer ``False`` for a plain value (finite numbers whose sum overflows): the strict
    reader then decides."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if depth > limit:
            return False
        children = list(item.values()) if type(item) is dict else item
        try:
            total = sum(children)  # a flat array of numbers: one pass in C
        except TypeError:
            pass
        else:
            if total - total != 0:  # an infinity among them (or an overflowing sum)
                return False
            continue
        for child in children:
            if type(child) in _CONTAINERS:
                stack.append((child, depth + 1))
            elif type(child) is float and not math.isfinite(child):
                return False
    return True


def parse_json(text: str, source: str) -> Any:
    """Parse JSON text strictly; ``source`` (the user's path) is the field of every error.

    The numbers are parsed by the C decoder first (the same correctly rounded floats); a
    document it reads differently (an overflowing literal, nesting too deep, a top-level
    scalar), and every error, goes to the strict reader, which names the problem."""
    try:
        value = json.loads(text, object_pairs_hook=_pairs, parse_constant=_constant)
    except Exception:  # noqa: BLE001 - the strict reader below names it
        return _parse_strict(text, source)
    if type(value) in _CONTAINERS and _plain(value, MAX_DEPTH):
        return value
    return _parse_strict(text, source)


def _parse_strict(text: str, source: str) -> Any:
    _check_depth(text, source)
    try:
        return json.loads(
            text, object_pairs_hook=_pairs, parse_constant=_constant, parse_float=_float
        )
    except json.JSONDecodeError as err:
        raise InputError(
            source, "valid JSON", f"{err.msg} at line {err.lineno} column {err.colno}"
        ) from None
    except _Duplicate as dup:
        found = _duplicate_places(text, dup.key)
        if found is None:
            raise InputError(source, "each key once per object", f"{dup.key!r} twice") from None
        path, first, second = found
        raise InputError(
            f"{source}: {path}", "each key once per object", f"a duplicate at {first} and {second}"
        ) from None
    except _Literal as lit:
        expected = "standard JSON numbers (finite, no NaN or Infinity)"
        place = _literal_place(text)
        if place is None:
            raise InputError(source, expected, lit.text) from None
        path, token, where = place
        field = f"{source}: {path}" if path else source
        raise InputError(field, expected, f"{token} at {where}") from None
    except RecursionError:
        _check_depth(text, source)
        raise InputError(
            source, f"JSON nested at most {MAX_DEPTH} levels deep", "deeper nesting"
        ) from None
    except ValueError as err:  # an integer literal too long to convert
        raise InputError(source, "numbers of ordinary length", str(err).split(";")[0]) from None


def _standard(value: Any) -> Any:
    """``value`` with NumPy/JAX values as Python ones and non-finite floats as ``None``."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _standard(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_standard(v) for v in value]
    if isinstance(value, str | int | bool) or value is None:
        return value
    tolist = getattr(value, "tolist", None)
    if tolist is not None:  # NumPy and JAX scalars and arrays
        return _standard(tolist())
    return value


def dumps_json(data: Any, *, indent: int | None = 2, sort_keys: bool = False) -> str:
    """Standard JSON text of ``data``: NaN and infinities are written as ``null``.

    Every JSON the project writes goes through here (``allow_nan=False`` then guarantees that
    no ``NaN`` literal, which is not JSON, can reach a file or stdout).
    """
    return json.dumps(_standard(data), indent=indent, allow_nan=False, sort_keys=sort_keys)


def read_json(path: str | os.PathLike, source: str | None = None) -> Any:
    """Read and parse a JSON file strictly (module docstring); errors name ``source`` or the path.

    Raises ``FileNotFoundError`` / ``IsADirectoryError`` for a missing path or a folder, which
    the CLI reports in one line too.
    """
    path = Path(path)
    source = str(path) if source is None else source
    return parse_json(decode_utf8(read_input_bytes(path, source), source), source)


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML text; :class:`InputError` naming ``source`` for a decode error."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(source, "valid TOML", str(err)) from None
    except RecursionError:
        raise InputError(source, "TOML nested less deeply", "deeper nesting") from None


def read_toml(path: str | os.PathLike, source: str | None = None) -> dict[str, Any]:
    """Read and parse a TOML file (UTF-8 checked as for JSON)."""
    path = Path(path)
    source = str(path) if source is None else source
    return parse_toml(decode_utf8(read_input_bytes(path, source), source), source)
