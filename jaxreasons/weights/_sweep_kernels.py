r"""The jit-compiled kernels of :func:`jaxreasons.sweep` (axis order: points ``W``,
candidates ``K``, agents ``n``).

**Kernels.** For up to ``COLUMN_MAX_AGENTS`` (16) agents and ``COLUMN_MAX_CANDIDATES`` (32)
candidates (decided in Python from the static shapes) the kernel is written column-wise: every
quantity is a ``(W,)`` column built by unrolled elementwise operations,
$S_w[:, k] = \sum_i w[:, i]\, S_{ki}$ as multiply-adds in agent order, $B$ from unrolled sums
and reciprocals of $w^*_i$ computed once on the host, the winner by a running comparison over
$k$ (an exact tie has margin 0, so it is ``-1``). On XLA:CPU this
avoids reductions over the tiny trailing ``n`` and ``K`` axes, which are many times slower than
the same arithmetic on columns. Larger ``n`` or ``K`` use the vectorised form (a ``lax.map``
over chunks of ``(chunk_size, K)`` products). $B$ from the column-wise kernel equals
:func:`jaxreasons.balance` to round-off (a few ulp).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks as check
from jaxreasons.engine._aggregate import balance
from jaxreasons.weights._ties import decide, winner_margin

#: Largest ``n`` (agents) and ``K`` (candidates) for the column-wise kernel; beyond them the
#: vectorised kernel (reductions over the trailing axes) is used.
COLUMN_MAX_AGENTS = 16
COLUMN_MAX_CANDIDATES = 32

#: An odd number of weight points is split into the even part and the last point: measured
#: on XLA:CPU (2 cores), the fused loops over an odd length ran 1.7-2.5x slower than over an
#: even one (W = 100,001 and 999,999 against 100,000 and 10^6), while an even length needs no
#: split (each split adds kernels and a join, about 20 us at the paper's 1,326 points). The
#: points are independent and the arithmetic per point is the same in both parts, so the
#: split changes no result.
_ALIGN = 2


#: Up to this many points a ``keep_scores=False`` sweep of the single-array kernel runs as a
#: full one and drops the scores and B afterwards. Without the scores as outputs, XLA:CPU
#: recomputes them inside each of the winner, margin and best loops, which makes each loop
#: heavy enough to be split across threads, and on 2 cores that hand-off costs more than the
#: loop: 163-180 us against 57-60 us at the paper's 1,326 points, 187-210 against 101-103 us
#: at 5,152; about even at 16,384, and from 32,768 points the threads pay off.
_LIGHT_AS_FULL_MAX = 16384


def _array_mode(mode: str, num_points: int) -> str:
    """The kernel mode that computes ``mode``'s outputs fastest for ``num_points`` points
    (static): ``"light"`` runs as ``"full"`` up to ``_LIGHT_AS_FULL_MAX`` points."""
    return "full" if mode == "light" and num_points <= _LIGHT_AS_FULL_MAX else mode


def _light_of_full(out: tuple) -> tuple:
    """``(winner, margin, best)`` of a ``"full"`` kernel's outputs (scores and B dropped)."""
    return out[1:4]


def _masked(out: tuple, w, dtype, mode: str, finite=None) -> tuple:
    """The outputs of a sweep kernel with the rows that could not be checked on the host
    (traced weights) masked: off the simplex (or ``finite`` False) gives NaN scores, margin,
    best and B and winner ``-1``."""
    ok = _rows_ok([w[:, i] for i in range(w.shape[1])], dtype)
    if finite is not None:
        ok = ok & finite
    nan = jnp.asarray(jnp.nan, dtype)
    if mode == "full":
        scores, winner, margin, best, b = out
        scores = jnp.where(ok[:, None], scores, nan)
        b = jnp.where(ok, b, nan)
    else:
        winner, margin, best = out
    winner = jnp.where(ok, winner, jnp.int32(-1))
    margin, best = jnp.where(ok, margin, nan), jnp.where(ok, best, nan)
    return (scores, winner, margin, best, b) if mode == "full" else (winner, margin, best)


