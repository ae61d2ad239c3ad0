r"""Plane polylines in arc-length form, for the adapters (NumPy, float64).

A polyline is an ``(M, 2)`` array of vertices in metres. Its arc length $s$ runs from 0 at the
first vertex; the signed lateral offset $d$ of a point is positive to the left of the direction
of travel.
"""

from __future__ import annotations

import numpy as np

from jaxreasons._errors import InputError

#: Most vertices a resampled reference path may have (1,000 km at the default 0.5 m spacing):
#: a longer one is a unit or data error, and its arrays would not fit in memory.
MAX_PATH_VERTICES = 2_000_000


def drop_repeats(points: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """The vertices without consecutive duplicates (closer than ``tol`` m)."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return points
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], step > tol])
    return points[keep]


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length at each vertex, m."""
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(step)])


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Vertices every ``spacing`` m along the polyline (both ends kept)."""
    points = drop_repeats(points)
    s = arc_length(points)
    if not (np.isfinite(s[-1]) and s[-1] / spacing <= MAX_PATH_VERTICES):
        raise InputError(
            "road",
            f"a reference line (lane centre) of finite length up to "
            f"{MAX_PATH_VERTICES * spacing / 1000:,.0f} km",
            f"{s[-1]:.4g} m",
        )
    n = max(int(np.ceil(s[-1] / spacing)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])])


def smooth(points: np.ndarray, passes: int = 3) -> np.ndarray:
    """Three-point moving averages, ends fixed: removes the kinks of a coarse polyline, so
    headings and curvature along it are continuous."""
    p = np.asarray(points, dtype=float).copy()
    for _ in range(passes):
        if len(p) < 3:
            break
        p[1:-1] = 0.25 * p[:-2] + 0.5 * p[1:-1] + 0.25 * p[2:]
    return p


class Path:
    r"""A reference path: position and heading as functions of arc length $s$.

    Built from a polyline resampled every ``spacing`` m and smoothed; ``frame(s, d)`` maps
    Frenet coordinates to the plane, ``project(xy)`` the reverse (nearest segment).
    """

    def __init__(self, points: np.ndarray, spacing: float = 0.5):
        pts = smooth(resample(points, spacing))
        self.points = pts
        self.s = arc_length(pts)
        seg = np.diff(pts, axis=0)
        seg_heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
        mid = 0.5 * (self.s[1:] + self.s[:-1])
        # heading at the segment midpoints, interpolated linearly between them
        self._mid, self._heading = mid, seg_heading
        self.length = float(self.s[-1])
        self._kappa = np.gradient(self.heading(self.s), self.s) if len(self.s) > 1 else np.zeros(1)

    def curvature(self, s: np.ndarray) -> np.ndarray:
        """Curvature of the path at arc length ``s``, 1/m (0 beyond the ends)."""
        s = np.asarray(s, dtype=float)
        inside = (s >= 0.0) & (s <= self.length)
        return np.where(inside, np.interp(s, self.s, self._kappa), 0.0)

    def heading(self, s: np.ndarray) -> np.ndarray:
        return np.interp(s, self._mid, self._heading)

    def position(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.interp(s, self.s, self.points[:, 0]), np.interp(s, self.s, self.points[:, 1])

    def frame(self, s: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Plane coordinates of Frenet $(s, d)$, m. Beyond the ends the path continues straight."""
        s = np.asarray(s, dtype=float)
        d = np.asarray(d, dtype=float)
        sc = np.clip(s, 0.0, self.length)
        x, y = self.position(sc)
        h = self.heading(sc)
        over = s - sc
        c, si = np.cos(h), np.sin(h)
        return x + over * c - d * si, y + over * si + d * c

    def project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frenet $(s, d)$ of points ``(N, 2)``: arc length of the nearest point on the path and
        the signed offset (positive to the left)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        a = self.points[:-1][None]
        ab = np.diff(self.points, axis=0)[None]
        ap = xy[:, None, :] - a
        denom = np.maximum(np.sum(ab * ab, axis=-1), 1e-12)
        u = np.clip(np.sum(ap * ab, axis=-1) / denom, 0.0, 1.0)
        foot = a + u[..., None] * ab
        dist = np.linalg.norm(xy[:, None, :] - foot, axis=-1)
        j = np.argmin(dist, axis=1)
        rows = np.arange(len(xy))
        seg_len = np.sqrt(denom[0, j])
        s = self.s[j] + u[rows, j] * seg_len
        cross = ab[0, j, 0] * ap[rows, j, 1] - ab[0, j, 1] * ap[rows, j, 0]
        d = np.sign(cross) * dist[rows, j]
        return s, d


def heading_from_path(x: np.ndarray, y: np.ndarray, fallback: float) -> np.ndarray:
    """Direction of travel at each sample: forward differences, the last repeating the previous;
    a step shorter than 1 mm carries the last defined heading (``fallback`` before the first)."""
    dx, dy = np.diff(x), np.diff(y)
    moving = np.hypot(dx, dy) > 1e-3
    out = np.empty(len(x))
    last = fallback
    for i in range(len(x) - 1):
        if moving[i]:
            last = float(np.arctan2(dy[i], dx[i]))
        out[i] = last
    out[-1] = out[-2] if len(x) > 1 else fallback
    return out
