"""Helpers of the hostile-input tests (tests/test_hostile_*.py).

:func:`refused` runs the CLI in-process and asserts the contract for bad input: exit status 2,
exactly one line on stderr, no traceback, the field named, and no output file created or
changed. :func:`snapshot` records a folder's files (name, bytes, mode) to compare afterwards.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from jaxreasons.cli import main


def snapshot(*paths: str | os.PathLike) -> dict[str, tuple[bytes, int]]:
    """Every file under ``paths`` (recursively) with its bytes and mode."""
    out = {}
    for root in map(Path, paths):
        if root.is_file():
            out[str(root)] = (root.read_bytes(), root.stat().st_mode)
        elif root.is_dir():
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    out[str(path)] = (path.read_bytes(), path.stat().st_mode)
    return out


_DOUBLED = re.compile(r"\b([A-Za-z]+) \1\b", re.IGNORECASE)
_A_VOWEL = re.compile(r"\ba (?=[aeio][a-z])", re.IGNORECASE)


def garbled(message: str) -> str | None:
    """What reads wrong in an error message: a doubled word ("expected a a for ...", a field
    name put where its description belongs) or "a" before a vowel ("a acceleration")."""
    for pattern in (_DOUBLED, _A_VOWEL):
        found = pattern.search(message)
        if found:
            return found.group(0)
    return None


def refused(
    capsys, argv: list[str], field: str, *watch: str | os.PathLike, contains: str | None = None
) -> str:
    """Run ``jaxreasons ARGV``; assert exit 2, one stderr line naming ``field``, nothing written.

    ``watch`` are files or folders that must be unchanged (and not created) afterwards.
    Returns the error line.
    """
    before = snapshot(*watch)
    existed = [Path(p).exists() for p in watch]
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert rc == 2, (rc, captured.err)
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    assert lines[0].startswith("jaxreasons"), lines[0]
    assert field in lines[0], (field, lines[0])
    if contains is not None:
        assert contains in lines[0], (contains, lines[0])
    assert "np.float" not in lines[0] and "/.tmp" not in lines[0]
    assert garbled(lines[0]) is None, lines[0]
    assert snapshot(*watch) == before
    assert [Path(p).exists() for p in watch] == existed
    return lines[0]


def run_subprocess(
    argv: list[str], cwd: str | os.PathLike | None = None, timeout: float = 300
) -> subprocess.CompletedProcess:
    """``python -m jaxreasons ARGV`` in a fresh process (the real entry point)."""
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="ignore")
    return subprocess.run(
        [sys.executable, "-m", "jaxreasons.cli", *map(str, argv)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=timeout,
    )


def example_dict(example_path: Path) -> dict:
    return json.loads(example_path.read_text(encoding="utf-8"))


def write_json_text(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path