def _columnwise(K: int, n: int) -> bool:
    """Static choice of the kernel form for ``K`` candidates and ``n`` agents."""
    return n <= COLUMN_MAX_AGENTS and K <= COLUMN_MAX_CANDIDATES


def _balance_constants(w_star, variant, dtype) -> np.ndarray:
    r"""``(2n + 1,)`` NumPy constants of :func:`_balance_columns`:
    $\mathbf w^*$, $1 / w^*_i$ and $1 / (n \lVert\mathbf w^*\rVert^2)$ (``"formula"``) or
    $1 / n$ (``"reported"``), computed once on the host in float64 and rounded to ``dtype``."""
    ws = np.asarray(w_star).astype(dtype)
    n = ws.shape[0]
    ws64 = ws.astype(np.float64)
    scale = 1.0 / (n * np.sum(ws64**2)) if variant == "formula" else 1.0 / n
    return np.concatenate([ws64, 1.0 / ws64, [scale]]).astype(dtype)


def _balance_columns(w_cols, consts):
    r"""$B$ (eq. 6, as :func:`jaxreasons.balance`) from the ``n`` weight columns.

    ``consts`` is :func:`_balance_constants` (the variant is folded into it). Written with
    multiplications by host-computed reciprocals instead of divisions, as
    $B = \big(1 - \sqrt{\textstyle\sum_i (w_i - w^*_i)^2 \cdot s}\big)\,
    \min_i w_i \cdot (1 / w^*_i)$: with divisions by these broadcast scalars, XLA:CPU
    compiled the sharded program differently from the one-device one and the last bit of $B$
    moved at a fifth of the points (a division by a broadcast scalar may be rewritten as a
    multiplication by its reciprocal); with no division in the kernel every point gets the
    same arithmetic in every program. Sums over agents are in
    agent order. Equal to :func:`jaxreasons.balance` up to round-off.
    """
    n = len(w_cols)
    w_star, inv_star, scale = consts[:n], consts[n : 2 * n], consts[2 * n]
    dev2 = (w_cols[0] - w_star[0]) ** 2
    for i in range(1, n):
        dev2 = dev2 + (w_cols[i] - w_star[i]) ** 2
    deviation = jnp.sqrt(dev2 * scale)
    ratio = w_cols[0] * inv_star[0]
    for i in range(1, n):
        ratio = jnp.minimum(ratio, w_cols[i] * inv_star[i])
    return (1.0 - deviation) * ratio


def _winner_margin_columns(cols, tol):
    """:func:`winner_margin` on ``K`` score columns by a running comparison over ``k``.

    Strictly greater replaces the best; the second best is the largest of the others, as in
    :func:`jaxreasons.weights._ties.winner_margin`, so an exact tie has margin 0 and is ``-1``.
    The scores are finite here (the inputs are checked), so no NaN handling is needed.
    """
    best = cols[0]
    arg = jnp.zeros(best.shape, jnp.int32)
    if len(cols) == 1:
        margin = jnp.full(best.shape, jnp.inf, best.dtype)
    else:
        second = jnp.full(best.shape, -jnp.inf, best.dtype)
        for k in range(1, len(cols)):
            c = cols[k]
            better = c > best
            second = jnp.where(better, best, jnp.maximum(second, c))
            arg = jnp.where(better, jnp.int32(k), arg)
            best = jnp.where(better, c, best)
        margin = best - second
    winner = jnp.where(margin <= tol * jnp.abs(best), jnp.int32(-1), arg)
    return winner, margin, best


