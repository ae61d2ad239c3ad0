r"""Parameter sensitivity: who wins, and how the winner regions move, over reason parameters.

Axis order: grid axes ``G1`` (and ``G2``), candidates ``K``, agents ``n``.

The reason parameters ($k_1..k_4$ in 1/m or 1/s, $d_{th}$, $d_{driver}$ in m, $t_{th}$,
$t_{driver}$ in s) enter the reason kernels, so a parameter map re-runs them, once, vmapped over
the whole grid: :func:`jaxreasons.agent_scores` is traced once and evaluated on a
:class:`jaxreasons.Params` whose leaves carry the grid axes. Everything after that is weight-space
analysis of a ``(K, n)`` matrix per grid point: the winner at fixed weights (with the tie rule of
:func:`jaxreasons.sweep`) and the exact winner-region areas and centroids
(:func:`jaxreasons.winner_regions`, for ``n = 3`` one half-space intersection per matrix).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BalanceVariant, balance
from jaxreasons.engine._types import PARAMETER_NAMES, PARAMETER_UNITS, POSITIVE_PARAMETERS, Params
from jaxreasons.weights._sweep import _check_options
from jaxreasons.weights._ties import decide, winner_margin


class ParameterMap(NamedTuple):
    r"""Result of :func:`parameter_map`; grid axes ``G = (G1,)`` or ``(G1, G2)`` (``"ij"`` order).

    - ``names``: the parameter names, one per grid axis; ``units`` their units.
    - ``values``: one 1-D array of values per axis.
    - ``agent_scores``: ``(*G, K, n)`` $S_{ai}$ at each grid point.
    - ``weights``: ``(n,)`` the fixed weights $\mathbf w$.
    - ``scores``: ``(*G, K)`` balanced scores $B(\mathbf w)\,S_w$ at ``weights``.
    - ``winner``: ``(*G,)`` winner at ``weights`` (``-1`` for a tie); ``margin``: best minus second.
    - ``areas``: ``(*G, K)`` exact winner-region areas (fractions of the simplex), or ``None``.
    - ``centroids``: ``(*G, K, n)`` exact region centroids (NaN where empty), or ``None``.
    - ``candidate_names``, ``agent_names``.
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    values: tuple[np.ndarray, ...]
    agent_scores: Array
    weights: Array
    scores: Array
    winner: Array
    margin: Array
    areas: np.ndarray | None
    centroids: np.ndarray | None
    candidate_names: tuple[str, ...]
    agent_names: tuple[str, ...]


def _check_axes(axes: Mapping[str, Sequence[float]]) -> tuple[tuple[str, ...], tuple]:
    if not isinstance(axes, Mapping) or not 1 <= len(axes) <= 2:
        raise InputError(
            "axes",
            "one or two parameters, {name: values}",
            repr(list(axes) if isinstance(axes, Mapping) else axes),
        )
    names, values = [], []
    for name, vals in axes.items():
        if name not in PARAMETER_NAMES:
            raise InputError(
                f"axes.{name}", f"one of {', '.join(PARAMETER_NAMES)}", "an unknown parameter"
            )
        arr = np.asarray(vals, dtype=np.float64)
        if arr.ndim != 1 or arr.size < 1:
            raise InputError(
                f"axes.{name}", "a non-empty 1-D sequence of values", f"shape {arr.shape}"
            )
        if name in POSITIVE_PARAMETERS:
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise InputError(f"axes.{name}", "finite values > 0", repr(arr.tolist()[:5]))
        elif not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise InputError(f"axes.{name}", "finite values >= 0", repr(arr.tolist()[:5]))
        names.append(name)
        values.append(arr)
    return tuple(names), tuple(values)


def parameter_grid(base: Params, axes: Mapping[str, Sequence[float]]) -> Params:
    """``base`` with the parameters in ``axes`` replaced by a grid (``"ij"`` meshgrid).

    The result's leaves have shape ``(G1,)`` or ``(G1, G2)``; the others are broadcast.
    """
    names, values = _check_axes(axes)
    dtype = base.k1.dtype
    grids = np.meshgrid(*values, indexing="ij")
    shape = grids[0].shape
    leaves = {
        k: jnp.broadcast_to(jnp.asarray(getattr(base, k), dtype), shape) for k in PARAMETER_NAMES
    }
    for name, grid in zip(names, grids, strict=True):
        leaves[name] = jnp.asarray(grid, dtype)
    return Params(**leaves)


