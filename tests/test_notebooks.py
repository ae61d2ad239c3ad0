"""Every notebook in notebooks/ runs as a script (headless), so none goes stale."""

import os
import runpy
from pathlib import Path

import pytest

# notebooks/ beside tests/: the checkout, or the sdist's copy that .ci/run tests the wheel from.
NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("[0-9]*.py"))


def test_there_are_notebooks_in_percent_format():
    jupytext = pytest.importorskip("jupytext")
    assert len(NOTEBOOKS) >= 3
    for path in NOTEBOOKS:
        nb = jupytext.read(path)
        kinds = {cell.cell_type for cell in nb.cells}
        assert {"markdown", "code"} <= kinds, path.name


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    if "commonroad" in path.read_text():
        pytest.importorskip(
            "commonroad", reason='needs the extra: pip install "jaxreasons[commonroad]"'
        )

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("JAXREASONS_NOTEBOOK_DIVISIONS", "12")
    monkeypatch.setenv("JAXREASONS_NOTEBOOK_LATTICE", "3")
    monkeypatch.setenv("JAXREASONS_NOTEBOOK_ALTERNATIVES", "12")
    try:
        runpy.run_path(str(path), run_name="__main__")
    finally:
        plt.close("all")
    written = [p for p in tmp_path.iterdir() if p.suffix == ".png"]
    assert written, "each notebook saves its figure"
    assert all(os.path.getsize(p) > 1000 for p in written)