def _rows_ok(w_cols, dtype):
    """``(c,)`` bool: the one simplex rule (:func:`jaxreasons._checks.on_simplex`: finite,
    ``w_i >= 0``, the sum within :data:`~jaxreasons._checks.SIMPLEX_TOLERANCE` of 1) on the
    rows given by their ``n`` weight columns, in the compute dtype."""
    tol = check.SIMPLEX_TOLERANCE
    ok = jnp.isfinite(w_cols[0]) & (w_cols[0] >= 0)
    total = w_cols[0]
    for i in range(1, len(w_cols)):
        ok = ok & jnp.isfinite(w_cols[i]) & (w_cols[i] >= 0)
        total = total + w_cols[i]
    return ok & (jnp.abs(total - 1) <= tol)


def _columns_outputs(S, w, valid, consts, tie_tol, variant, mode):
    """:func:`_chunk_outputs` for small ``n`` and ``K``, written on columns.

    Every quantity is a ``(c,)`` column built by unrolled elementwise operations
    (``S_w[:, k] = sum_i w[:, i] * S[k, i]`` in agent order, $B$ from unrolled sums, the
    winner by a running comparison over ``k``): the same arithmetic per point for any chunk
    length, layout or device, and no reduction over the tiny trailing axes.
    ``valid`` is ``None`` when every point is real; ``consts`` is :func:`_balance_constants`.
    """
    dtype = S.dtype
    K, n = S.shape
    w_cols = [w[:, i] for i in range(n)]
    b = _balance_columns(w_cols, consts)
    sw_cols = []
    for k in range(K):
        sw = w_cols[0] * S[k, 0]
        for i in range(1, n):
            sw = sw + w_cols[i] * S[k, i]
        sw_cols.append(sw)
    cols = [b * sw for sw in sw_cols]
    if mode == "full":
        # The scores and B are outputs anyway: materialise them once, so that XLA does not
        # recompute them inside each of the winner / margin / best loops.
        scores, b = jax.lax.optimization_barrier((jnp.stack(cols, axis=1), b))
        cols = [scores[:, k] for k in range(K)]
    # The one decision (jaxreasons.weights._ties.decide): the winner from S_w, a tie where
    # some w_i <= 0; margin and best are those of the balanced scores.
    winner, _, _ = _winner_margin_columns(sw_cols, tie_tol)
    if K >= 2:
        smallest = w_cols[0]
        for i in range(1, n):
            smallest = jnp.minimum(smallest, w_cols[i])
        winner = jnp.where(smallest <= 0, jnp.int32(-1), winner)
    _, margin, best = _winner_margin_columns(cols, tie_tol)
    ok = _rows_ok(w_cols, dtype)
    bad = ~ok if valid is None else valid & ~ok
    if mode == "counts":
        # One variadic reduction: the K win counts, the ties and the invalid rows in a single
        # pass (K + 2 separate sums would each recompute the scores).
        hits = [winner == k for k in range(K)] + [winner < 0]
        if valid is not None:
            hits = [valid & h for h in hits]
        sums = jax.lax.reduce(
            tuple(h.astype(jnp.int32) for h in hits + [bad]),
            (jnp.int32(0),) * (K + 2),
            lambda xs, ys: tuple(x + y for x, y in zip(xs, ys, strict=True)),
            (0,),
        )
        return jnp.stack(sums[:K]), sums[K], sums[K + 1]
    invalid = jnp.sum(bad, dtype=jnp.int32)
    if mode == "full":
        return scores, winner, margin, best, b, invalid
    return winner, margin, best, invalid


