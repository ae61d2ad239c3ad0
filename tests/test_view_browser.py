"""The view page in a real browser: Debian's chromium, headless, driven by playwright.

One browser for the module. The expected answers come from NumPy on the scene's score matrix
(arg max of S.w) and from the package's Python functions (winner_regions, stability_radius),
never from the page. Skips, with the reason, where plotly, playwright or chromium is missing.
The screenshots are written to $JAXREASONS_VIEW_SHOTS (default: the test's temporary folder)
for a person to look at.
"""

import json
import os
import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("plotly", reason='needs the view extra (pip install "jaxreasons[view]")')
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="needs playwright (the test extra) to drive the browser"
)

CHROMIUM = next(
    (p for p in (os.environ.get("CHROMIUM"), "/usr/bin/chromium") if p and Path(p).is_file()),
    shutil.which("chromium"),
)
if CHROMIUM is None:
    pytest.skip(
        "no chromium browser installed (apt-get install chromium; .ci/run installs it)",
        allow_module_level=True,
    )

from jaxreasons.engine._evaluate import evaluate  # noqa: E402
from jaxreasons.io._scenario_file import load_scenario  # noqa: E402
from jaxreasons.view import view_data, write_view  # noqa: E402
from jaxreasons.view._data import slice_scores  # noqa: E402
from jaxreasons.weights import stability_radius, winner_regions  # noqa: E402

READY = (
    "window.jrReady === true || "
    "document.getElementById('jr-status').textContent.startsWith('error')"
)


def _data_file(name):
    return Path(str(resources.files("jaxreasons.data") / name))


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    folder = os.environ.get("JAXREASONS_VIEW_SHOTS")
    path = Path(folder) if folder else tmp_path_factory.mktemp("view-shots")
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


class Page:
    """A page opened in the browser, with every console error and page error kept."""

    def __init__(self, browser, path):
        self.page = browser.new_page(viewport={"width": 1500, "height": 1100})
        self.errors = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(Path(path).as_uri())
        self.page.wait_for_function(READY, timeout=120_000)

    def status(self):
        return self.page.text_content("#jr-status")


@pytest.fixture(scope="module")
def example(browser, tmp_path_factory):
    path = _data_file("example.json")
    scenario = load_scenario(path)
    S = np.asarray(evaluate(scenario).agent_scores, np.float64)
    page_path = tmp_path_factory.mktemp("view") / "example.html"
    write_view(page_path, scenario)
    page = Page(browser, page_path)
    yield page, scenario, S
    page.page.close()


def _label_centre(page, name):
    """The centre (page px) of the map's text label of candidate ``name``, as plotly drew it."""
    box = page.page.evaluate(
        """(name) => {
            const t = Array.from(document.querySelectorAll('#jr-map text'))
                .find(e => e.textContent === name);
            const r = t.getBoundingClientRect();
            return [r.left + r.width / 2 + window.scrollX, r.top + r.height / 2 + window.scrollY];
        }""",
        name,
    )
    return box


def test_opens_without_errors_and_selects_the_argmax(example):
    page, scenario, S = example
    assert page.status().startswith("ready"), page.status()
    assert page.errors == []
    w = np.asarray(scenario.weights, np.float64)
    best = int(np.argmax(S @ w))
    assert page.page.text_content("#jr-selected") == scenario.candidate_names[best]


@pytest.mark.parametrize("name", ["T2", "T1", "T3"])
def test_click_inside_a_winner_region_reads_back_its_winner(example, shots, name):
    page, scenario, S = example
    x, y = _label_centre(page, name)
    page.page.mouse.click(x, y)
    page.page.wait_for_function("window.jr.timings.updates.length > 0")
    w = np.array(page.page.evaluate("window.jr.w"))
    assert w.sum() == pytest.approx(1.0) and np.all(w > 0)
    scores = S @ w
    assert int(np.argmax(scores)) == scenario.candidate_names.index(name)  # NumPy's winner
    assert page.page.text_content("#jr-winner") == name
    assert page.page.text_content("#jr-selected") == name
    # the highlighted path is the winner's
    assert page.page.evaluate("window.jr.drawn.selected") == scenario.candidate_names.index(name)
    assert page.errors == []
    if name == "T2":
        page.page.screenshot(path=str(shots / "view-example-T2.png"), full_page=True)


def test_hover_margin_and_radius_match_the_package(example):
    page, scenario, S = example
    for w in ([0.5, 0.3, 0.2], [0.2, 0.6, 0.2], [0.1, 0.1, 0.8]):
        got = page.page.evaluate(
            "(w) => { const d = window.jr.describe(w); "
            "return [d.ev.winner, d.ev.margin, d.radius, d.across]; }",
            w,
        )
        r = stability_radius(S, np.array(w))
        wa = np.array(w)
        b = (1 - np.sqrt(np.mean((wa - 1 / 3) ** 2)) / np.sqrt(3 / 9)) * np.min(wa * 3)
        final = np.sort(b * (S @ wa))
        assert got[0] == int(r.winner) == int(np.argmax(S @ wa))
        assert got[1] == pytest.approx(final[-1] - final[-2], rel=1e-9)
        assert got[2] == pytest.approx(float(r.radius), rel=1e-9, abs=1e-12)
        assert got[3] == int(r.across)
    # a real hover: the tip names the winner under the mouse
    x, y = _label_centre(page, "T1")
    page.page.mouse.move(x, y)
    tip = page.page.text_content("#jr-tip")
    assert page.page.is_visible("#jr-tip") and tip.startswith("T1") and "stability radius" in tip


