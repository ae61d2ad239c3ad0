r"""Ternary plots of weights on the 2-simplex, on mpltern's ternary axes (imported lazily).

Weights $\mathbf w = (w_1, w_2, w_3)$ are given in barycentric coordinates, rows ``(..., 3)``
in agent order, and drawn with agent 1 at the bottom-left corner, agent 2 at the bottom-right
and agent 3 at the top (the triangle of :func:`jaxreasons.to_plane`; for the paper's agents:
policymaker, driver, cyclist). Each axis carries ticks and labels of its agent's weight and a
title; the grid is drawn over fills and maps.

API (each takes the ternary ``Axes`` that :func:`ternary_axes` returns):

- :func:`ternary_axes`: ternary axes with ticks, grid and agent names.
- :func:`ternary_title`: a title above the top agent's name, placed once.
- :func:`plot_field`: a scalar field over lattice points (``tripcolor`` or ``tricontourf``);
  :func:`plot_contours`: its labelled iso-lines.
- :func:`plot_winner_map`: the winner over the simplex: exact region polygons, or filled
  contours of the lattice's winners when no regions are given.
- :func:`plot_polygon`: a polygon given by barycentric vertices (e.g. an exact region).
- :func:`plot_points`: markers at barycentric points, optionally annotated.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.plot._style import GRID_COLOUR, TEXT_COLOUR, candidate_colour, pyplot


def _mpltern():
    try:
        import mpltern
    except ImportError as exc:
        raise ImportError("jaxreasons' ternary figures need mpltern: pip install mpltern") from exc
    return mpltern


def _check3(w, field: str) -> np.ndarray:
    arr = np.asarray(w, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != 3:
        raise InputError(
            field, "barycentric points with 3 columns (n = 3 agents)", f"shape {arr.shape}"
        )
    return arr


def _tlr(w, field: str = "weights") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """mpltern's (top, left, right) from agent-order rows: (w_3, w_1, w_2), each normalised."""
    arr = _check3(w, field)
    arr = arr / np.sum(arr, axis=-1, keepdims=True)
    return arr[..., 2], arr[..., 0], arr[..., 1]


def _is_ternary(ax) -> bool:
    return getattr(ax, "name", "") == "ternary"


def axis_titles(agent_names: Sequence[str]) -> tuple[str, ...]:
    """Ternary axis titles: each agent's name and weight symbol, ``"driver ($w_2$)"``."""
    return tuple(f"{name} ($w_{i + 1}$)" for i, name in enumerate(agent_names))


def ternary_axes(
    target=None,
    labels: Sequence[str] = ("agent 1", "agent 2", "agent 3"),
    *,
    ticks: int = 5,
    grid: bool = True,
    fontsize: float = 8.0,
):
    """Ternary axes for weights of three agents; returns them (draw on the returned axes).

    - ``target``: ``None`` (a new figure), a ``Figure`` (a new subplot filling it), ternary
      axes (styled in place) or ordinary axes (replaced by ternary axes at their position).
    - ``labels[i]``: the name of agent ``i + 1``, the title of the axis of $w_{i+1}$, written
      at its corner ($w_{i+1} = 1$).
    - ``ticks``: intervals per axis (5: ticks every 0.2); ``grid``: grid lines at the ticks,
      drawn over the map.
    """
    if len(labels) != 3:
        raise InputError("labels", "three agent names", f"{len(labels)}")
    ticks = check.integer(ticks, "ticks")
    _mpltern()
    from matplotlib.figure import Figure
    from matplotlib.ticker import FormatStrFormatter, MultipleLocator

    if target is None:
        fig = pyplot().figure(figsize=(5.0, 4.6))
        ax = fig.add_subplot(projection="ternary")
    elif isinstance(target, Figure):
        ax = target.add_subplot(projection="ternary")
    elif _is_ternary(target):
        ax = target
    else:
        fig = target.figure
        spec = target.get_subplotspec()
        position = target.get_position()
        target.remove()
        ax = (
            fig.add_subplot(spec, projection="ternary")
            if spec is not None
            else fig.add_axes(position, projection="ternary")
        )
    step = 1.0 / int(ticks)
    for axis in (ax.taxis, ax.laxis, ax.raxis):
        axis.set_major_locator(MultipleLocator(step))
        axis.set_major_formatter(FormatStrFormatter("%g"))
    ax.tick_params(labelsize=fontsize - 1.5, colors=TEXT_COLOUR, length=2.5, width=0.5)
    # mpltern: top = agent 3, left = agent 1, right = agent 2.
    ax.set_llabel(labels[0], fontsize=fontsize)
    ax.set_rlabel(labels[1], fontsize=fontsize)
    ax.set_tlabel(labels[2], fontsize=fontsize)
    for axis in (ax.taxis, ax.laxis, ax.raxis):
        axis.set_label_position("corner")
        axis.set_label_rotation_mode("horizontal")
    ax._jaxreasons_grid = bool(grid)
    _grid(ax)
    return ax


