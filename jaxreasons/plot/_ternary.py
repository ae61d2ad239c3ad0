r"""A small ternary-plot toolkit on plain matplotlib (imported inside the functions).

Weights $\mathbf w$ on the 2-simplex are drawn in the equilateral triangle of
:func:`jaxreasons.to_plane`: agent 0 at the bottom-left corner, agent 1 at the bottom-right,
agent 2 at the top (for the paper's agents: policymaker, driver, cyclist). The corner of agent
$i$ is $w_i = 1$; its tick values run along the edge that ends at that corner.

API (all take a matplotlib ``Axes`` first):

- :func:`ternary_axes`: the triangle frame, ticks, a light grid and the agent names.
- :func:`plot_field`: a scalar field over lattice points (``tripcolor`` / ``tricontour``).
- :func:`plot_winner_map`: the winner index over lattice points, one colour per candidate.
- :func:`plot_polygon`: a polygon given by barycentric vertices (e.g. an exact region).
- :func:`plot_points`: markers at barycentric points.

Colours: the Okabe-Ito palette (colour-blind safe), ties in light grey.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from jaxreasons.weights._simplex import TRIANGLE_VERTICES, to_plane

#: Okabe-Ito colours (without black), colour-blind safe; candidate ``a`` gets ``OKABE_ITO[a % 7]``.
OKABE_ITO = ("#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7")
TIE_COLOR = "#DDDDDD"


def use_agg_if_headless() -> None:
    """Select the Agg backend unless ``MPLBACKEND`` is set (call before creating figures)."""
    import matplotlib

    if not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")


def candidate_color(index: int) -> str:
    """The colour of candidate ``index`` (:data:`TIE_COLOR` for ``-1``)."""
    return TIE_COLOR if index < 0 else OKABE_ITO[index % len(OKABE_ITO)]


def _check3(w, field: str) -> np.ndarray:
    from jaxreasons._errors import InputError

    arr = np.asarray(w, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != 3:
        raise InputError(field, "barycentric points with 3 columns (n = 3 agents)",
                         f"shape {arr.shape}")
    return arr


def ternary_axes(ax, labels: Sequence[str] = ("agent 1", "agent 2", "agent 3"), *,
                 ticks: int = 5, grid: bool = True, fontsize: float = 9.0):
    """Draw the triangle frame on ``ax`` with ``ticks`` intervals per edge and agent names.

    ``labels[i]`` is written at the corner $w_i = 1$. Returns ``ax``.
    """
    if len(labels) != 3:
        from jaxreasons._errors import InputError

        raise InputError("labels", "three agent names", f"{len(labels)}")
    v = TRIANGLE_VERTICES
    ax.plot(*np.vstack([v, v[:1]]).T, color="black", lw=1.0, zorder=5)
    fractions = np.linspace(0.0, 1.0, ticks + 1)[1:-1]
    for i in range(3):
        for f in fractions:
            # the line w_i = f, from the edge (i, i+1) to the edge (i, i+2)
            j, k = (i + 1) % 3, (i + 2) % 3
            a = f * v[i] + (1 - f) * v[j]
            b = f * v[i] + (1 - f) * v[k]
            if grid:
                ax.plot([a[0], b[0]], [a[1], b[1]], color="0.85", lw=0.5, zorder=0.5)
            # tick label on the edge from corner k to corner i (value of w_i)
            direction = a - b
            pos = a + 0.035 * direction / np.linalg.norm(direction)
            ax.text(pos[0], pos[1], f"{f:g}", ha="center", va="center", fontsize=fontsize - 2,
                    color="0.3")
    offsets = np.array([[-0.04, -0.05], [0.04, -0.05], [0.0, 0.045]])
    align = (("right", "top"), ("left", "top"), ("center", "bottom"))
    for i in range(3):
        pos = v[i] + offsets[i]
        ax.text(pos[0], pos[1], labels[i], ha=align[i][0], va=align[i][1], fontsize=fontsize,
                fontweight="bold")
    ax.set_xlim(-0.15, 1.15)
    ax.set_ylim(-0.12, v[2, 1] + 0.1)
    ax.set_aspect("equal")
    ax.axis("off")
    return ax


def _triangulation(weights):
    import matplotlib.tri as mtri

    xy = to_plane(_check3(weights, "weights"))
    return mtri.Triangulation(xy[:, 0], xy[:, 1])


def plot_field(ax, weights, values, *, cmap: str = "viridis",
               contours: Sequence[float] | None = None,
               filled: bool = False, levels: int | Sequence[float] = 20, colorbar: bool = True,
               label: str | None = None, **kwargs):
    """A scalar field ``values (W,)`` at lattice points ``weights (W, 3)``.

    ``filled=False`` uses Gouraud-shaded ``tripcolor``; ``filled=True`` ``tricontourf`` with
    ``levels``. ``contours`` draws labelled iso-lines at those values. Returns the mappable.
    """
    tri = _triangulation(weights)
    values = np.asarray(values, dtype=np.float64)
    if filled:
        mappable = ax.tricontourf(tri, values, levels=levels, cmap=cmap, **kwargs)
    else:
        mappable = ax.tripcolor(tri, values, shading="gouraud", cmap=cmap, **kwargs)
    if contours is not None:
        cs = ax.tricontour(tri, values, levels=sorted(contours), colors="black", linewidths=0.8)
        ax.clabel(cs, fontsize=7, fmt="%g")
    if colorbar:
        bar = ax.figure.colorbar(mappable, ax=ax, shrink=0.7)
        if label:
            bar.set_label(label)
    return mappable


def plot_winner_map(ax, weights, winner, names: Sequence[str], *, regions=None,
                    contours_of=None, contour_levels: Sequence[float] | None = None,
                    legend: bool = True):
    """Colour each lattice triangle by the winner (the most common non-tie corner, lowest index
    on a split; grey when all three corners are ties).

    - ``weights (W, 3)``, ``winner (W,)`` from :func:`jaxreasons.sweep` (``-1`` = tie).
    - ``names``: candidate names, for the legend.
    - ``regions``: optional output of :func:`jaxreasons.winner_regions`; their exact edges are
      drawn over the map.
    - ``contours_of``: optional ``(W,)`` values (e.g. the best score) to draw iso-lines of.
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch

    tri = _triangulation(weights)
    winner = np.asarray(winner).astype(np.int64)
    corners = winner[tri.triangles]  # (T, 3)
    k = max(int(winner.max()) + 1, 1)
    votes = np.stack([(corners == a).sum(axis=1) for a in range(k)], axis=1)  # (T, k)
    face = np.where(votes.max(axis=1) > 0, votes.argmax(axis=1), -1)
    xy = np.stack([tri.x, tri.y], axis=1)
    polys = xy[tri.triangles]
    colors = [candidate_color(int(a)) for a in face]
    ax.add_collection(PolyCollection(polys, facecolors=colors, edgecolors=colors, linewidths=0.2,
                                     zorder=1))
    if contours_of is not None:
        cs = ax.tricontour(tri, np.asarray(contours_of, np.float64),
                           levels=contour_levels if contour_levels is not None else 8,
                           colors="black", linewidths=0.5, alpha=0.6, zorder=3)
        ax.clabel(cs, fontsize=6, fmt="%.2f")
    if regions is not None:
        for r in regions:
            if r.can_win:
                plot_polygon(ax, r.vertices, color="black", lw=1.2, zorder=4)
    if legend:
        present = sorted({int(a) for a in np.unique(winner)})
        handles = [Patch(facecolor=candidate_color(a), edgecolor="none",
                         label=names[a] if a >= 0 else "tie") for a in present]
        ax.legend(handles=handles, loc="upper left", fontsize=8, frameon=False)
    return ax


