"""Class 8: nothing stray is left behind; SIGTERM cleans up like Ctrl-C; files get the umask."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time

import numpy as np
import pytest

from jaxreasons.cli import main
from jaxreasons.io._atomic import remove_stale, write_text

BIG = """kind = "weights"
[scores]
matrix = [[0.1, 0.9], [0.8, 0.2], [0.45, 0.55]]
[weights]
divisions = 500_000
acceptability_samples = 0
regions = false
[output]
figures = false
"""


def _hidden(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


@pytest.mark.slow
def test_sigterm_removes_the_temporary_file_and_a_rerun_succeeds(tmp_path, capsys):
    toml = tmp_path / "big.toml"
    toml.write_text(BIG, encoding="utf-8")
    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="ignore")
    argv = [sys.executable, "-m", "jaxreasons.cli", "sweep", str(toml), "--out", str(out)]
    proc = subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env
    )
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if out.is_dir() and _hidden(out):
                break
            time.sleep(0.005)
        assert proc.poll() is None, "the sweep finished before a temporary file was seen"
        assert _hidden(out), "no temporary file appeared in time"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, (proc.returncode, err)
    assert "Traceback" not in err and err.strip().endswith("terminated")
    assert _hidden(out) == []
    # The rerun in this process (x64 off, as in the child): the first run left nothing behind.
    capsys.readouterr()
    rerun = main(argv[3:])
    assert rerun == 0, capsys.readouterr().err
    assert _hidden(out) == []
    with np.load(out / "sweep.npz") as data:
        assert data["winner"].shape == (500_001,)
    with open(out / "points.csv", encoding="utf-8") as fh:
        assert sum(1 for _ in fh) == 500_002


def test_a_rerun_removes_stale_temporary_files(tmp_path, capsys):
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nmatrix = [[0.1, 0.9], [0.8, 0.2]]\n'
        "[weights]\ndivisions = 4\nacceptability_samples = 0\n[output]\n"
        "figures = false\n",
        encoding="utf-8",
    )
    out = tmp_path / "o"
    out.mkdir()
    dead = 2**22 + 12345  # above Linux's largest pid: no such process
    stale = out / f".sweep.npz.{dead}.k2j4h1x9.npz"
    stale.write_bytes(b"half")
    live = out / f".sweep.npz.{os.getppid()}.a1b2c3d4.npz"
    live.write_bytes(b"someone else's")
    other = out / ".keep-me"
    other.write_text("not ours\n", encoding="utf-8")
    assert main(["sweep", str(toml), "--out", str(out)]) == 0
    assert not stale.exists() and live.exists() and other.exists()
    assert remove_stale(out / "sweep.npz") == []


@pytest.mark.parametrize(
    "umask,mode", [(0o022, 0o644), (0o027, 0o640), (0o077, 0o600), (0o002, 0o664)]
)
def test_files_get_the_umask(tmp_path, capsys, umask, mode):
    old = os.umask(umask)
    try:
        path = write_text(tmp_path / "a.txt", "x\n")
        assert stat.S_IMODE(path.stat().st_mode) == mode
        toml = tmp_path / "s.toml"
        toml.write_text(
            'kind = "weights"\n[scores]\nmatrix = [[0.1, 0.9], [0.8, 0.2]]\n'
            "[weights]\ndivisions = 4\nacceptability_samples = 0\n[output]\n"
            "figures = false\n",
            encoding="utf-8",
        )
        assert main(["sweep", str(toml), "--out", str(tmp_path / "o")]) == 0
    finally:
        os.umask(old)
    for path in (tmp_path / "o").iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == mode, path


def test_failed_writer_leaves_nothing(tmp_path):
    from jaxreasons.io._atomic import write_with

    (tmp_path / "r.txt").write_text("old\n", encoding="utf-8")

    def broken(tmp):
        tmp.write_text("half", encoding="utf-8")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_with(tmp_path / "r.txt", broken)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.txt"]
    assert (tmp_path / "r.txt").read_text(encoding="utf-8") == "old\n"


def test_outputs_never_overwrite_inputs(tmp_path, capsys, example_path):
    from _hostile import refused

    scenario = tmp_path / "scene.json"
    scenario.write_bytes(example_path.read_bytes())
    refused(capsys, ["evaluate", scenario, "--out", scenario], "--out", scenario)
    scores = tmp_path / "regions.csv"
    scores.write_text("c,a,b\nX,0.1,0.9\nY,0.8,0.2\n", encoding="utf-8")
    toml = tmp_path / "s.toml"
    toml.write_text(
        'kind = "weights"\n[scores]\nfile = "regions.csv"\n[weights]\ndivisions = 4\n',
        encoding="utf-8",
    )
    refused(capsys, ["sweep", toml, "--out", tmp_path], "--out", tmp_path)


def test_sigterm_right_after_the_temporary_file_is_created_removes_it(tmp_path, monkeypatch):
    """The gap between creating the temporary file and writing it: SIGTERM delivered by the
    very system call that creates the file (``os.open`` with ``O_CREAT``, whatever calls it)
    must find the file registered for cleanup, so nothing is left behind."""
    from jaxreasons.io._atomic import Terminated

    original = os.open
    created = []

    def open_then_signal(file, flags, *args, **kwargs):
        fd = original(file, flags, *args, **kwargs)
        if flags & os.O_CREAT and not created:
            created.append(file)
            os.kill(os.getpid(), signal.SIGTERM)
        return fd

    monkeypatch.setattr(os, "open", open_then_signal)
    previous = signal.signal(signal.SIGTERM, signal.SIG_DFL)  # so the writer installs its own
    try:
        with pytest.raises(Terminated) as info:
            write_text(tmp_path / "out.txt", "never written")
    finally:
        signal.signal(signal.SIGTERM, previous)
        monkeypatch.undo()
    assert created and info.value.code == 143
    assert list(tmp_path.iterdir()) == []
