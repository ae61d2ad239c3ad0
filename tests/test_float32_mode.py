"""The default user mode: the README's API path and the CLI in a fresh process with x64 off.

The rest of the suite runs under strict promotion (tests/conftest.py); here nothing of the
test configuration reaches the child: ``JAX_ENABLE_X64`` and the promotion settings are
removed from its environment, so it runs exactly as a user's script does. Its numbers are
checked against NumPy float64 references computed here from the child's own agent scores,
and against the engine in float64 in this process.
"""

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import jaxreasons as jr

F32 = {"rtol": 2e-5, "atol": 2e-6}

README_PATH = textwrap.dedent("""
    import json, sys
    import numpy as np
    import jax
    import jaxreasons as jr

    assert not jax.config.jax_enable_x64
    scenario = jr.load_scenario(sys.argv[1])
    result = jr.evaluate(scenario, weights=[0.2, 0.6, 0.2])
    S = jr.agent_scores(scenario)
    grid = jr.simplex_grid(3, 300)
    sweep = jr.sweep(S, grid)
    regions = jr.winner_regions(S)
    radius = jr.stability_radius(S, [1/3, 1/3, 1/3])
    shift = jr.inverse.minimal_shift(S, "T4")
    region = jr.inverse.consistent_region(S, "T4")
    case = jr.scenarios.overtaking()
    equal = jr.evaluate(case.scenario)
    sample = np.linspace(0, grid.shape[0] - 1, 2000).astype(int)
    out = {
        "dtypes": sorted({str(a.dtype) for a in (result.per_step, result.reason_values,
                          result.agent_scores, result.scores, S, grid, sweep.scores)}),
        "agent_scores": np.asarray(result.agent_scores).tolist(),
        "scores": np.asarray(result.scores).tolist(),
        "balance": float(result.balance),
        "selected": int(result.selected),
        "names": list(result.candidate_names),
        "formula": float(jr.balance([0.2, 0.6, 0.2])),
        "reported": float(jr.balance([0.2, 0.6, 0.2], variant="reported")),
        "S": np.asarray(S).tolist(),
        "grid": np.asarray(grid)[sample].tolist(),
        "winner": np.asarray(sweep.winner)[sample].tolist(),
        "margin": np.asarray(sweep.margin)[sample].tolist(),
        "win_fraction": [float(np.mean(np.asarray(sweep.winner) == k))
                         for k in range(S.shape[0])],
        "region_area": [float(r.area) for r in regions],
        "radius": float(np.asarray(radius.radius)),
        "shift_weight": np.asarray(shift.weight).tolist(),
        "shift_consistent": bool(shift.consistent),
        "region_points": int(np.asarray(region.points).shape[0]),
        "equal_selected": equal.selected_name,
    }
    print(json.dumps(out))
""")


def _user_env() -> dict[str, str]:
    env = {
        k: v for k, v in os.environ.items() if not k.startswith(("JAX_ENABLE_X64", "JAX_NUMPY_"))
    }
    env["MPLBACKEND"] = "Agg"
    env["JAX_PLATFORMS"] = "cpu"
    return env


def _cli() -> list[str]:
    script = Path(sys.executable).parent / "jaxreasons"
    if script.exists():
        return [str(script)]
    found = shutil.which("jaxreasons")
    assert found, "the jaxreasons console script is installed with the package"
    return [found]


