"""The windowed nearest-segment search on adversarial road lines: it must give the exhaustive
search's answer (proven, or by falling back), against a plain-NumPy exhaustive reference."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxreasons.engine import _line_search as search
from jaxreasons.engine import line_margin, window_bounds
from tests._helpers import assert_close

LENGTH, WIDTH = 4.5, 1.8


def _reference(x, y, h, line, side=1.0):
    """Exhaustive nearest segment per point (the earlier on a tie), its margin and arc."""
    n = len(line) - 1
    best = np.full(x.shape, np.inf)
    second = np.full(x.shape, np.inf)
    idx = np.zeros(x.shape, int)
    signed = np.zeros(x.shape)
    param = np.zeros(x.shape)
    for j in range(n):
        (ax, ay), (bx, by) = line[j], line[j + 1]
        dx, dy = bx - ax, by - ay
        t = ((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)
        tc = np.clip(t, 0.0, 1.0)
        dist = np.hypot(x - ax - tc * dx, y - ay - tc * dy)
        second = np.where(dist < best, best, np.minimum(second, dist))
        better = dist < best
        cross = dx * (y - ay) - dy * (x - ax)
        s = np.where(tc != t, np.where(cross > 0, -dist, dist), -cross / np.hypot(dx, dy))
        best, idx = np.where(better, dist, best), np.where(better, j, idx)
        signed = np.where(better, s, signed)
        param = np.where(better, t if j in (0, n - 1) else tc, param)
    seg = np.diff(line, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    theta = np.arctan2(seg[idx, 1], seg[idx, 0])
    margin = side * signed - LENGTH / 2 * np.abs(np.sin(h - theta))
    margin -= WIDTH / 2 * np.abs(np.cos(h - theta))
    beyond = ((idx == 0) & (param < 0)) | ((idx == n - 1) & (param > 1))
    start = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    clear = second - best > 1e-2  # no near-tie that float32 rounding could decide
    return np.where(beyond, np.inf, margin), start[idx] + param * lengths[idx], idx, clear


def _hairpin():
    """East 60 m, a tight U-turn of radius 3 m, back west: branches 6 m apart."""
    east = np.stack([np.linspace(0.0, 60.0, 31), np.zeros(31)], 1)
    a = np.linspace(-np.pi / 2, np.pi / 2, 13)[1:-1]
    turn = np.stack([60.0 + 3.0 * np.cos(a), 3.0 + 3.0 * np.sin(a)], 1)
    west = np.stack([np.linspace(60.0, 0.0, 31), np.full(31, 6.0)], 1)
    return np.concatenate([east, turn, west])


def _uneven():
    """A curve whose vertex spacing jumps between 0.2 m and 15 m."""
    rng = np.random.default_rng(3)
    steps = np.where(rng.random(80) < 0.5, rng.uniform(0.2, 0.5, 80), rng.uniform(5.0, 15.0, 80))
    s = np.concatenate([[0.0], np.cumsum(steps)])
    return np.stack([s, 0.002 * s**2 - 0.00001 * s**3], 1)


def _paths(line, kind, K=24, T=40, seed=0):
    rng = np.random.default_rng(seed)
    along = np.linspace(0.0, 1.0, T)[None, :] * rng.uniform(20.0, 50.0, (K, 1))
    x0 = rng.uniform(0.0, 30.0, (K, 1))
    if kind == "hairpin":
        # drive the lower branch, some weaving up to the middle between the branches
        x = x0 + along
        y = rng.uniform(-2.0, 3.0, (K, 1)) * np.sin(np.linspace(0, np.pi, T))[None, :]
    elif kind == "far":
        x = x0 + along
        y = np.interp(x, line[:, 0], line[:, 1]) + rng.choice([-80.0, 60.0, 150.0], (K, 1))
    else:
        x = x0 + along
        y = np.interp(x, line[:, 0], line[:, 1]) + rng.uniform(-4.0, 4.0, (K, 1))
    if kind == "jump":
        # teleport by 40-90 m along the line halfway through
        x[:, T // 2 :] += rng.uniform(40.0, 90.0, (K, 1))
        y = np.interp(x, line[:, 0], line[:, 1]) + rng.uniform(-3.0, 3.0, (K, 1))
    h = np.arctan2(np.gradient(y, axis=1), np.gradient(x, axis=1))
    return x, y, h


CASES = [("hairpin", _hairpin), ("uneven", _uneven), ("far", _uneven), ("jump", _uneven)]


@pytest.mark.parametrize("kind, make_line", CASES, ids=[c[0] for c in CASES])
def test_windowed_search_equals_exhaustive_on_adversarial_lines(kind, make_line, dtype):
    window = 2
    line = make_line()
    x, y, h = _paths(line, kind)
    bounds = window_bounds(line, window)
    args = [jnp.asarray(v, dtype) for v in (x, y, h)] + [jnp.asarray(LENGTH, dtype)]
    args += [jnp.asarray(WIDTH, dtype)]

    @jax.jit
    def run(x, y, h, length, width, line, bounds):
        return line_margin(x, y, h, length, width, line, window=window, bounds=bounds)

    margin, arc = run(*args, jnp.asarray(line, dtype), jnp.asarray(bounds, dtype))
    exhaustive = jax.jit(lambda *a: line_margin(*a))(*args, jnp.asarray(line, dtype))
    # the exhaustive search's answer, in the same precision
    assert_close((margin, arc), exhaustive, dtype)
    want_margin, want_arc, _, clear = _reference(x, y, h, line)
    finite = np.isfinite(want_margin)
    assert np.array_equal(np.isfinite(np.asarray(margin)), finite)
    tol = {"atol": 2e-4} if dtype == np.float32 else {}  # float32 distances of ~100 m points
    assert_close(np.asarray(margin)[finite & clear], want_margin[finite & clear], dtype, **tol)
    assert_close(np.asarray(arc)[clear], want_arc[clear], dtype, **tol)


def _proof(line, x, y, window, dtype=np.float64):
    seg = search.Segments(jnp.asarray(line, dtype))
    px, py = jnp.asarray(x, dtype)[None], jnp.asarray(y, dtype)[None]
    table = jnp.asarray(window_bounds(line, window), dtype)
    state, ok = jax.jit(lambda px, py: search.windowed(px, py, seg, False, window, table))(px, py)
    return np.asarray(state[3][0]), np.asarray(ok[0])


@pytest.mark.x64
def test_proof_passes_on_a_gentle_road_and_agrees_where_it_passes():
    """The fast path is taken on an ordinary scene; where a proof passes it is right, and
    the jumping candidates are caught (so the fallback runs for them)."""
    s = np.linspace(0.0, 300.0, 200)
    line = np.stack([s, 0.0004 * s**2], 1)
    x, y, _ = _paths(line, "near", seed=4)
    idx, ok = _proof(line, x, y, 2)
    assert ok.all()
    assert np.array_equal(idx, _reference(x, y, np.zeros_like(x), line)[2])
    x, y, _ = _paths(line, "jump", seed=5)
    idx, ok = _proof(line, x, y, 2)
    want = _reference(x, y, np.zeros_like(x), line)[2]
    assert not ok.all()
    assert np.array_equal(idx[ok], want[ok])


@pytest.mark.x64
def test_proof_refuses_the_other_branch_of_a_hairpin():
    """A point between the hairpin's branches whose window only covers one branch: its
    answer may be on the other branch, and the proof does not claim otherwise."""
    line = _hairpin()
    n = len(line) - 1
    low = np.array([[5]], np.int32)
    x, y = np.array([[12.0]]), np.array([[3.2]])  # nearer the upper (west-bound) branch
    seg = search.Segments(jnp.asarray(line))
    state = search._nearest_window(jnp.asarray(x), jnp.asarray(y), seg, False, low, 2)
    table = jnp.asarray(window_bounds(line, 2))
    ok = search._proved(state, jnp.asarray(low), seg, False, table, 2, x, y)
    assert int(state[3][0, 0]) < n // 2  # the window's own best is on the lower branch
    assert int(_reference(x, y, np.zeros_like(x), line)[2][0, 0]) > n // 2
    assert not bool(ok[0, 0])
