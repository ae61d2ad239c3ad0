"""The view page's data and file (no browser: tests/test_view_browser.py opens the page).

Expected values come from the scene file, NumPy and the package's own analyses
(``evaluate``, ``winner_regions``, ``consistent_region``), which the page only embeds.
"""

import json
import re
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from jaxreasons import InputError
from jaxreasons.cli import main
from jaxreasons.engine._evaluate import evaluate
from jaxreasons.io._scenario_file import load_scenario, scenario_from_dict
from jaxreasons.view import view_data
from jaxreasons.view._data import slice_scores
from jaxreasons.weights import winner_regions

EXAMPLE = Path(str(resources.files("jaxreasons.data") / "example.json"))
REAL = Path(str(resources.files("jaxreasons.data") / "real_scene.json"))


@pytest.fixture(scope="module")
def example():
    scenario = load_scenario(EXAMPLE)
    return scenario, view_data(scenario)


def test_data_embeds_the_scene_and_its_scores(example):
    scenario, data = example
    raw = json.loads(EXAMPLE.read_text())
    ox, oy = scenario.origin
    assert data["candidates"] == list(raw["candidates"])
    assert data["agents"] == ["policymaker", "driver", "cyclist"]
    S = np.asarray(evaluate(scenario).agent_scores)
    assert np.array_equal(np.asarray(data["S"]), S.astype(np.float64))  # exact values
    for k, name in enumerate(raw["candidates"]):
        np.testing.assert_allclose(
            data["x"][k], np.array(raw["candidates"][name]["x"]) - ox, atol=6e-4
        )
        np.testing.assert_allclose(
            data["y"][k], np.array(raw["candidates"][name]["y"]) - oy, atol=6e-4
        )
    (line,) = data["road"]
    assert line["kind"] == "no_passing"
    np.testing.assert_allclose(line["x"], np.array(raw["road"]["divider"])[:, 0] - ox, atol=6e-4)
    (cyc,) = data["entities"]
    assert cyc["type"] == "cyclist" and cyc["point"] and (cyc["length"], cyc["width"]) == (1.8, 0.6)
    np.testing.assert_allclose(cyc["x"], np.array(raw["entities"]["cyclist"]["x"]) - ox, atol=6e-4)
    assert data["d_th"] == raw["parameters"]["d_th"]
    assert data["steps"] == len(raw["candidates"]["T1"]["x"]) and data["dt"] == pytest.approx(0.1)
    # per-step values f(t): the mean over the steps is the reason value F (phi = mean)
    f = np.asarray(data["f"])
    np.testing.assert_allclose(f.mean(axis=2), np.asarray(data["F"]), atol=2e-5)
    assert [r["agent"] for r in data["reasons"]] == [0, 1, 2]


def test_regions_are_the_exact_winner_regions(example):
    scenario, data = example
    S = np.asarray(data["S"])
    exact = [r for r in winner_regions(S, scenario.candidate_names) if r.can_win]
    assert [r["name"] for r in data["regions"]] == [r.name for r in exact]
    for mine, ref in zip(data["regions"], exact, strict=True):
        np.testing.assert_array_equal(mine["vertices"], ref.vertices)
        # NumPy: the candidate wins at its region's centroid
        assert int(np.argmax(S @ np.asarray(mine["centroid"]))) == mine["index"]
    assert sum(r["area"] for r in data["regions"]) == pytest.approx(1.0)


