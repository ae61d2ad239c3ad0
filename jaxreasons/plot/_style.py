"""The one palette and style of every figure, and the one headless-backend switch.

Candidate ``k`` is drawn in ``PALETTE[k % 7]``, the Okabe-Ito colours (colour-blind safe,
without black) in the order that gives the paper's candidates their colours: T1 blue, T2
bluish green, T3 orange (the paper's "yellow"), T4 vermillion (the paper's "red"). A tie (no
unique best, index ``-1``) is :data:`TIE_COLOUR` everywhere.
"""

from __future__ import annotations

import os
from typing import Any

#: Okabe-Ito colours without black; candidate ``k`` gets ``PALETTE[k % len(PALETTE)]``.
PALETTE: tuple[str, ...] = (
    "#0072B2",
    "#009E73",
    "#E69F00",
    "#D55E00",
    "#CC79A7",
    "#56B4E9",
    "#F0E442",
)
#: The same colours under their historical name.
OKABE_ITO = PALETTE
#: Ties (``winner == -1``): no unique best candidate.
TIE_COLOUR = "#999999"
#: Grid lines and tick labels of ternary axes.
GRID_COLOUR = "#808080"
TEXT_COLOUR = "#333333"

#: One IEEE column, in inches (the paper's figures).
COLUMN_WIDTH = 3.5

_RC: dict[str, Any] = {
    "font.size": 8,
    "axes.labelsize": 8,
    "axes.titlesize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "lines.linewidth": 1.2,
    "axes.linewidth": 0.6,
    "savefig.dpi": 300,
    "pdf.fonttype": 42,
    "legend.frameon": False,
}


def candidate_colour(index: int) -> str:
    """The colour of candidate ``index`` (:data:`TIE_COLOUR` for ``-1``)."""
    return TIE_COLOUR if index < 0 else PALETTE[index % len(PALETTE)]


def rc() -> dict[str, Any]:
    """matplotlib rc settings of the house style (small print for one-column figures)."""
    return dict(_RC)


def pyplot():
    """``matplotlib.pyplot``, with the Agg backend unless ``MPLBACKEND`` is set.

    The one place the package picks a backend: figures render without a display (CI, the
    CLI over ssh) and a user's own choice in ``MPLBACKEND`` is kept.
    """
    try:
        import matplotlib
    except ImportError as exc:  # a runtime dependency; say so if an environment lacks it
        raise ImportError("jaxreasons figures need matplotlib: pip install matplotlib") from exc
    if not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def close(fig) -> None:
    """Close ``fig`` (free its memory once saved)."""
    pyplot().close(fig)
