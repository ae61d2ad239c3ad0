r"""Weight sweeps: the balanced score of every candidate at many weight points, and who wins.

Axis order in this module: weight points ``W``, candidates ``K``, agents ``n``.

At a weight point $\mathbf w$ the final score of candidate $a$ is

$$S_a(\mathbf w) = B(\mathbf w, \mathbf w^*)\, \sum_i w_i S_{ai},$$

with the agent scores $S_{ai}$ (``(K, n)``, from :func:`jaxreasons.evaluate` or any matrix) fixed:
a sweep never re-runs the reason kernels, it is a ``(W, n) x (n, K)`` product scaled by $B$.

**Ties.** The one tie rule of weight space (:func:`jaxreasons.weights.winner_margin`, documented in
docs/sensitivity.md): the winner is the arg max, except that a point whose best and second-best
scores differ by at most ``tie_tol * |best|`` (relative; default ``64 * eps`` of the score
dtype) is a tie, reported as ``-1``; exact ties and the simplex edges ($B = 0$, every score 0)
are ties too. ``tie_tol=0`` reports exact ties only. The winner is the one decision
(:func:`jaxreasons.weights.winners_at`): ranked by $S_w$, in the dtype the scores were given in
(a float64 NumPy matrix is decided in float64 with x64 off too; the scores, margin and best
stay in JAX's dtype).

**Kernels** (the jit-compiled XLA programs) are in :mod:`jaxreasons.weights._sweep_kernels`.

**Memory.** A single weight array on one device is swept by one jit-compiled call on the whole
array (no padding, no blocks to join: its memory is that of the outputs). Streams of blocks,
several devices, and the vectorised kernel process the points in device blocks of
``block_chunks * chunk_size`` points by one jit-compiled kernel whose input shape is fixed (the
last block is padded), so new weights of the same shape never recompile; ``progress`` is called
after each block (once, for a single array on one device).
:func:`sweep` returns per-point results (``keep_scores=False`` drops the ``(W, K)`` scores);
:func:`sweep_summary` keeps only win counts, so a stream of $10^8$ points (for example
:func:`jaxreasons.dirichlet_blocks`) needs memory for one block only.

**Devices.** With several JAX devices the points of each chunk are sharded across a 1-D mesh
(``jax.sharding.NamedSharding``, axis ``"w"``); the agent scores are replicated. Every point is
computed by the same arithmetic as on one device, so the results are identical.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxreasons import _checks as check
from jaxreasons._checks import w_star as check_w_star
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BalanceVariant
from jaxreasons.weights._sweep_kernels import (
    _array_kernel,
    _array_mode,
    _balance_constants,
    _block_kernel,
    _columnwise,
    _light_of_full,
    _masked,
)
from jaxreasons.weights._ties import check_tie_tol, decide_at, decision_dtype

Progress = Callable[[int, "int | None"], None]


class SweepResult(NamedTuple):
    r"""Per-point results of :func:`sweep`.

    - ``scores``: ``(W, K)`` balanced scores $S_a(\mathbf w)$ (None with ``keep_scores=False``).
    - ``winner``: ``(W,)`` int32, the winning candidate's index, ``-1`` for a tie.
    - ``margin``: ``(W,)`` best minus second-best score (``inf`` when ``K = 1``).
    - ``best``: ``(W,)`` the best score.
    - ``balance``: ``(W,)`` $B(\mathbf w, \mathbf w^*)$, or ``None`` with ``keep_scores=False``.
    """

    scores: Array | None
    winner: Array
    margin: Array
    best: Array
    balance: Array | None


class SweepSummary(NamedTuple):
    """Win counts of :func:`sweep_summary`.

    - ``counts``: ``(K,)`` int64 NumPy, points won by each candidate.
    - ``ties``: points with no winner (``winner == -1``), including the $B = 0$ edges.
    - ``total``: points swept.
    - ``fraction``: ``(K,)`` ``counts / total`` (for uniform samples: Monte Carlo estimates of the
      exact region areas of :func:`jaxreasons.winner_regions`).
    - ``standard_error``: ``(K,)`` binomial standard error ``sqrt(f (1 - f) / total)``.
    """

    counts: np.ndarray
    ties: int
    total: int
    fraction: np.ndarray
    standard_error: np.ndarray


def _scores_on_host(agent_scores, field: str = "agent_scores") -> np.ndarray:
    """The checks of :func:`check_agent_scores` in NumPy; the matrix in its JAX dtype."""
    arr = check.score_array(agent_scores, field)
    dtype = arr.dtype if np.issubdtype(arr.dtype, np.floating) else jnp.result_type(float)
    return arr.astype(jax.dtypes.canonicalize_dtype(dtype), copy=False)


def check_agent_scores(agent_scores, field: str = "agent_scores") -> Array:
    """Check a ``(K, n)`` score matrix (finite, ``K >= 1``, ``n >= 2``); return it as an array."""
    arr = _scores_on_host(agent_scores, field)
    if np.issubdtype(arr.dtype, np.floating):
        return jnp.asarray(agent_scores, dtype=jax.dtypes.canonicalize_dtype(arr.dtype))
    return jnp.asarray(arr, dtype=jnp.result_type(float))


def _options_on_host(
    n: int, dtype, balance_variant, w_star, tie_tol, chunk_size, block_chunks
) -> tuple[np.ndarray, float]:
    """The checks of :func:`_check_options`; ``w_star`` as a float64 NumPy array."""
    check.balance_variant(balance_variant)
    w_star_arr = check_w_star(w_star, n, "w_star")
    tie_tol = check_tie_tol(tie_tol, dtype)
    check.integer(chunk_size, "chunk_size")
    check.integer(block_chunks, "block_chunks")
    return w_star_arr, float(tie_tol)


def _check_options(n: int, dtype, balance_variant, w_star, tie_tol, chunk_size, block_chunks):
    w_star_arr, tol = _options_on_host(
        n, dtype, balance_variant, w_star, tie_tol, chunk_size, block_chunks
    )
    return jnp.asarray(w_star_arr, dtype=dtype), tol


def _mesh(devices) -> Mesh | None:
    devices = list(jax.devices() if devices is None else devices)
    if len(devices) <= 1:
        return None
    return Mesh(np.asarray(devices), ("w",))


class _Blocker:
    """Cuts weight arrays into padded device blocks of a fixed shape ``(m, c, n)``."""

    def __init__(self, n, dtype, chunk_size, block_chunks, mesh, num_points=None):
        d = 1 if mesh is None else mesh.devices.size
        chunk = chunk_size if num_points is None else min(chunk_size, max(num_points, 1))
        chunk = -(-chunk // d) * d
        m = block_chunks if num_points is None else min(block_chunks, -(-num_points // chunk))
        self.n, self.dtype, self.chunk, self.m = n, dtype, chunk, max(m, 1)
        self.size = self.chunk * self.m
        self.mesh = mesh

    def blocks(self, weights):
        """Yield ``(w_block, count)`` for a ``(W, n)`` array-like."""
        total = weights.shape[0]
        on_host = isinstance(weights, np.ndarray)
        for start in range(0, total, self.size):
            part = weights[start : start + self.size]
            count = part.shape[0]
            if on_host:
                block = np.full((self.size, self.n), 1.0 / self.n, dtype=self.dtype)
                block[:count] = part
                w_block = block.reshape(self.m, self.chunk, self.n)
            else:
                w_block = _pad_block(part, size=self.size, shape=(self.m, self.chunk, self.n))
            if self.mesh is not None:
                w_block = jax.device_put(
                    w_block, NamedSharding(self.mesh, PartitionSpec(None, "w", None))
                )
            else:
                w_block = jnp.asarray(w_block, dtype=self.dtype)
            yield w_block, count


@partial(jax.jit, static_argnames=("size", "shape"))
def _pad_block(part, *, size, shape):
    n = shape[-1]
    pad = jnp.full((size - part.shape[0], n), 1.0 / n, part.dtype)
    return jnp.concatenate([part, pad], axis=0).reshape(shape)


def _as_weight_source(weights, n: int):
    """An array ``(W, n)`` -> ``([array], W)``; an iterable of arrays -> ``(iterable, None)``."""
    if isinstance(weights, (jax.Array, np.ndarray, list, tuple)):
        arr = check.real_array(weights, "weights", f"a (W, {n}) array")
        return [arr], arr.shape[0] if arr.ndim == 2 else None
    if isinstance(weights, Iterable):
        return weights, None
    raise InputError(
        "weights", f"a (W, {n}) array or an iterable of such blocks", type(weights).__name__
    )


def _check_block(arr, n: int):
    if arr.ndim != 2 or arr.shape[1] != n:
        raise InputError(
            "weights",
            f"a (W, {n}) array, one column per agent (n = {n})",
            f"shape {tuple(arr.shape)}",
        )


def _run(
    agent_scores,
    weights,
    *,
    balance_variant,
    w_star,
    tie_tol,
    chunk_size,
    block_chunks,
    devices,
    progress,
    mode,
):
    # The checks run in NumPy on the small (K, n) matrix; the kernels take NumPy arguments
    # (or the caller's own array) directly, with no separate conversion dispatches.
    S_host = _scores_on_host(agent_scores)
    S = (
        agent_scores
        if isinstance(agent_scores, jax.Array) and agent_scores.dtype == S_host.dtype
        else S_host
    )
    n = S_host.shape[1]
    w_star_arr, tol = _options_on_host(
        n, S_host.dtype, balance_variant, w_star, tie_tol, chunk_size, block_chunks
    )
    consts = _balance_constants(w_star_arr.astype(S_host.dtype), balance_variant, S_host.dtype)
    # The dtype rule (jaxreasons.weights._ties): scores given in a wider dtype than JAX holds
    # (float64 with x64 off) are decided in that dtype, never cast down first.
    given = decision_dtype(agent_scores)
    redecide = None
    if given != S_host.dtype:
        given_tol = check_tie_tol(tie_tol, given)

        def redecide(out, part):
            return _with_winners(out, decide_at(agent_scores, part, given_tol), mode)

    mesh = _mesh(devices)
    if mesh is not None:
        S = jax.device_put(S, NamedSharding(mesh, PartitionSpec()))
        consts = jax.device_put(consts, NamedSharding(mesh, PartitionSpec()))
    source, total = _as_weight_source(weights, n)
    invalid = []
    if mesh is None and total is not None and _columnwise(S.shape[0], n):
        # One array on one device: a single call on the whole array, no padding, no blocks
        # to join. Its memory is that of the outputs, which the caller keeps anyway.
        arr = source[0]
        _check_block(arr, n)
        if total:
            kernel_mode = _array_mode(mode, total)
            out = _array_kernel(S, arr, consts, tol, variant=balance_variant, mode=kernel_mode)
            if kernel_mode != mode:
                out = _light_of_full(out) + out[-1:]
            if redecide is not None:
                out = redecide(out, arr)
            invalid.append(out[-1])
            yield out[:-1], total
            if progress is not None:
                progress(total, total)
    else:
        blocker = _Blocker(n, S.dtype, chunk_size, block_chunks, mesh, total)
        flat = mesh is None and _columnwise(S.shape[0], n)
        done = 0
        for arr in source:
            arr = check.real_array(arr, "weights", f"(W, {n}) blocks")
            _check_block(arr, n)
            start = 0
            for w_block, count in blocker.blocks(arr):
                out = _block_kernel(
                    S, w_block, count, consts, tol, variant=balance_variant, mode=mode, flat=flat
                )
                if redecide is not None:
                    out = redecide(out, arr[start : start + count])
                start += count
                # Waiting for each block keeps a stream from queueing up ahead of the device
                # (memory) and makes ``progress`` report finished points.
                invalid.append(int(out[-1]))
                yield out[:-1], count
                done += count
                if progress is not None:
                    progress(done, total)
    bad = sum(int(x) for x in invalid)
    if bad:
        raise InputError(
            "weights", f"(W, {n}) rows of {check.SIMPLEX_EXPECTED}", f"{bad} invalid row(s)"
        )


def _with_winners(out: tuple, winner: np.ndarray, mode: str) -> tuple:
    """A kernel's outputs with the winners of the first ``len(winner)`` points replaced (the
    counts recounted in ``"counts"`` mode)."""
    if mode == "counts":
        counts, _, invalid = out
        K = counts.shape[0]
        hits = np.bincount(winner[winner >= 0], minlength=K)
        return jnp.asarray(hits, counts.dtype), int(np.sum(winner < 0)), invalid
    at = 1 if mode == "full" else 0
    kept = out[at]
    full = np.asarray(kept).copy()
    full[: winner.shape[0]] = winner
    return out[:at] + (jnp.asarray(full, kept.dtype),) + out[at + 1 :]


def sweep(
    agent_scores,
    weights,
    *,
    balance_variant: BalanceVariant = "formula",
    w_star=None,
    tie_tol: float | None = None,
    chunk_size: int = 8192,
    block_chunks: int = 32,
    keep_scores: bool = True,
    devices=None,
    progress: Progress | None = None,
) -> SweepResult:
    r"""Balanced scores, winners and margins of ``K`` candidates at ``W`` weight points.

    **Arguments:**

    - ``agent_scores``: $S_{ai}$, ``(K, n)``, finite (dimensionless, usually in [0, 1]).
    - ``weights``: $\mathbf w$, ``(W, n)`` rows on the simplex (:func:`jaxreasons.simplex_grid`),
      or an iterable of such blocks.
    - ``balance_variant``: ``"formula"`` (eq. 6 as printed) or ``"reported"``,
      see :func:`jaxreasons.balance`.
    - ``w_star``: the balanced weights $\mathbf w^*$, ``(n,)``, default uniform.
    - ``tie_tol``: relative tie tolerance on the balanced score (module docstring).
    - ``chunk_size``, ``block_chunks``: points per chunk and chunks per device block, for
      streams, several devices and large ``n`` or ``K`` (a single array on one device with
      small ``n`` and ``K`` is swept in one call; module docstring).
    - ``keep_scores``: with ``False`` the ``(W, K)`` scores and ``(W,)`` balance are not kept.
    - ``devices``: the devices to shard over (default: all of ``jax.devices()``).
    - ``progress``: optional callback ``progress(points_done, total_or_None)`` after each block.

    **Returns:** a :class:`SweepResult`. Raises :class:`InputError` for NaN scores, a weight
    matrix with the wrong number of columns, or rows off the simplex.
    """
    mode = "full" if keep_scores else "light"
    if isinstance(agent_scores, jax.core.Tracer) or isinstance(weights, jax.core.Tracer):
        return _traced_sweep(
            agent_scores, weights, balance_variant, w_star, tie_tol, mode, chunk_size, block_chunks
        )
    parts = list(
        _run(
            agent_scores,
            weights,
            balance_variant=balance_variant,
            w_star=w_star,
            tie_tol=tie_tol,
            chunk_size=chunk_size,
            block_chunks=block_chunks,
            devices=devices,
            progress=progress,
            mode=mode,
        )
    )
    if not parts:
        raise InputError("weights", "at least one weight point", "none")
    if len(parts) > 1:
        fields = [
            jnp.concatenate([p[i][:count] for p, count in parts]) for i in range(len(parts[0][0]))
        ]
    else:
        ((out, count),) = parts
        fields = [f if f.shape[0] == count else f[:count] for f in out]
    if keep_scores:
        scores, winner, margin, best, b = fields
        return SweepResult(scores, winner, margin, best, b)
    winner, margin, best = fields
    return SweepResult(None, winner, margin, best, None)


def _traced_sweep(
    agent_scores, weights, balance_variant, w_star, tie_tol, mode, chunk_size, block_chunks
) -> SweepResult:
    """:func:`sweep` inside a caller's ``jax.jit`` or ``vmap`` (scores or weights traced): the
    shapes and options are checked on the host, the values cannot be, so a row off the simplex,
    or any non-finite score, gives NaN scores, margin, best and B and winner -1."""
    S = jnp.asarray(check.real_array(agent_scores, "agent_scores", "a (K, n) matrix"))
    check.score_shape(S.shape, "agent_scores")
    if not jnp.issubdtype(S.dtype, jnp.floating):
        S = S.astype(jnp.result_type(float))
    K, n = S.shape
    w = jnp.asarray(check.real_array(weights, "weights", f"a (W, {n}) array"))
    _check_block(w, n)
    if w.shape[0] < 1:
        raise InputError("weights", "at least one weight point", "none")
    w = w.astype(S.dtype)
    w_star_arr, tol = _options_on_host(
        n, S.dtype, balance_variant, w_star, tie_tol, chunk_size, block_chunks
    )
    consts = _balance_constants(w_star_arr.astype(S.dtype), balance_variant, S.dtype)
    if _columnwise(K, n):
        kernel_mode = _array_mode(mode, w.shape[0])
        out = _array_kernel(S, w, consts, tol, variant=balance_variant, mode=kernel_mode)[:-1]
        out = _light_of_full(out) if kernel_mode != mode else out
    else:  # the host path's padded blocks, so that the arithmetic is the same
        blocker = _Blocker(n, S.dtype, chunk_size, block_chunks, None, w.shape[0])
        parts = [
            tuple(
                f[:count]
                for f in _block_kernel(
                    S, block, count, consts, tol, variant=balance_variant, mode=mode
                )[:-1]
            )
            for block, count in blocker.blocks(w)
        ]
        out = tuple(jnp.concatenate(fs) for fs in zip(*parts, strict=True))
    out = _masked(out, w, S.dtype, mode, finite=jnp.all(jnp.isfinite(S)))
    if mode == "full":
        scores, winner, margin, best, b = out
        return SweepResult(scores, winner, margin, best, b)
    winner, margin, best = out
    return SweepResult(None, winner, margin, best, None)


def sweep_summary(
    agent_scores,
    weights,
    *,
    balance_variant: BalanceVariant = "formula",
    w_star=None,
    tie_tol: float | None = None,
    chunk_size: int = 8192,
    block_chunks: int = 32,
    devices=None,
    progress: Progress | None = None,
) -> SweepSummary:
    r"""Win counts over a (possibly streamed) set of weight points, in memory for one block.

    The arguments are those of :func:`sweep`; ``weights`` is typically a generator such as
    :func:`jaxreasons.dirichlet_blocks` or :func:`jaxreasons.simplex_grid_blocks`. With uniform
    samples, ``fraction`` estimates each candidate's first-rank acceptability (region area).
    """
    K = check_agent_scores(agent_scores).shape[0]
    counts = np.zeros(K, np.int64)
    ties = total = 0
    for (block_counts, block_ties), count in _run(
        agent_scores,
        weights,
        balance_variant=balance_variant,
        w_star=w_star,
        tie_tol=tie_tol,
        chunk_size=chunk_size,
        block_chunks=block_chunks,
        devices=devices,
        progress=progress,
        mode="counts",
    ):
        counts += np.asarray(block_counts, np.int64)
        ties += int(block_ties)
        total += count
    if total == 0:
        raise InputError("weights", "at least one weight point", "none")
    fraction = counts / total
    return SweepSummary(counts, ties, total, fraction, np.sqrt(fraction * (1 - fraction) / total))
