"""The page: one self-contained HTML file (plotly.js inside it, gzip-compressed), no server.

plotly.js comes from the ``view`` extra (the ``plotly`` Python package ships it:
``plotly.offline.get_plotlyjs()``). Its 4.8 MB are stored gzip-compressed and base64-encoded
(about 2 MB) and unpacked by the browser's own ``DecompressionStream`` when the page opens,
so a 755-candidate page stays well under 5 MB and works from ``file://`` with no network.

``JAXREASONS_PLOTLY_JS=FILE`` embeds another plotly.js bundle instead: the page needs only
the ``scatter`` and ``scatterternary`` traces, so plotly.js' cartesian partial bundle (npm's
``plotly.js-cartesian-dist-min``, 1.5 MB against 4.8 MB) serves, and the browser parses a
third of the code when the page opens (docs/view.md, "Size and speed").
"""

from __future__ import annotations

import base64
import functools
import gzip
import importlib
import json
import os
import re
from importlib import resources
from pathlib import Path
from types import ModuleType
from typing import Any

from jaxreasons._errors import InputError


def require_plotly() -> ModuleType:
    """``plotly.offline``; a missing plotly is one :class:`InputError` line saying what to
    install."""
    try:
        importlib.import_module("plotly")
    except ModuleNotFoundError as err:
        if err.name != "plotly":
            raise
        raise InputError(
            "plotly", 'the "view" extra: pip install "jaxreasons[view]"', "not installed"
        ) from None
    return importlib.import_module("plotly.offline")


#: The environment variable naming another plotly.js bundle to embed.
ENV_PLOTLY_JS = "JAXREASONS_PLOTLY_JS"
#: The banner of a plotly.js build: "plotly.js v4.1.1", "plotly.js (cartesian - minified) v4.1.1".
_BANNER = re.compile(r"plotly\.js(?: \([^)]*\))? v(\d+\.\d+\.\d+)")


def _plotly_packed() -> tuple[str, str]:
    """(base64 of gzip of the plotly.js to embed, its version): ``JAXREASONS_PLOTLY_JS``'s
    file where set, else the plotly package's full bundle."""
    given = os.environ.get(ENV_PLOTLY_JS, "").strip()
    if not given:
        return _packed_default()
    path = Path(given).expanduser()
    try:
        stat = path.stat()
    except OSError:
        raise InputError(ENV_PLOTLY_JS, "a plotly.js bundle file", f"{given} (not found)") from None
    return _packed_file(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=1)
def _packed_default() -> tuple[str, str]:
    offline = require_plotly()
    import plotly

    code = offline.get_plotlyjs().encode("utf-8")
    return _pack(code), getattr(plotly, "__version__", "")


@functools.lru_cache(maxsize=4)
def _packed_file(path: str, size: int, mtime_ns: int) -> tuple[str, str]:
    expected = "a plotly.js bundle with the scatter and scatterternary traces"
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(ENV_PLOTLY_JS, expected, f"{path} ({err})") from None
    banner = _BANNER.search(text[:2000])
    if banner is None or "scatterternary" not in text:
        raise InputError(ENV_PLOTLY_JS, expected, f"{path} (not such a bundle)")
    return _pack(text.encode("utf-8")), banner.group(1)


def _pack(code: bytes) -> str:
    return base64.b64encode(gzip.compress(code, compresslevel=9, mtime=0)).decode("ascii")


def _asset(name: str) -> str:
    return (resources.files("jaxreasons.view") / name).read_text(encoding="utf-8")


def _script_json(data: Any) -> str:
    """JSON safe inside a ``<script>`` element (no ``</`` and no ``<!--``)."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return text.replace("</", "<\\/").replace("<!--", "<\\!--")


def page_html(data: dict[str, Any]) -> str:
    """The HTML text of the page for :func:`jaxreasons.view.view_data`'s ``data``."""
    import html

    packed, version = _plotly_packed()
    page = _asset("view.html")
    script = _asset("view.js")
    if "</script" in script.lower():
        raise AssertionError("view.js must not contain a closing script tag")
    parts = {
        "@@TITLE@@": html.escape(str(data.get("title", "jaxreasons view"))),
        "@@PLOTLY_VERSION@@": html.escape(version),
        "@@DATA@@": _script_json(data),
        "@@SCRIPT@@": script,
        "@@PLOTLY@@": packed,
    }
    out = []
    rest = page
    # one pass in template order, so no inserted text is searched again
    while True:
        hits = [(rest.find(k), k) for k in parts if rest.find(k) >= 0]
        if not hits:
            out.append(rest)
            break
        pos, key = min(hits)
        out.append(rest[:pos])
        out.append(parts[key])
        rest = rest[pos + len(key) :]
    return "".join(out)


def write_page(path: str | Path, data: dict[str, Any]) -> Path:
    """Write the page atomically to ``path``; returns the path."""
    from jaxreasons.io import _atomic

    return _atomic.write_text(path, page_html(data))
