"""The bucketed nearest-segment search on long road lines against a NumPy exhaustive search.

The proof of each answer is tested on its own (wherever it says "proven", the segment must be
the true nearest one), and ``line_margin`` end to end on lines where a window is easy to get
wrong: a fast candidate, a hairpin, a closed loop, a point equidistant to two segments.
"""

import json
import math
from importlib import resources

import _reference as ref
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import assert_close

import jaxreasons as jr
from jaxreasons._stored_programs import stored
from jaxreasons.engine import _line_search as search
from jaxreasons.engine._geometry import line_margin
from jaxreasons.engine._paths import search_window
from jaxreasons.io import scenario_from_dict


def _nearest_numpy(px, py, line, extend):
    """Index, signed distance and arc coordinate of the nearest segment (the earlier on a
    tie), every segment tried, and every segment's distance ``(P, n)``; ``extend``: the end
    segments continue as straight lines."""
    n = len(line) - 1
    best = np.full(px.shape, np.inf)
    index = np.zeros(px.shape, int)
    signed_best = np.zeros(px.shape)
    arc_best = np.zeros(px.shape)
    start = 0.0
    every = np.empty(px.shape + (n,))
    for j in range(n):
        (ax, ay), (bx, by) = line[j], line[j + 1]
        dx, dy = bx - ax, by - ay
        seg = math.hypot(dx, dy)
        t = ((px - ax) * dx + (py - ay) * dy) / (seg * seg)
        lo = -np.inf if extend and j == 0 else 0.0
        hi = np.inf if extend and j == n - 1 else 1.0
        tc = np.clip(t, lo, hi)
        dist = np.hypot(px - ax - tc * dx, py - ay - tc * dy)
        cross = dx * (py - ay) - dy * (px - ax)
        signed = np.where(tc == t, -cross / seg, np.where(cross > 0, -dist, dist))
        every[:, j] = np.abs(signed)
        better = np.abs(signed) < best
        best = np.where(better, np.abs(signed), best)
        index = np.where(better, j, index)
        signed_best = np.where(better, signed, signed_best)
        arc_best = np.where(better, start + (t if j in (0, n - 1) else tc) * seg, arc_best)
        start += seg
    return index, signed_best, arc_best, every


def _random_walk(rng, n, turn, step=(0.5, 5.0)):
    """A polyline of ``n`` segments, each turning by up to ``turn`` rad (hairpins, loops and
    self-crossings where ``turn`` is large)."""
    heading = np.cumsum(rng.uniform(-turn, turn, n))
    length = rng.uniform(*step, n)
    xy = np.cumsum(np.stack([length * np.cos(heading), length * np.sin(heading)], 1), 0)
    return np.concatenate([np.zeros((1, 2)), xy])


def _hairpin(gap=4.0, straight=56.0):
    """Out along y = 0 at 1 m vertices, a half circle, and back along y = gap."""
    out = np.stack([np.arange(0.0, straight + 1), np.zeros(int(straight) + 1)], 1)
    a = np.linspace(-np.pi / 2, np.pi / 2, 9)[1:-1]
    bend = np.stack([straight + gap / 2 * np.cos(a), gap / 2 + gap / 2 * np.sin(a)], 1)
    back = out[::-1] + np.array([0.0, gap])
    return np.concatenate([out, bend, back])


def _loop(radius=30.0, count=121):
    """A closed circle (its last vertex is its first)."""
    angle = np.linspace(0.0, 2 * np.pi, count)
    line = np.stack([radius * np.cos(angle), radius * np.sin(angle)], 1)
    line[-1] = line[0]
    return line


# Every test line has the same vertex count, so the search's operations compile once per
# window for all of them (each new count would compile them again).
_VERTICES = 121
_GENTLE_SPACING = 1260.0 / (_VERTICES - 1)


def _lines():
    rng = np.random.default_rng(7)
    x = np.linspace(-60.0, 1200.0, _VERTICES)
    zig = np.arange(float(_VERTICES))
    return {
        "gentle": np.stack([x, 0.00004 * (x + 60.0) ** 2], 1),
        "walk": _random_walk(rng, _VERTICES - 1, 0.3),
        "wild": _random_walk(rng, _VERTICES - 1, 2.5),
        "zigzag": np.stack([zig * 0.3, 0.2 * (zig % 2)], 1),
        "hairpin": _hairpin(),
        "loop": _loop(count=_VERTICES),
    }


