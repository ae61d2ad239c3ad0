"""Class 5: argument errors are one line (exit 2); the usage stays under --help."""

from __future__ import annotations

import pytest
from _hostile import refused, run_subprocess

from jaxreasons.cli import main


@pytest.mark.parametrize(
    "argv,field",
    [
        ([], "COMMAND"),
        (["evaluate"], "scenario"),
        (["nonsense"], "invalid choice"),
        (["evaluate", "x.json", "--bogus"], "--bogus"),
        (["evaluate", "x.json", "--phi", "median"], "--phi"),
        (["evaluate", "x.json", "--weights"], "--weights"),
        (["reproduce", "--divisions", "1e6"], "--divisions"),
        (["reproduce", "--divisions", "many"], "--divisions"),
        (["reproduce", "--dpi"], "--dpi"),
        (["sweep"], "file"),
        (["inverse", "--threshold"], "--threshold"),
    ],
)
def test_argument_errors_one_line(tmp_path, capsys, argv, field):
    line = refused(capsys, argv, field, tmp_path)
    assert "usage:" not in line and "--help" in line


def test_negative_numbers_are_values(tmp_path, capsys, example_path):
    out = tmp_path / "r.json"
    line = refused(
        capsys,
        ["evaluate", example_path, "--weights", "-0.2,0.6,0.6", "--out", out],
        "--weights",
        out,
    )
    assert ">= 0" in line and "-0.2" in line
    line = refused(capsys, ["evaluate", example_path, "--weights", "-.5,0.75,0.75"], "--weights")
    assert ">= 0" in line


def test_help_still_prints_usage(capsys):
    with pytest.raises(SystemExit) as info:
        main(["evaluate", "--help"])
    assert info.value.code == 0
    assert "usage: jaxreasons evaluate" in capsys.readouterr().out


def test_entry_point_one_line(tmp_path):
    proc = run_subprocess(["evaluate", "--weights", "-0.2,0.6,0.6"], cwd=tmp_path)
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr
    assert "scenario" in proc.stderr and not any(tmp_path.iterdir())
