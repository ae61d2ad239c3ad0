"""The inverse figure: a consistent region (``n = 3``) with the answers to the point queries."""

from __future__ import annotations

import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.plot._style import PALETTE, TEXT_COLOUR, candidate_colour, pyplot
from jaxreasons.plot._ternary import (
    _tlr,
    axis_titles,
    plot_points,
    plot_polygon,
    ternary_axes,
    ternary_title,
)

_REGION = PALETTE[5]  # sky blue: the verified raster
_POINTS = PALETTE[0]  # blue: verified gradient points
_HULL = PALETTE[3]  # vermillion: the gradient hull
_SHIFT = PALETTE[4]  # reddish purple: the minimal shift
_BALANCED = PALETTE[1]  # bluish green: the most balanced weights
_LIKELIHOOD = PALETTE[2]  # orange: the maximum-likelihood weight and its region


def draw_likelihood(ax, fit) -> None:
    """The maximum-likelihood weight of a :class:`jaxreasons.inverse.LikelihoodFit` and the
    outline of its Wald region at the fit's level (where it has one) on ternary axes."""
    region = fit.region()
    if region is not None and region.polygon is not None and len(region.polygon) >= 3:
        plot_polygon(
            ax,
            region.polygon,
            color=_LIKELIHOOD,
            linestyle="-.",
            linewidth=1.3,
            zorder=5,
            label=f"{region.level:.0%} likelihood region (Wald)",
        )
    plot_points(ax, fit.weight, marker="P", color=_LIKELIHOOD, size=80, label="max likelihood")


def _three_agent_axes(ax, agent_names, field: str, what: str):
    """``(figure, ternary axes)`` for a figure of three agents: new ones, or ``ax`` made
    ternary; anything but three agents is refused naming ``field``."""
    names = tuple(agent_names)
    if len(names) != 3:
        raise InputError(field, f"{what} of n = 3 agents", f"{len(names)} agents")
    if ax is None:
        fig = pyplot().figure(figsize=(6.2, 5.6), layout="constrained")
        return fig, ternary_axes(fig, axis_titles(names))
    ax = ternary_axes(ax, axis_titles(names))
    return ax.figure, ax


def likelihood_figure(fit, *, ax=None, title: str | None = None):
    """Ternary figure of a :class:`jaxreasons.inverse.LikelihoodFit` (``n = 3``): the estimate
    and its region; returns the figure."""
    fig, ax = _three_agent_axes(ax, fit.agent_names, "fit", "a likelihood fit")
    draw_likelihood(ax, fit)
    _legend(ax)
    ternary_title(ax, title or "", fontsize=9, pad=18)
    return fig


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(
            loc="upper left",
            bbox_to_anchor=(-0.08, 1.08),
            fontsize=7,
            frameon=False,
            markerscale=1.2,
            labelcolor=TEXT_COLOUR,
        )


def region_figure(
    region, shift=None, balanced=None, *, ax=None, title: str | None = None, likelihood=None
):
    """Ternary figure of a consistent region (``n = 3``); returns the figure.

    - ``region``: a :class:`jaxreasons.inverse.ConsistentRegion`: its verified raster (filled,
      with its outline), the verified gradient points, the exact polytope where the problem is
      linear (black edges) and the gradient hull (dashed).
    - ``shift``: a :func:`jaxreasons.inverse.minimal_shift` answer: the reference, the nearest
      consistent weight and the segment between them.
    - ``balanced``: ``{variant: answer}`` of :func:`jaxreasons.inverse.most_balanced`.
    - ``ax``: draw into these axes (replaced by ternary axes unless they are some already).
    - ``likelihood``: a :class:`jaxreasons.inverse.LikelihoodFit`: its estimate and the
      outline of its Wald region (:func:`draw_likelihood`).

    The legend lists only what is drawn.
    """
    fig, ax = _three_agent_axes(ax, region.agent_names, "region", "a consistent region")
    cells = np.asarray(region.cells, dtype=np.float64)
    mask = np.asarray(region.mask, dtype=bool)
    if mask.any() and not mask.all() and cells.shape[0] >= 3:
        top, left, right = _tlr(cells, "region.cells")
        ax.tricontourf(
            top,
            left,
            right,
            mask.astype(np.float64),
            levels=[0.5, 1.5],
            colors=[_REGION],
            alpha=0.45,
            zorder=1,
        )
    elif mask.all() and cells.shape[0]:
        plot_polygon(ax, np.eye(3), fill=True, color=_REGION, alpha=0.45, zorder=1)
    if mask.any():
        ax.fill([], [], [], color=_REGION, alpha=0.45, label="consistent (verified raster)")
    if region.outline is not None and len(region.outline):
        for segment in np.asarray(region.outline, dtype=np.float64).reshape(-1, 2, 3):
            plot_polygon(ax, segment, closed=False, color=_POINTS, linewidth=0.6, zorder=2)
    points = np.asarray(region.points, dtype=np.float64).reshape(-1, 3)
    if len(points):
        plot_points(
            ax,
            points,
            color=_POINTS,
            size=3.0,
            linewidths=0,
            zorder=4,
            label="verified gradient points",
        )
    if region.exact_vertices is not None and len(region.exact_vertices):
        plot_polygon(
            ax,
            region.exact_vertices,
            color="black",
            linewidth=1.2,
            zorder=5,
            label="exact polytope",
        )
    if region.boundary is not None and len(region.boundary) >= 3:
        plot_polygon(
            ax,
            region.boundary,
            color=_HULL,
            linestyle="--",
            linewidth=1.0,
            zorder=5,
            label="gradient hull",
        )
    if shift is not None:
        plot_points(ax, shift.reference, marker="s", color="grey", size=40, label="reference")
        if shift.consistent:
            plot_points(ax, shift.weight, marker="*", color=_SHIFT, size=110, label="minimal shift")
            plot_polygon(
                ax,
                np.stack([shift.reference, shift.weight]),
                closed=False,
                color=_SHIFT,
                linewidth=0.8,
                zorder=5,
            )
    markers = {"formula": "D", "reported": "^"}
    for variant, answer in (balanced or {}).items():
        if answer.consistent:
            plot_points(
                ax,
                answer.weight,
                marker=markers.get(variant, "o"),
                color=_BALANCED,
                size=45,
                label=f"most balanced ({variant})",
            )
    if region.inconsistency is not None:
        plot_points(
            ax,
            region.inconsistency.least_violating,
            marker="X",
            color=candidate_colour(3),
            size=70,
            label="least violating",
        )
    if likelihood is not None:
        draw_likelihood(ax, likelihood)
    _legend(ax)
    ternary_title(ax, title or "", fontsize=9, pad=18)
    return fig
