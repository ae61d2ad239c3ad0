"""Class 3: values the compute dtype cannot hold never give NaN scores, a NaN selection or
non-standard JSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _hostile import example_dict

import jaxreasons as jr
from jaxreasons.cli import main
from jaxreasons.io._json import dumps_json


def _strict_loads(text):
    def refuse(name):
        raise AssertionError(f"non-standard JSON literal {name}")

    return json.loads(text, parse_constant=refuse)


def _set(data, path, value):
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


CASES = [
    (("candidates", "T2", "x", 5), 1e39),
    (("candidates", "T1", "y", 0), -1e39),
    (("entities", "cyclist", "x", 3), 1e300),
    (("dt",), 1e300),
    (("parameters", "k1"), 1e300),
    (("ego", "length"), 1e300),
    (("road", "lane_width"), 1e39),
]


@pytest.mark.parametrize("path,value", CASES)
def test_overflow_is_refused_or_finite_api(example_path, path, value):
    data = _set(example_dict(example_path), path, value)
    try:
        scenario = jr.io.scenario_from_dict(data)
        result = jr.evaluate(scenario)
    except jr.InputError as err:
        assert path[0] in err.field
        return
    scores = np.asarray(result.scores, np.float64)
    assert np.all(np.isfinite(scores)) and np.all((scores >= 0) & (scores <= 1))
    assert math.isfinite(float(scores[result.selected]))


@pytest.mark.parametrize("path,value", CASES)
def test_overflow_cli_never_prints_nan(tmp_path, capsys, example_path, path, value):
    file = tmp_path / "s.json"
    file.write_text(json.dumps(_set(example_dict(example_path), path, value)), encoding="utf-8")
    out = tmp_path / "r.json"
    rc = main(["evaluate", str(file), "--json", "--out", str(out)])
    captured = capsys.readouterr()
    if rc == 2:
        assert len(captured.err.splitlines()) == 1 and not out.exists()
        return
    assert rc == 0
    for text in (captured.out, out.read_text(encoding="utf-8")):
        report = _strict_loads(text)
        assert report["selected"] in report["candidates"]
        assert all(math.isfinite(c["score"]) for c in report["candidates"].values())


def test_json_writer_is_standard(tmp_path):
    from jaxreasons.io._atomic import write_json

    data = {
        "a": float("nan"),
        "b": [np.float32("inf"), 1.5],
        "c": np.array([np.nan, 2.0]),
        "d": {"e": np.int64(3), "f": -math.inf},
    }
    text = dumps_json(data)
    assert _strict_loads(text) == {
        "a": None,
        "b": [None, 1.5],
        "c": [None, 2.0],
        "d": {"e": 3, "f": None},
    }
    path = write_json(tmp_path / "x.json", data)
    assert _strict_loads(path.read_text(encoding="utf-8"))["a"] is None


def test_sweep_summary_is_standard_json(tmp_path, capsys):
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nmatrix = [[0.1, 0.9], [0.8, 0.2]]\n'
        "[weights]\ndivisions = 4\nacceptability_samples = 0\n[output]\n"
        "figures = false\n",
        encoding="utf-8",
    )
    assert main(["sweep", str(toml), "--out", str(tmp_path / "o")]) == 0
    summary = _strict_loads((tmp_path / "o" / "summary.json").read_text(encoding="utf-8"))
    assert summary["points"] == 5


def test_huge_number_literals_refused(tmp_path):
    for text in ('{"dt": 1e400}', '{"dt": ' + "9" * 5000 + "}", '{"dt": NaN}', '{"dt": -Infinity}'):
        path = tmp_path / "s.json"
        path.write_text(text, encoding="utf-8")
        with pytest.raises(jr.InputError) as info:
            jr.load_scenario(path)
        # a literal is named by its field, line and column (a too long integer by the file)
        literal = "9" * 50 not in text
        assert info.value.field == (f"{path}: dt" if literal else str(path))
        assert ("at line 1 column 8" in str(info.value)) == literal


def test_names_that_break_csv_are_quoted(tmp_path, capsys):
    import csv

    scores = tmp_path / "s.csv"
    scores.write_text('name,"a,1","b""q"\n"A,x",0.1,0.9\n"B\nline",0.8,0.2\n', encoding="utf-8")
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nfile = "s.csv"\n[weights]\ndivisions = 4\n'
        "acceptability_samples = 0\n[output]\nfigures = false\n",
        encoding="utf-8",
    )
    assert main(["sweep", str(toml), "--out", str(tmp_path / "o")]) == 0
    with open(tmp_path / "o" / "points.csv", encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["winner", "w_a,1", 'w_b"q']
    assert len(rows) == 6 and all(len(r) == len(rows[0]) for r in rows)
    assert {r[0] for r in rows[1:]} <= {"A,x", "B\nline", "tie"}
    with open(tmp_path / "o" / "regions.csv", encoding="utf-8", newline="") as fh:
        assert [r[0] for r in csv.reader(fh)][1:] == ["A,x", "B\nline"]


def test_empty_out_is_refused(tmp_path, capsys, example_path):
    from _hostile import refused

    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nmatrix = [[0.1, 0.9], [0.8, 0.2]]\n[weights]\ndivisions = 4\n',
        encoding="utf-8",
    )
    refused(capsys, ["sweep", toml, "--out", ""], "--out", tmp_path)
    refused(capsys, ["evaluate", example_path, "--out", " "], "--out", tmp_path)
