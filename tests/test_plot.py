"""Figures: mpltern ternary axes, the grid over the map, exact polygons, honest legends."""

import subprocess
import sys

import numpy as np
import pytest

import jaxreasons as jr
from jaxreasons import plot

pytestmark = pytest.mark.x64


@pytest.fixture
def plt():
    from jaxreasons.plot._style import pyplot

    pyplot_module = pyplot()
    yield pyplot_module
    pyplot_module.close("all")


def _barycentric(ax, xy):
    """mpltern data coordinates back to agent-order weights (mpltern: top, left, right)."""
    tlr = ax.transProjection.inverted().transform(np.asarray(xy))
    return tlr[:, [1, 2, 0]]


def test_importing_the_plot_namespace_does_not_import_matplotlib_or_optax():
    # optax is imported by the gradient searches that use it (0.12-0.15 s at import)
    code = (
        "import sys, jaxreasons, jaxreasons.plot, jaxreasons.paper; "
        "print(*(m in sys.modules for m in ('matplotlib', 'mpltern', 'optax')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", "False", "False"]


def test_one_palette_and_one_tie_colour():
    assert plot.candidate_colour(-1) == plot.TIE_COLOUR
    assert [plot.candidate_colour(k) for k in range(9)] == [
        plot.PALETTE[k % len(plot.PALETTE)] for k in range(9)
    ]
    assert len(set(plot.PALETTE)) == len(plot.PALETTE) and plot.TIE_COLOUR not in plot.PALETTE


def test_ternary_axes_have_three_labelled_ticked_axes_and_a_grid_over_fields(plt):
    fig, cartesian = plt.subplots()
    ax = plot.ternary_axes(cartesian, ("p", "d", "c"), ticks=4)
    assert ax.name == "ternary" and cartesian not in fig.axes
    assert (ax.get_llabel(), ax.get_rlabel(), ax.get_tlabel()) == ("p", "d", "c")
    fig.canvas.draw()
    for axis in (ax.taxis, ax.laxis, ax.raxis):
        locs = axis.get_majorticklocs()
        shown = locs[(locs > -1e-9) & (locs < 1 + 1e-9)]
        np.testing.assert_allclose(shown, [0, 0.25, 0.5, 0.75, 1.0])
        texts = {t.get_text() for t in axis.get_majorticklabels() if t.get_visible()}
        assert {"0", "0.25", "0.5", "0.75", "1"} <= texts
    grid = np.asarray(jr.simplex_grid(3, 10))
    mappable = plot.plot_field(ax, grid, grid[:, 0], colorbar=False)
    fig.canvas.draw()
    for axis in (ax.taxis, ax.laxis, ax.raxis):
        lines = axis.get_gridlines()
        assert lines and all(line.get_visible() for line in lines)
        assert all(line.get_zorder() > mappable.get_zorder() for line in lines)


def test_winner_map_fills_the_exact_polygons_and_lists_only_what_is_drawn(plt):
    # Candidate 2 is dominated by candidate 0 and wins nowhere.
    S = np.array([[0.9, 0.2, 0.5], [0.1, 0.8, 0.6], [0.5, 0.1, 0.3]])
    grid = jr.simplex_grid(3, 20)
    sweep = jr.sweep(S, grid)
    regions = jr.winner_regions(S)
    winners = [r for r in regions if r.can_win]
    assert [r.index for r in winners] == [0, 1]
    fig = plot.winner_map_figure(
        grid, sweep.winner, ("p", "d", "c"), ("A", "B", "C"), regions=regions, best=sweep.best
    )
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    ties = bool((np.asarray(sweep.winner) < 0).any())
    assert labels == ["A", "B"] + (["tie"] if ties else [])
    filled = [p for p in ax.patches if p.get_fill()]
    assert len(filled) == len(winners)
    for patch, region in zip(filled, winners, strict=True):
        np.testing.assert_allclose(
            _barycentric(ax, patch.get_xy()[: len(region.vertices)]), region.vertices, atol=1e-12
        )
        assert patch.get_facecolor()[:3] == pytest.approx(
            tuple(int(plot.candidate_colour(region.index)[i : i + 2], 16) / 255 for i in (1, 3, 5))
        )


def test_winner_map_without_regions_is_filled_contours_not_lattice_triangles(plt):
    S = np.array([[0.9, 0.2, 0.5], [0.1, 0.8, 0.6]])
    grid = jr.simplex_grid(3, 30)
    sweep = jr.sweep(S, grid)
    fig = plot.winner_map_figure(
        grid, sweep.winner, ("p", "d", "c"), ("A", "B"), scores=sweep.scores
    )
    ax = fig.axes[0]
    from matplotlib.contour import ContourSet

    sets = [c for c in ax.get_children() if isinstance(c, ContourSet)]
    assert len(sets) == 2 and not ax.patches
    assert [t.get_text() for t in ax.get_legend().get_texts()][:2] == ["A", "B"]


def test_points_and_polygons_are_placed_in_barycentric_coordinates(plt):
    ax = plot.ternary_axes(None, ("p", "d", "c"))
    w = np.array([[0.2, 0.5, 0.3], [0.6, 0.1, 0.3]])
    points = plot.plot_points(ax, w, labels=["a", "b"])
    np.testing.assert_allclose(_barycentric(ax, points.get_offsets()), w, atol=1e-12)
    line = plot.plot_polygon(ax, w, closed=False)
    np.testing.assert_allclose(_barycentric(ax, line.get_xydata()), w, atol=1e-12)
    with pytest.raises(jr.InputError, match="vertices"):
        plot.plot_polygon(ax, np.ones((3, 4)))


def test_region_figure_draws_the_consistent_region(plt):
    S = np.array([[0.9, 0.2, 0.5], [0.1, 0.8, 0.6], [0.4, 0.4, 0.9]])
    region = jr.inverse.consistent_region(S, 1, num_starts=16, steps=60, resolution=20)
    shift = jr.inverse.minimal_shift(S, 1)
    fig = plot.region_figure(region, shift, title="B")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "consistent (verified raster)" in labels and "minimal shift" in labels
    assert "least violating" not in labels


@pytest.mark.parametrize("fontsize", [6.0, 8.0, 12.0])
def test_ternary_title_clears_the_top_corner_and_stays_put(plt, fontsize):
    fig = plt.figure(figsize=(4.0, 4.0), layout="constrained")
    ax = plot.ternary_axes(fig, ("a", "b", "a much longer top label"), fontsize=fontsize)
    title = plot.ternary_title(ax, "two\nlines", pad=5.0, fontsize=fontsize)
    with pytest.raises(jr.InputError, match="ax"):
        plot.ternary_title(fig.add_axes((0, 0, 0.1, 0.1)), "x")
    fig.delaxes(fig.axes[-1])
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    above = max(a.get_tightbbox(renderer).y1 for a in (ax.taxis, ax.laxis, ax.raxis))
    bottom = title.get_window_extent(renderer).y0
    assert bottom > above
    # Layout ran after the title was placed: it must not have moved the title off its place.
    assert title.get_position()[1] == 1.0
    gap_points = (bottom - above) * 72.0 / fig.dpi
    assert gap_points < 5.0 + fontsize
