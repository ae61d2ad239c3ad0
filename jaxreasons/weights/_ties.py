r"""The one tie rule of weight space, used by every function that names a winner at a weight.

At a weight point $\mathbf w$ the final scores are $S_a(\mathbf w) = B(\mathbf w)\, S_w(T_a)$,
$S_w(T_a) = \sum_i w_i S_{ai}$. The winner is the arg max of $S_a(\mathbf w)$, except:

- **round-off ties**: where best minus second best is at most ``tie_tol * |best|`` (relative,
  dimensionless; default :func:`tie_tolerance`, ``64 * eps`` of the score dtype) the point is a
  tie, reported as winner ``-1``. Being relative, the test gives the same answer on $S$ and on
  $S_w$ wherever $B > 0$ (a common positive factor), so the small $B$ near the edges does not
  widen the band there;
- **exact ties** are ties (``-1``), never "the lowest index";
- **the simplex boundary**: where some $w_i = 0$, $B = 0$ and every score is 0, so the point is
  a tie. $B > 0$ everywhere in the open simplex, for both balance variants and every
  $\mathbf w^* > 0$ (its deviation factor is below 1 on the whole simplex), so the functions that
  rank by $S_w$ alone treat a point with ``min(w) <= 0`` as a tie;
- **NaN never wins**: it is treated as $-\infty$; a point whose scores are all NaN is a tie.

With a single candidate (``K = 1``) there is no rival: it wins everywhere (``margin = inf``).

:func:`winner_margin` is the JAX form (inside the sweep kernels), :func:`winner_margin_np` its
NumPy twin, and :func:`winners_at` a float64 host oracle on any weights.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons._errors import InputError

#: Multiple of the dtype's machine epsilon in the default relative tie tolerance.
TIE_EPS_MULTIPLE = 64


def tie_tolerance(dtype) -> float:
    """The default relative tie tolerance for scores of ``dtype``: ``64 * eps(dtype)``.

    About ``7.6e-6`` in float32 and ``1.4e-14`` in float64 (dimensionless)."""
    return TIE_EPS_MULTIPLE * float(np.finfo(np.dtype(dtype)).eps)


def check_tie_tol(tie_tol, dtype) -> float:
    """``tie_tol`` or the dtype's default, checked to be a finite number >= 0."""
    if tie_tol is None:
        return tie_tolerance(dtype)
    if (
        isinstance(tie_tol, bool)
        or not isinstance(tie_tol, (int, float, np.floating))
        or not (np.isfinite(tie_tol) and tie_tol >= 0)
    ):
        raise InputError("tie_tol", "a finite number >= 0", repr(tie_tol))
    return float(tie_tol)


def winner_margin(scores: Array, tie_tol=None) -> tuple[Array, Array, Array]:
    """``scores (..., K)`` -> ``(winner, margin, best)``, each ``(...)``, under the tie rule.

    ``winner`` is int32, ``-1`` at a tie; ``margin`` is best minus second best (``inf`` for
    ``K = 1``, 0 where every score is NaN); ``best`` the largest score (NaN read as ``-inf``).
    ``tie_tol`` may be a traced scalar; ``None`` is :func:`tie_tolerance` of the dtype.
    """
    scores = jnp.asarray(scores)
    tol = tie_tolerance(scores.dtype) if tie_tol is None else tie_tol
    scores = jnp.where(jnp.isnan(scores), -jnp.inf, scores)
    K = scores.shape[-1]
    best = jnp.max(scores, axis=-1)
    if K >= 2:
        arg = jnp.argmax(scores, axis=-1)
        index = jnp.arange(K).reshape((1,) * arg.ndim + (K,))
        others = jnp.where(index == arg[..., None], -jnp.inf, scores)
        margin = best - jnp.max(others, axis=-1)
    else:
        arg = jnp.zeros(best.shape, jnp.int32)
        margin = jnp.full(best.shape, jnp.inf, scores.dtype)
    none = best == -jnp.inf
    margin = jnp.where(none, jnp.zeros((), scores.dtype), margin)
    tie = none | (margin <= tol * jnp.abs(best))
    winner = jnp.where(tie, -1, arg).astype(jnp.int32)
    return winner, margin, best


