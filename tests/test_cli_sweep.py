import json
import math
import os

import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import load_npz

from jaxreasons.cli import main


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


MATRIX_TOML = """
title = "inline"
kind = "weights"
[scores]
matrix = [[0.9, 0.2, 0.3], [0.2, 0.9, 0.4], [0.3, 0.3, 0.9], [0.4, 0.4, 0.4]]
candidates = ["A", "B", "C", "D"]
agents = ["policymaker", "driver", "cyclist"]
[weights]
divisions = 20
acceptability_samples = 2000
[output]
figures = {figures}
"""


def test_weights_sweep_from_matrix(tmp_path, capsys):
    from jaxreasons.weights._regions import winner_regions
    from jaxreasons.weights._simplex import simplex_grid
    from jaxreasons.weights._sweep import sweep

    out = tmp_path / "out"
    assert (
        main(["sweep", write(tmp_path, MATRIX_TOML.format(figures="true")), "--out", str(out)]) == 0
    )
    text = capsys.readouterr().out
    assert "231 weight points" in text and "exact area" in text
    for name in (
        "sweep.npz",
        "points.csv",
        "regions.csv",
        "acceptability.csv",
        "summary.json",
        "winner_map.png",
        "balance_map.png",
        "acceptability.png",
    ):
        assert (out / name).stat().st_size > 0, name
    data = load_npz(out / "sweep.npz")
    S = np.array([[0.9, 0.2, 0.3], [0.2, 0.9, 0.4], [0.3, 0.3, 0.9], [0.4, 0.4, 0.4]])
    ref = sweep(jnp.asarray(S), simplex_grid(3, 20))  # as the CLI: in JAX's compute dtype
    np.testing.assert_array_equal(data["winner"], np.asarray(ref.winner))
    areas = [r.area for r in winner_regions(S)]
    np.testing.assert_allclose(data["region_area"], areas)
    lines = (out / "regions.csv").read_text().splitlines()
    assert lines[0].startswith("candidate,points_won,fraction_won,exact_area,can_win")
    assert len(lines) == 5 and math.isclose(float(lines[1].split(",")[3]), areas[0], rel_tol=1e-8)
    rows = (out / "points.csv").read_text().splitlines()
    assert len(rows) == 232 and rows[0].startswith("winner,w_policymaker")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["points"] == 231 and summary["candidates"] == ["A", "B", "C", "D"]


def test_csv_source_and_parameters_kind(tmp_path, capsys, example_path):
    (tmp_path / "scores.csv").write_text("candidate,a,b\nX,0.2,0.8\nY,0.7,0.1\n")
    path = write(
        tmp_path,
        """
kind = "weights"
[scores]
file = "scores.csv"
[weights]
samples = 500
seed = 3
acceptability_samples = 0
[output]
figures = false
""",
    )
    assert main(["sweep", path, "--out", str(tmp_path / "o1")]) == 0
    data = load_npz(tmp_path / "o1" / "sweep.npz")
    assert list(data["candidates"]) == ["X", "Y"] and list(data["agents"]) == ["a", "b"]
    assert data["weights"].shape == (500, 2)
    scen = str(example_path)
    path = write(
        tmp_path,
        f"""
kind = "parameters"
[scores]
scenario = "{scen}"
[parameters]
weights = [0.2, 0.6, 0.2]
[[parameters.axis]]
name = "d_th"
values = [4.0, 10.0, 16.0]
[[parameters.axis]]
name = "t_th"
start = 2.0
stop = 6.0
num = 2
[output]
figures = true
""",
        "p.toml",
    )
    assert main(["sweep", path, "--out", str(tmp_path / "o2")]) == 0
    assert "parameter map d_th (3) x t_th (2)" in capsys.readouterr().out
    data = load_npz(tmp_path / "o2" / "parameter_map.npz")
    assert data["winner"].shape == (3, 2) and data["region_area"].shape[:2] == (3, 2)
    assert (tmp_path / "o2" / "parameter_map.png").stat().st_size > 0
    assert len((tmp_path / "o2" / "parameter_map.csv").read_text().splitlines()) == 7


