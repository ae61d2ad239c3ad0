"""The interactive page (``jaxreasons view``) of a 755-candidate x 31-step planner scene: the
time to write it, its size, and in headless chromium the time it takes to open and to
re-colour after a weight click.

The scene is :func:`benchmarks.workloads._view_scene.planner_scene` (the Frenetix log sample
plus frenetix samples, needs the ``commonroad`` and ``frenetix`` extras); the browser is
Debian's chromium driven by playwright (``--quick`` writes the paper's 4-candidate page and
runs no browser).
"""

from __future__ import annotations

import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from .._harness import fmt_time, markdown_table, time_python
from ._common import Config, Section, Target

#: The plan's targets: open (s), re-colour after a weight click (s), file size (bytes).
OPEN_TARGET_S = 2.0
RECOLOUR_TARGET_S = 0.050
SIZE_TARGET_BYTES = 5_000_000
#: Weight clicks timed per page (points spread over the map).
CLICKS = (
    (0.6, 0.2, 0.2),
    (0.2, 0.6, 0.2),
    (0.2, 0.2, 0.6),
    (0.45, 0.45, 0.1),
    (0.1, 0.45, 0.45),
    (0.34, 0.33, 0.33),
    (0.7, 0.1, 0.2),
    (0.15, 0.7, 0.15),
)
#: Page loads timed (fresh tab each, the browser already started).
OPENS = 5


def _chromium() -> str | None:
    for path in (os.environ.get("CHROMIUM"), "/usr/bin/chromium"):
        if path and Path(path).is_file():
            return path
    return shutil.which("chromium")


def _children_cpu() -> float:
    """CPU seconds (user + system) used so far by this process's live descendants (the
    browser's processes and playwright's driver), from /proc; 0 where there is no /proc."""
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    parent: dict[int, int] = {}
    cpu: dict[int, float] = {}
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid = int(entry.name)
        parent[pid] = int(fields[1])
        cpu[pid] = (int(fields[11]) + int(fields[12])) / tick
    me, total = os.getpid(), 0.0
    for pid in cpu:
        p = parent.get(pid)
        while p is not None and p > 1:
            if p == me:
                total += cpu[pid]
                break
            p = parent.get(p)
    return total


def plotly_only_page(path: Path) -> Path:
    """A page holding only the view page's packed plotly.js and its unpacking code (the
    baseline: what loading plotly.js itself costs)."""
    from importlib import resources

    from jaxreasons.view._page import _plotly_packed

    packed, _ = _plotly_packed()
    js = (resources.files("jaxreasons.view") / "view.js").read_text(encoding="utf-8")
    load = js[js.index("async function loadPlotly") : js.index("// ---- weight space")]
    path.write_text(
        '<!doctype html><html><body><script type="application/octet-stream" id="jr-plotly">'
        f"{packed}</script><script>{load}(async () => {{ await loadPlotly(); "
        "window.jr = {timings: {open_ms: performance.now(), updates: []}}; "
        "window.jrReady = true; })();</script></body></html>",
        encoding="utf-8",
    )
    return path


def measure_page(path: Path, clicks=CLICKS, opens: int = OPENS) -> dict:
    """Open ``path`` ``opens`` times in headless chromium and click ``clicks`` weights on the
    map: wall times (s) from navigation to the page's ready flag, the page's own
    ``performance.now()`` at ready, and each click's re-colour time (the page's update path,
    from the click to the next animation frame after plotly has redrawn)."""
    from playwright.sync_api import sync_playwright

    chromium = _chromium()
    if chromium is None:
        raise RuntimeError("no chromium")
    out: dict = {"open_wall": [], "open_page": [], "open_cpu": [], "recolour": [], "click_cpu": []}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        try:
            for i in range(opens):
                page = browser.new_page(viewport={"width": 1500, "height": 1100})
                errors: list[str] = []
                page.on("pageerror", lambda e, errors=errors: errors.append(str(e)))
                cpu = _children_cpu()
                start = time.perf_counter()
                page.goto(path.as_uri())
                page.wait_for_function("window.jrReady === true", timeout=120_000)
                out["open_wall"].append(time.perf_counter() - start)
                out["open_cpu"].append(_children_cpu() - cpu)
                out["open_page"].append(page.evaluate("window.jr.timings.open_ms") / 1e3)
                if errors:
                    raise AssertionError(f"view page: {errors[0]}")
                if i == opens - 1 and clicks:
                    for w in clicks:
                        before = page.evaluate("window.jr.timings.updates.length")
                        xy = page.evaluate("(w) => window.jr.pixelOf(w)", list(w))
                        cpu = _children_cpu()
                        page.mouse.click(xy["x"], xy["y"])
                        page.wait_for_function(
                            f"window.jr.timings.updates.length > {before}", timeout=60_000
                        )
                        out["click_cpu"].append(_children_cpu() - cpu)
                        out["recolour"].append(
                            page.evaluate("window.jr.timings.last_update_ms") / 1e3
                        )
                page.close()
        finally:
            browser.close()
    return out


