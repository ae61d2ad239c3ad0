r"""Publication figures of the overtaking experiment (matplotlib and mpltern, imported lazily).

Every function returns a ``matplotlib.figure.Figure`` sized for one IEEE column (3.5 in wide)
with axes labelled in units, in the house palette and style of :mod:`jaxreasons.plot`: T1 blue,
T2 bluish green, T3 orange (the paper's "yellow"), T4 vermillion (the paper's "red"), ties
grey. Ternary panels put the policymaker at the bottom left, the driver at the bottom right and
the cyclist at the top (the triangle of :func:`jaxreasons.to_plane`).
"""

from __future__ import annotations

import math

import numpy as np

from jaxreasons.plot._style import COLUMN_WIDTH, PALETTE, TIE_COLOUR, candidate_colour, pyplot
from jaxreasons.plot._style import close as close
from jaxreasons.plot._style import rc as _style
from jaxreasons.plot._ternary import (
    plot_contours,
    plot_field,
    plot_polygon,
    ternary_axes,
    ternary_title,
)

HISTORY_COLOUR = PALETTE[3]
AFTER_COLOUR = PALETTE[0]


def colour(name: str, index: int = 0) -> str:
    """The colour of candidate number ``index`` (``name`` is kept for the callers' clarity)."""
    return candidate_colour(index)


# ---------------------------------------------------------------------------- spatial view
def scenario_figure(case, evaluation=None):
    """Road, cyclist and the candidates T1-T4 in the road frame (x along, y across, m)."""
    plt = pyplot()
    from matplotlib.patches import Polygon, Rectangle

    cfg = case.config
    traj = case.trajectories
    cx, cy = case.cyclist_path()
    with plt.rc_context(_style()):
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.3), layout="constrained")
        x_lo = float(traj.x[:, 0].min()) - 0.6 * cfg.ego_length - 2.0
        x_hi = float(max(traj.x[:, -1].max(), cx[-1])) + 0.6 * cfg.ego_length + 2.0
        w = cfg.lane_width
        ax.add_patch(Rectangle((x_lo, -w), x_hi - x_lo, 2 * w, color="#EEEEEE", zorder=0, lw=0))
        for y in (-w, w):
            ax.plot([x_lo, x_hi], [y, y], color="black", lw=1.0, zorder=1)
        for y in (-0.07, 0.07):
            ax.plot([x_lo, x_hi], [y, y], color="#444444", lw=0.7, zorder=1)
        ax.text(
            x_hi - 1.0, -w + 0.25, "own lane", ha="right", va="bottom", fontsize=6, color="#555555"
        )
        ax.text(
            x_hi - 1.0,
            w - 0.25,
            "oncoming lane (empty)",
            ha="right",
            va="top",
            fontsize=6,
            color="#555555",
        )
        ax.text(
            x_hi - 1.0,
            0.22,
            "no-passing line",
            ha="right",
            va="bottom",
            fontsize=6,
            color="#555555",
        )
        # cyclist: path, and its envelope at the start and at the end
        ax.plot(cx, cy, color="black", lw=0.8, ls=":", zorder=2)
        for k, alpha in ((0, 1.0), (-1, 0.45)):
            ax.add_patch(
                Rectangle(
                    (cx[k] - 0.5 * cfg.cyclist_length, cy[k] - 0.5 * cfg.cyclist_width),
                    cfg.cyclist_length,
                    cfg.cyclist_width,
                    facecolor="black",
                    alpha=alpha,
                    zorder=4,
                    lw=0,
                )
            )
        ax.annotate(
            f"cyclist, {3.6 * cfg.cyclist_speed:.0f} km/h",
            (cx[0], cy[0] + 0.3),
            xytext=(0, 1),
            textcoords="offset points",
            ha="left",
            va="bottom",
            fontsize=6,
        )
        # ego at the trigger
        _footprint(ax, Polygon, traj.x[0, 0], traj.y[0, 0], 0.0, cfg, "#333333", fill=True)
        ax.annotate(
            "ego at $t^*$",
            (traj.x[0, 0], traj.y[0, 0] - 1.0),
            xytext=(0, -1),
            textcoords="offset points",
            ha="center",
            va="top",
            fontsize=6,
            color="#333333",
        )
        scores = None if evaluation is None else np.asarray(evaluation.scores, dtype=float)
        for k, name in enumerate(traj.names):
            col = colour(name, k)
            label = name if scores is None else f"{name} (S = {scores[k]:.3f})"
            ax.plot(traj.x[k], traj.y[k], color=col, label=label, zorder=5)
            # footprint where the ego is alongside the cyclist
            rel = traj.x[k] - cx
            j = int(np.argmin(np.abs(rel)))
            if abs(rel[j]) < 1.0:
                _footprint(
                    ax,
                    Polygon,
                    traj.x[k, j],
                    traj.y[k, j],
                    traj.heading[k, j],
                    cfg,
                    col,
                    fill=False,
                )
            ax.plot(
                traj.x[k, ::20], traj.y[k, ::20], ls="none", marker="o", ms=2.0, color=col, zorder=6
            )
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylim(-w - 0.4, w + 0.4)
        ax.set_xlabel("longitudinal position $x$ (m)")
        ax.set_ylabel("lateral position $y$ (m)")
        ax.set_title(
            f"Candidates from the trigger state ($t^*$ = {case.trigger_time:.1f} s, "
            f"dots every 2 s; $y$ exaggerated)",
            fontsize=7,
        )
        ax.legend(
            loc="lower center",
            bbox_to_anchor=(0.5, 1.12),
            ncol=2,
            frameon=False,
            handlelength=1.5,
            columnspacing=1.0,
        )
    return fig