def winner_margin_np(scores, tie_tol=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NumPy twin of :func:`winner_margin` (same rule, same outputs, int32 winners)."""
    scores = np.asarray(scores)
    if not np.issubdtype(scores.dtype, np.floating):
        scores = scores.astype(np.float64)
    tol = check_tie_tol(tie_tol, scores.dtype)
    scores = np.where(np.isnan(scores), -np.inf, scores)
    K = scores.shape[-1]
    best = np.max(scores, axis=-1)
    if K >= 2:
        arg = np.argmax(scores, axis=-1)
        others = np.where(np.arange(K) == arg[..., None], -np.inf, scores)
        with np.errstate(invalid="ignore"):
            margin = best - np.max(others, axis=-1)
    else:
        arg = np.zeros(best.shape, np.int32)
        margin = np.full(best.shape, np.inf, scores.dtype)
    none = best == -np.inf
    margin = np.where(none, 0.0, margin).astype(scores.dtype)
    tie = none | (margin <= tol * np.abs(best))
    return np.where(tie, -1, arg).astype(np.int32), margin, best


def balance_np(weights, w_star=None, variant: str = "formula") -> np.ndarray:
    r"""$B(\mathbf w, \mathbf w^*)$ in float64 NumPy, as :func:`jaxreasons.balance` (eq. 6)."""
    w = np.asarray(weights, dtype=np.float64)
    n = w.shape[-1]
    ws = np.full(n, 1.0 / n) if w_star is None else np.asarray(w_star, dtype=np.float64)
    rms = np.sqrt(np.sum((w - ws) ** 2, axis=-1) / n)
    if variant == "formula":
        deviation = rms / np.sqrt(np.sum(ws**2))
    elif variant == "reported":
        deviation = rms
    else:
        raise InputError("variant", "one of formula, reported", repr(variant))
    return (1.0 - deviation) * np.min(w / ws, axis=-1)


def winners_at(
    agent_scores, weights, *, w_star=None, variant: str = "formula", tie_tol=None
) -> np.ndarray:
    r"""Host oracle: the winner at each weight point under the tie rule, in float64.

    ``agent_scores`` $S$ ``(K, n)``, ``weights`` ``(W, n)`` or ``(n,)``; the final scores
    $B(\mathbf w, \mathbf w^*)\,\mathbf w\cdot S_a$ in float64. ``tie_tol`` defaults to the
    tolerance of the *input* score dtype, so that a float32 matrix is judged by the float32 band.
    **Returns:** int32 winners, ``-1`` at ties, shaped like ``weights`` without its last axis.
    """
    S_in = np.asarray(agent_scores)
    S = S_in.astype(np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if S.ndim != 2 or w.shape[-1:] != S.shape[1:]:
        raise InputError(
            "weights",
            f"(W, {S.shape[-1]}) weights for a (K, n) score matrix",
            f"shapes {S.shape} and {w.shape}",
        )
    dtype = S_in.dtype if np.issubdtype(S_in.dtype, np.floating) else np.float64
    b = balance_np(w, w_star, variant)
    scores = b[..., None] * (w @ S.T)
    winner, _, _ = winner_margin_np(scores, check_tie_tol(tie_tol, dtype))
    return winner


def ranked_winner_np(sw, weights, tie_tol) -> np.ndarray:
    """Winners from unbalanced $S_w$ ``(..., K)``: the rule with ``min(w) <= 0`` a tie."""
    winner, _, _ = winner_margin_np(sw, tie_tol)
    if sw.shape[-1] >= 2:
        winner = np.where(np.min(weights, axis=-1) <= 0, -1, winner).astype(np.int32)
    return winner
