r"""Weight sweeps: the balanced score of every candidate at many weight points, and who wins.

Axis order in this module: weight points ``W``, candidates ``K``, agents ``n``.

At a weight point $\mathbf w$ the final score of candidate $a$ is

$$S_a(\mathbf w) = B(\mathbf w, \mathbf w^*)\, \sum_i w_i S_{ai},$$

with the agent scores $S_{ai}$ (``(K, n)``, from :func:`jaxreasons.evaluate` or any matrix) fixed:
a sweep never re-runs the reason kernels, it is a ``(W, n) x (n, K)`` product scaled by $B$.

**Ties.** The winner is the arg max, except that a point whose best and second-best scores differ
by at most ``tie_tol * |best|`` (a *relative* tolerance, dimensionless) is a tie, reported as
winner ``-1``. Relative, because round-off in a score is relative to its size, and because $B$
scales every score of a point alike: the tie test is then the same as on the unbalanced $S_w$,
so the small $B$ near the simplex edges does not widen the tie band there. On the edges
themselves ($w_i = 0$ for some $i$) $B = 0$, every score is 0 and the point is a tie for any
``tie_tol >= 0``. The default ``tie_tol`` is ``64 * eps`` of the score dtype (about ``7.6e-6``
in float32, ``1.4e-14`` in float64), i.e. only round-off ties; ``tie_tol=0`` reports exact ties
only.

**Memory.** Weight points are processed in device blocks of ``block_chunks * chunk_size`` points,
each a ``lax.map`` over chunks of ``chunk_size`` points, by one jit-compiled kernel whose input
shape is fixed (the last block is padded), so new weights of the same shape never recompile.
:func:`sweep` returns per-point results (``keep_scores=False`` drops the ``(W, K)`` scores);
:func:`sweep_summary` keeps only win counts, so a stream of $10^8$ points (for example
:func:`jaxreasons.dirichlet_blocks`) needs memory for one block only.

**Devices.** With several JAX devices the points of each chunk are sharded across a 1-D mesh
(``jax.sharding.NamedSharding``, axis ``"w"``); the agent scores are replicated. Every point is
computed by the same arithmetic as on one device, so the results are identical.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._aggregate import BALANCE_VARIANTS, balance
from ._errors import InputError

#: Number of times the block kernel has been traced (a recompile guard for tests).
TRACE_COUNT = 0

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


def check_agent_scores(agent_scores, field: str = "agent_scores") -> Array:
    """Check a ``(K, n)`` score matrix (finite, ``K >= 1``, ``n >= 2``); return it as an array."""
    arr = np.asarray(agent_scores)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 2:
        raise InputError(field, "a (K, n) matrix with K >= 1 candidates and n >= 2 agents",
                         f"shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise InputError(field, "real numbers", f"dtype {arr.dtype}")
    bad = ~np.isfinite(arr.astype(np.float64))
    if bad.any():
        k, i = np.argwhere(bad)[0]
        raise InputError(field, "finite numbers", f"{arr[k, i]} at candidate {k}, agent {i}")
    if np.issubdtype(arr.dtype, np.floating):
        return jnp.asarray(agent_scores, dtype=arr.dtype)
    return jnp.asarray(arr, dtype=jnp.result_type(float))


def _check_options(n: int, dtype, balance_variant, w_star, tie_tol, chunk_size, block_chunks):
    if balance_variant not in BALANCE_VARIANTS:
        raise InputError("balance_variant", f"one of {', '.join(BALANCE_VARIANTS)}",
                         repr(balance_variant))
    if w_star is None:
        w_star_arr = np.full((n,), 1.0 / n)
    else:
        w_star_arr = np.asarray(w_star, dtype=np.float64)
        if w_star_arr.shape != (n,) or not np.all(np.isfinite(w_star_arr)) or np.any(
                w_star_arr <= 0):
            raise InputError("w_star", f"{n} positive finite weights", repr(w_star_arr.tolist()))
    if tie_tol is None:
        tie_tol = 64.0 * float(jnp.finfo(dtype).eps)
    if not (isinstance(tie_tol, (int, float, np.floating)) and math.isfinite(tie_tol)
            and tie_tol >= 0):
        raise InputError("tie_tol", "a finite number >= 0", repr(tie_tol))
    for name, value in (("chunk_size", chunk_size), ("block_chunks", block_chunks)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise InputError(name, "an integer >= 1", repr(value))
    return jnp.asarray(w_star_arr, dtype=dtype), float(tie_tol)


def winner_margin(scores: Array, tie_tol) -> tuple[Array, Array, Array]:
    """``scores (..., K)`` -> ``(winner, margin, best)``, each ``(...)``: the module's tie rule.

    ``winner`` is the arg max (int32) or ``-1`` where best minus second best
    ``<= tie_tol * |best|``;
    ``margin`` is ``inf`` when ``K = 1``.
    """
    K = scores.shape[-1]
    best = jnp.max(scores, axis=-1)
    if K >= 2:
        arg = jnp.argmax(scores, axis=-1)
        others = jnp.where(jnp.arange(K) == arg[..., None], -jnp.inf, scores)
        margin = best - jnp.max(others, axis=-1)
    else:
        arg = jnp.zeros(best.shape, jnp.int32)
        margin = jnp.full(best.shape, jnp.inf, scores.dtype)
    winner = jnp.where(margin <= tie_tol * jnp.abs(best), -1, arg).astype(jnp.int32)
    return winner, margin, best


def _chunk_outputs(S, w, valid, w_star, tie_tol, variant, mode):
    """One chunk: ``w`` (c, n), ``valid`` (c,) -> per-point results or counts."""
    dtype = S.dtype
    K = S.shape[0]
    b = balance(w, w_star, variant)  # (c,)
    # Elementwise products summed over n in a fixed order (not a dot or a reduce): the same
    # arithmetic per point whatever the chunk's size or placement, so sharded and chunked
    # sweeps are bit-identical.
    sw = w[:, 0:1] * S[None, :, 0]  # (c, K)
    for i in range(1, S.shape[1]):
        sw = sw + w[:, i:i + 1] * S[None, :, i]
    scores = b[:, None] * sw
    winner, margin, best = winner_margin(scores, tie_tol)
    slack = 1e-6 if dtype == jnp.float64 else 4e-4
    ok = (jnp.all(jnp.isfinite(w), axis=-1) & jnp.all(w >= -slack, axis=-1)
          & (jnp.abs(jnp.sum(w, axis=-1) - 1) <= slack))
    invalid = jnp.sum(valid & ~ok)
    if mode == "counts":
        hits = jnp.where(valid[:, None], jax.nn.one_hot(winner, K, dtype=jnp.int32), 0)
        ties = jnp.sum(valid & (winner < 0))
        return jnp.sum(hits, axis=0), ties, invalid
    if mode == "full":
        return scores, winner, margin, best, b, invalid
    return winner, margin, best, invalid


@partial(jax.jit, static_argnames=("variant", "mode"))
def _block_kernel(S, w_block, count, w_star, tie_tol, *, variant, mode):
    """A device block ``w_block`` (m, c, n) whose first ``count`` points are real (the rest is
    padding): ``lax.map`` of :func:`_chunk_outputs` over the ``m`` chunks."""
    global TRACE_COUNT
    TRACE_COUNT += 1
    tol = jnp.asarray(tie_tol, S.dtype)
    m, c = w_block.shape[:2]
    valid = jnp.arange(m * c).reshape(m, c) < count
    with jax.named_scope("jaxreasons.sweep"):
        outs = jax.lax.map(
            lambda args: _chunk_outputs(S, args[0], args[1], w_star, tol, variant, mode),
            (w_block.astype(S.dtype), valid),
        )
    if mode == "counts":
        counts, ties, invalid = outs
        return jnp.sum(counts, axis=0), jnp.sum(ties), jnp.sum(invalid)
    *fields, invalid = outs
    return tuple(f.reshape((-1,) + f.shape[2:]) for f in fields) + (jnp.sum(invalid),)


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
            part = weights[start:start + self.size]
            count = part.shape[0]
            if on_host:
                block = np.full((self.size, self.n), 1.0 / self.n, dtype=self.dtype)
                block[:count] = part
                w_block = block.reshape(self.m, self.chunk, self.n)
            else:
                w_block = _pad_block(part, size=self.size, shape=(self.m, self.chunk, self.n))
            if self.mesh is not None:
                w_block = jax.device_put(
                    w_block, NamedSharding(self.mesh, PartitionSpec(None, "w", None)))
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
        arr = weights if isinstance(weights, (jax.Array, np.ndarray)) else np.asarray(weights)
        return [arr], arr.shape[0] if arr.ndim == 2 else None
    if isinstance(weights, Iterable):
        return weights, None
    raise InputError("weights", f"a (W, {n}) array or an iterable of such blocks",
                     type(weights).__name__)


def _check_block(arr, n: int):
    if arr.ndim != 2 or arr.shape[1] != n:
        raise InputError("weights", f"a (W, {n}) array, one column per agent (n = {n})",
                         f"shape {tuple(arr.shape)}")


def _run(agent_scores, weights, *, balance_variant, w_star, tie_tol, chunk_size, block_chunks,
         devices, progress, mode):
    S = check_agent_scores(agent_scores)
    n = S.shape[1]
    w_star_arr, tol = _check_options(n, S.dtype, balance_variant, w_star, tie_tol, chunk_size,
                                     block_chunks)
    mesh = _mesh(devices)
    if mesh is not None:
        S = jax.device_put(S, NamedSharding(mesh, PartitionSpec()))
        w_star_arr = jax.device_put(w_star_arr, NamedSharding(mesh, PartitionSpec()))
    source, total = _as_weight_source(weights, n)
    blocker = _Blocker(n, S.dtype, chunk_size, block_chunks, mesh, total)
    done = 0
    invalid = 0
    for arr in source:
        arr = arr if hasattr(arr, "shape") else np.asarray(arr)
        _check_block(arr, n)
        for w_block, count in blocker.blocks(arr):
            out = _block_kernel(S, w_block, count, w_star_arr, tol, variant=balance_variant,
                                mode=mode)
            invalid += int(out[-1])
            yield out[:-1], count
            done += count
            if progress is not None:
                progress(done, total)
    bad = int(invalid)
    if bad:
        raise InputError("weights", "finite rows on the simplex (w_i >= 0, sum 1)",
                         f"{bad} invalid row(s)")


def sweep(agent_scores, weights, *, balance_variant: str = "formula", w_star=None,
          tie_tol: float | None = None, chunk_size: int = 8192, block_chunks: int = 32,
          keep_scores: bool = True, devices=None, progress: Progress | None = None) -> SweepResult:
    r"""Balanced scores, winners and margins of ``K`` candidates at ``W`` weight points.

    **Arguments:**

    - ``agent_scores``: $S_{ai}$, ``(K, n)``, finite (dimensionless, usually in [0, 1]).
    - ``weights``: $\mathbf w$, ``(W, n)`` rows on the simplex (:func:`jaxreasons.simplex_grid`),
      or an iterable of such blocks.
    - ``balance_variant``: ``"formula"`` (eq. 6 as printed) or ``"reported"``,
      see :func:`jaxreasons._aggregate.balance`.
    - ``w_star``: the balanced weights $\mathbf w^*$, ``(n,)``, default uniform.
    - ``tie_tol``: relative tie tolerance on the balanced score (module docstring).
    - ``chunk_size``, ``block_chunks``: points per ``lax.map`` step and steps per device block.
    - ``keep_scores``: with ``False`` the ``(W, K)`` scores and ``(W,)`` balance are not kept.
    - ``devices``: the devices to shard over (default: all of ``jax.devices()``).
    - ``progress``: optional callback ``progress(points_done, total_or_None)`` after each block.

    **Returns:** a :class:`SweepResult`. Raises :class:`InputError` for NaN scores, a weight
    matrix with the wrong number of columns, or rows off the simplex.
    """
    mode = "full" if keep_scores else "light"
    parts = list(_run(agent_scores, weights, balance_variant=balance_variant, w_star=w_star,
                      tie_tol=tie_tol, chunk_size=chunk_size, block_chunks=block_chunks,
                      devices=devices, progress=progress, mode=mode))
    if not parts:
        raise InputError("weights", "at least one weight point", "none")
    fields = [jnp.concatenate([p[i][:count] for p, count in parts]) if len(parts) > 1
              else parts[0][0][i][:parts[0][1]] for i in range(len(parts[0][0]))]
    if keep_scores:
        scores, winner, margin, best, b = fields
        return SweepResult(scores, winner, margin, best, b)
    winner, margin, best = fields
    return SweepResult(None, winner, margin, best, None)


def sweep_summary(agent_scores, weights, *, balance_variant: str = "formula", w_star=None,
                  tie_tol: float | None = None, chunk_size: int = 8192, block_chunks: int = 32,
                  devices=None, progress: Progress | None = None) -> SweepSummary:
    r"""Win counts over a (possibly streamed) set of weight points, in memory for one block.

    The arguments are those of :func:`sweep`; ``weights`` is typically a generator such as
    :func:`jaxreasons.dirichlet_blocks` or :func:`jaxreasons.simplex_grid_blocks`. With uniform
    samples, ``fraction`` estimates each candidate's first-rank acceptability (region area).
    """
    K = check_agent_scores(agent_scores).shape[0]
    counts = np.zeros(K, np.int64)
    ties = total = 0
    for (block_counts, block_ties), count in _run(
            agent_scores, weights, balance_variant=balance_variant, w_star=w_star,
            tie_tol=tie_tol, chunk_size=chunk_size, block_chunks=block_chunks, devices=devices,
            progress=progress, mode="counts"):
        counts += np.asarray(block_counts, np.int64)
        ties += int(block_ties)
        total += count
    if total == 0:
        raise InputError("weights", "at least one weight point", "none")
    fraction = counts / total
    return SweepSummary(counts, ties, total, fraction, np.sqrt(fraction * (1 - fraction) / total))
