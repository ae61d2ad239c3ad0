"""The index page of a ``batch evaluate`` table: the worst-margin and the most contested
scenes (smallest stability radius), each linked to its own view page written beside it."""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

from jaxreasons._errors import InputError

COLUMNS = (
    "index",
    "scene",
    "source",
    "num_candidates",
    "weights",
    "selected_name",
    "margin",
    "stability_radius",
    "across",
    "observed",
    "observed_selected",
)


def _ranked(rows: list[dict], key: str, count: int) -> list[dict]:
    finite = [r for r in rows if r.get(key) is not None and math.isfinite(r[key])]
    return sorted(finite, key=lambda r: (r[key], r["index"]))[:count]


def _page_name(index: int) -> str:
    return f"scene_{index:06d}.html"


def _table(title: str, rows: list[dict], pages: dict[int, str]) -> str:
    head = (
        "<tr><th>scene</th><th>candidates</th><th>selected</th><th>margin</th>"
        "<th>stability radius</th><th>across</th><th>observed</th></tr>"
    )
    body = []
    for r in rows:
        name = html.escape(str(r["scene"]))
        link = f'<a href="{pages[r["index"]]}">{name}</a>' if r["index"] in pages else name
        radius = r.get("stability_radius")
        obs = r.get("observed")
        obs_text = "" if obs is None else html.escape(str(obs))
        if obs is not None and r.get("observed_selected") is not None:
            obs_text += " (selected)" if r["observed_selected"] else " (not selected)"
        body.append(
            f"<tr><td>{link}</td><td>{r['num_candidates']}</td>"
            f"<td>{html.escape(str(r['selected_name']))}</td><td>{r['margin']:.6g}</td>"
            f"<td>{'' if radius is None else format(radius, '.6g')}</td>"
            f"<td>{html.escape(str(r.get('across') or ''))}</td><td>{obs_text}</td></tr>"
        )
    return f"<h2>{html.escape(title)}</h2><table>{head}{''.join(body)}</table>"


def write_index(
    scenes: str | Path, table: str | Path, out_dir: str | Path, *, count: int = 10
) -> dict[str, Any]:
    """Write ``out_dir/index.html`` and one view page per listed scene of the ``batch
    evaluate`` table ``table`` (the scenes read again from the collection ``scenes``, and
    viewed at the weights the table used). Returns ``{"index": path, "pages": [paths]}``."""
    import pyarrow.parquet as pq

    from jaxreasons import _checks as check
    from jaxreasons.batch._collection import Collection
    from jaxreasons.io import _atomic
    from jaxreasons.io._scenario_file import scenario_from_dict
    from jaxreasons.view import write_view
    from jaxreasons.view._page import require_plotly

    count = check.integer(count, "count", 1, 1000)
    require_plotly()
    out = Path(out_dir)
    rows = pq.read_table(table, columns=list(COLUMNS)).to_pylist()
    worst = _ranked(rows, "margin", count)
    contested = _ranked(rows, "stability_radius", count)
    wanted = {r["index"]: r for r in [*worst, *contested]}
    out.mkdir(parents=True, exist_ok=True)
    pages: dict[int, str] = {}
    written = []
    for record in Collection(scenes):
        row = wanted.get(record.index)
        if row is None or record.data is None or record.name != row["scene"]:
            continue
        scenario = scenario_from_dict(record.data, source=record.source)
        observed = record.observed
        if isinstance(observed, int):
            observed = scenario.candidate_names[observed]
        if observed is not None and observed not in scenario.candidate_names:
            raise InputError(f"{record.source}: observed", "a candidate of the scene", observed)
        name = _page_name(record.index)
        written.append(
            write_view(
                out / name,
                scenario,
                row["weights"],
                observed=observed,
                title=f"{record.name} ({record.source})",
            )
        )
        pages[record.index] = name
    style = (
        "body{font-family:system-ui,sans-serif;margin:16px;color:#222}"
        "table{border-collapse:collapse;font-size:13px;margin-bottom:24px}"
        "td,th{padding:3px 10px;border-bottom:1px solid #ddd;text-align:right}"
        "td:first-child,th:first-child{text-align:left}"
    )
    text = (
        '<!doctype html><html lang="en"><head><meta charset="utf-8">'
        f"<title>jaxreasons batch: {html.escape(Path(table).name)}</title>"
        f"<style>{style}</style></head><body>"
        f"<h1>{html.escape(Path(table).name)}: {len(rows)} scenes</h1>"
        + _table(f"Worst margin (the {len(worst)} smallest)", worst, pages)
        + _table(
            f"Most contested (the {len(contested)} smallest stability radii)", contested, pages
        )
        + "<p>Each scene links to its own page (docs/view.md), at the weights of the table."
        "</p></body></html>"
    )
    index = _atomic.write_text(out / "index.html", text)
    return {"index": index, "pages": written}