@pytest.mark.parametrize(
    "text,message",
    [
        ("", "empty TOML"),
        (
            'kind = "weights"\nfoo = 1\n[scores]\nmatrix=[[1.0,2.0]]',
            "foo: expected one of the keys",
        ),
        ('kind = "maps"\n[scores]\nmatrix=[[1.0,2.0]]', "kind: expected one of"),
        (
            'kind = "weights"\n[scores]\nmatrix=[[0.1,0.2],[0.3,0.4]]\n[weights]\ndivisions = 0',
            "weights.divisions: expected an integer >= 1",
        ),
        (
            'kind = "weights"\n[scores]\nmatrix=[[0.1,nan],[0.3,0.4]]\n[weights]\ndivisions = 4',
            r"scores.matrix\[0\]\[1\]: expected a finite score",
        ),
        (
            'kind = "weights"\n[scores]\nmatrix=[[0.1,0.2],[0.3,0.4,0.5]]\n'
            "[weights]\ndivisions = 4",
            r"scores.matrix\[1\]: expected 2 scores",
        ),
        (
            'kind = "weights"\n[scores]\nmatrix=[[0.1,0.2],[0.3,0.4]]\n[weights]\ndivisions = 4\n'
            "w_star = [0.3, 0.3, 0.4]",
            "weights.w_star: expected 2 weights",
        ),
        (
            'kind = "weights"\n[scores]\nmatrix=[[0.1,0.2],[0.3,0.4]]\n[weights]\ndivisions = 4\n'
            "w_star = [0.3, 0.3]",
            r"weights.w_star: expected weights summing to 1",
        ),
        (
            'kind = "weights"\n[scores]\nmatrix=[[0.1,0.2],[0.3,0.4]]\nagents=["a","b","c"]\n'
            "[weights]\ndivisions = 4",
            "scores.agents: expected a list of 2 names",
        ),
        (
            'kind = "weights"\n[scores]\nscenario = "builtin:nope"\n[weights]\ndivisions = 4',
            "scores.scenario: expected builtin:NAME",
        ),
        (
            'kind = "parameters"\n[scores]\nmatrix=[[0.1,0.2],[0.3,0.4]]\n[parameters]\n'
            '[[parameters.axis]]\nname="d_th"\nvalues=[1.0]',
            "scores.scenario: expected a scenario",
        ),
        (
            'kind = "weights"\n[scores]\nmatrix=[[0.1,0.2]]\n[weights]\ndivisions = 4\nsamples = 3',
            "weights: expected exactly one of divisions",
        ),
        (
            'kind = "weights"\n[scores]\nmatrix=[[0.1,0.2]]\n[weights]\ndivisions = 4\n[output]\n'
            "colour = true",
            "output.colour: expected one of the keys",
        ),
        ("kind = [", "expected valid TOML"),
    ],
)
def test_bad_definitions(tmp_path, capsys, text, message):
    import re

    assert main(["sweep", write(tmp_path, text), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("jaxreasons sweep: error: ") and re.search(message, err), err
    assert not (tmp_path / "o").exists()


def test_missing_file(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "file not found" in capsys.readouterr().err


def test_shipped_definitions_parse(source_root):
    from jaxreasons.io._sweep_def import read_sweep_definition

    folder = os.path.join(source_root, "sweeps")
    for name in ("paper_weights", "dense_weights", "dth_tth"):
        defn = read_sweep_definition(os.path.join(folder, f"{name}.toml"))
        assert defn.scores.scenario == "builtin:example"
    assert read_sweep_definition(os.path.join(folder, "paper_weights.toml")).weights.divisions == 50


def test_progress_bar_waits_then_draws():
    import io

    from jaxreasons.cli._progress import ProgressBar

    buf = io.StringIO()
    bar = ProgressBar("sweep", stream=buf, delay=0.0, width=10)
    bar(5, 10)
    bar.close()
    assert "[#####     ]  50.0% 5/10" in buf.getvalue() and buf.getvalue().endswith("\n")
    quiet = io.StringIO()
    late = ProgressBar("sweep", stream=quiet, delay=60.0)
    late(1, 2)
    late.close()
    assert quiet.getvalue() == ""