def test_page_regions_are_the_exact_ones(example):
    page, scenario, S = example
    exact = {r.name: r.area for r in winner_regions(S, scenario.candidate_names) if r.can_win}
    drawn = page.page.evaluate(
        "() => window.jr.regions.map(r => [window.jr.D.candidates[r.index], r.area])"
    )
    assert dict(drawn) == pytest.approx(exact, rel=1e-9)
    # the page's own clipping (used for n > 3 slices) agrees with winner_regions
    clipped = page.page.evaluate(
        "() => regions3(window.jr.model.S, window.jr.K)"
        ".map(r => [window.jr.D.candidates[r.index], r.area])"
    )
    assert dict(clipped) == pytest.approx(exact, rel=1e-7)


def test_time_slider_moves_the_road_users(example, shots):
    page, scenario, S = example
    page.page.locator("#jr-t").fill("50")
    page.page.wait_for_function("window.jr.t === 50")
    assert "t = 5.00 s" in page.page.text_content("#jr-t-label")
    placed = page.page.evaluate("window.jr.placed")
    raw = json.loads(_data_file("example.json").read_text())
    ox, oy = scenario.origin
    assert [p["name"] for p in placed] == ["cyclist"]
    assert placed[0]["x"] == pytest.approx(raw["entities"]["cyclist"]["x"][50] - ox, abs=1e-3)
    assert placed[0]["y"] == pytest.approx(raw["entities"]["cyclist"]["y"][50] - oy, abs=1e-3)
    # something is painted on the canvas where the cyclist is
    alpha = page.page.evaluate(
        """(p) => { const c = document.getElementById('jr-canvas');
            const r = window.devicePixelRatio || 1;
            return c.getContext('2d').getImageData(Math.round(p.px * r), Math.round(p.py * r),
                1, 1).data[3]; }""",
        placed[0],
    )
    assert alpha > 100
    other = next(c for c in scenario.candidate_names if c != page.page.text_content("#jr-selected"))
    page.page.select_option("#jr-pick", label=other)
    assert f"clicked {other}" in page.page.text_content("#jr-table")
    assert page.errors == []
    page.page.screenshot(path=str(shots / "view-example-t5.png"), full_page=True)


def test_slice_sliders_recompute_the_exact_regions(browser, tmp_path, shots):
    """n = 4: moving the off-slice agent's slider redraws the slice's regions; they are the
    winner regions of the slice's score matrix at the new weights (Python)."""
    scenario = load_scenario(_data_file("real_scene.json"))
    data = view_data(scenario)
    S = np.asarray(data["S"])
    path = tmp_path / "real.html"
    write_view(path, scenario)
    page = Page(browser, path)
    try:
        assert page.errors == [] and page.status().startswith("ready")
        slider = page.page.locator("#jr-w-3")
        slider.fill("0.5")
        page.page.wait_for_function("Math.abs(window.jr.w[3] - 0.5) < 1e-9")
        page.page.wait_for_function("window.jr.timings.updates.length > 0")
        w = np.array(page.page.evaluate("window.jr.w"))
        assert w.sum() == pytest.approx(1.0)
        S3 = slice_scores(S, [0, 1, 2], w)
        exact = {r.name: r.area for r in winner_regions(S3, scenario.candidate_names) if r.can_win}
        drawn = page.page.evaluate(
            "() => window.jr.regions.map(r => [window.jr.D.candidates[r.index], r.area])"
        )
        assert dict(drawn) == pytest.approx(exact, rel=1e-7)
        assert (
            page.page.text_content("#jr-winner") == scenario.candidate_names[int(np.argmax(S @ w))]
        )
        assert page.errors == []
        page.page.screenshot(path=str(shots / "view-real-slice.png"), full_page=True)
    finally:
        page.page.close()


def test_clicking_a_trajectory_makes_it_the_clicked_candidate(example):
    page, scenario, S = example
    names = scenario.candidate_names
    # the last sample of each candidate, in page pixels, and the one lying alone (8 px)
    points = page.page.evaluate(
        """() => { const jr = window.jr, g = jr.axes(), box = jr.sceneDiv.getBoundingClientRect();
            return jr.D.x.map((xs, k) => {
                const t = xs.length - 1;
                return [box.left + window.scrollX + g.left + jr.toPixel.X(xs[t]),
                        box.top + window.scrollY + g.top + jr.toPixel.Y(jr.D.y[k][t])]; }); }"""
    )
    p = np.array(points)
    gap = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p)) * 1e9
    k = int(np.argmax(gap.min(axis=1)))
    assert gap[k].min() > 16
    page.page.mouse.click(*points[k])
    page.page.wait_for_function(f"window.jr.clicked === {k}")
    assert f"clicked {names[k]}" in page.page.text_content("#jr-table") or (
        page.page.text_content("#jr-selected") == names[k]
    )
    assert page.errors == []