def ternary_title(ax, text: str, *, pad: float = 6.0, **kwargs: Any):
    """Title ternary axes ``pad`` points above everything at the top corner; returns the ``Text``.

    mpltern's automatic title position is recomputed from every tick label's outline on each
    draw, several times per ``savefig`` (seconds per figure). This measures the top corner's
    clearance once, in points (it does not depend on the axes' size), and fixes the title there.
    An empty ``text`` only switches the automatic placement off. ``kwargs`` go to
    ``Axes.set_title`` (``fontsize``, ``loc``, ...).
    """
    if not _is_ternary(ax):
        raise InputError("ax", "ternary axes (from ternary_axes)", type(ax).__name__)
    clearance = 0.0
    if text:
        fig = ax.figure
        renderer = fig.canvas.get_renderer()
        top = ax.get_window_extent(renderer).y1
        above = max(axis.get_tightbbox(renderer).y1 for axis in (ax.taxis, ax.laxis, ax.raxis))
        clearance = max(0.0, above - top) * 72.0 / fig.dpi
    return ax.set_title(text, y=1.0, pad=clearance + float(pad), **kwargs)


def _grid(ax) -> None:
    """(Re)draw the grid over the map: ``tripcolor`` switches an axes' grid off."""
    if getattr(ax, "_jaxreasons_grid", False):
        for axis in (ax.taxis, ax.laxis, ax.raxis):
            axis.grid(True, color=GRID_COLOUR, alpha=0.85, linewidth=0.4)
        ax.set_axisbelow(False)


def plot_field(
    ax,
    weights,
    values,
    *,
    cmap: str = "viridis",
    contours: Sequence[float] | None = None,
    filled: bool = False,
    levels: int | Sequence[float] = 20,
    colorbar: bool = True,
    label: str | None = None,
    contour_colour: str = "black",
    **kwargs,
):
    """A scalar field ``values (W,)`` at lattice points ``weights (W, 3)``; returns the mappable.

    ``filled=False``: Gouraud-shaded ``tripcolor``; ``filled=True``: ``tricontourf`` with
    ``levels``. ``contours``: labelled iso-lines at those values (in ``contour_colour``).
    ``kwargs`` go to the fill (``vmin``, ``vmax``, ...).
    """
    top, left, right = _tlr(weights)
    values = np.asarray(values, dtype=np.float64)
    if values.shape != top.shape:
        raise InputError(
            "values", f"one value per weight point, shape {top.shape}", f"shape {values.shape}"
        )
    if filled:
        mappable = ax.tricontourf(top, left, right, values, levels=levels, cmap=cmap, **kwargs)
    else:
        mappable = ax.tripcolor(
            top, left, right, values, shading="gouraud", cmap=cmap, rasterized=True, **kwargs
        )
        _grid(ax)
    if contours is not None:
        plot_contours(ax, weights, values, sorted(contours), colour=contour_colour)
    if colorbar:
        bar = ax.figure.colorbar(mappable, ax=ax, shrink=0.7, pad=0.12)
        if label:
            bar.set_label(label)
    return mappable


def plot_contours(
    ax,
    weights,
    values,
    levels: int | Sequence[float] = 8,
    *,
    colour: str = "black",
    linewidth: float = 0.6,
    fmt: str = "%g",
    fontsize: float = 6.0,
    zorder: float = 3.0,
):
    """Labelled iso-lines of ``values (W,)`` over lattice points ``weights (W, 3)``."""
    top, left, right = _tlr(weights)
    cs = ax.tricontour(
        top,
        left,
        right,
        np.asarray(values, dtype=np.float64),
        levels=levels,
        colors=colour,
        linewidths=linewidth,
        zorder=zorder,
    )
    ax.clabel(cs, fmt=fmt, fontsize=fontsize, inline=True)
    return cs