def _run(argv, cwd, timeout=300):
    proc = subprocess.run(
        argv, capture_output=True, text=True, cwd=cwd, env=_user_env(), timeout=timeout
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def _numpy_balance(w, reported=False):
    w = np.asarray(w, dtype=np.float64)
    n = w.size
    w_star = np.full(n, 1.0 / n)
    rms = np.sqrt(np.mean((w - w_star) ** 2))
    scale = 1.0 if reported else np.linalg.norm(w_star)
    return (1.0 - rms / scale) * np.min(w / w_star)


@pytest.fixture(scope="module")
def readme(example_path, tmp_path_factory):
    cwd = tmp_path_factory.mktemp("readme")
    proc = _run([sys.executable, "-c", README_PATH, str(example_path)], cwd)
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.numerics
@pytest.mark.slow
def test_readme_path_runs_in_float32(readme):
    assert readme["dtypes"] == ["float32"]
    np.testing.assert_allclose(readme["formula"], 0.40404, atol=5e-6)
    np.testing.assert_allclose(readme["formula"], _numpy_balance([0.2, 0.6, 0.2]), **F32)
    np.testing.assert_allclose(readme["reported"], _numpy_balance([0.2, 0.6, 0.2], True), **F32)
    S = np.asarray(readme["agent_scores"], dtype=np.float64)
    w = np.array([0.2, 0.6, 0.2])
    expected = _numpy_balance(w) * (S @ w)
    np.testing.assert_allclose(readme["scores"], expected, **F32)
    np.testing.assert_allclose(readme["balance"], _numpy_balance(w), **F32)
    assert readme["selected"] == int(np.argmax(expected))
    assert readme["equal_selected"] == "T1"


@pytest.mark.numerics
@pytest.mark.slow
@pytest.mark.x64
def test_float32_scores_match_the_float64_engine(readme, example_path):
    S64 = np.asarray(jr.agent_scores(jr.load_scenario(example_path)))
    assert S64.dtype == np.float64
    np.testing.assert_allclose(readme["S"], S64, **F32)


@pytest.mark.numerics
@pytest.mark.slow
def test_float32_sweep_and_regions_against_numpy(readme):
    S = np.asarray(readme["S"], dtype=np.float64)
    grid = np.asarray(readme["grid"], dtype=np.float64)
    scores = np.array([_numpy_balance(w) for w in grid])[:, None] * (grid @ S.T)
    ranked = np.sort(scores, axis=1)
    clear = (ranked[:, -1] - ranked[:, -2]) > 1e-4
    assert clear.sum() > 1000
    np.testing.assert_array_equal(
        np.asarray(readme["winner"])[clear], np.argmax(scores, axis=1)[clear]
    )
    np.testing.assert_allclose(
        np.asarray(readme["margin"])[clear],
        (ranked[:, -1] - ranked[:, -2])[clear],
        rtol=1e-4,
        atol=2e-6,
    )
    # Exact region areas (fractions of the simplex) against the 300-division lattice's shares.
    area = np.asarray(readme["region_area"])
    np.testing.assert_allclose(area.sum(), 1.0, atol=1e-6)
    np.testing.assert_allclose(area, readme["win_fraction"], atol=0.02)
    # The stability radius at equal weights: the winner there holds within it.
    assert readme["radius"] > 0
    names = readme["names"]
    t4 = names.index("T4")
    shifted = np.asarray(readme["shift_weight"], dtype=np.float64)
    assert readme["shift_consistent"]
    at_shift = S @ shifted
    assert at_shift[t4] >= at_shift.max() - 1e-5
    assert readme["region_points"] > 0


@pytest.mark.slow
def test_cli_evaluate_in_float32(example_path, tmp_path):
    proc = _run(
        [*_cli(), "evaluate", str(example_path), "--weights", "0.2,0.6,0.2", "--json"], tmp_path
    )
    report = json.loads(proc.stdout)
    np.testing.assert_allclose(report["balance"], _numpy_balance([0.2, 0.6, 0.2]), **F32)
    scores = [report["candidates"][name]["score"] for name in ("T1", "T2", "T3", "T4")]
    assert report["selected"] == ("T1", "T2", "T3", "T4")[int(np.argmax(scores))]


@pytest.mark.slow
def test_cli_reproduce_in_float32(tmp_path):
    """The Quick start's command. (tests/test_cli_sweep.py and tests/test_cli_inverse.py run
    the other commands with x64 off in this process.)"""
    _run(
        [
            *_cli(),
            "reproduce",
            "--out",
            str(tmp_path / "reproduce"),
            "--divisions",
            "12",
            "--dpi",
            "60",
        ],
        tmp_path,
    )
    out = tmp_path / "reproduce"
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert report["equal_weights"]["selected"] == "T1"
    # Every promised file (tests/test_reproduce.py checks the numbers, in float64).
    figures = ("scenario", "timeline", "balance", "weight_map")
    expected = {f"{f}.{ext}" for f in figures for ext in ("png", "pdf")}
    # and the interactive page where the view extra is installed (docs/view.md)
    page = {"view.html"} if importlib.util.find_spec("plotly") is not None else set()
    assert {p.name for p in out.iterdir()} == expected | {"report.md", "report.json"} | page
    assert set(report["figures"]) == expected
    for f in figures:
        assert (out / f"{f}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / f"{f}.pdf").read_bytes()[:5] == b"%PDF-"
    assert (out / "weight_map.png").stat().st_size > 1000
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "| T1 |" in md and "claims" in md
    if page:  # the page's embedded data (tests/test_view.py tests the page itself)
        text = (out / "view.html").read_text(encoding="utf-8")
        data = json.loads(re.search(r'id="jr-data">(.*?)</script>', text, re.S).group(1))
        assert data["candidates"] == ["T1", "T2", "T3", "T4"]
        assert data["title"] == "reproduce (paper preset)"
