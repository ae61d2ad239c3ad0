"""Figure-level plots of sweeps, regions, acceptability and parameter maps (matplotlib, lazy).

Each function returns a new ``matplotlib.figure.Figure``; save it with ``fig.savefig`` (the CLI
writes through a temporary file). The ternary building blocks are :func:`ternary_axes`,
:func:`plot_field`, :func:`plot_winner_map`, :func:`plot_polygon` and :func:`plot_points`;
colours come from :data:`PALETTE`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from jaxreasons.plot._style import candidate_colour, pyplot
from jaxreasons.plot._ternary import (
    axis_titles,
    plot_field,
    plot_points,
    plot_polygon,
    plot_winner_map,
    ternary_axes,
    ternary_title,
)


def _figure(**kwargs):
    return pyplot().subplots(layout="constrained", **kwargs)


def _ternary_figure(agent_names: Sequence[str], figsize: tuple[float, float]):
    fig = pyplot().figure(figsize=figsize, layout="constrained")
    return fig, ternary_axes(fig, axis_titles(agent_names))


def winner_map_figure(
    weights,
    winner,
    agent_names: Sequence[str],
    candidate_names: Sequence[str],
    *,
    regions=None,
    best=None,
    scores=None,
    title: str | None = None,
    mark_centroids: bool = True,
):
    """Ternary winner map of a sweep: the exact region polygons (and centroids) when given.

    ``weights (W, 3)``, ``winner (W,)`` (from :func:`jaxreasons.sweep`), optional ``regions``
    (:func:`jaxreasons.winner_regions`), ``scores (W, K)`` (the sweep's, for interpolated
    boundaries without regions) and ``best (W,)`` for iso-lines of the best score.
    """
    fig, ax = _ternary_figure(agent_names, (6.0, 5.4))
    plot_winner_map(
        ax, weights, winner, candidate_names, regions=regions, scores=scores, contours_of=best
    )
    if regions is not None and mark_centroids:
        for r in regions:
            if r.can_win:
                plot_points(ax, r.centroid, labels=[r.name], color="black", marker="x", size=25)
    ternary_title(ax, title or "")
    return fig


def field_figure(
    weights,
    values,
    agent_names: Sequence[str],
    *,
    label: str = "",
    contours: Sequence[float] | None = None,
    cmap: str = "viridis",
    title: str | None = None,
    points=None,
    point_labels=None,
):
    """Ternary map of a scalar field (e.g. the balance $B$ or the margin) over lattice points."""
    fig, ax = _ternary_figure(agent_names, (6.0, 5.0))
    plot_field(ax, weights, values, cmap=cmap, contours=contours, label=label)
    if points is not None:
        plot_points(ax, points, labels=point_labels, color="red", marker="*", size=60)
    ternary_title(ax, title or "")
    return fig


def acceptability_figure(
    candidate_names: Sequence[str],
    rank=None,
    exact_areas=None,
    standard_error=None,
    *,
    title: str | None = None,
):
    """Bar chart of rank acceptability indices (stacked by rank), with the exact first-rank
    acceptability (region areas) as markers.

    ``rank (K, K)`` from :func:`jaxreasons.rank_acceptability` (optional), ``exact_areas (K,)``
    from :func:`jaxreasons.winner_regions` (optional), ``standard_error (K, K)`` for error bars.
    """
    fig, ax = _figure(figsize=(max(4.0, 0.8 * len(candidate_names) + 2.5), 3.8))
    k = len(candidate_names)
    x = np.arange(k)
    if rank is not None:
        rank = np.asarray(rank)
        bottom = np.zeros(k)
        alphas = np.linspace(1.0, 0.25, k)
        for r in range(k):
            ax.bar(
                x,
                rank[:, r],
                bottom=bottom,
                color=[candidate_colour(a) for a in range(k)],
                alpha=float(alphas[r]),
                edgecolor="white",
                label=f"rank {r + 1}" if r < 3 else None,
            )
            bottom += rank[:, r]
        if standard_error is not None:
            ax.errorbar(
                x,
                rank[:, 0],
                yerr=3 * np.asarray(standard_error)[:, 0],
                fmt="none",
                ecolor="black",
                capsize=3,
                lw=0.8,
            )
    if exact_areas is not None:
        ax.scatter(
            x, exact_areas, marker="_", s=400, color="black", zorder=5, label="exact area (rank 1)"
        )
    ax.set_xticks(x, list(candidate_names))
    ax.set_ylim(0, 1.05 if rank is not None else max(1e-3, float(np.max(exact_areas)) * 1.15))
    ax.set_ylabel("acceptability")
    ax.legend(fontsize=8, frameon=False, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=4)
    if title:
        ax.set_title(title)
    return fig


def parameter_map_figure(pmap, *, title: str | None = None):
    """Winner at fixed weights over the parameter grid and each candidate's region area.

    For one parameter: winner strip and area curves; for two: a winner map and one area map per
    candidate that can win somewhere on the grid. ``pmap`` is a :class:`ParameterMap`.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    winner = np.asarray(pmap.winner)
    names = pmap.candidate_names
    k = len(names)
    cmap = ListedColormap([candidate_colour(-1)] + [candidate_colour(a) for a in range(k)])
    norm = BoundaryNorm(np.arange(-1.5, k), cmap.N)
    axis_label = [f"{n} ({u})" for n, u in zip(pmap.names, pmap.units, strict=True)]
    handles = [
        Patch(facecolor=candidate_colour(a), label=names[a] if a >= 0 else "tie")
        for a in sorted({int(a) for a in np.unique(winner)})
    ]
    areas = None if pmap.areas is None else np.asarray(pmap.areas)
    if len(pmap.names) == 1:
        fig, axes = _figure(
            nrows=2, figsize=(6.5, 5.0), sharex=True, gridspec_kw={"height_ratios": [1, 3]}
        )
        v = pmap.values[0]
        edges = _edges(v)
        axes[0].pcolormesh(edges, [0, 1], winner[None, :], cmap=cmap, norm=norm)
        axes[0].set_yticks([])
        axes[0].set_title(
            "winner at w = " + ", ".join(f"{x:.3g}" for x in np.asarray(pmap.weights))
        )
        axes[0].legend(
            handles=handles,
            fontsize=7,
            frameon=False,
            ncol=len(handles),
            loc="lower left",
            bbox_to_anchor=(0, 1.25),
        )
        if areas is not None:
            for a in range(k):
                axes[1].plot(v, areas[:, a], color=candidate_colour(a), label=names[a], lw=1.5)
            axes[1].set_ylabel("winner-region area")
            axes[1].legend(fontsize=8, frameon=False)
        axes[1].set_xlabel(axis_label[0])
    else:
        show = (
            []
            if areas is None
            else [(a, areas[..., a]) for a in range(k) if areas[..., a].max() > 0]
        )
        ncols = 1 + len(show)
        fig, axes = _figure(ncols=ncols, figsize=(3.6 * ncols, 3.4), squeeze=False)
        axes = axes[0]
        ex, ey = _edges(pmap.values[0]), _edges(pmap.values[1])
        axes[0].pcolormesh(ex, ey, winner.T, cmap=cmap, norm=norm)
        axes[0].set_xlabel(axis_label[0])
        axes[0].set_ylabel(axis_label[1])
        axes[0].set_title("winner at fixed w")
        axes[0].legend(handles=handles, fontsize=7, frameon=False, loc="upper right")
        for ax, (a, area) in zip(axes[1:], show, strict=True):
            mesh = ax.pcolormesh(ex, ey, area.T, cmap="viridis", vmin=0, vmax=1)
            ax.set_title(f"area of {names[a]}'s region")
            ax.set_xlabel(axis_label[0])
            fig.colorbar(mesh, ax=ax, shrink=0.8)
    if title:
        fig.suptitle(title)
    return fig


def _edges(v):
    v = np.asarray(v, dtype=np.float64)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def polygons_figure(
    polytopes,
    agent_names: Sequence[str],
    *,
    labels: Sequence[str] | None = None,
    points=None,
    point_labels=None,
    title: str | None = None,
):
    """Filled polygons on ternary axes (e.g. consistent weight regions), one colour each."""
    fig, ax = _ternary_figure(agent_names, (5.6, 5.0))
    for i, p in enumerate(polytopes):
        verts = p.vertices if hasattr(p, "vertices") else np.asarray(p)
        colour = candidate_colour(i)
        plot_polygon(
            ax,
            verts,
            fill=True,
            color=colour,
            zorder=1,
            label=None if labels is None else labels[i],
        )
        plot_polygon(ax, verts, color=colour, linewidth=1.0, zorder=2)
    if points is not None:
        plot_points(ax, points, labels=point_labels)
    if labels is not None:
        ax.legend(fontsize=8, frameon=False, loc="upper left")
    ternary_title(ax, title or "")
    return fig
