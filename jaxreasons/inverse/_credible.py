r"""The Wald (Laplace) region of a logit fit's weight on the simplex: the noisy-choice
counterpart of the consistent region (:func:`jaxreasons.inverse.max_likelihood`,
:meth:`LikelihoodFit.region`; the method is in ``_likelihood``'s docstring)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from jaxreasons.inverse import _logit


@dataclass(frozen=True, eq=False)
class CredibleRegion:
    r"""A Wald (Laplace) region of $\mathbf w$ at ``level``, on the simplex.

    - ``center`` $\hat{\mathbf w}$; ``covariance`` ``(n, n)`` of $\hat{\mathbf w}$ (rank
      $n - 1$); ``quantile`` $\chi^2_{n-1}(\text{level})$: $\mathbf w$ is inside where
      $(\mathbf w - \hat{\mathbf w})^\top \mathrm{Cov}^+(\mathbf w - \hat{\mathbf w}) \le$
      ``quantile`` (:meth:`contains`).
    - ``intervals`` ``(n, 2)``: each weight's marginal interval $\hat w_i \pm z\sigma_i$ at
      ``level``, clipped to [0, 1].
    - ``polygon`` (``n = 3``): ``(m, 3)`` weights tracing the ellipse's boundary clipped to
      the simplex, for the ternary map; ``None`` for other ``n``.
    """

    level: float
    center: np.ndarray
    covariance: np.ndarray
    quantile: float
    intervals: np.ndarray
    polygon: np.ndarray | None
    agent_names: tuple[str, ...]

    def distance(self, weights: Any) -> np.ndarray:
        """The squared Mahalanobis distance of each weight ``(..., n)`` from the center."""
        w = np.asarray(weights, np.float64)
        diff = w - self.center
        prec = np.linalg.pinv(self.covariance, hermitian=True, rcond=1e-12)
        return np.einsum("...i,ij,...j->...", diff, prec, diff)

    def contains(self, weights: Any) -> np.ndarray:
        """Whether each weight ``(..., n)`` lies in the region."""
        return self.distance(weights) <= self.quantile

    def to_dict(self) -> dict:
        return {
            "level": self.level,
            "center": self.center.tolist(),
            "covariance": self.covariance.tolist(),
            "quantile": self.quantile,
            "intervals": {
                a: [float(lo), float(hi)] for a, (lo, hi) in zip(self.agent_names, self.intervals)
            },
            "polygon": None if self.polygon is None else self.polygon.tolist(),
        }


def _clip_polygon(points: np.ndarray) -> np.ndarray:
    """Clip a closed polygon of barycentric points ``(m, 3)`` to the simplex (each
    coordinate >= 0; Sutherland-Hodgman against the three edges)."""
    out = points
    for i in range(points.shape[1]):
        if len(out) == 0:
            break
        kept = []
        for j in range(len(out)):
            a, b = out[j - 1], out[j]
            ina, inb = a[i] >= 0, b[i] >= 0
            if ina != inb:
                t = a[i] / (a[i] - b[i])
                cross = a + t * (b - a)
                cross[i] = 0.0
                kept.append(cross)
            if inb:
                kept.append(b)
        out = np.asarray(kept).reshape(-1, points.shape[1])
    return out


def wald_region(
    center: np.ndarray, cov: np.ndarray, level: float, agents: tuple[str, ...], points: int = 96
) -> CredibleRegion:
    """The :class:`CredibleRegion` of a simplex estimate with covariance ``cov``."""
    n = len(center)
    level = _logit.check_level(level)
    quantile = _logit.chi2_quantile(level, n - 1)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    half = _logit.z_value(level) * sd
    intervals = np.clip(np.stack([center - half, center + half], axis=1), 0.0, 1.0)
    polygon = None
    if n == 3:
        # an orthonormal basis of the simplex's tangent plane {x : sum x = 0}
        basis = np.linalg.svd(np.eye(3) - 1.0 / 3.0)[0][:, :2]
        inner = basis.T @ cov @ basis
        vals, vecs = np.linalg.eigh(0.5 * (inner + inner.T))
        radii = np.sqrt(np.clip(vals, 0.0, None) * quantile)
        t = np.linspace(0.0, 2 * np.pi, points, endpoint=False)
        circle = np.stack([np.cos(t), np.sin(t)], axis=1) * radii
        ring = center + (circle @ vecs.T) @ basis.T
        polygon = _clip_polygon(ring)
        polygon = polygon / polygon.sum(axis=1, keepdims=True)
    return CredibleRegion(level, center, cov, quantile, intervals, polygon, agents)