def _footprint(ax, Polygon, x, y, heading, cfg, col, fill):
    hl, hw = 0.5 * cfg.ego_length, 0.5 * cfg.ego_width
    local = np.array([[hl, hw], [hl, -hw], [-hl, -hw], [-hl, hw]])
    c, s = math.cos(heading), math.sin(heading)
    pts = local @ np.array([[c, s], [-s, c]]) + np.array([x, y])
    ax.add_patch(
        Polygon(
            pts,
            closed=True,
            facecolor=col if fill else "none",
            edgecolor=col,
            lw=0.8,
            zorder=5,
            alpha=0.9,
        )
    )


# ---------------------------------------------------------------------------- timeline
def per_step_scores(evaluation, agents=None, weights=None) -> np.ndarray:
    r"""Per-step score $B\sum_i w_i \sum_b \alpha_{ib} f_{ib,l}$ of each candidate, ``(K, T)``."""
    import jax.numpy as jnp

    from jaxreasons.engine._aggregate import balance

    f = np.asarray(evaluation.per_step, dtype=float)  # (K, R, T)
    n = len(evaluation.agent_names)
    w = np.full(n, 1.0 / n) if weights is None else np.asarray(weights, dtype=float)
    agent = _agent_matrix(agents)  # (R, n)
    b = float(balance(jnp.asarray(w)))
    return b * np.einsum("krt,rn,n->kt", f, agent, w)


def _agent_matrix(agents) -> np.ndarray:
    """``(R, n)``: the weight alpha of each reason in its agent's score (default: the paper's)."""
    from jaxreasons.engine._model import agent_model
    from jaxreasons.engine._reasons import PAPER_AGENTS

    return agent_model(tuple(agents or PAPER_AGENTS)).membership()


