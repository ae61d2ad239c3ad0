"""An interactive, self-contained HTML page of one scene, its weight space and its inverse.

``jaxreasons view SCENE.json --out view.html`` (or :func:`write_view`) writes one HTML file
that opens offline in a browser: the scene from above, the ternary weight map with the exact
winner regions, and a per-candidate panel; the page computes $S\\cdot\\mathbf w$ itself, so a
click anywhere on the map is answered at once. Needs the ``view`` extra (plotly); see
docs/view.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from jaxreasons.view._data import view_data as view_data
from jaxreasons.view._page import page_html as page_html


def view_html(scenario, weights: Any = None, **options: Any) -> str:
    """The page for ``scenario`` as HTML text (options as for :func:`view_data`)."""
    return page_html(view_data(scenario, weights, **options))


def write_view(path: str | Path, scenario, weights: Any = None, **options: Any) -> Path:
    """Write the page for ``scenario`` to ``path`` atomically (options as for
    :func:`view_data`: ``regions=[(label, vertices)]`` extra outlines such as a credible
    region, ``consistent``, ``slice_agents``, ``phi``, ``balance_variant``, ``title``)."""
    from jaxreasons.view._page import require_plotly, write_page

    require_plotly()  # before any computation
    return write_page(path, view_data(scenario, weights, **options))


def write_view_if_available(
    path: str | Path, scenario, weights: Any = None, **options: Any
) -> Path | None:
    """:func:`write_view`, or ``None`` with nothing written when the ``view`` extra (plotly) is
    not installed (for commands that write the page beside their other outputs)."""
    from jaxreasons._errors import InputError
    from jaxreasons.view._page import require_plotly

    try:
        require_plotly()
    except InputError:
        return None
    return write_view(path, scenario, weights, **options)


__all__ = ["page_html", "view_data", "view_html", "write_view", "write_view_if_available"]
