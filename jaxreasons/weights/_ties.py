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
NumPy twin.

**The one decision.** Every public function that names a winner at a weight point decides it by
:func:`decide` (JAX) or its NumPy twin :func:`decide_np`: the rule above applied to the
*unbalanced* scores $S_w(T_a) = \sum_i w_i S_{ai}$, summed by multiply-adds in agent order,
with a point where ``min(w) <= 0`` a tie ($B = 0$ there) when ``K >= 2``. $B > 0$ scales every
candidate alike in the open simplex, so ranking by $S_w$ is the rule on the balanced scores,
without a rounding of $B$ that could move a point across the band's edge.

**The dtype rule.** A matrix is decided in the dtype it was *given* in
(:func:`decision_dtype`): a float32 array (NumPy or JAX) in float32 with float32's band, a
float64 array in float64 with float64's band, never cast down first (with x64 off as well:
then the decision runs under a local ``jax.enable_x64``), anything else (lists, integers) in
float64. The weights are cast to that dtype. Host callers decide through :func:`decide_at`,
the jitted :func:`decide`, so a host function and a jitted sweep run the same XLA arithmetic
(XLA:CPU fuses multiply-adds, so a NumPy sum can differ from it in the last bit: only
:func:`decide_np`, the documented reference, is written in NumPy).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons import _checks as check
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
    if check.balance_variant(variant, "variant") == "formula":
        deviation = rms / np.sqrt(np.sum(ws**2))
    else:
        deviation = rms
    return (1.0 - deviation) * np.min(w / ws, axis=-1)


def decision_dtype(agent_scores) -> np.dtype:
    """The dtype in which winners of ``agent_scores`` are decided (module docstring): the
    float dtype the matrix was given in; float64 for anything else (lists, integers)."""
    dtype = getattr(agent_scores, "dtype", None)
    if dtype is None:
        try:
            dtype = np.asarray(agent_scores).dtype
        except (TypeError, ValueError):  # ragged or odd input: the score check refuses it
            return np.dtype(np.float64)
    dtype = np.dtype(dtype)
    if dtype in (np.dtype(np.float32), np.dtype(np.float64)):
        return dtype
    return np.dtype(np.float64)


def _expand(x, ndim: int):
    return x.reshape((1,) * (ndim - x.ndim) + x.shape)


def weighted(S, w):
    r"""$S_w$ ``(..., K)`` of scores ``S (..., K, n)`` at weights ``w (..., n)`` (JAX), summed
    by multiply-adds in agent order (no dot: the same arithmetic for every shape)."""
    n = S.shape[-1]
    out = None
    for i in range(n):
        a, b = w[..., i : i + 1], S[..., i]
        nd = max(a.ndim, b.ndim)
        term = _expand(a, nd) * _expand(b, nd)
        out = term if out is None else out + term
    return out


def weighted_np(S, w) -> np.ndarray:
    """NumPy twin of :func:`weighted`."""
    n = S.shape[-1]
    out = w[..., 0:1] * S[..., 0]
    for i in range(1, n):
        out = out + w[..., i : i + 1] * S[..., i]
    return out


def decide(S, w, tie_tol=None, candidates=None) -> Array:
    """The winner at weights ``w (..., n)`` for scores ``S (K, n)`` or ``(..., K, n)`` (JAX,
    in ``S.dtype``): :func:`winner_margin` of :func:`weighted`, a tie where ``min(w) <= 0``
    (``K >= 2``). int32, ``-1`` at a tie. ``tie_tol`` may be traced; ``candidates`` an
    optional ``(K,)`` bool mask of the real rows (padding left out; the edge rule then
    applies only with two or more)."""
    S = jnp.asarray(S)
    w = jnp.asarray(w).astype(S.dtype)
    tol = tie_tolerance(S.dtype) if tie_tol is None else jnp.asarray(tie_tol, S.dtype)
    sw = weighted(S, w)
    if candidates is not None:
        sw = jnp.where(_expand(candidates, sw.ndim), sw, -jnp.inf)
    winner, _, _ = winner_margin(sw, tol)
    if S.shape[-2] >= 2:
        edge = _expand(jnp.min(w, axis=-1) <= 0, winner.ndim)
        if candidates is not None:
            edge = edge & (jnp.sum(candidates) >= 2)
        winner = jnp.where(edge, jnp.int32(-1), winner)
    return winner