def run(config: Config, ceilings) -> Section:
    section = Section(
        "view",
        "view",
        "Interactive page of a planner scene",
        "`jaxreasons view` (`jaxreasons.view.write_view`) of a 755-candidate x 31-step scene "
        "(the Frenetix planner-log sample's candidates plus frenetix samples from the logged "
        "state, three agents): the time to write the page, the file's size, and in headless "
        "Debian chromium (playwright) the time from navigation to the page's ready flag "
        f"(best and median of {OPENS} loads, fresh tab each) and the re-colour after a weight "
        f"click on the map ({len(CLICKS)} clicks: the page's S.w, winner, margin, radius and the "
        "redraw of the scene, the map and the panel, to the next animation frame).",
    )
    try:
        import plotly  # noqa: F401
    except ImportError:
        section.notes.append('Not measured: the "view" extra (plotly) is not installed.')
        return section
    from jaxreasons.io._scenario_file import load_scenario, scenario_from_dict
    from jaxreasons.view import write_view

    if config.quick:
        from importlib import resources

        scenario = load_scenario(str(resources.files("jaxreasons.data") / "example.json"))
        label = "paper scene (4 x 101)"
    else:
        from ._view_scene import planner_scene

        scenario = scenario_from_dict(planner_scene(), source="view scene")
        label = "planner scene (755 x 31)"
    k, steps = len(scenario.candidate_names), scenario.num_steps
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "view.html"
        write_view(path, scenario)  # warm: the scene's kernels compiled, plotly.js packed
        build = time_python(lambda: write_view(path, scenario), repeat=1 if config.quick else 3)
        size = path.stat().st_size
        bundle = os.environ.get("JAXREASONS_PLOTLY_JS", "").strip()
        rows = [
            ["scene", f"{label}: {k} candidates x {steps} steps"],
            [
                "plotly.js embedded",
                f"JAXREASONS_PLOTLY_JS={Path(bundle).name}" if bundle else "the plotly package's",
            ],
            ["write the page (steady)", fmt_time(build.steady)],
            ["file size", f"{size / 1e6:.2f} MB"],
        ]
        section.targets.append(
            Target(
                f"view page of {k} x {steps} under 5 MB",
                f"{size / 1e6:.2f} MB",
                size < SIZE_TARGET_BYTES if not config.quick else None,
            )
        )
        measured = baseline = None
        why = ""
        if config.quick:
            why = "quick mode runs no browser"
        elif _chromium() is None:
            why = "no chromium installed"
        else:
            try:
                import playwright  # noqa: F401
            except ImportError:
                why = "playwright is not installed"
            else:
                measured = measure_page(path)
                baseline = measure_page(plotly_only_page(Path(tmp) / "plotly.html"), clicks=())
    if measured is None:
        section.notes.append(f"Browser timings not measured: {why}.")
        for goal in ("opens in headless chromium under 2 s", "re-colours under 50 ms"):
            section.targets.append(Target(f"view page {goal}", "-", None, why))
    else:
        open_best = min(measured["open_wall"])
        rec = measured["recolour"]
        rows += [
            [
                "open: navigation to ready (wall, best / median)",
                f"{fmt_time(open_best)} / {fmt_time(statistics.median(measured['open_wall']))}",
            ],
            [
                "open: the page's performance.now() at ready (best)",
                fmt_time(min(measured["open_page"])),
            ],
            [
                "open: CPU time of the browser's processes per load (best)",
                fmt_time(min(measured["open_cpu"])),
            ],
            [
                "baseline: a page with only plotly.js, wall / CPU (best)",
                f"{fmt_time(min(baseline['open_wall']))} / {fmt_time(min(baseline['open_cpu']))}",
            ],
            [
                "re-colour after a weight click (median / worst)",
                f"{fmt_time(statistics.median(rec))} / {fmt_time(max(rec))}",
            ],
            [
                "CPU time of the browser's processes per click, with playwright's (median)",
                fmt_time(statistics.median(measured["click_cpu"])),
            ],
        ]
        section.targets.append(
            Target(
                "view page opens in headless chromium under 2 s",
                fmt_time(open_best),
                open_best < OPEN_TARGET_S,
                ""
                if open_best < OPEN_TARGET_S
                else "plotly.js alone takes "
                f"{fmt_time(min(baseline['open_wall']))} here (row 'baseline'); a partial "
                "plotly.js bundle (cartesian + ternary) would cut it",
            )
        )
        section.targets.append(
            Target(
                "view page re-colours under 50 ms after a weight click",
                f"{fmt_time(statistics.median(rec))} median, {fmt_time(max(rec))} worst",
                max(rec) < RECOLOUR_TARGET_S,
                ""
                if max(rec) < RECOLOUR_TARGET_S
                else "the machine's load (see the CPU time per click and the load average)",
            )
        )
    section.tables.append(markdown_table(["measure", "value"], rows))
    section.notes.append(
        "Load average at the end of the run: "
        + ", ".join(f"{v:.1f}" for v in os.getloadavg())
        + " (the machine is shared: browser timings rise with it)."
    )
    return section
