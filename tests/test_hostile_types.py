"""Class 4: types are exact; duplicates are errors naming both places."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _hostile import example_dict, refused

import jaxreasons as jr
from jaxreasons import _checks as check
from jaxreasons.io._scores import read_scores
from jaxreasons.io._sweep_def import parse_sweep_definition


def _changed(data, path, value):
    data = json.loads(json.dumps(data))
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    "path,value,field",
    [
        (("candidates", "T1", "x", 3), "12.5", "candidates.T1.x"),
        (("candidates", "T1", "y", 0), True, "candidates.T1.y"),
        (("dt",), "0.1", "dt"),
        (("dt",), True, "dt"),
        (("road", "lane_width"), False, "road.lane_width"),
        (("weights", "driver"), "0.6", "weights.driver"),
        (("weights", "driver"), True, "weights.driver"),
        (("format",), True, "format"),
        (("format",), 1.0 + 1e-9, "format"),
        (("description",), 42, "description"),
        (("description",), ["a"], "description"),
        (("metadata",), "a string", "metadata"),
        (("metadata",), [1, 2], "metadata"),
    ],
)
def test_scenario_types_exact(tmp_path, capsys, example_path, path, value, field):
    data = _changed(example_dict(example_path), path, value)
    with pytest.raises(jr.InputError) as info:
        jr.io.scenario_from_dict(data)
    assert field in info.value.field
    file = tmp_path / "bad.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    refused(capsys, ["evaluate", file, "--out", tmp_path / "r.json"], field, tmp_path / "r.json")


def test_duplicate_candidate_names_both_places(tmp_path, capsys, example_path):
    text = example_path.read_text(encoding="utf-8")
    data = example_dict(example_path)
    t1 = json.dumps(data["candidates"]["T1"])
    # a second "T1" object after T4, in the same candidates object
    lines = text.splitlines()
    cands = json.dumps({"T1": data["candidates"]["T1"], "T2": data["candidates"]["T2"]})
    cands = cands[:-1] + ', "T1": ' + t1 + "}"
    data.pop("candidates")
    body = json.dumps(data, indent=1)[:-2] + ',\n "candidates": ' + cands + "\n}\n"
    file = tmp_path / "dup.json"
    file.write_text(body, encoding="utf-8")
    assert lines  # the example is multi-line; the duplicate report names lines and columns
    with pytest.raises(jr.InputError) as info:
        jr.load_scenario(file)
    message = str(info.value)
    assert "candidates.T1" in message and message.count("line ") == 2
    refused(capsys, ["evaluate", file], "candidates.T1")


def test_duplicate_keys_named_by_line(tmp_path):
    file = tmp_path / "d.json"
    file.write_text('{\n "a": {\n  "x": 1,\n  "y": 2,\n  "x": 3\n }\n}\n', encoding="utf-8")
    with pytest.raises(jr.InputError) as info:
        jr.load_scenario(file)
    assert "a.x" in str(info.value)
    assert "line 3 column 3" in str(info.value) and "line 5 column 3" in str(info.value)


def test_score_file_duplicate_candidate_rows(tmp_path, capsys):
    file = tmp_path / "s.csv"
    file.write_text("candidate,a,b\nT1,0.1,0.2\nT2,0.3,0.4\nT1,0.5,0.6\n", encoding="utf-8")
    with pytest.raises(jr.InputError) as info:
        read_scores(file)
    assert "line 4" in str(info.value) and "line 2" in str(info.value)
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nfile = "s.csv"\n[weights]\ndivisions = 4\n', encoding="utf-8"
    )
    refused(
        capsys,
        ["sweep", toml, "--out", tmp_path / "o"],
        str(file),
        tmp_path / "o",
        contains="line 4",
    )
    js = tmp_path / "s.json"
    js.write_text(
        json.dumps({"scores": [[0.1, 0.2], [0.3, 0.4]], "candidates": ["A", "A"]}), encoding="utf-8"
    )
    with pytest.raises(jr.InputError, match=r"candidates\[1\].*first at .*candidates\[0\]"):
        read_scores(js)


@pytest.mark.parametrize(
    "text,field",
    [
        ('[[0.1, "0.2"], [0.3, 0.4]]', "scores"),
        ("[[0.1, true], [0.3, 0.4]]", "scores"),
        ('{"scores": [[0.1, 0.2]], "agents": ["a", 3]}', "agents[1]"),
        ('{"scores": [[0.1, 0.2]], "extra": 1}', "extra"),
        ('{"candidates": {"T1": {"a": 0.1, "b": "0.2"}}}', "candidates.T1.b"),
        ("[[0.1, 0.2], [0.3]]", "scores[1]"),
        ('"scores"', "bad.json"),
    ],
)
def test_score_json_types_exact(tmp_path, text, field):
    file = tmp_path / "bad.json"
    file.write_text(text, encoding="utf-8")
    with pytest.raises(jr.InputError) as info:
        read_scores(file)
    assert field in info.value.field or field in str(info.value)


BASE = 'kind = "weights"\n[scores]\nmatrix = [[0.1, 0.9], [0.8, 0.2]]\n[weights]\n'


@pytest.mark.parametrize(
    "extra,field",
    [
        ("divisions = 5.0", "weights.divisions"),
        ("divisions = true", "weights.divisions"),
        ('divisions = "5"', "weights.divisions"),
        ("divisions = 5\nregions = 1", "weights.regions"),
        ("divisions = 5\nbalance_variant = 1", "weights.balance_variant"),
        ('divisions = 5\nw_star = [0.5, "0.5"]', "weights.w_star"),
        ("divisions = 5\ntie_tol = true", "weights.tie_tol"),
        ("divisions = 5\nseed = 1.5", "weights.seed"),
        ('divisions = 5\n[output]\nfigures = "no"', "output.figures"),
        ("divisions = 5\n[output]\ndpi = 100.0", "output.dpi"),
    ],
)
def test_sweep_definition_types_exact(tmp_path, capsys, extra, field):
    text = BASE + extra + "\n"
    with pytest.raises(jr.InputError) as info:
        parse_sweep_definition(text)
    assert info.value.field == field
    toml = tmp_path / "s.toml"
    toml.write_text(text, encoding="utf-8")
    refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], field, tmp_path / "o")


def test_title_and_matrix_types(tmp_path, capsys):
    for text, field in [
        ("title = 3\n" + BASE + "divisions = 4\n", "title"),
        (BASE.replace("0.9]", "true]") + "divisions = 4\n", "scores.matrix"),
    ]:
        with pytest.raises(jr.InputError) as info:
            parse_sweep_definition(text)
        assert info.value.field == field


def test_checks_accessors():
    for bad in (True, "1", None, [1], np.bool_(True)):
        with pytest.raises(jr.InputError):
            check.number(bad, "x")
    for bad in (True, 1.0, "1", 0, np.float64(2.0)):
        with pytest.raises(jr.InputError):
            check.integer(bad, "n")
    assert check.integer(np.int64(3), "n") == 3 and check.number(np.float32(0.5), "x") == 0.5
    for bad in (1, "true", None):
        with pytest.raises(jr.InputError):
            check.boolean(bad, "b")
    with pytest.raises(jr.InputError):
        check.array(np.array([True, False]), "a", ndim=1)
    with pytest.raises(jr.InputError):
        check.array(np.array(["1.0"]), "a", ndim=1)
    with pytest.raises(jr.InputError, match=r"at \[1\]"):
        check.array([1.0, True], "a", ndim=1)


def test_cli_weights_named_twice(tmp_path, capsys, example_path):
    refused(
        capsys,
        [
            "evaluate",
            example_path,
            "--weights",
            "driver=0.6,driver=0.2,cyclist=0.2",
            "--out",
            tmp_path / "r.json",
        ],
        "--weights",
        tmp_path / "r.json",
        contains="twice",
    )


_S = [[0.9, 0.2, 0.4], [0.3, 0.8, 0.5], [0.5, 0.5, 0.9]]
_W = [[0.2, 0.3, 0.5]]
_API = {
    "sweep": lambda s, w: jr.sweep(s, w),
    "sweep_summary": lambda s, w: jr.sweep_summary(s, w),
    "winner_regions": lambda s, w: jr.winner_regions(s),
    "stability_radius": lambda s, w: jr.stability_radius(s, w[0] if w is _W else w),
    "prune": lambda s, w: jr.prune(s),
    "winnable": lambda s, w: jr.winnable(s),
    "rank_acceptability": lambda s, w: jr.rank_acceptability(s, jr.simplex_grid(3, 4)),
}


@pytest.mark.parametrize("api", sorted(_API))
@pytest.mark.parametrize(
    "matrix",
    [[[0.1, 0.2, 0.3], [0.3]], [["a", "b", "c"]], None, [[0.5 + 1j, 0.1, 0.2]], [[True, False]]],
    ids=["ragged", "strings", "none", "complex", "booleans"],
)
def test_api_score_matrices_that_are_not_real_arrays_are_refused(api, matrix):
    with pytest.raises(jr.InputError) as err:
        _API[api](matrix, _W)
    assert str(err.value).startswith("agent_scores:"), str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("api", ["sweep", "sweep_summary", "stability_radius"])
@pytest.mark.parametrize(
    "weights", [[[0.2, 0.8], [0.5]], [["a", "b", "c"]], [[0.2 + 0j, 0.3, 0.5]]], ids=str
)
def test_api_weights_that_are_not_real_arrays_are_refused(api, weights):
    with pytest.raises(jr.InputError) as err:
        _API[api](_S, weights)
    assert str(err.value).split(":")[0] in ("weights", "w"), str(err.value)


@pytest.mark.parametrize("key", ["names", "agent_names"])
@pytest.mark.parametrize("value", [5, "abc", {"a": 1}])
def test_inverse_names_that_are_not_lists_are_refused(key, value):
    with pytest.raises(jr.InputError, match=rf"^{key}: expected a list of names"):
        jr.inverse.consistent_region(np.asarray(_S), 0, **{key: value})
