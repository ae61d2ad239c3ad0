"""Figures of the claims-fitted setting: the default and fitted weight maps side by side, and
the fragility and area sensitivities of the fitted setting (matplotlib imported lazily)."""

from __future__ import annotations

from typing import Any

import numpy as np

from jaxreasons.plot._style import COLUMN_WIDTH, TIE_COLOUR, candidate_colour, pyplot
from jaxreasons.plot._style import rc as _style
from jaxreasons.plot._ternary import plot_polygon, ternary_axes, ternary_title


def weight_maps_figure(reps, titles):
    """Exact winner regions of each :class:`Reproduction` in ``reps``, side by side."""
    plt = pyplot()
    from matplotlib.patches import Patch

    with plt.rc_context(_style()):
        fig = plt.figure(figsize=(2 * COLUMN_WIDTH, 3.6), layout="constrained")
        handles: dict[str, Any] = {}
        for i, (rep, title) in enumerate(zip(reps, titles, strict=True)):
            ax = ternary_axes(
                fig.add_subplot(1, len(reps), i + 1),
                tuple(f"{n} ($w_{j + 1}$)" for j, n in enumerate(rep.agent_names)),
                fontsize=7.0,
            )
            shares = []
            for r in rep.regions:
                if not r.can_win or len(r.vertices) < 3:
                    continue
                col = candidate_colour(r.index)
                plot_polygon(ax, r.vertices, fill=True, color=col, alpha=1.0, zorder=1, lw=0.0)
                plot_polygon(ax, r.vertices, color="black", lw=0.5, zorder=2)
                handles.setdefault(r.name, Patch(facecolor=col, edgecolor="black", label=r.name))
                shares.append(f"{r.name} {float(r.area):.1%}")
            for w, mark in (((0.1, 0.8, 0.1), "D"), ((0.1, 0.1, 0.8), "C"), ((0.8, 0.1, 0.1), "P")):
                ax.plot(
                    [w[2]],
                    [w[0]],
                    [w[1]],
                    marker="o",
                    ms=3,
                    color="white",
                    mec="black",
                    mew=0.5,
                    ls="none",
                    zorder=5,
                )
            ternary_title(ax, f"{title}\n" + ", ".join(shares), fontsize=7, pad=12)
        handles["tie"] = Patch(facecolor=TIE_COLOUR, label="edges: B = 0, all tie")
        fig.legend(
            handles=list(handles.values()),
            loc="lower center",
            ncol=5,
            frameon=False,
            fontsize=6.5,
            bbox_to_anchor=(0.5, -0.06),
        )
    return fig


def fragility_figure(doc: dict[str, Any]):
    """Left: how far each value can move (share of its range) before a verdict flips; right:
    the change of each region's area per 1 % of each range (percentage points)."""
    plt = pyplot()
    rows = doc["fragility"]
    sens = doc["sensitivity"]["d_area_du"]
    names = [r["name"] for r in rows]
    y = np.arange(len(rows))[::-1]
    with plt.rc_context(_style()):
        fig, (ax, bx) = plt.subplots(
            1,
            2,
            figsize=(2 * COLUMN_WIDTH, 3.4),
            layout="constrained",
            gridspec_kw={"width_ratios": [1.2, 1.0]},
        )
        for yi, r in zip(y, rows, strict=True):
            span = r["high"] - r["low"]
            u = (r["value"] - r["low"]) / span
            lo = 0.0 if r["down"] is None else u - r["down"] / span
            hi = 1.0 if r["up"] is None else u + r["up"] / span
            ax.plot([0, 1], [yi, yi], color="#DDDDDD", lw=4, solid_capstyle="butt", zorder=1)
            ax.plot(
                [lo, hi], [yi, yi], color=candidate_colour(0), lw=4, solid_capstyle="butt", zorder=2
            )
            ax.plot([u], [yi], marker="|", color="black", ms=8, zorder=3)
            d = (r["default"] - r["low"]) / span
            ax.plot([d], [yi], marker="o", color="white", mec="black", ms=3.5, zorder=4)
        ax.set_yticks(y, names, fontsize=6.5)
        ax.set_xlim(-0.02, 1.02)
        ax.set_xlabel("position in the range (0: low end, 1: high end)")
        ax.set_title("every verdict kept (blue); fitted |, default o", fontsize=7)
        m = np.array([[sens[n][k] for k in ("T1", "T2", "T3", "T4")] for n in names])
        lim = float(np.max(np.abs(m))) or 1.0
        im = bx.imshow(m, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
        bx.set_xticks(range(4), ["T1", "T2", "T3", "T4"])
        bx.set_yticks(range(len(names)), names, fontsize=6.5)
        for (i, j), v in np.ndenumerate(m):
            if abs(v) >= 0.005:
                bx.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=5.5)
        cb = fig.colorbar(im, ax=bx, shrink=0.8)
        cb.set_label("area change, pp of the triangle per 1 % of the range", fontsize=6)
        bx.set_title("sensitivity of each region's area (central differences)", fontsize=7)
    return fig
