"""Class 6: messages name the user's path and plain values, never internals."""

from __future__ import annotations

import numpy as np
import pytest
from _hostile import refused

import jaxreasons as jr
from jaxreasons import _checks as check
from jaxreasons.io._atomic import save_npz, write_text


def test_writing_onto_a_folder_names_the_folder(tmp_path, capsys, example_path):
    target = tmp_path / "report.json"
    target.mkdir()
    with pytest.raises(jr.InputError) as info:
        write_text(target, "{}")
    assert str(target) in str(info.value) and ".report.json." not in str(info.value)
    line = refused(capsys, ["evaluate", example_path, "--out", target], str(target), target)
    assert ".report.json." not in line
    with pytest.raises(jr.InputError) as info:
        save_npz(tmp_path, a=np.zeros(2))
    assert str(tmp_path) in str(info.value)
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


@pytest.mark.parametrize(
    "value,text",
    [
        (np.float64("nan"), "nan"),
        (np.float32("inf"), "inf"),
        (np.array(0.5), "0.5"),
        (np.int64(3), "3"),
        (True, "true"),
        ("s", "'s'"),
    ],
)
def test_plain_values(value, text):
    assert check.plain(value) == text


def test_no_numpy_reprs_in_messages(tmp_path, capsys):
    cases = [
        lambda: check.number(np.float64("nan"), "x"),
        lambda: check.score_matrix(np.array([[0.1, np.nan]]), "s"),
        lambda: check.w_star(np.array([0.5, -0.5, 1.0]), 3),
        lambda: check.simplex_weights(np.array([0.5, np.float64(0.7)]), ("a", "b"), "w"),
        lambda: check.array(np.array([1.0, np.inf]), "a", ndim=1),
        lambda: check.fits_dtype(np.array([1e39]), np.float32, "c"),
    ]
    for case in cases:
        with pytest.raises(jr.InputError) as info:
            case()
        assert "np." not in str(info.value) and "float64(" not in str(info.value)
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nmatrix = [[0.1, nan], [0.8, 0.2]]\n[weights]\ndivisions = 4\n',
        encoding="utf-8",
    )
    line = refused(
        capsys, ["sweep", toml, "--out", tmp_path / "o"], "scores.matrix[0][1]", tmp_path / "o"
    )
    assert line.endswith("got nan")


def test_input_error_survives_pickling():
    import pickle

    err = pickle.loads(pickle.dumps(jr.InputError("weights.driver", "a number", "'x'")))
    assert (err.field, err.expected, err.got) == ("weights.driver", "a number", "'x'")
    assert str(err) == "weights.driver: expected a number, got 'x'"
