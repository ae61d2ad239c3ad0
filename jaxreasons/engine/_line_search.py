r"""Nearest-segment search on a polyline, exact and sub-linear in the vertices.

The exhaustive search evaluates every segment for every point. The windowed search looks at
``2 w + 1`` consecutive segments around a guess per point (the previous step's answer, or a
coarse chord search at the first step) and proves its answer: a segment outside the window
can only be nearer than the window's best distance $d$ if $d$ reaches a per-segment bound
$\rho$ (below). Where any point fails its proof, the whole batch falls back to the exhaustive
search (``lax.cond``), so the result is always the exhaustive one.

The bound. Let $q$ be the nearest point of the chosen segment $j$ to a point $p$,
$d = |p - q|$, $p - q = d\,u$ with $|u| = 1$, and $z$ any point of another segment $k$:
$|p - z|^2 = |q - z|^2 + d^2 - 2 d\, u \cdot (z - q)$. With $D \le |q - z|$ and
$h \ge u \cdot (z - q)$, $|p - z| > d$ whenever $d < D^2 / (2 h)$; the triangle inequality
gives $|p - z| > d$ whenever $d < D / 2$. For $q$ inside the segment $u = \pm n_j$ and $h$ is
the largest offset of $k$'s end vertices from $j$'s line; for $q$ at a vertex $u$ lies in
that vertex's normal cone (the point is beyond this segment and before the adjacent one).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

_UNROLL_SEGMENTS = 16
_SAFETY = 0.99
"""A proof needs $d \\le 0.99 \\rho$ less a rounding allowance, so a certified answer is not a
near-tie that float rounding could flip."""


def _hypot(dx: Array, dy: Array) -> Array:
    sq = dx * dx + dy * dy
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def _segment_eval(px, py, ax, ay, dx, dy, first, last, extend: bool):
    """Signed distance (right-positive), arc parameter and 'beyond the line' of points to one
    segment ``a -> a + (dx, dy)``; ``first``/``last`` flag the line's end segments."""
    seg_len2 = dx * dx + dy * dy
    rx, ry = px - ax, py - ay
    t = (rx * dx + ry * dy) / seg_len2
    lo: Any
    hi: Any
    if extend:
        lo = jnp.where(first, -jnp.inf, 0.0)
        hi = jnp.where(last, jnp.inf, 1.0)
    else:
        lo, hi = 0.0, 1.0
    t_clamped = jnp.clip(t, lo, hi)
    cross = dx * ry - dy * rx
    perpendicular = -cross / jnp.sqrt(seg_len2)
    to_vertex = _hypot(rx - t_clamped * dx, ry - t_clamped * dy)
    signed = jnp.where(t_clamped != t, jnp.where(cross > 0, -to_vertex, to_vertex), perpendicular)
    beyond = (first & (t < 0)) | (last & (t > 1))
    return signed, jnp.where(first | last, t, t_clamped), beyond


class Segments:
    """A polyline as segment arrays: starts, directions, lengths, arc length at each start."""

    def __init__(self, line: Array):
        self.line = line
        self.ax, self.ay = line[:-1, 0], line[:-1, 1]
        self.dx, self.dy = line[1:, 0] - line[:-1, 0], line[1:, 1] - line[:-1, 1]
        seg = jnp.sqrt(self.dx * self.dx + self.dy * self.dy)
        self.length = seg
        self.start = jnp.concatenate([jnp.zeros((1,), line.dtype), jnp.cumsum(seg)[:-1]])
        self.count = line.shape[0] - 1
        self.table = jnp.stack([self.ax, self.ay, self.dx, self.dy], axis=1)

    def at(self, px, py, j, extend):
        n = self.count
        return _segment_eval(
            px, py, self.ax[j], self.ay[j], self.dx[j], self.dy[j], j == 0, j == n - 1, extend
        )


def _best(state, cand, j):
    """Keep the nearer of two (signed, t, beyond, index) projections (the earlier on a tie)."""
    signed, t, beyond, idx = state
    s, tt, b = cand
    better = jnp.abs(s) < jnp.abs(signed)
    return (
        jnp.where(better, s, signed),
        jnp.where(better, tt, t),
        jnp.where(better, b, beyond),
        jnp.where(better, j, idx),
    )


def nearest_all(px, py, seg: Segments, extend: bool):
    """Exhaustive nearest-segment projection of points ``px, py`` (any shape)."""
    zero = jnp.zeros(jnp.shape(px), jnp.int32)
    s, t, b = seg.at(px, py, zero, extend)
    state = (s, t, b, zero)
    if seg.count <= _UNROLL_SEGMENTS:
        for j in range(1, seg.count):
            jj = jnp.full(jnp.shape(px), j, jnp.int32)
            state = _best(state, seg.at(px, py, jj, extend), jj)
        return state

    def body(j, st):
        jj = jnp.full(jnp.shape(px), j, jnp.int32)
        return _best(st, seg.at(px, py, jj, extend), jj)

    return jax.lax.fori_loop(1, seg.count, body, state)


def _window_low(previous, seg: Segments, window: int):
    return jnp.clip(previous - window, 0, seg.count - 1 - 2 * window)


