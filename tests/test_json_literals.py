"""A non-standard number (NaN, Infinity, -Infinity, 1e400) anywhere in any JSON the project
reads (scenes, score files, batch collections) is named by its field path, line and column."""

from __future__ import annotations

import json

import pytest
from _hostile import refused

import jaxreasons as jr
from jaxreasons.io._json import parse_json

EXPECTED = "expected standard JSON numbers (finite, no NaN or Infinity)"


def _place(text: str, token: str) -> str:
    """'line L column C' of the first ``token`` outside strings, found by hand."""
    pos = text.index(token)
    line = text.count("\n", 0, pos) + 1
    return f"line {line} column {pos - text.rfind(chr(10), 0, pos)}"


@pytest.mark.parametrize(
    "data, path",
    [
        ({"candidates": {"T1": {"x": [0.0, 1.0, 2.0, "@"]}}}, "candidates.T1.x[3]"),
        ({"a": [[1.0, 2.0], [3.0, "@"]], "b": "NaN in a string"}, "a[1][1]"),
        ([1.0, {"k": "@"}], "[1].k"),
        ({"s": "x,[{:", "t": {"u": "@"}}, "t.u"),
    ],
)
@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_literal_named_by_path_line_and_column(data, path, token):
    text = json.dumps(data, indent=2).replace('"@"', token)
    with pytest.raises(jr.InputError) as info:
        parse_json(text, "f.json")
    assert info.value.field == f"f.json: {path}"
    assert str(info.value) == f"f.json: {path}: {EXPECTED}, got {token} at {_place(text, token)}"


def test_cli_scene_and_score_file(tmp_path, capsys, example_path):
    scene = json.loads(example_path.read_text(encoding="utf-8"))
    name = next(iter(scene["candidates"]))
    scene["candidates"][name]["x"][3] = "@"
    text = json.dumps(scene, indent=1).replace('"@"', "NaN")
    path = tmp_path / "scene.json"
    path.write_text(text, encoding="utf-8")
    where = _place(text, "NaN")
    line = refused(capsys, ["evaluate", path], f"{path}: candidates.{name}.x[3]")
    assert line.endswith(f"got NaN at {where}")
    scores = tmp_path / "scores.json"
    text = '{"scores": [[0.1, 0.9],\n  [0.8, Infinity]], "agents": ["a", "b"]}'
    scores.write_text(text, encoding="utf-8")
    out = tmp_path / "inv"
    line = refused(
        capsys,
        ["inverse", "--scores", scores, "--observed", "0", "--no-figure", "--out", out],
        f"{scores}: scores[1][1]",
        out,
    )
    assert line.endswith("got Infinity at line 2 column 9")


def test_batch_collection_names_the_field():
    from jaxreasons.batch._collection import parse_scene

    with pytest.raises(jr.InputError) as info:
        parse_scene('{"dt": 0.1, "candidates": {"A": {"y": [0, -Infinity]}}}', "scenes/7.json")
    assert info.value.field == "scenes/7.json: candidates.A.y[1]"