def decide_np(S, w, tie_tol=None) -> np.ndarray:
    """NumPy twin of :func:`decide` (in ``S``'s float dtype; int32 winners)."""
    S = np.asarray(S)
    if not np.issubdtype(S.dtype, np.floating):
        S = S.astype(np.float64)
    w = np.asarray(w).astype(S.dtype)
    tol = check_tie_tol(tie_tol, S.dtype)
    winner, _, _ = winner_margin_np(weighted_np(S, w), S.dtype.type(tol))
    if S.shape[-2] >= 2:
        winner = np.where(np.min(w, axis=-1) <= 0, -1, winner).astype(np.int32)
    return winner


_decide_jit = jax.jit(decide)


def _bucket(count: int) -> int:
    """Rows a host decision is padded to (powers of two from 8: few compiled shapes)."""
    return max(8, 1 << max(count - 1, 0).bit_length())


def decide_at(agent_scores, weights, tie_tol=None) -> np.ndarray:
    """The one host entry of the decision: winners ``(W,)`` int32 of ``agent_scores (K, n)`` at
    ``weights (W, n)`` or ``(n,)`` (then a 0-d array), by the jitted :func:`decide` in
    :func:`decision_dtype` (module docstring). ``tie_tol`` defaults to that dtype's band."""
    dtype = decision_dtype(agent_scores)
    tol = check_tie_tol(tie_tol, dtype)
    S = np.asarray(agent_scores).astype(dtype)
    w = np.asarray(weights).astype(dtype)
    single = w.ndim == 1
    w = np.atleast_2d(w)
    count, n = w.shape
    if count == 0:
        return np.zeros(0, np.int32)
    size = _bucket(count)
    if size != count:
        w = np.concatenate([w, np.full((size - count, n), 1.0 / n, dtype)])
    with x64_for(dtype):
        winner = np.asarray(_decide_jit(S, w, np.asarray(tol, dtype)))[:count]
    return winner[0] if single else winner


def jax_holds(dtype) -> bool:
    """Whether JAX keeps arrays of ``dtype`` as they are (float64 only with x64 on)."""
    return jax.dtypes.canonicalize_dtype(np.dtype(dtype)) == np.dtype(dtype)


def x64_for(dtype):
    """A context in which JAX computes in ``dtype``: ``jax.enable_x64`` for float64 with x64
    off, else nothing."""
    import contextlib

    if jax_holds(dtype):
        return contextlib.nullcontext()
    return jax.enable_x64(True)


def winners_at(
    agent_scores, weights, *, w_star=None, variant: str = "formula", tie_tol=None
) -> np.ndarray:
    r"""Host form of the one decision: the winner at each weight point.

    ``agent_scores`` $S$ ``(K, n)``, ``weights`` ``(W, n)`` or ``(n,)``, decided by
    :func:`decide_at` in the dtype the scores were given in (module docstring; $B$ scales every
    candidate alike, so ``w_star`` and ``variant`` are checked but never change the answer).
    **Returns:** int32 winners, ``-1`` at ties, shaped like ``weights`` without its last axis.
    """
    S = np.asarray(agent_scores)
    w = np.asarray(weights)
    if S.ndim != 2 or w.shape[-1:] != S.shape[1:] or w.ndim not in (1, 2):
        raise InputError(
            "weights",
            f"(W, {S.shape[-1]}) weights for a (K, n) score matrix",
            f"shapes {S.shape} and {w.shape}",
        )
    check.simplex_array(weights, "weights", S.shape[1])
    balance_np(np.full(S.shape[1], 1.0 / S.shape[1]), w_star, variant)  # checks the options
    return decide_at(agent_scores, weights, tie_tol)