def _chunk_outputs(S, w, valid, consts, tie_tol, variant, mode):
    r"""One chunk: ``w`` (c, n), ``valid`` (c,) -> per-point results or counts.

    ``consts`` is :func:`_balance_constants` (its first ``n`` entries are $\mathbf w^*$)."""
    dtype = S.dtype
    K = S.shape[0]
    if _columnwise(K, S.shape[1]):
        return _columns_outputs(S, w, valid, consts, tie_tol, variant, mode)
    b = balance(w, consts[None, : S.shape[1]], variant)  # (c,); w* as (1, n): no rank promotion
    # Elementwise products summed over n in a fixed order (not a dot or a reduce): the same
    # arithmetic per point whatever the chunk's size or placement, so sharded and chunked
    # sweeps are bit-identical.
    sw = w[:, 0:1] * S[None, :, 0]  # (c, K)
    for i in range(1, S.shape[1]):
        sw = sw + w[:, i : i + 1] * S[None, :, i]
    scores = b[:, None] * sw
    _, margin, best = winner_margin(scores, tie_tol)
    winner = decide(S, w, tie_tol)  # the one decision, from S_w (the same sums as above)
    ok = _rows_ok([w[:, i] for i in range(w.shape[1])], dtype)
    invalid = jnp.sum(valid & ~ok)
    if mode == "counts":
        hits = jnp.where(valid[:, None], jax.nn.one_hot(winner, K, dtype=jnp.int32), 0)
        ties = jnp.sum(valid & (winner < 0))
        return jnp.sum(hits, axis=0), ties, invalid
    if mode == "full":
        return scores, winner, margin, best, b, invalid
    return winner, margin, best, invalid


@partial(jax.jit, static_argnames=("variant", "mode"))
def _array_kernel(S, w, consts, tie_tol, *, variant, mode):
    """All of a ``(W, n)`` weight array on one device, no padding (small ``n`` and ``K``).

    An odd number of points is split into a leading part whose length is a multiple of
    ``_ALIGN`` and the remaining tail, each run through :func:`_columns_outputs`, and the
    outputs joined.
    """
    tol = jnp.asarray(tie_tol, S.dtype)
    w = w.astype(S.dtype)
    W = w.shape[0]
    head = W - W % _ALIGN
    with jax.named_scope("jaxreasons.sweep"):
        parts = [
            _columns_outputs(S, w[a:b], None, consts, tol, variant, mode)
            for a, b in ((0, head), (head, W))
            if b > a
        ]
    if len(parts) == 1:
        return parts[0]
    (*x, inv_x), (*y, inv_y) = parts
    if mode == "counts":
        return x[0] + y[0], x[1] + y[1], inv_x + inv_y
    # The barrier keeps the join a plain copy: fused into it, the arithmetic would run in a
    # loop of the odd length W again.
    x, y = jax.lax.optimization_barrier((x, y))
    return tuple(jnp.concatenate([a, b]) for a, b in zip(x, y, strict=True)) + (inv_x + inv_y,)


@partial(jax.jit, static_argnames=("variant", "mode", "flat"))
def _block_kernel(S, w_block, count, consts, tie_tol, *, variant, mode, flat=False):
    """A device block ``w_block`` (m, c, n) whose first ``count`` points are real (the rest is
    padding): ``lax.map`` of :func:`_chunk_outputs` over the ``m`` chunks, or with ``flat``
    (one device, small ``n`` and ``K``) :func:`_columns_outputs` on all ``m * c`` points."""
    tol = jnp.asarray(tie_tol, S.dtype)
    m, c, n = w_block.shape
    if flat:
        # One device, small n and K: the column-wise kernel needs no chunking (it keeps no
        # (c, K) intermediates), so the block is one flat array of m * c points.
        valid = jnp.arange(m * c) < count
        with jax.named_scope("jaxreasons.sweep"):
            return _columns_outputs(
                S, w_block.reshape(m * c, n).astype(S.dtype), valid, consts, tol, variant, mode
            )
    valid = jnp.arange(m * c).reshape(m, c) < count
    with jax.named_scope("jaxreasons.sweep"):
        outs = jax.lax.map(
            lambda args: _chunk_outputs(S, args[0], args[1], consts, tol, variant, mode),
            (w_block.astype(S.dtype), valid),
        )
    if mode == "counts":
        counts, ties, invalid = outs
        return jnp.sum(counts, axis=0), jnp.sum(ties), jnp.sum(invalid)
    *fields, invalid = outs
    return tuple(f.reshape((-1,) + f.shape[2:]) for f in fields) + (jnp.sum(invalid),)