def timeline_figure(case, evaluation):
    """Score over time: the history (red) up to the trigger, the candidates (blue) after it."""
    plt = pyplot()
    h = case.history
    l_star = h.trigger_step
    t_hist = h.t[: l_star + 1]
    series = h.value()[: l_star + 1]
    t0 = h.trigger_time
    per_step = per_step_scores(evaluation, case.scenario.agents)
    t_c = t0 + np.arange(per_step.shape[1]) * case.config.dt
    scores = np.asarray(evaluation.scores, dtype=float)
    with plt.rc_context(_style()):
        fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.3), layout="constrained")
        ax.axvspan(0.0, t0, color=HISTORY_COLOUR, alpha=0.12, lw=0)
        ax.axvspan(t0, t_c[-1], color=AFTER_COLOUR, alpha=0.10, lw=0)
        label = "history: running score" if h.trigger == "score" else "history: lowest reason value"
        ax.plot(t_hist, series, color="black", lw=1.4, label=label)
        for k, name in enumerate(evaluation.candidate_names):
            ax.plot(
                t_c,
                per_step[k],
                color=colour(name, k),
                lw=1.1,
                label=f"{name}: per-step score, S = {scores[k]:.3f}",
            )
            ax.plot(
                [t_c[-1] + 0.15, t_c[-1] + 0.9],
                [scores[k]] * 2,
                color=colour(name, k),
                lw=2.2,
                solid_capstyle="butt",
                clip_on=False,
            )
        thr = h.threshold
        ax.axhline(thr, color="black", ls="--", lw=0.8)
        ax.text(0.3, thr + 0.015, f"trigger threshold {thr:g}", fontsize=6, va="bottom")
        ax.axvline(t0, color="black", lw=0.6)
        ax.text(t0, 1.04, f" $t^*$ = {t0:.1f} s", fontsize=6, va="bottom", ha="left")
        ax.text(
            0.5 * t0, 0.04, "history (following)", ha="center", fontsize=6, color=HISTORY_COLOUR
        )
        ax.text(
            0.5 * (t0 + t_c[-1]),
            0.04,
            "candidates evaluated",
            ha="center",
            fontsize=6,
            color=AFTER_COLOUR,
        )
        ax.set_xlim(0.0, t_c[-1] + 1.0)
        ax.set_ylim(0.0, 1.08)
        ax.set_xlabel("time $t$ (s)")
        ax.set_ylabel("score at equal weights (–)")
        ax.legend(
            loc="lower left", bbox_to_anchor=(0.0, 0.1), frameon=False, fontsize=6, handlelength=1.4
        )
    return fig


# ---------------------------------------------------------------------------- ternary helpers
def _agent_labels(names) -> tuple[str, str, str]:
    a, b, c = (f"{n} ($w_{i + 1}$)" for i, n in enumerate(names))
    return a, b, c


def _ternary(plt, height: float):
    fig = plt.figure(figsize=(COLUMN_WIDTH, height), layout="constrained")
    return fig


def _mark(
    ax,
    w,
    text: str,
    *,
    marker: str,
    size: float,
    colour: str = "white",
    offset: tuple[float, float] = (5, 2),
) -> None:
    """A marker at barycentric ``w`` with a short label beside it."""
    top, left, right = float(w[2]), float(w[0]), float(w[1])
    ax.plot(
        [top],
        [left],
        [right],
        marker=marker,
        color=colour,
        ms=size,
        mec="black",
        mew=0.5,
        ls="none",
        zorder=12,
    )
    x, y = ax.transProjection.transform([[top, left, right]])[0]
    ax.annotate(
        text,
        (x, y),
        xytext=offset,
        textcoords="offset points",
        color=colour,
        fontsize=6.5,
        zorder=12,
    )