def _nearest_window(px, py, seg: Segments, extend: bool, low, window: int):
    """Nearest among segments ``low .. low + 2 window`` (and, extended, the two end
    segments), evaluated in increasing index so that ties keep the earlier one."""
    n = seg.count
    # one gather of the window's rows per point (not four per segment)
    offsets = jnp.arange(2 * window + 1, dtype=jnp.int32).reshape((1,) * jnp.ndim(low) + (-1,))
    rows = seg.table.at[low[..., None] + offsets].get(mode="promise_in_bounds")

    def at(o):
        jj = low + o
        r = rows[..., o, :]
        return _segment_eval(
            px, py, r[..., 0], r[..., 1], r[..., 2], r[..., 3], jj == 0, jj == n - 1, extend
        ), jj

    if extend:
        zero = jnp.zeros(jnp.shape(px), jnp.int32)
        state = (*seg.at(px, py, zero, extend), zero)
        start = 0
    else:
        first, jj = at(0)
        state = (*first, jj)
        start = 1
    for o in range(start, 2 * window + 1):
        cand, jj = at(o)
        state = _best(state, cand, jj)
    if extend:
        last = jnp.full(jnp.shape(px), n - 1, jnp.int32)
        state = _best(state, seg.at(px, py, last, extend), last)
    return state


def _proved(state, low, seg: Segments, extend: bool, table: Array, window: int, px, py):
    signed, t, _, idx = state
    case = jnp.where(t >= 1.0, 1, jnp.where(t <= 0.0, 2, 0))
    inside = (idx >= low) & (idx <= low + 2 * window)
    offset = jnp.clip(idx - low, 0, 2 * window)
    rho = table[case, low, offset]
    d = jnp.abs(signed)
    allowance = 1e-5 * (jnp.abs(px) + jnp.abs(py) + d)
    ok = inside & (d + allowance <= _SAFETY * rho)
    if extend:
        # a nearest point on an extension beyond an end: the bounds do not cover it
        n = seg.count
        ok = ok & ~(((idx == 0) & (t < 0)) | ((idx == n - 1) & (t > 1)))
    return ok


def _point_segment(px, py, ax, ay, dx, dy):
    len2 = dx * dx + dy * dy
    t = jnp.clip(((px - ax) * dx + (py - ay) * dy) / len2, 0.0, 1.0)
    return _hypot(px - ax - t * dx, py - ay - t * dy)


def _chord_guess(px, py, seg: Segments):
    """A first guess per point: the middle segment of the nearest chord over every ``m``
    vertices, ``m`` about $\\sqrt{n}$."""
    n = seg.count
    m = max(2, int(round(n**0.5)))
    starts = list(range(0, n, m))
    line = seg.line
    best = None
    guess = jnp.zeros(jnp.shape(px), jnp.int32)
    for c in starts:
        e = min(c + m, n)
        a, b = line[c], line[e]
        d = _point_segment(px, py, a[0], a[1], b[0] - a[0], b[1] - a[1])
        mid = jnp.full(jnp.shape(px), (c + e) // 2, jnp.int32)
        if best is None:
            best, guess = d, mid
        else:
            better = d < best
            best, guess = jnp.where(better, d, best), jnp.where(better, mid, guess)
    return guess, m


def windowed(px, py, seg: Segments, extend: bool, window: int, table: Array):
    """The windowed search of points ``(P, K, T)`` along time and, per point, whether its
    answer is proven to be the exhaustive one (``table`` from
    :func:`jaxreasons.engine._line_proof.window_bounds`)."""
    # The first step's guess: the nearest chord, then every segment under it and its
    # neighbours' halves (a guess only: the scan's first step searches and proves again).
    x0, y0 = px[:, :, 0], py[:, :, 0]
    guess, m = _chord_guess(x0, y0, seg)
    wide = min(m // 2 + 1, (seg.count - 1) // 2)
    guess = _nearest_window(x0, y0, seg, extend, _window_low(guess, seg, wide), wide)[3]

    def step(previous, pts):
        low = _window_low(previous, seg, window)
        state = _nearest_window(pts[0], pts[1], seg, extend, low, window)
        return state[3], (*state, low)

    xs = (px.transpose(2, 0, 1), py.transpose(2, 0, 1))
    _, stacked = jax.lax.scan(step, guess, xs)
    *state, low = (a.transpose(1, 2, 0) for a in stacked)
    return tuple(state), _proved(tuple(state), low, seg, extend, table, window, px, py)


def nearest_windowed(points, seg: Segments, extend: bool, window: int, table: Array):
    """Nearest-segment projections of ``points`` (a list of ``(x, y)``, each ``(K, T)``), by
    the proven windowed search along time, falling back to :func:`nearest_all` for all
    points where any one is not proven."""
    px = jnp.stack([p[0] for p in points])
    py = jnp.stack([p[1] for p in points])
    state, ok = windowed(px, py, seg, extend, window, table)

    def exhaustive():
        return nearest_all(px, py, seg, extend)

    result = jax.lax.cond(jnp.all(ok), lambda: state, exhaustive)
    return [tuple(a[i] for a in result) for i in range(len(points))]