def plot_polygon(ax, vertices, *, fill: bool = False, color: str = "black", closed: bool = True,
                 label: str | None = None, alpha: float = 0.3, **kwargs):
    """Outline (or fill) the polygon with barycentric ``vertices (V, 3)`` in order."""
    xy = to_plane(_check3(vertices, "vertices"))
    if xy.shape[0] == 0:
        return None
    if fill:
        from matplotlib.patches import Polygon

        patch = Polygon(xy, closed=True, facecolor=color, edgecolor=color, alpha=alpha,
                        label=label, **kwargs)
        ax.add_patch(patch)
        return patch
    if closed:
        xy = np.vstack([xy, xy[:1]])
    (line,) = ax.plot(xy[:, 0], xy[:, 1], color=color, label=label, **kwargs)
    return line


def plot_points(ax, w, *, labels: Sequence[str] | None = None, marker: str = "o",
                color: str = "black", size: float = 30.0, **kwargs):
    """Markers at barycentric points ``w (P, 3)`` (or one ``(3,)``), optionally annotated."""
    xy = np.atleast_2d(to_plane(_check3(w, "w")))
    out = ax.scatter(xy[:, 0], xy[:, 1], marker=marker, c=color, s=size, zorder=6, **kwargs)
    if labels is not None:
        for (x, y), text in zip(xy, labels, strict=True):
            ax.annotate(text, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=8)
    return out