def plot_winner_map(
    ax,
    weights,
    winner,
    names: Sequence[str],
    *,
    regions=None,
    scores=None,
    contours_of=None,
    contour_levels: int | Sequence[float] | None = None,
    legend: bool = True,
    show_ties: bool = True,
):
    """The winner over the simplex, one colour per candidate; returns ``ax``.

    - ``weights (W, 3)``, ``winner (W,)`` from :func:`jaxreasons.sweep` (``-1`` = tie).
    - ``names``: candidate names, for the legend.
    - ``regions``: :func:`jaxreasons.winner_regions` of the same scores: their exact polygons
      are filled (with black edges). Without them each candidate's winning set on the
      lattice is filled as a contour: of its lead over the best rival when ``scores (W, K)``
      (:attr:`SweepResult.scores`) are given (boundaries interpolated between lattice
      points), else of its lattice points.
    - ``contours_of``: optional ``(W,)`` values (e.g. the best score) drawn as iso-lines.
    - ``show_ties``: grey dots at the lattice's ties (on the edges, where $B = 0$).

    The legend lists only what is drawn: the candidates that win somewhere, and ties where
    there are any.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    winner = np.asarray(winner).astype(np.int64)
    top, left, right = _tlr(weights)
    if winner.shape != top.shape:
        raise InputError(
            "winner", f"one index per weight point, shape {top.shape}", f"shape {winner.shape}"
        )
    drawn: list[int] = []
    if regions is not None:
        for region in regions:
            if region.can_win and len(region.vertices) >= 3:
                colour = candidate_colour(region.index)
                plot_polygon(
                    ax, region.vertices, fill=True, color=colour, alpha=1.0, zorder=1, linewidth=0.0
                )
                plot_polygon(ax, region.vertices, color="black", linewidth=0.6, zorder=2)
                drawn.append(region.index)
    else:
        values = None if scores is None else np.asarray(scores, dtype=np.float64)
        for k in sorted(int(a) for a in np.unique(winner) if a >= 0):
            if values is not None and values.shape == (top.shape[0], len(names)):
                rivals = np.delete(values, k, axis=1).max(axis=1)
                lead = values[:, k] - rivals
                highest = max(float(lead.max()), 1e-12)
                ax.tricontourf(
                    top,
                    left,
                    right,
                    lead,
                    levels=[0.0, 2.0 * highest],
                    colors=[candidate_colour(k)],
                    zorder=1,
                )
            else:
                inside = (winner == k).astype(np.float64)
                ax.tricontourf(
                    top,
                    left,
                    right,
                    inside,
                    levels=[0.5, 1.5],
                    colors=[candidate_colour(k)],
                    zorder=1,
                )
            drawn.append(k)
    if contours_of is not None:
        plot_contours(
            ax,
            weights,
            contours_of,
            contour_levels if contour_levels is not None else 8,
            fmt="%.2f",
        )
    ties = winner < 0
    if show_ties and ties.any():
        ax.scatter(
            top[ties],
            left[ties],
            right[ties],
            s=2.0,
            color=candidate_colour(-1),
            linewidths=0,
            zorder=4,
        )
    if legend:
        handles: list[Any] = [
            Patch(facecolor=candidate_colour(k), edgecolor="black", linewidth=0.4, label=names[k])
            for k in sorted(drawn)
        ]
        if show_ties and ties.any():
            handles.append(
                Line2D([], [], ls="none", marker="o", ms=3, color=candidate_colour(-1), label="tie")
            )
        ax.legend(
            handles=handles,
            loc="upper left",
            bbox_to_anchor=(-0.05, 1.05),
            fontsize=7,
            frameon=False,
        )
    return ax


def plot_polygon(
    ax,
    vertices,
    *,
    fill: bool = False,
    color: str = "black",
    closed: bool = True,
    label: str | None = None,
    alpha: float = 0.3,
    **kwargs,
):
    """Outline (or fill) the polygon with barycentric ``vertices (V, 3)`` in order.

    Returns the patch or line drawn, ``None`` for no vertices.
    """
    arr = _check3(vertices, "vertices").reshape(-1, 3)
    if arr.shape[0] == 0:
        return None
    top, left, right = _tlr(arr, "vertices")
    if fill:
        (patch,) = ax.fill(
            top, left, right, facecolor=color, edgecolor=color, alpha=alpha, label=label, **kwargs
        )
        return patch
    if closed:
        top, left, right = (np.append(c, c[:1]) for c in (top, left, right))
    (line,) = ax.plot(top, left, right, color=color, label=label, **kwargs)
    return line


def plot_points(
    ax,
    w,
    *,
    labels: Sequence[str] | None = None,
    marker: str = "o",
    color: str = "black",
    size: float = 30.0,
    fontsize: float = 7.0,
    **kwargs,
):
    """Markers at barycentric points ``w (P, 3)`` (or one ``(3,)``), optionally annotated."""
    arr = np.atleast_2d(_check3(w, "w"))
    top, left, right = _tlr(arr, "w")
    kwargs.setdefault("zorder", 6)
    out = ax.scatter(top, left, right, marker=marker, c=color, s=size, **kwargs)
    if labels is not None:
        if len(labels) != arr.shape[0]:
            raise InputError("labels", f"one label per point ({arr.shape[0]})", f"{len(labels)}")
        xy = ax.transProjection.transform(np.column_stack([top, left, right]))
        for (x, y), text in zip(xy, labels, strict=True):
            ax.annotate(
                text, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=fontsize, zorder=7
            )
    return out
