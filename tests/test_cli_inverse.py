"""``jaxreasons inverse`` end to end (in-process through jaxreasons.cli.main)."""

import json
from importlib import resources

import numpy as np

from jaxreasons.cli import main

EXAMPLE = str(resources.files("jaxreasons") / "data" / "example.json")  # the installed copy


def test_cli_paper_scenario_writes_report(tmp_path, capsys):
    out = tmp_path / "inv"
    rc = main(["inverse", EXAMPLE, "--observed", "T4", "--out", str(out), "--resolution", "40"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "consistent region" in text and "minimal shift" in text
    data = json.loads((out / "inverse.json").read_text())
    assert data["region"]["consistent"] and data["region"]["iou_gradient_vs_exact"] >= 0.98
    shift = data["minimal_shift"]
    assert abs(shift["distance"] - shift["exact_distance"]) < 1e-3
    assert (out / "inverse.md").read_text().startswith("# Inverse interpretability report")
    assert (out / "inverse.png").stat().st_size > 1000


def test_cli_score_matrix_csv_json(tmp_path, capsys):
    csv = tmp_path / "scores.csv"
    csv.write_text(
        "candidate,policymaker,driver,cyclist\n"
        "A,0.9,0.2,0.5\nB,0.3,0.9,0.4\nC,0.5,0.5,0.9\nD,0.2,0.2,0.2\n"
    )
    rc = main(
        [
            "inverse",
            "--scores",
            str(csv),
            "--observed",
            "B",
            "--reference",
            "0.2,0.2,0.6",
            "--order",
            "driver>=cyclist",
            "--json",
            "--resolution",
            "40",
            "--no-figure",
        ]
    )
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    w = np.asarray(data["minimal_shift"]["weight"])
    S = np.array([[0.9, 0.2, 0.5], [0.3, 0.9, 0.4], [0.5, 0.5, 0.9], [0.2, 0.2, 0.2]])
    assert np.argmax(S @ w) == 1 and w[1] >= w[2]
    assert data["region"]["agent_names"] == ["policymaker", "driver", "cyclist"]
    assert abs(data["minimal_shift"]["distance"] - data["minimal_shift"]["exact_distance"]) < 1e-3


def test_cli_json_scores_inconsistent_scenes(tmp_path, capsys):
    scores = {
        "agents": ["policymaker", "driver", "cyclist"],
        "candidates": ["A", "B", "C", "D"],
        "scores": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.1, 0.1, 0.1], [0.0, 0.0, 0.2]],
    }
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scores))
    rc = main(
        [
            "inverse",
            "--scores",
            str(path),
            "--scores",
            str(path),
            "--observed",
            "A",
            "--observed",
            "B",
            "--bound",
            "policymaker=0.6:",
            "--no-figure",
            "--out",
            str(tmp_path / "o"),
            "--resolution",
            "40",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "inconsistent" in text and "conflicting observations" in text
    data = json.loads((tmp_path / "o" / "inverse.json").read_text())
    assert "scene 1: B" in data["region"]["inconsistency"]["conflicts"]


def test_cli_bad_input_one_line_exit_2(tmp_path, capsys):
    assert main(["inverse", EXAMPLE, "--observed", "T9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "observed: expected one of the candidates" in err[0]
    bad = tmp_path / "bad.csv"
    bad.write_text("candidate,policymaker,driver,cyclist\nA,0.1,x,0.3\n")
    assert main(["inverse", "--scores", str(bad), "--observed", "A"]) == 2
    assert "expected a number" in capsys.readouterr().err
    assert main(["inverse", "--observed", "A"]) == 2
    assert main(["inverse", EXAMPLE, "--observed", "T1", "--order", "driver"]) == 2


def _one_line_error(capsys, *fragments):
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in captured.err, captured.err
    for fragment in fragments:
        assert fragment in err[0], err[0]
    return err[0]


def test_cli_ranges_sizes_and_outputs_refused_up_front(tmp_path, capsys):
    csv = tmp_path / "scores.csv"
    csv.write_text("candidate,policymaker,driver,cyclist\nA,0.9,0.2,0.5\nB,0.3,0.9,0.4\n")
    base = ["inverse", "--scores", str(csv), "--observed", "A", "--no-figure"]
    for value in ("1.5", "-0.1", "nan"):
        assert main(base + ["--threshold", value]) == 2
        _one_line_error(capsys, "--threshold")
    assert main(base + ["--bound", "cyclist=0.6:0.2"]) == 2
    _one_line_error(capsys, "--bound cyclist", "low <= high")
    assert main(base + ["--bound", "cyclist=-0.2:"]) == 2
    _one_line_error(capsys, "--bound cyclist")
    assert main(base + ["--resolution", "1000000"]) == 2
    _one_line_error(capsys, "--resolution", "memory")
    assert main(base + ["--resolution", "0"]) == 2
    _one_line_error(capsys, "--resolution", "integer >= 1")
    blocker = tmp_path / "file.txt"
    blocker.write_text("keep me")
    for out in (blocker, blocker / "sub"):
        assert main(base + ["--out", str(out)]) == 2
        _one_line_error(capsys, "--out", str(blocker))
        assert blocker.read_text() == "keep me"


def test_cli_duplicate_candidate_rows_refused_naming_both(tmp_path, capsys):
    csv = tmp_path / "dup.csv"
    csv.write_text(
        "candidate,policymaker,driver,cyclist\nA,0.9,0.2,0.5\nB,0.3,0.9,0.4\nA,0.1,0.1,0.1\n"
    )
    assert main(["inverse", "--scores", str(csv), "--observed", "A", "--no-figure"]) == 2
    line = _one_line_error(capsys, str(csv), "A")
    assert "2" in line and "4" in line  # both rows (file lines) are named