def _points(rng, line, count):
    """Points near the line (on its vertices' normals, up to 8 m), and anywhere around it."""
    j = rng.integers(0, len(line) - 1, count)
    t = rng.uniform(0, 1, count)
    foot = line[j] + t[:, None] * (line[j + 1] - line[j])
    near = foot + rng.normal(0, 3.0, (count, 2))
    low, high = line.min(0) - 30, line.max(0) + 30
    anywhere = rng.uniform(low, high, (count, 2))
    return np.concatenate([near, anywhere])


@pytest.mark.x64
@pytest.mark.parametrize("extend", [False, True])
@pytest.mark.parametrize("name", list(_lines()))
def test_a_proven_answer_is_the_nearest_segment(name, extend):
    """Wherever the proof holds, the bucketed search's segment (up to ties in the last bit),
    distance and arc coordinate are the exhaustive search's; on the gentle curve the proof
    holds for the points near it."""
    line = _lines()[name]
    rng = np.random.default_rng(len(name))
    pts = _points(rng, line, 1500)
    want_index, want_signed, want_arc, every = _nearest_numpy(pts[:, 0], pts[:, 1], line, extend)
    rows = np.arange(len(pts))
    px, py = jnp.asarray(pts[:, 0]), jnp.asarray(pts[:, 1])
    for window in (1, 2, 4, 8):
        found, state = _bucketed(px, py, jnp.asarray(line), window=window, extend=extend)
        ok = np.asarray(found) >= 0
        index = np.asarray(state[3])
        # another segment only where the two tie to rounding (a vertex both share)
        other = ok & (index != want_index)
        assert np.all(every[rows, index][other] - every[rows, want_index][other] < 1e-12)
        # at such a tie (a vertex) the two segments may sign it differently
        same = ok & (index == want_index)
        assert_close(np.asarray(state[0])[same], want_signed[same], np.float64)
        assert_close(np.abs(np.asarray(state[0]))[ok], np.abs(want_signed)[ok], np.float64)
        arc = np.asarray(state[7] + state[1] * state[6])
        assert_close(arc[same], want_arc[same], np.float64, atol=1e-9)
        if name == "gentle":
            # the near points (within about a window's segments) are all proven
            close = np.abs(want_signed) < 0.5 * window * _GENTLE_SPACING - 0.5
            assert ok[: len(ok) // 2][close[: len(ok) // 2]].all()
            assert ok.mean() > 0.3


def _path(x, y):
    return {"C0": {"x": np.asarray(x, float), "y": np.asarray(y, float)}}


_STEPS = np.arange(10) * 0.1
_HARD = {
    # 12 m per step along a curve of 1 m vertices: a window that follows the previous step's
    # segment would lose it (the bucketed search has no memory of the previous step)
    "fast": (
        np.stack([np.arange(float(_VERTICES)), 0.004 * np.arange(float(_VERTICES)) ** 2], 1),
        _path(-5.0 + 120.0 * _STEPS, 0.004 * (-5.0 + 120.0 * _STEPS) ** 2 - 1.5),
    ),
    # between the branches of a hairpin 4 m apart (the proof fails: exhaustive)
    "hairpin, between": (_hairpin(), _path(10.0 + 40.0 * _STEPS, 2.0 + 0 * _STEPS)),
    # round the bend and beside a branch
    "hairpin, round": (_hairpin(), _path(46.0 + 20.0 * _STEPS, -1.5 + 9.0 * _STEPS)),
    # across a closed loop, inside and outside
    "loop": (_loop(), _path(-40.0 + 800.0 * _STEPS, -3.0 + 60.0 * _STEPS)),
}


# Jitted as the engine calls it: eagerly, each call would trace and compile both branches of
# its conditionals anew; jitted, the lines of equal vertex count share one program, and a
# rerun of the suite reads the traced programs back (jaxreasons._stored_programs).
_STATIC = ("side", "window", "extend")
_line_margin = stored(jax.jit(line_margin, static_argnames=_STATIC), _STATIC)


def _bucketed_search(px, py, line, window, extend):
    """The bucketed search's segment per point (-1: not proven) and the projection state on
    it (at segment 0 where not proven), as one program: called eagerly, each of its array
    operations would compile on its own."""
    seg = search.Segments(line)
    table = search.bucket_table(seg, window, extend)
    found = search.bucketed_index(px, py, seg, table, window, extend)
    return found, search.state_at(px, py, seg, jnp.maximum(found, 0), extend)


_bucketed = stored(
    jax.jit(_bucketed_search, static_argnames=("window", "extend")), ("window", "extend")
)


def _margins(dtype, line, candidates, window, extend=False):
    s = jr.make_scenario(
        dt=0.1,
        lines=[{"kind": "no_passing", "points": line.tolist()}],
        candidates=candidates,
        dtype=dtype,
    )
    c = s.candidates
    args = (c.x, c.y, c.heading, c.length, c.width)
    line_arr = s.road.lines[0]
    got = _line_margin(*args, line_arr, window=window, extend=extend)
    want_line = np.asarray(line_arr, float).tolist()
    states = [
        list(zip(*(np.asarray(a, float)[k].tolist() for a in (c.x, c.y, c.heading))))
        for k in range(c.x.shape[0])
    ]
    size = float(c.length), float(c.width)
    return s, got, states, size, want_line


@pytest.mark.parametrize("name", list(_HARD))
def test_line_margin_on_hard_lines_matches_reference(dtype, name):
    line, candidates = _HARD[name]
    # float32: the distances are differences of coordinates of up to 120 m (ulp 8e-6)
    tol = 2e-4 if dtype == np.float32 else 1e-9
    for window in (1, 2):
        _, (margin, arc), states, size, lst = _margins(dtype, line, candidates, window)
        want = [ref.line_margin(x, y, h, *size, lst) for x, y, h in states[0]]
        want_arc = [ref.line_signed(x, y, lst)[1] for x, y, _ in states[0]]
        assert_close(np.asarray(margin)[0], want, dtype, atol=tol)
        assert_close(np.asarray(arc)[0], want_arc, dtype, atol=tol)
        _, (d_veh, _), states, size, lst = _margins(dtype, line, candidates, window, extend=True)
        want = [ref.d_veh(x, y, h, *size, lst) for x, y, h in states[0]]
        assert_close(np.asarray(d_veh)[0], want, dtype, atol=tol)


def test_point_equidistant_to_two_segments_takes_the_earlier(dtype):
    """A peak at vertex 20 of a straight line: (20, 0) is 1/sqrt(2) m from the segments on
    both sides (exactly, in both precisions); the earlier one decides the footprint's
    margin (its normal) and the arc coordinate, as in the exhaustive search."""
    x = np.arange(float(_VERTICES))
    line = np.stack([x, np.where(x == 20, 1.0, 0.0)], 1)
    t = np.arange(10) * 0.1
    candidates = {"C0": {"x": 20.0 + 0 * t, "y": 0 * t, "heading": np.full(10, 0.3)}}
    for window in (1, 2, 4):
        s, (margin, arc), states, size, lst = _margins(dtype, line, candidates, window)
        want = [ref.line_margin(x, y, h, *size, lst) for x, y, h in states[0]]
        assert_close(np.asarray(margin)[0], want, dtype)
        assert_close(np.asarray(arc)[0], [ref.line_signed(20.0, 0.0, lst)[1]] * 10, dtype)
    # the two segments' margins differ, so the test tells which one was taken
    later = 2**-0.5 - 0.5 * size[0] * abs(math.sin(0.3 + math.pi / 4))
    later -= 0.5 * size[1] * abs(math.cos(0.3 + math.pi / 4))
    assert abs(later - want[0]) > 0.1


def _benchmark_like(K=40, T=30):
    rng = np.random.default_rng(11)
    t = np.arange(T) * 0.1
    xs = np.linspace(-60.0, 1200.0, 200)
    line = np.stack([xs, 0.00004 * (xs + 60.0) ** 2], 1)
    v = rng.uniform(6.0, 14.0, K)[:, None]
    x = rng.uniform(-3.0, 3.0, K)[:, None] + v * t
    y = (
        np.interp(x, xs, line[:, 1])
        - 1.75
        + rng.uniform(0, 3.5, K)[:, None] * np.sin(np.pi * t / t[-1]) ** 2
    )
    return line, {f"C{k}": {"x": x[k], "y": y[k]} for k in range(K)}


def test_window_sized_so_the_proofs_pass():
    """make_scenario's window on a 200-vertex curve: small, and every state is proven (the
    search never falls back to the exhaustive one)."""
    line, candidates = _benchmark_like()
    s, _, _, _, _ = _margins(np.float32, line, candidates, 0)
    assert 1 <= s.road.window <= 2
    c = s.candidates
    found, _ = _bucketed(c.x, c.y, s.road.lines[0], window=s.road.window, extend=False)
    assert bool(np.all(np.asarray(found) >= 0))


def test_window_of_the_shipped_real_scene_lets_every_proof_pass():
    path = resources.files("jaxreasons") / "data" / "real_scene.json"
    s = scenario_from_dict(json.loads(path.read_text()))
    assert s.road.window > 0
    seg_count = [line.shape[0] - 1 for line in s.road.lines]
    for line, n, kind in zip(s.road.lines, seg_count, s.road.kinds, strict=True):
        if kind == "lane_line" or 2 * s.road.window + 1 >= n:
            continue
        c = s.candidates
        found, _ = _bucketed(c.x, c.y, line, window=s.road.window, extend=False)
        assert bool(np.all(np.asarray(found) >= 0)), kind


def test_search_window_is_zero_without_long_lines_and_a_power_of_two_otherwise():
    xs = np.arange(10.0)[None, :] * np.ones((3, 1))
    ys = np.zeros((3, 10)) - 1.5
    hs = np.zeros((3, 10))
    short = np.array([[0.0, 0.0], [100.0, 0.0]])
    assert search_window([short], xs, ys, hs, 4.5, 1.8) == 0
    long = np.stack([np.linspace(-10, 200, 100), np.zeros(100)], 1)
    w = search_window([long], xs, ys, hs, 4.5, 1.8)
    assert w >= 1 and w & (w - 1) == 0
    # farther from the line than the window covers: a wider window (or none)
    far = search_window([long], xs, ys - 30.0, hs, 4.5, 1.8)
    assert far == 0 or far > w


def _proven_reference(line, window, px, py, extend):
    """Plain Python, from the definitions: is every point's bucketed answer proven at this
    window? (bucket b of the chord coordinate s gives a guess segment; the point's foot by arc
    length along it picks a cell of arc length, whose segment is the window's centre; the
    window [low, low + 2w]; the segments outside it in groups of 4, 16 and the rest on each
    side, each bounded by the box of its vertices, in the frame along the window's chord (the
    rest: in the line's own axes); the
    float64 sizing margin; a point near a cell boundary must pass in both cells)."""
    n = len(line) - 1
    width = 2 * window + 1
    (x0, y0), (x1, y1) = line[0], line[-1]
    norm = math.hypot(x1 - x0, y1 - y0)
    if norm > 0:
        ux, uy = (x1 - x0) / norm, (y1 - y0) / norm
    else:
        d = math.hypot(line[1][0] - x0, line[1][1] - y0)
        ux, uy = (line[1][0] - x0) / d, (line[1][1] - y0) / d
    s = [(x - x0) * ux + (y - y0) * uy for x, y in line]
    buckets = 4 * n
    inverse = buckets / (max(s) - min(s))
    running, climbing = [], -math.inf
    for v in s:
        climbing = max(climbing, v)
        running.append(climbing)
    lengths = [math.dist(line[j], line[j + 1]) for j in range(n)]
    starts = [sum(lengths[:j]) for j in range(n)]
    per_arc = buckets / sum(lengths)
    ends = {0, n - 1} if extend else set()
    tolerance = 1e-3 * (1.0 + max(abs(c) for xy in line for c in xy))

    def distance(p, q, j):
        (ax, ay), (bx, by) = line[j], line[j + 1]
        dx, dy = bx - ax, by - ay
        t = ((p - ax) * dx + (q - ay) * dy) / (dx * dx + dy * dy)
        if not (extend and (j == 0 and t < 0 or j == n - 1 and t > 1)):
            t = min(max(t, 0.0), 1.0)
        return math.hypot(p - ax - t * dx, q - ay - t * dy)

    def home(cell):
        middle = (cell + 0.5) / per_arc
        return min(max(sum(1 for v in starts if v <= middle) - 1, 0), n - 1)

    def groups(low):
        first, last = (1, n - 1) if extend else (0, n)
        out, edge = [], low
        for size in (4, 16, None):
            start = first if size is None else max(edge - size, first)
            out.append((start, edge))
            edge = start
        edge = low + width
        for size in (4, 16, None):
            stop = last if size is None else min(edge + size, last)
            out.append((edge, stop))
            edge = stop
        return out

    def bound(p, q, low):
        (ox, oy), (ex, ey) = line[low], line[low + width]
        fx, fy = ex - ox, ey - oy
        if math.hypot(fx, fy) <= 0:
            (ax, ay), (bx, by) = line[low], line[low + 1]
            fx, fy = bx - ax, by - ay
        f = math.hypot(fx, fy)
        bx, by = fx / f, fy / f

        def frame(x, y):
            return (x - ox) * bx + (y - oy) * by, (y - oy) * bx - (x - ox) * by

        ps, pn = frame(p, q)
        best = math.inf
        for g, (a, b) in enumerate(groups(low)):
            if b <= a:
                continue
            rest = g in (2, 5)  # the rest on each side: a box in the line's own axes
            coords = [tuple(line[v]) if rest else frame(*line[v]) for v in range(a, b + 1)]
            if rest:
                ps, pn = p, q
            else:
                ps, pn = frame(p, q)
            ss, nn = [c[0] for c in coords], [c[1] for c in coords]
            gs = max(min(ss) - ps, ps - max(ss), 0.0)
            gn = max(min(nn) - pn, pn - max(nn), 0.0)
            best = min(best, math.hypot(gs, gn))
        return best

    for p, q in zip(px, py, strict=True):
        b = min(max(math.floor(((p - x0) * ux + (q - y0) * uy - min(s)) * inverse), 0), buckets - 1)
        centre = min(s) + (b + 0.5) / inverse
        g = min(max(sum(1 for v in running if v < centre) - 1, 0), n - 1)
        (ax, ay), (ex, ey) = line[g], line[g + 1]
        arc = starts[g] + ((p - ax) * (ex - ax) + (q - ay) * (ey - ay)) / lengths[g]
        cells = {min(max(math.floor(arc * per_arc + e), 0), buckets - 1) for e in (-1e-3, 0, 1e-3)}
        for cell in cells:
            low = min(max(home(cell) - window, 0), n - width)
            best = min(distance(p, q, j) for j in set(range(low, low + width)) | ends)
            if not bound(p, q, low) > 1.01 * best + tolerance:
                return False
    return True


def test_search_window_is_the_least_window_that_proves_every_answer():
    """The sizing gives the window that trying each window in turn, from the definitions,
    gives."""
    rng = np.random.default_rng(5)
    lines = [*_lines().values()]
    seen = set()
    for trial in range(12):
        line = lines[trial % len(lines)]
        K, T = int(rng.integers(1, 5)), int(rng.integers(2, 6))
        j = rng.integers(0, len(line) - 1, (K, 1))
        spread = (0.5, 3.0, 20.0)[trial % 3]
        xs = line[j, 0] + rng.normal(0, spread, (K, T)) + np.linspace(0, 8.0, T)
        ys = line[j, 1] + rng.normal(0, spread, (K, T))
        hs = rng.uniform(-np.pi, np.pi, (K, T))
        divider = line if trial % 2 else None
        got = search_window([line], xs, ys, hs, 4.5, 1.8, divider=divider)
        sets = [(xs, ys, False)]
        if divider is not None:
            sets.append((xs, ys, True))
            c, s = np.cos(hs), np.sin(hs)
            for sl, sw in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
                cx = xs + c * sl * 2.25 - s * sw * 0.9
                cy = ys + s * sl * 2.25 + c * sw * 0.9
                sets.append((cx, cy, True))
        want, window = 0, 1
        lst = line.tolist()
        while 2 * window + 1 < len(line) - 1:
            if all(
                _proven_reference(lst, window, px.ravel(), py.ravel(), ext) for px, py, ext in sets
            ):
                want = window
                break
            window *= 2
        assert got == want, trial
        seen.add(got)
    assert len(seen) >= 3, seen


def test_lanelet_bound_across_both_lanes_small_window_and_exact(dtype):
    """A real lanelet bound's geometry (a curve of unevenly spaced vertices, a factor of about
    30 between gaps) with a planner's candidates spread across both lanes: the window stays
    small (a chord-placed window proven by the along gap alone needed 16), every state is
    proven (no exhaustive fallback) and the margins are the brute-force NumPy search's."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from benchmarks.workloads.real_scenes import _on_curve, lanelet_bound

    line = lanelet_bound(_VERTICES)
    rng = np.random.default_rng(2)
    t = np.arange(31) * 0.1
    s = 20.0 + rng.uniform(6.0, 14.0, (24, 1)) * t
    d = -1.75 + rng.uniform(-1.5, 5.0, (24, 1)) * np.minimum(t / 3.0, 1.0)
    xy = _on_curve(s, d)
    candidates = {f"C{k}": {"x": xy[k, :, 0], "y": xy[k, :, 1]} for k in range(24)}
    scenario, (margin, _), states, size, lst = _margins(dtype, line, candidates, 0)
    window = scenario.road.window
    assert 1 <= window <= 4, window
    line_arr = scenario.road.lines[0]
    c = scenario.candidates
    found, _ = _bucketed(c.x, c.y, line_arr, window=window, extend=False)
    assert bool(np.all(np.asarray(found) >= 0))
    got = np.asarray(
        _line_margin(c.x, c.y, c.heading, c.length, c.width, line_arr, window=window)[0]
    )
    # the brute-force reference: every segment, in float64
    px, py = np.asarray(c.x, float).ravel(), np.asarray(c.y, float).ravel()
    index, signed, _, _ = _nearest_numpy(px, py, np.asarray(lst), False)
    pts = np.asarray(lst)
    theta = np.arctan2(*(pts[index + 1] - pts[index])[:, ::-1].T)
    h = np.asarray(c.heading, float).ravel()
    want = (
        signed
        - 0.5 * size[0] * np.abs(np.sin(h - theta))
        - 0.5 * size[1] * np.abs(np.cos(h - theta))
    )
    tol = 2e-4 if dtype == np.float32 else 1e-9
    assert_close(got.ravel(), want, dtype, atol=tol)
    # and the exhaustive search (window 0) agrees
    exhaustive = np.asarray(
        _line_margin(c.x, c.y, c.heading, c.length, c.width, line_arr, window=0)[0]
    )
    np.testing.assert_allclose(got, exhaustive, rtol=0, atol=tol)


def test_host_proof_rest_boxes_equal_the_extremes_of_their_vertices():
    # The host proof boxes each side's rest of the line by running extremes: per point, the
    # least and greatest coordinate over its own vertex range, as a slice would give them.
    from jaxreasons.engine._paths import _BucketProof

    rng = np.random.default_rng(11)
    coord = rng.normal(size=60)
    for left in (True, False):
        fixed = 1 if left else 58
        moving = rng.integers(0, 60, size=40)
        start = np.full(40, fixed) if left else moving
        stop = moving if left else np.full(40, fixed)
        low, high = _BucketProof._rest_box(coord, start, stop, left)
        for p in range(40):
            a, b = start[p], stop[p]
            if b >= a:
                assert low[p] == coord[a : b + 1].min() and high[p] == coord[a : b + 1].max()


def _proof_case(seed):
    from jaxreasons.engine._paths import _BucketProof

    rng = np.random.default_rng(seed)
    n = int(rng.integers(20, 60))
    steps = rng.exponential(1.0, n) * rng.choice([0.2, 1.0, 5.0], n)
    heading = np.cumsum(rng.normal(0.0, rng.choice([0.02, 0.1, 0.5]), n))
    line = np.stack(
        [
            np.concatenate([[0.0], np.cumsum(steps * np.cos(heading))]),
            np.concatenate([[0.0], np.cumsum(steps * np.sin(heading))]),
        ],
        1,
    )
    near = line[rng.integers(0, n + 1, 60)] + rng.normal(0.0, rng.choice([0.1, 0.5, 2.0]), (60, 2))
    return _BucketProof(line, near[:, 0], near[:, 1], extend=bool(seed % 2))


def _verdict(proof, window, homes):
    px, py = proof.px, proof.py
    width = 2 * window + 1
    for home in homes:
        low = np.clip(home - window, 0, proof.n - width)
        js = [low + o for o in range(width)]
        if proof.extend:
            js += [np.zeros_like(low), np.full_like(low, proof.n - 1)]
        best = np.min([proof.distance(px, py, j) for j in js], axis=0)
        if not np.all(proof._bound(window, px, py, low) > 1.01 * best + proof.tolerance):
            return False
    return True


def _checked_windows(proof, seed):
    """Each window that leaves segments out, with the verdict of proving every point for
    every neighbouring home, once the proof has been checked to give it."""
    for window in (1, 2, 4, 8):
        if 2 * window + 1 < proof.n:
            expected = _verdict(proof, window, (proof.home, *proof.homes))
            assert proof.proves(window) == expected, (seed, window)
            yield window, expected


def test_host_proof_decides_as_proving_every_point_for_every_neighbouring_home():
    # The host proof checks each point for its home segment, then again only where a
    # neighbouring arc cell's home differs: the same verdict as checking every point for all
    # three homes with the proof's own distance and bound. Seed 810 is a line where a
    # neighbouring home alone fails the proof at window 2.
    verdicts, mattered = set(), False
    for seed in (810, *range(12)):
        proof = _proof_case(seed)
        for window, expected in _checked_windows(proof, seed):
            verdicts.add(expected)
            mattered |= expected != _verdict(proof, window, (proof.home,))
    assert mattered and verdicts == {True, False}


def test_host_proof_by_groups_decides_as_proving_every_point():
    # Points that share a grid cell and a home are proven at once (by their box's centre, with
    # the box's half-diagonal as slack); a group that fails is proven point by point. The
    # verdict is the one of proving every point alone, and some verdicts need the fallback.
    from jaxreasons.engine._paths import _BucketProof

    fallback, grouped, verdicts = False, False, set()
    for seed in range(16):
        rng = np.random.default_rng(900 + seed)
        base = _proof_case(seed)
        line = base.line
        spacing = float(np.median(np.hypot(*np.diff(line, axis=0).T)))
        centres = line[rng.integers(0, line.shape[0], 25)]
        centres = centres + rng.normal(0.0, rng.choice([0.2, 1.0, 3.0]), centres.shape)
        near = np.repeat(centres, 24, axis=0) + rng.normal(0.0, 0.05 * spacing, (600, 2))
        proof = _BucketProof(line, near[:, 0], near[:, 1], extend=bool(seed % 2))
        home, qx, qy, radius, order, counts = proof.first
        grouped |= qx.size < proof.px.size
        for window, expected in _checked_windows(proof, seed):
            verdicts.add(expected)
            at_once = proof.proven(window, home, qx, qy, radius).all()
            fallback |= expected and not at_once
    assert grouped and fallback and verdicts == {True, False}


def test_host_proof_with_slack_vouches_for_every_point_within_it():
    # A point proven with slack r proves every point within r of it (the bound and the best
    # distance each move by at most the distance moved); without the slack it would not.
    rng = np.random.default_rng(31)
    needed = False
    for seed in range(12):
        proof = _proof_case(seed)
        spacing = float(np.median(np.hypot(*np.diff(proof.line, axis=0).T)))
        r = 0.5 * spacing
        angle = rng.uniform(0.0, 2.0 * np.pi, (proof.px.size, 16))
        reach = r * np.sqrt(rng.uniform(0.0, 1.0, angle.shape))
        reach[:, 0] = r  # the circle itself
        px = proof.px[:, None] + reach * np.cos(angle)
        py = proof.py[:, None] + reach * np.sin(angle)
        for window in (1, 2, 4):
            if 2 * window + 1 >= proof.n:
                continue
            home = np.repeat(proof.home, 16)
            each = proof.proven(window, home, px.ravel(), py.ravel()).reshape(px.shape)
            vouched = proof.proven(window, proof.home, proof.px, proof.py, r)
            assert each[vouched].all(), (seed, window)
            needed |= bool(
                (proof.proven(window, proof.home, proof.px, proof.py) & ~each.all(1)).any()
            )
    assert needed