def test_consistent_region_of_the_observed_choice_is_the_inverse_one():
    """'auto': the observed candidate's exact winner region, which is what
    consistent_region's exact polytope is for one scene."""
    from jaxreasons.inverse import consistent_region
    from jaxreasons.weights import polygon_area3

    raw = json.loads(EXAMPLE.read_text())
    raw["observed"] = "T2"
    scenario = scenario_from_dict(raw)
    data = view_data(scenario)
    (overlay,) = data["overlays"]
    assert overlay["kind"] == "consistent" and overlay["label"] == "consistent with T2"
    S = np.asarray(data["S"])
    inv = consistent_region(S, 1, num_starts=16, lattice=4, steps=50)
    assert inv.exact_area == pytest.approx(polygon_area3(overlay["vertices"]), rel=1e-9)
    assert data["observed"] == 1
    # an extra polygon (e.g. a credible region) is kept as given, after the consistent one
    tri = [[0.2, 0.3, 0.5], [0.3, 0.3, 0.4], [0.25, 0.4, 0.35]]
    data = view_data(scenario, regions=[("credible 90%", tri)])
    assert [o["kind"] for o in data["overlays"]] == ["consistent", "extra"]
    assert data["overlays"][1] == {"label": "credible 90%", "kind": "extra", "vertices": tri}


def test_slice_of_four_agents():
    scenario = load_scenario(REAL)
    data = view_data(scenario, slice_agents=["driver", "cyclists", "oncoming_driver"])
    S, w = np.asarray(data["S"]), np.asarray(data["weights"])
    assert data["slice"] == [1, 2, 3]
    S3 = slice_scores(S, [1, 2, 3], w)
    # on the slice S.w == S'.u (NumPy, at a point of the slice)
    u = np.array([0.2, 0.5, 0.3])
    full = w.copy()
    full[[1, 2, 3]] = (1 - w[0]) * u
    np.testing.assert_allclose(S @ full, S3 @ u, atol=1e-12)
    exact = [r.name for r in winner_regions(S3, scenario.candidate_names) if r.can_win]
    assert [r["name"] for r in data["regions"]] == exact
    assert data["overlays"] == []  # n = 4: no consistent polygon on a slice


@pytest.mark.parametrize(
    "kwargs, field, text",
    [
        ({"regions": [("x", [[0.5, 0.5, 0.0], [0.5, 0.6, 0.0]])]}, "regions[0]", "(V, 3)"),
        ({"regions": [("x", [[0.5, 0.6, 0.1]] * 3)]}, "regions[0]", "points of the simplex"),
        ({"regions": ["just a label"]}, "regions[0]", "a (label, vertices) pair"),
        ({"slice_agents": ["driver", "cyclist"]}, "slice_agents", "3"),
        ({"slice_agents": ["driver", "cyclist", "nobody"]}, "slice_agents", "agents of the scene"),
    ],
)
def test_bad_options(example, kwargs, field, text):
    scenario, _ = example
    with pytest.raises(InputError) as err:
        view_data(scenario, **kwargs)
    assert err.value.field == field and text in str(err.value)


def test_page_is_one_offline_file(tmp_path, capsys):
    pytest.importorskip("plotly", reason='needs the view extra (pip install "jaxreasons[view]")')
    import base64
    import gzip

    import plotly.offline

    out = tmp_path / "page.html"
    assert main(["view", str(EXAMPLE), "--out", str(out), "--weights", "0.2,0.6,0.2"]) == 0
    said = capsys.readouterr().out
    assert said.startswith(f"wrote {out}") and "4 candidates, 101 steps, 4 winner regions" in said
    text = out.read_text(encoding="utf-8")
    # nothing is fetched: no src or href to another file or host
    assert not re.search(r"""(src|href)\s*=\s*["'](?!#)""", text, re.I)
    assert "http://" not in text.split('id="jr-plotly"')[0]
    # the embedded plotly.js is the package's own, unpacked
    packed = re.search(r'id="jr-plotly"[^>]*>([^<]+)<', text).group(1)
    assert gzip.decompress(base64.b64decode(packed)).decode() == plotly.offline.get_plotlyjs()
    data = json.loads(re.search(r'id="jr-data">(.*?)</script>', text, re.S).group(1))
    assert data["weights"] == pytest.approx([0.2, 0.6, 0.2])
    assert data["title"] == "example.json"


