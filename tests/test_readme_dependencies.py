"""README truth: the runtime dependencies the README lists are exactly pyproject's."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _requirement_name(spec: str) -> str:
    """The distribution name of a PEP 508 requirement (before extras, versions and markers)."""
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", spec)
    assert match, spec
    return re.sub(r"[-_.]+", "-", match.group(1)).lower()


def _readme_runtime_names() -> set[str]:
    text = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    match = re.search(r"the runtime needs (?:only )?([^.;]*)", text)
    assert match, "README.md: no sentence 'the runtime needs ...'"
    parts = re.split(r",\s*|\s+and\s+", match.group(1))
    return {re.sub(r"[-_.]+", "-", p.strip().strip("`")).lower() for p in parts if p.strip()}


def test_readme_names_every_runtime_dependency_and_no_other():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    required = {_requirement_name(spec) for spec in project["dependencies"]}
    listed = _readme_runtime_names()
    assert required - listed == set(), f"README.md does not name {sorted(required - listed)}"
    assert listed - required == set(), f"README.md names {sorted(listed - required)} too"
