r"""SMAA acceptability indices from weight samples (jit-compiled JAX).

Axis order: samples ``N``, candidates ``K``, agents ``n``.

Each sample is ranked by $S_w$ (the balance $B > 0$ does not change ranks in the open simplex)
under the one tie rule (docs/sensitivity.md): a sample whose best and second-best $S_w$ differ
by at most ``tie_tol * |best|``, or that lies on the simplex boundary ($B = 0$), has no
winner; it is counted in ``ties`` and not ranked.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.weights._ties import check_tie_tol, decide, decision_dtype, weighted, x64_for


class Acceptability(NamedTuple):
    r"""SMAA indices estimated from weight samples (:func:`rank_acceptability`).

    - ``rank``: ``(K, K)`` $b_a^r$, the fraction of samples where candidate ``a`` has rank ``r``
      (0 = best); each row and each column sums to ``1 - ties``.
    - ``pairwise``: ``(K, K)`` $p_{ab}$, the fraction where $S_w(T_a) > S_w(T_b)$.
    - ``central_weights``: ``(K, n)`` mean weight over the samples where ``a`` ranks first (NaN if
      it never does): the Monte Carlo central weight vector.
    - ``standard_error``: ``(K, K)`` binomial standard error of ``rank``.
    - ``num_samples``: number of samples.
    - ``ties``: the fraction of samples with no winner under the tie rule (not ranked).
    """

    rank: np.ndarray
    pairwise: np.ndarray
    central_weights: np.ndarray
    standard_error: np.ndarray
    num_samples: int
    ties: float = 0.0


@jax.jit
def _acceptability_chunks(S, samples, valid, tie_tol):
    k = S.shape[0]

    def one(args):
        w, v = args
        sw = weighted(S, w)  # (c, K), the sums of the one decision
        winner = decide(S, w, tie_tol)
        ranked = v & (winner >= 0)
        order = jnp.argsort(-sw, axis=1, stable=True)  # order[:, r] = candidate at rank r
        rf = ranked.astype(S.dtype)
        rank_counts = jnp.einsum("c,crk->kr", rf, jax.nn.one_hot(order, k, dtype=S.dtype))
        vf = v.astype(S.dtype)
        pair = jnp.einsum("c,cab->ab", vf, (sw[:, :, None] > sw[:, None, :]).astype(S.dtype))
        first = jax.nn.one_hot(order[:, 0], k, dtype=S.dtype) * rf[:, None]
        return rank_counts, pair, first.T @ w, jnp.sum(v & ~ranked)

    rank, pair, wsum, ties = jax.lax.map(one, (samples, valid))
    return rank.sum(0), pair.sum(0), wsum.sum(0), ties.sum()


def rank_acceptability(
    agent_scores, samples, *, chunk_size: int = 16384, tie_tol: float | None = None
) -> Acceptability:
    r"""Monte Carlo SMAA: rank acceptability, pairwise winning indices and central weights.

    **Arguments:**

    - ``agent_scores``: $S$, ``(K, n)``; the dtype it is given in is the dtype of the
      computation (float64 with x64 off too: the dtype rule of docs/sensitivity.md).
    - ``samples``: ``(N, n)`` weights on the simplex, e.g. :func:`jaxreasons.dirichlet_samples`
      (uniform: the SMAA default of no preference information).
    - ``chunk_size``: samples per ``lax.map`` step (bounded memory).
    - ``tie_tol``: relative tie tolerance (default ``64 * eps`` of the dtype; module docstring).

    With uniform samples ``rank[:, 0]`` estimates :attr:`Region.area` and ``central_weights``
    :attr:`Region.centroid`.
    """
    # The dtype rule (docs/sensitivity.md): float64 scores are ranked in float64, with x64
    # off too (the outputs are NumPy float64 either way).
    with x64_for(decision_dtype(agent_scores)):
        return _rank_acceptability(agent_scores, samples, chunk_size, tie_tol)


def _rank_acceptability(agent_scores, samples, chunk_size, tie_tol) -> Acceptability:
    from jaxreasons.weights._sweep import check_agent_scores

    S = check_agent_scores(agent_scores)
    k, n = S.shape
    tol = check_tie_tol(tie_tol, S.dtype)
    samples = check.simplex_array(samples, "samples", n, ndim=(2,))
    w = jnp.asarray(samples, dtype=S.dtype)
    if w.shape[0] < 1:
        raise InputError("samples", f"a (N, {n}) array of weights", f"shape {tuple(w.shape)}")
    chunk_size = check.integer(chunk_size, "chunk_size")
    num = w.shape[0]
    chunk = min(chunk_size, num)
    m = -(-num // chunk)
    pad = m * chunk - num
    valid = jnp.arange(m * chunk) < num
    w_pad = jnp.concatenate([w, jnp.full((pad, n), 1.0 / n, S.dtype)]) if pad else w
    rank, pair, wsum, ties = _acceptability_chunks(
        S, w_pad.reshape(m, chunk, n), valid.reshape(m, chunk), jnp.asarray(tol, S.dtype)
    )
    rank = np.asarray(rank, np.float64) / num
    pair = np.asarray(pair, np.float64) / num
    firsts = rank[:, 0] * num
    with np.errstate(invalid="ignore", divide="ignore"):
        central = np.where(
            firsts[:, None] > 0, np.asarray(wsum, np.float64) / firsts[:, None], np.nan
        )
    return Acceptability(
        rank, pair, central, np.sqrt(rank * (1 - rank) / num), int(num), float(int(ties) / num)
    )