def test_another_plotly_bundle_is_embedded_or_refused(tmp_path, capsys, monkeypatch):
    pytest.importorskip("plotly", reason='needs the view extra (pip install "jaxreasons[view]")')
    import base64
    import gzip

    import plotly.offline

    # a bundle of the plotly.js banner and the traces the page needs (as a partial bundle has)
    full = plotly.offline.get_plotlyjs()
    code = full.replace("plotly.js v", "plotly.js (cartesian - minified) v", 1)  # its banner
    assert code != full
    bundle = tmp_path / "plotly-cartesian.min.js"
    bundle.write_text(code, encoding="utf-8")
    monkeypatch.setenv("JAXREASONS_PLOTLY_JS", str(bundle))
    out = tmp_path / "page.html"
    assert main(["view", str(EXAMPLE), "--out", str(out)]) == 0
    capsys.readouterr()
    packed = re.search(r'id="jr-plotly"[^>]*>([^<]+)<', out.read_text(encoding="utf-8")).group(1)
    assert gzip.decompress(base64.b64decode(packed)).decode() == code
    for content, got in (("var x = 1;", "not such a bundle"), (None, "not found")):
        wrong = tmp_path / "wrong.js"
        if content is None:
            wrong.unlink(missing_ok=True)
        else:
            wrong.write_text(content, encoding="utf-8")
        monkeypatch.setenv("JAXREASONS_PLOTLY_JS", str(wrong))
        page = tmp_path / "refused.html"
        assert main(["view", str(EXAMPLE), "--out", str(page)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("jaxreasons view: error: JAXREASONS_PLOTLY_JS: expected ")
        assert got in err and err.count("\n") == 1
        assert not page.exists()


def test_missing_plotly_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "plotly", None)  # import plotly fails, as when absent
    out = tmp_path / "page.html"
    assert main(["view", str(EXAMPLE), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (
        'jaxreasons view: error: plotly: expected the "view" extra: '
        'pip install "jaxreasons[view]", got not installed\n'
    )
    assert not out.exists()


@pytest.mark.parametrize(
    "extra, text",
    [
        (["--slice", "driver,cyclist"], "--slice: expected three comma-separated agent names"),
        (["--slice", "a,b,c"], "--slice: expected agents of the scene"),
        (["--region", "nolabel"], "--region: expected LABEL=FILE"),
        (["--weights", "0.5,0.6,0.2"], "--weights: expected weights summing to 1"),
    ],
)
def test_cli_errors(tmp_path, capsys, extra, text):
    pytest.importorskip("plotly", reason='needs the view extra (pip install "jaxreasons[view]")')
    out = tmp_path / "page.html"
    assert main(["view", str(EXAMPLE), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and text in err, err
    assert not out.exists()


def test_cli_region_file_and_out_checks(tmp_path, capsys):
    pytest.importorskip("plotly", reason='needs the view extra (pip install "jaxreasons[view]")')
    region = tmp_path / "credible.json"
    region.write_text(
        json.dumps({"vertices": [[0.2, 0.3, 0.5], [0.3, 0.3, 0.4], [0.25, 0.4, 0.35]]})
    )
    out = tmp_path / "page.html"
    assert main(["view", str(EXAMPLE), "--out", str(out), "--region", f"credible={region}"]) == 0
    text = out.read_text(encoding="utf-8")
    data = json.loads(re.search(r'id="jr-data">(.*?)</script>', text, re.S).group(1))
    assert [o["label"] for o in data["overlays"]] == ["credible"]
    capsys.readouterr()
    assert main(["view", str(EXAMPLE), "--out", str(tmp_path)]) == 2
    assert "--out: expected a file path" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([[0.5, 0.7, 0.1], [0.2, 0.2, 0.6], [0.1, 0.1, 0.8]]))
    assert main(["view", str(EXAMPLE), "--out", str(out), "--region", f"r={bad}"]) == 2
    assert "--region: expected points of the simplex" in capsys.readouterr().err


def _page_data(path):
    text = Path(path).read_text(encoding="utf-8")
    return json.loads(re.search(r'id="jr-data">(.*?)</script>', text, re.S).group(1))


def test_inverse_out_writes_the_page_with_the_consistent_region(tmp_path, capsys):
    pytest.importorskip("plotly", reason='needs the view extra (pip install "jaxreasons[view]")')
    from jaxreasons.weights import polygon_area3

    out = tmp_path / "inv"
    argv = ["inverse", str(EXAMPLE), "--observed", "T4", "--out", str(out), "--resolution", "30"]
    assert main(argv) == 0
    assert f"wrote view: {out / 'view.html'}" in capsys.readouterr().out
    data = _page_data(out / "view.html")
    report = json.loads((out / "inverse.json").read_text())
    (overlay,) = data["overlays"]
    assert overlay["label"] == "consistent with the observation"
    assert overlay["vertices"] == report["region"]["exact_vertices"]
    assert polygon_area3(overlay["vertices"]) == pytest.approx(report["region"]["exact_area"])
    assert data["observed"] == 3


def test_inverse_likelihood_out_draws_the_logit_region_on_the_page(tmp_path, capsys):
    pytest.importorskip("plotly", reason='needs the view extra (pip install "jaxreasons[view]")')
    out = tmp_path / "inv"
    argv = ["inverse", str(EXAMPLE), "--observed", "T1", "--likelihood", "--out", str(out)]
    assert main(argv) == 0
    data = _page_data(out / "view.html")
    region = json.loads((out / "inverse.json").read_text())["max_likelihood"]["region"]
    (drawn,) = [o for o in data["overlays"] if o["label"] == "95% region (logit fit)"]
    np.testing.assert_allclose(drawn["vertices"], region["polygon"])
    assert np.allclose(np.sum(drawn["vertices"], axis=1), 1.0)


@pytest.mark.slow
def test_batch_index_links_the_worst_margin_and_most_contested_scenes(tmp_path, capsys):
    pytest.importorskip("plotly", reason='needs the view extra (pip install "jaxreasons[view]")')
    pq = pytest.importorskip("pyarrow.parquet")
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    raw = json.loads(EXAMPLE.read_text())
    for name, w in (("a", [0.2, 0.6, 0.2]), ("b", [1 / 3, 1 / 3, 1 / 3]), ("c", [0.1, 0.3, 0.6])):
        raw["weights"] = dict(zip(["policymaker", "driver", "cyclist"], w, strict=True))
        (scenes / f"{name}.json").write_text(json.dumps(raw))
    table, index = tmp_path / "r.parquet", tmp_path / "index"
    argv = ["batch", "evaluate", str(scenes), "--out", str(table), "--index", str(index)]
    assert main([*argv, "--index-count", "2"]) == 0
    assert f"wrote {index / 'index.html'} and " in capsys.readouterr().out
    rows = pq.read_table(table).to_pylist()
    text = (index / "index.html").read_text(encoding="utf-8")
    worst, contested = text.split("Most contested")
    by_margin = [r["scene"] for r in sorted(rows, key=lambda r: r["margin"])[:2]]
    by_radius = [r["scene"] for r in sorted(rows, key=lambda r: r["stability_radius"])[:2]]
    assert re.findall(r">(\w)</a>", worst) == by_margin
    assert re.findall(r">(\w)</a>", contested) == by_radius
    for href in set(re.findall(r'href="([^"]+)"', text)):
        data = _page_data(index / href)
        row = next(r for r in rows if f"scene_{r['index']:06d}.html" == href)
        assert data["weights"] == pytest.approx(row["weights"])


def test_the_view_module_and_the_parser_import_no_plotly():
    import subprocess

    code = (
        "import sys, jaxreasons.view, jaxreasons.cli._main as m; m.build_parser(); "
        "print(sys.modules.get('plotly') is not None)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"]
