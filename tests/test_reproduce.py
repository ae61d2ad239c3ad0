"""`jaxreasons reproduce`: every promised file, the report's numbers equal the engine's."""

import json

import numpy as np
import pytest

import jaxreasons
from jaxreasons import cli
from jaxreasons.paper import AUTHORS_TABLE, reproduce
from jaxreasons.scenarios import overtaking

# End to end, with float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = [pytest.mark.x64, pytest.mark.slow]


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "out"
    # The figures are checked on the float32 run of the same command (tests/test_float32_mode.py).
    code = cli.main(["reproduce", "--out", str(out), "--divisions", "12", "--no-figures"])
    return code, out


def test_cli_writes_the_report_files(cli_run):
    code, out = cli_run
    assert code == 0
    assert {p.name for p in out.iterdir()} == {"report.md", "report.json"}
    md = (out / "report.md").read_text()
    assert "| T1 |" in md and "claims" in md
    assert json.loads((out / "report.json").read_text())["figures"] == []


def test_report_numbers_equal_the_engines(cli_run):
    _, out = cli_run
    report = json.loads((out / "report.json").read_text())
    case = overtaking()
    ev = jaxreasons.evaluate(case.scenario)
    s_i = np.asarray(ev.agent_scores, dtype=float)
    scores = np.asarray(ev.scores, dtype=float)
    for k, name in enumerate(ev.candidate_names):
        row = report["equal_weights"]["candidates"][name]
        for i, agent in enumerate(ev.agent_names):
            assert row[agent] == pytest.approx(s_i[k, i], rel=1e-12)
        assert row["score"] == pytest.approx(scores[k], rel=1e-12)
        table = next(r for r in report["table"] if r["candidate"] == name)
        assert table["score"] == pytest.approx(scores[k], rel=1e-12)
        assert tuple(table["authors"].values()) == AUTHORS_TABLE[name]
    assert report["equal_weights"]["selected"] == ev.selected_name
    assert report["trigger"]["time_s"] == pytest.approx(case.trigger_time)
    # claims follow from the engine's numbers
    claims = {c["key"]: c["holds"] for c in report["claims"]}
    names = ev.candidate_names
    assert claims["equal-weights"] == (
        names[int(np.argmax(scores))] == "T1" and names[int(np.argmin(scores))] == "T4"
    )
    w = np.array([0.1, 0.8, 0.1])
    b = jaxreasons.balance(w)
    assert claims["strong-driver"] == (names[int(np.argmax(float(b) * s_i @ w))] == "T1")
    assert claims["edges-zero"] is True
    assert report["balance"]["point_formula"] == pytest.approx(0.40404, abs=5e-6)
    assert report["balance"]["point_reported"] == pytest.approx(0.487, abs=5e-4)
    area = sum(r["area"] for r in report["regions"] if r["can_win"])
    assert area == pytest.approx(1.0, abs=1e-9)


def test_sweep_matches_plain_numpy():
    rep = reproduce(divisions=10)
    s_i = np.asarray(rep.evaluation.agent_scores, dtype=float)
    w = rep.weights
    w_star = np.full(3, 1 / 3)
    rms = np.sqrt(np.mean((w - w_star) ** 2, axis=1))
    b = (1 - rms / np.linalg.norm(w_star)) * np.min(w / w_star, axis=1)
    np.testing.assert_allclose(
        np.asarray(rep.sweep.scores), b[:, None] * (w @ s_i.T), rtol=1e-12, atol=1e-12
    )
    text = rep.summary_text()
    assert "T1" in text and "trigger" in text


def test_cli_refuses_a_non_empty_folder(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    code = cli.main(["reproduce", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "--out" in err[0] and "--force" in err[0]
    assert (tmp_path / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_cli_force_writes_into_a_non_empty_folder(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    code = cli.main(
        ["reproduce", "--out", str(tmp_path), "--force", "--no-figures", "--divisions", "8"]
    )
    assert code == 0
    assert {"report.md", "report.json", "keep.txt"} <= {p.name for p in tmp_path.iterdir()}
    printed = capsys.readouterr().out
    assert "authors' code" in printed and "T4" in printed
