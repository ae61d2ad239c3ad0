"""Class 1: input that used to end in a traceback gets one line and exit 2 (API: InputError)."""

from __future__ import annotations

import pytest
from _hostile import refused

import jaxreasons as jr
from jaxreasons.io._json import MAX_DEPTH, read_json
from jaxreasons.io._scores import read_scores
from jaxreasons.io._sweep_def import read_sweep_definition


def _latin1_scenario(tmp_path, example_path):
    text = example_path.read_text(encoding="utf-8")
    data = text.replace('"description": "The paper', '"description": "Caf\u00e9 the paper')
    path = tmp_path / "latin1.json"
    path.write_bytes(data.encode("latin-1"))
    return path


def test_scenario_not_utf8(tmp_path, capsys, example_path):
    path = _latin1_scenario(tmp_path, example_path)
    offset = path.read_bytes().index(b"\xe9")
    with pytest.raises(jr.InputError) as info:
        jr.load_scenario(path)
    assert info.value.field == str(path) and f"offset {offset}" in str(info.value)
    refused(
        capsys,
        ["evaluate", path, "--out", tmp_path / "r.json"],
        str(path),
        tmp_path / "r.json",
        contains="UTF-8",
    )


def test_score_file_not_utf8(tmp_path, capsys):
    path = tmp_path / "scores.csv"
    path.write_bytes("candidate,a,b\nCaf\u00e9,0.1,0.2\n".encode("latin-1"))
    with pytest.raises(jr.InputError, match="UTF-8"):
        read_scores(path)
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nfile = "scores.csv"\n[weights]\ndivisions = 4\n',
        encoding="utf-8",
    )
    refused(
        capsys,
        ["sweep", toml, "--out", tmp_path / "o"],
        str(path),
        tmp_path / "o",
        contains="UTF-8",
    )


def test_sweep_definition_not_utf8(tmp_path, capsys):
    toml = tmp_path / "s.toml"
    toml.write_bytes('title = "Caf\u00e9"\nkind = "weights"\n'.encode("latin-1"))
    with pytest.raises(jr.InputError, match="UTF-8"):
        read_sweep_definition(toml)
    refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], str(toml), tmp_path / "o")


@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 100_000])
def test_deep_nesting(tmp_path, capsys, depth):
    path = tmp_path / "deep.json"
    path.write_text("[" * depth + "]" * depth, encoding="utf-8")
    with pytest.raises(jr.InputError, match="nested"):
        read_json(path)
    with pytest.raises(jr.InputError, match="nested"):
        jr.load_scenario(path)
    refused(capsys, ["evaluate", path], str(path), contains="nested")
    inside = tmp_path / "inside.json"
    inside.write_text('{"dt": ' + "[" * depth + "]" * depth + "}", encoding="utf-8")
    with pytest.raises(jr.InputError):
        jr.load_scenario(inside)


def test_deep_toml(tmp_path, capsys):
    toml = tmp_path / "s.toml"
    toml.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n", encoding="utf-8")
    with pytest.raises(jr.InputError):
        read_sweep_definition(toml)
    refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], str(toml), tmp_path / "o")


@pytest.fixture
def a_file(tmp_path):
    path = tmp_path / "afile"
    path.write_text("keep me\n", encoding="utf-8")
    return path


def test_evaluate_out_through_or_onto_a_file(tmp_path, capsys, example_path, a_file):
    refused(capsys, ["evaluate", example_path, "--out", a_file / "r.json"], "--out", a_file)
    refused(capsys, ["evaluate", example_path, "--out", tmp_path], "--out", a_file)


def test_sweep_out_through_or_onto_a_file(tmp_path, capsys, a_file):
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nmatrix = [[0.1, 0.9], [0.8, 0.2]]\n[weights]\ndivisions = 4\n',
        encoding="utf-8",
    )
    refused(capsys, ["sweep", toml, "--out", a_file], "--out", a_file)
    refused(capsys, ["sweep", toml, "--out", a_file / "sub"], "--out", a_file)


def test_reproduce_out_checked_before_the_computation(tmp_path, capsys, a_file, monkeypatch):
    import jaxreasons.paper._reproduce as paper

    def never(*args, **kwargs):
        raise AssertionError("the computation ran before the output path was checked")

    monkeypatch.setattr(paper, "reproduce", never)
    refused(capsys, ["reproduce", "--out", a_file], "--out", a_file)
    refused(capsys, ["reproduce", "--out", a_file / "x"], "--out", a_file)
    full = tmp_path / "full"
    full.mkdir()
    (full / "old.txt").write_text("old\n", encoding="utf-8")
    refused(capsys, ["reproduce", "--out", full], "--out", full)


def test_atomic_writer_refuses_folder_and_file_in_the_way(tmp_path):
    from jaxreasons.io._atomic import write_text

    (tmp_path / "folder").mkdir()
    with pytest.raises(jr.InputError) as info:
        write_text(tmp_path / "folder", "x")
    assert str(tmp_path / "folder") in str(info.value) and ".folder." not in str(info.value)
    (tmp_path / "f").write_text("x", encoding="utf-8")
    with pytest.raises(jr.InputError, match="is a file"):
        write_text(tmp_path / "f" / "out.txt", "x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "folder"]


def test_special_files_are_refused_not_read_forever(tmp_path, capsys):
    import os

    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    for path in (fifo, "/dev/zero"):
        with pytest.raises(jr.InputError, match="regular file"):
            read_json(path)
        refused(capsys, ["evaluate", path], str(path), contains="regular file")
    refused(capsys, ["sweep", fifo, "--out", tmp_path / "o"], str(fifo), tmp_path / "o")
    refused(capsys, ["evaluate", tmp_path], str(tmp_path), contains="folder")
