r"""The bounds that prove a windowed nearest-segment answer exhaustive (NumPy, float64, once
per line when a scenario is built; see :mod:`jaxreasons.engine._line_search`).

For segments $j$ and $k$ of a polyline, ``bound[case, j, k]`` is a distance $\rho$ such that
a point $p$ whose nearest point $q$ on $j$ is at $d < \rho$ is strictly nearer to $j$ than to
every point of $k$. Case 0: $q$ inside $j$ (so $p - q = \pm d\, n_j$); case 1: $q$ is $j$'s end
vertex (then $p - q$ lies in that vertex's normal cone: beyond $j$, before $j + 1$); case 2:
$q$ is $j$'s start vertex (beyond $j$ backwards, after $j - 1$). With $D$ a lower bound on
$|q - z|$ and $h$ an upper bound on $u \cdot (z - q)$ for $z$ on $k$, $u = (p - q)/d$:
$|p - z|^2 \ge D^2 + d^2 - 2 d h$, so $\rho = \max(D/2,\ D^2 / (2 h))$.
"""

from __future__ import annotations

import numpy as np

_ROWS = 256
"""Segments ``j`` per block (bounds the temporary memory to ``_ROWS x V`` per array)."""


def _point_segment(px, py, ax, ay, dx, dy):
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(px - ax - t * dx, py - ay - t * dy)


def _cone_reach(wx, wy, normals):
    r"""$\max u \cdot w$ over unit $u$ with $u \cdot c \ge 0$ for each ``c`` in ``normals``:
    $|w|$ where $w$ is in the cone, else the best of the cone's edge directions."""
    inside = np.ones(np.broadcast_shapes(np.shape(wx), np.shape(normals[0][0])), bool)
    for cx, cy in normals:
        inside &= wx * cx + wy * cy >= 0
    best = np.where(inside, np.hypot(wx, wy), -np.inf)
    for i, (cx, cy) in enumerate(normals):
        for sign in (1.0, -1.0):
            ux, uy = -sign * cy, sign * cx
            ok = np.ones(np.shape(ux), bool)
            for m, (ox, oy) in enumerate(normals):
                if m != i:
                    ok &= ux * ox + uy * oy >= -1e-9
            best = np.maximum(best, np.where(ok, ux * wx + uy * wy, -np.inf))
    return best


def _bound(distance, reach, slack):
    d = np.maximum(distance - slack, 0.0)
    h = reach + slack
    with np.errstate(divide="ignore"):
        return np.maximum(0.5 * d, np.where(h > 0, d * d / (2.0 * h), np.inf))


def pair_bounds(line: np.ndarray, extend: bool) -> np.ndarray:
    """``(3, n, n)`` bounds of a polyline's ``n`` segments (module docstring)."""
    line = np.asarray(line, np.float64)
    ax, ay = line[:-1, 0], line[:-1, 1]
    dx, dy = np.diff(line[:, 0]), np.diff(line[:, 1])
    bx, by = ax + dx, ay + dy
    n = len(ax)
    length = np.hypot(dx, dy)
    ux, uy = dx / length, dy / length
    # float32 rounding of the runtime distances, taken off D and added to h
    slack = 1e-5 * (np.max(np.abs(line)) + np.max(length))
    nxt_x, nxt_y = np.append(ux[1:], ux[-1]), np.append(uy[1:], uy[-1])
    prv_x, prv_y = np.append(ux[0], ux[:-1]), np.append(uy[0], uy[:-1])
    is_first, is_last = np.arange(n) == 0, np.arange(n) == n - 1
    out = np.empty((3, n, n))
    for lo in range(0, n, _ROWS):
        j = slice(lo, min(lo + _ROWS, n))
        c = (j, None)

        def col(a, c=c):
            return a[c]

        # segment-to-segment distance: 0 where they cross, else the nearest end to the other
        pair = np.minimum.reduce(
            [
                _point_segment(col(ax), col(ay), ax, ay, dx, dy),
                _point_segment(col(bx), col(by), ax, ay, dx, dy),
                _point_segment(ax, ay, col(ax), col(ay), col(dx), col(dy)),
                _point_segment(bx, by, col(ax), col(ay), col(dx), col(dy)),
            ]
        )

        def side(px, py, qx, qy, rx, ry):
            return (rx - qx) * (py - qy) - (ry - qy) * (px - qx)

        s1 = side(ax, ay, col(ax), col(ay), col(bx), col(by))
        s2 = side(bx, by, col(ax), col(ay), col(bx), col(by))
        s3 = side(col(ax), col(ay), ax, ay, bx, by)
        s4 = side(col(bx), col(by), ax, ay, bx, by)
        pair = np.where((s1 * s2 <= 0) & (s3 * s4 <= 0), 0.0, pair)
        nx, ny = col(uy), -col(ux)
        offset = np.maximum(
            np.abs(nx * (ax - col(ax)) + ny * (ay - col(ay))),
            np.abs(nx * (bx - col(ax)) + ny * (by - col(ay))),
        )
        out[0, j] = _bound(pair, offset, slack)

        def vertex(vx, vy, cone):
            dist = _point_segment(vx, vy, ax, ay, dx, dy)
            reach = np.maximum(
                _cone_reach(ax - vx, ay - vy, cone), _cone_reach(bx - vx, by - vy, cone)
            )
            return _bound(dist, reach, slack)

        last, first = col(is_last), col(is_first)
        end_cone = [
            (col(ux), col(uy)),
            (np.where(last, col(ux), -col(nxt_x)), np.where(last, col(uy), -col(nxt_y))),
        ]
        start_cone = [
            (-col(ux), -col(uy)),
            (np.where(first, -col(ux), col(prv_x)), np.where(first, -col(uy), col(prv_y))),
        ]
        out[1, j] = vertex(col(bx), col(by), end_cone)
        out[2, j] = vertex(col(ax), col(ay), start_cone)
    if extend:
        # the extended end segments are searched for every point, so never "outside"
        out[:, :, [0, n - 1]] = np.inf
    return out


def window_bounds(line: np.ndarray, window: int, extend: bool = False) -> np.ndarray:
    """``(3, n - 2 window, 2 window + 1)``: for the window of segments ``low .. low + 2
    window`` and the chosen segment ``low + o``, the smallest pair bound over the segments
    outside the window (what :func:`jaxreasons.engine.line_margin` checks each answer by)."""
    bounds = pair_bounds(line, extend)
    n, width = bounds.shape[1], 2 * window + 1
    inf = np.full((3, n, 1), np.inf)
    before = np.concatenate([inf, np.minimum.accumulate(bounds, axis=2)], axis=2)
    after = np.concatenate([np.minimum.accumulate(bounds[:, :, ::-1], axis=2)[:, :, ::-1], inf], 2)
    low = np.arange(n - width + 1)[:, None]
    j = low + np.arange(width)[None, :]
    return np.minimum(before[:, j, low], after[:, j, low + width])