def parameter_scores(scenario, params: Params, **kwargs) -> Array:
    """Agent scores ``(*G, K, n)`` for a :class:`Params` with grid-shaped leaves.

    One vmapped call of :func:`jaxreasons.agent_scores` (``kwargs`` are passed to it).
    """
    from jaxreasons.engine._kernels import agent_scores

    shape = params.k1.shape
    flat = jax.tree_util.tree_map(lambda x: x.reshape(-1), params)
    out = jax.vmap(lambda p: agent_scores(scenario, p, **kwargs))(flat)
    return out.reshape(shape + out.shape[1:])


@functools.partial(jax.jit, static_argnames=("balance_variant",))
def _scores_and_margins(S, w, w_star, tol, balance_variant):
    """Each grid point's $B\\,S_w$ and its margin (best minus second), as one program."""
    scores = balance(w, w_star, balance_variant) * (S @ w)
    _, margin, _ = winner_margin(scores, tol)
    return scores, margin


def parameter_map(
    scenario,
    axes: Mapping[str, Sequence[float]],
    weights=None,
    *,
    balance_variant: BalanceVariant = "formula",
    w_star=None,
    tie_tol: float | None = None,
    regions: bool = True,
    **score_kwargs,
) -> ParameterMap:
    r"""Winner at fixed weights and winner regions over a grid of one or two reason parameters.

    **Arguments:**

    - ``scenario``: a :class:`jaxreasons.Scenario`; its parameters are the base values.
    - ``axes``: ``{name: values}`` for one or two of ``k1..k4, d_th, t_th, d_driver, t_driver``.
    - ``weights``: $\mathbf w$, ``(n,)`` (default: the scenario's weights).
    - ``balance_variant``, ``w_star``, ``tie_tol``: as in :func:`jaxreasons.sweep`.
    - ``regions``: also compute the exact region areas and centroids at each grid point
      (NumPy geometry: about a millisecond per grid point for ``n = 3``, more for larger ``n``).
    - ``score_kwargs``: ``phi``, ``discount``, ``temperature``, ``alpha`` for
      :func:`jaxreasons.agent_scores`.

    **Returns:** a :class:`ParameterMap`.
    """
    from jaxreasons.weights._regions import region_areas_3, winner_regions

    names, values = _check_axes(axes)
    n = len(scenario.agents)
    params = parameter_grid(scenario.params, dict(zip(names, values, strict=True)))
    S = parameter_scores(scenario, params, **score_kwargs)
    dtype = S.dtype
    if weights is None:
        w = jnp.asarray(scenario.weights, dtype)
    else:
        w_np = np.asarray(check.simplex_array(weights, "weights", n, ndim=(1,)), np.float64)
        w = jnp.asarray(w_np, dtype)
    w_star_arr, tol = _check_options(n, dtype, balance_variant, w_star, tie_tol, 1, 1)
    scores, margin = _scores_and_margins(S, w, w_star_arr, jnp.asarray(tol, dtype), balance_variant)
    winner = decide(S, w, jnp.asarray(tol, dtype))  # the one decision (docs/sensitivity.md)
    areas = centroids = None
    if regions:
        flat = np.asarray(S, np.float64).reshape((-1,) + S.shape[-2:])
        k = flat.shape[1]
        areas = np.zeros((flat.shape[0], k))
        centroids = np.full((flat.shape[0], k, n), np.nan)
        for g, mat in enumerate(flat):
            if n == 3:
                areas[g], centroids[g] = region_areas_3(mat)
            else:
                regs = winner_regions(mat)
                areas[g] = [r.area for r in regs]
                centroids[g] = [r.centroid if r.can_win else np.full(n, np.nan) for r in regs]
        areas = areas.reshape(S.shape[:-1])
        centroids = centroids.reshape(S.shape)
    return ParameterMap(
        names,
        tuple(PARAMETER_UNITS[k] for k in names),
        values,
        S,
        w,
        scores,
        winner,
        margin,
        areas,
        centroids,
        tuple(scenario.candidate_names),
        tuple(scenario.agent_names),
    )