# ---------------------------------------------------------------------------- balance
def balance_figure(divisions: int = 150, agent_names=("policymaker", "driver", "cyclist")):
    r"""$B(\mathbf w, \mathbf w^*)$ (eq. 6 as printed, uniform $\mathbf w^*$) over the simplex."""
    plt = pyplot()
    import jax.numpy as jnp

    from jaxreasons.engine._aggregate import balance
    from jaxreasons.weights._simplex import simplex_grid

    w = np.asarray(simplex_grid(3, divisions), dtype=float)
    b = np.asarray(balance(jnp.asarray(w)), dtype=float)
    with plt.rc_context(_style()):
        fig = _ternary(plt, 3.7)
        ax = ternary_axes(fig, _agent_labels(agent_names), fontsize=7.0)
        pcm = plot_field(ax, w, b, cmap="viridis", colorbar=False, vmin=0.0, vmax=1.0)
        plot_contours(ax, w, b, [0.2, 0.4, 0.6, 0.8], colour="white", fontsize=5.5)
        _mark(ax, np.full(3, 1 / 3), "B = 1", marker="*", size=7, offset=(-26, 5))
        p = np.array([0.2, 0.6, 0.2])
        bp = float(balance(jnp.asarray(p)))
        br = float(balance(jnp.asarray(p), variant="reported"))
        _mark(ax, p, "a", marker="o", size=4, offset=(5, -8))
        cb = fig.colorbar(
            pcm,
            ax=ax,
            shrink=0.75,
            pad=0.14,
            orientation="horizontal",
            location="bottom",
            aspect=30,
        )
        cb.set_label("balance $B(\\mathbf{w}, \\mathbf{w}^*)$ (–)")
        ternary_title(
            ax,
            "Balance function, eq. (6), $\\mathbf{w}^*$ uniform; 0 on the edges\n"
            f"a: w = (0.2, 0.6, 0.2), B = {bp:.5f}; the paper's 0.487 is {br:.5f},\n"
            "the same formula without the division by $\\|\\mathbf{w}^*\\|_2$",
            fontsize=6.5,
            pad=12,
        )
    return fig


# ---------------------------------------------------------------------------- weight map
def weight_map_figure(rep):
    """Winner regions over the weight simplex (exact polygons), ties, white score contours.

    The legend lists what is drawn: the candidates whose region is not empty (with its share
    of the simplex), and the lattice's ties where there are any.
    """
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    w = np.asarray(rep.weights, dtype=float)
    best = np.asarray(rep.sweep.best, dtype=float)
    winner = np.asarray(rep.sweep.winner)
    with plt.rc_context(_style()):
        fig = _ternary(plt, 3.8)
        ax = ternary_axes(fig, _agent_labels(rep.agent_names), fontsize=7.0)
        handles = []
        for r in rep.regions:
            if not r.can_win or len(r.vertices) < 3:
                continue
            col = colour(r.name, r.index)
            plot_polygon(ax, r.vertices, fill=True, color=col, alpha=1.0, zorder=1, lw=0.0)
            plot_polygon(ax, r.vertices, color="black", lw=0.5, zorder=2)
            handles.append(
                Patch(
                    facecolor=col,
                    edgecolor="black",
                    lw=0.4,
                    label=f"{r.name} wins ({float(r.area):.1%})",
                )
            )
        plot_contours(
            ax,
            w,
            best,
            np.arange(0.1, 1.0, 0.1),
            colour="white",
            fmt="%.1f",
            fontsize=5.0,
            zorder=3,
        )
        tie = winner < 0
        if tie.any():
            ax.plot(
                w[tie, 2],
                w[tie, 0],
                w[tie, 1],
                ls="none",
                marker="o",
                ms=1.2,
                color=TIE_COLOUR,
                zorder=4,
            )
            handles.append(
                Line2D(
                    [],
                    [],
                    ls="none",
                    marker="o",
                    ms=3,
                    color=TIE_COLOUR,
                    label="tie: no unique best (edges: B = 0, all S = 0)",
                )
            )
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.1),
            frameon=False,
            fontsize=6,
            handlelength=1.0,
            ncol=2,
            columnspacing=1.0,
        )
        ternary_title(
            ax,
            f"Winner at each weight (exact regions); white: best score S\n"
            f"ties from a {w.shape[0]:,}-point lattice (authors: 1,326)",
            fontsize=7,
            pad=12,
        )
    return fig


def all_figures(rep):
    """``(stem, figure)`` pairs for every figure of the report, in order."""
    case, ev = rep.case, rep.evaluation
    yield "scenario", scenario_figure(case, ev)
    yield "timeline", timeline_figure(case, ev)
    yield "balance", balance_figure(agent_names=rep.agent_names)
    yield "weight_map", weight_map_figure(rep)
