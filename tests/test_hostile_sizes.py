"""Class 2: every size gets a preflight: it fits, it streams with progress, or it is refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _hostile import refused

import jaxreasons as jr
from jaxreasons import _checks as check
from jaxreasons.io import _sweep_def as sweep_def
from jaxreasons.io import _sweep_plan as sweep_plan

MATRIX = "matrix = [[0.1, 0.9], [0.8, 0.2], [0.5, 0.5]]"
WEIGHTS = f'kind = "weights"\n[scores]\n{MATRIX}\n[weights]\n'


def _plan(text, k=3, n=2, itemsize=4, limit=None):
    return sweep_plan.plan_weights(sweep_def.parse_sweep_definition(text), k, n, itemsize, limit)


@pytest.mark.parametrize(
    "extra,field",
    [
        ("samples = 1_000_000_000_000", "weights.samples"),
        ("divisions = 1_000_000_000_000", "weights.divisions"),
        (
            "divisions = 4\nacceptability_samples = 1_000_000_000_000",
            "weights.acceptability_samples",
        ),
        ("samples = 100_000_000\nchunk_size = 100_000_000", "weights.chunk_size"),
    ],
)
def test_weight_sizes_refused_with_estimate_and_limit(tmp_path, capsys, extra, field):
    text = WEIGHTS + extra + "\n[output]\nfigures = false\n"
    with pytest.raises(jr.InputError) as info:
        _plan(text)
    assert info.value.field == field
    assert "limit" in info.value.expected and (
        "estimated" in info.value.got or "needing" in info.value.got
    )
    toml = tmp_path / "s.toml"
    toml.write_text(text, encoding="utf-8")
    line = refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], field, tmp_path / "o")
    assert "limit" in line


def test_a_billion_samples_stream():
    plan = _plan(WEIGHTS + "samples = 1_000_000_000\n")
    assert plan.streamed and plan.points == 10**9
    small = _plan(WEIGHTS + "samples = 1000\n")
    assert not small.streamed and small.keep_scores


def test_streamed_sweep_counts_match_a_numpy_loop(tmp_path, capsys, monkeypatch):
    from jaxreasons.weights._simplex import dirichlet_blocks

    monkeypatch.setattr(check, "memory_limit", lambda: 10**6)
    toml = tmp_path / "s.toml"
    toml.write_text(
        WEIGHTS + "samples = 50_000\nseed = 7\nchunk_size = 256\n"
        "acceptability_samples = 0\n[output]\nfigures = false\n",
        encoding="utf-8",
    )
    out = tmp_path / "o"
    assert jr.cli.main(["sweep", str(toml), "--out", str(out)]) == 0
    assert "streaming 50,000 points" in capsys.readouterr().out
    assert not (out / "points.csv").exists()
    with np.load(out / "sweep.npz") as data:
        won, ties = data["points_won"], int(data["ties"])
    S = np.array([[0.1, 0.9], [0.8, 0.2], [0.5, 0.5]])
    w = np.concatenate(
        [
            np.asarray(b, np.float64)
            for b in dirichlet_blocks(7, 2, 50_000, sweep_plan.STREAM_BLOCK, dtype=np.float32)
        ]
    )
    # the documented tie rule: best - second <= 64 eps(float32) * |best| is a tie
    tol = 64 * float(np.finfo(np.float32).eps)
    counts, ref_ties = np.zeros(3, int), 0
    for row in w:
        values = sorted(((float(row @ s), -a) for a, s in enumerate(S)), reverse=True)
        if values[0][0] - values[1][0] <= tol * abs(values[0][0]):
            ref_ties += 1
        else:
            counts[-values[0][1]] += 1
    np.testing.assert_array_equal(won, counts)
    assert ties == ref_ties
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["streamed"] is True and summary["points"] == 50_000


def test_parameter_axis_sizes_refused(tmp_path, capsys, example_path):
    for axis, field in [
        (
            'name = "d_th"\nstart = 0.0\nstop = 1.0\nnum = 1_000_000_000_000',
            "parameters.axis[0].num",
        ),
        (
            'name = "d_th"\nstart = 0.0\nstop = 1.0\nnum = 3\n[[parameters.axis]]\n'
            'name = "t_th"\nstart = 0.0\nstop = 1.0\nnum = 10_000_000',
            "parameters.axis[1].num",
        ),
    ]:
        text = (
            f'kind = "parameters"\n[scores]\nscenario = "{example_path}"\n[parameters]\n'
            f"[[parameters.axis]]\n{axis}\n"
        )
        defn = sweep_def.parse_sweep_definition(text)
        with pytest.raises(jr.InputError) as info:
            sweep_plan.plan_parameters(defn, 4, 3, 101, 4)
        assert info.value.field == field
        toml = tmp_path / "p.toml"
        toml.write_text(text, encoding="utf-8")
        refused(capsys, ["sweep", toml, "--out", tmp_path / "o"], field, tmp_path / "o")


def test_reproduce_divisions_refused(tmp_path, capsys):
    refused(
        capsys,
        ["reproduce", "--divisions", "1000000", "--out", tmp_path / "o"],
        "--divisions",
        tmp_path / "o",
    )


def test_memory_limit_is_conservative():
    limit = check.memory_limit()
    assert 0 < limit <= check.MEMORY_CAP
    with pytest.raises(jr.InputError, match="needing about 2 GB"):
        check.fits_memory("x", 5, 2 * 2**30, limit=2**30)


def test_streamed_lattice_counts_match_a_numpy_loop(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(check, "memory_limit", lambda: 10**6)
    toml = tmp_path / "s.toml"
    toml.write_text(
        WEIGHTS + "divisions = 4000\nchunk_size = 256\nacceptability_samples = 0\n"
        "[output]\nfigures = false\n",
        encoding="utf-8",
    )
    out = tmp_path / "o"
    assert jr.cli.main(["sweep", str(toml), "--out", str(out)]) == 0
    assert "streaming 4,001 points" in capsys.readouterr().out
    with np.load(out / "sweep.npz") as data:
        won, ties = data["points_won"], int(data["ties"])
    S = np.array([[0.1, 0.9], [0.8, 0.2], [0.5, 0.5]])
    counts, ref_ties = np.zeros(3, int), 0
    tol = 64 * float(np.finfo(np.float32).eps)
    for i in range(4001):
        w = np.array([i / 4000, 1 - i / 4000], np.float32).astype(np.float64)
        values = sorted(((float(w @ s), -a) for a, s in enumerate(S)), reverse=True)
        # B = 0 on the two corners (a zero weight): every score is 0 there, a tie
        if min(w) == 0 or values[0][0] - values[1][0] <= tol * abs(values[0][0]):
            ref_ties += 1
        else:
            counts[-values[0][1]] += 1
    np.testing.assert_array_equal(won, counts)
    assert ties == ref_ties
