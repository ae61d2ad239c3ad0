r"""The consistent region: every weight under which the observed candidate(s) win.

The gradient side projects many starts onto the set (:mod:`jaxreasons.inverse._search`); the
exact side classifies a raster ($n = 3$) or uniform samples ($n > 3$) by the one tie rule and,
without a threshold, computes the set's closure exactly as a polytope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from jaxreasons import _checks
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BalanceVariant
from jaxreasons.inverse import _geometry as geo
from jaxreasons.inverse._optim import start_bucket, starts
from jaxreasons.inverse._problem import (
    Problem,
    build,
    row_bucket,
    upper_bound_vertices,
)
from jaxreasons.inverse._scenes import scene_list
from jaxreasons.inverse._search import Inconsistency, diagnose, search, strict_point

#: Largest exact polytope attempted: vertices by McMullen's upper bound, estimated up front.
MAX_EXACT_VERTICES = 1_000_000
#: Largest estimated run time of one query before it is refused (s), at the assumed rate below.
MAX_SECONDS = 3600.0
#: Assumed sustained arithmetic rate of the host for the time estimates (flop/s).
ASSUMED_FLOPS = 5e9

Oversize = Literal["raise", "monte-carlo"]


@dataclass(frozen=True)
class ConsistentRegion:
    r"""The set of weights consistent with the observations, as recovered and exactly.

    - ``points``: ``(N, n)`` gradient-recovered weights, each verified consistent by exact
      forward evaluation (the one tie rule).
    - ``area``: fraction of the simplex, from the verified raster ($n = 3$, ``area_method =
      "raster"``, $D^2$ equal-area cells) or uniform samples (``"monte-carlo"``, with standard
      error ``area_se``).
    - ``boundary``: $n = 3$ without a threshold: the convex hull of ``points`` (``(V, 3)``,
      the gradient-recovered region); otherwise ``None`` (see ``outline``).
    - ``outline``: $n = 3$: segments ``(E, 2, 3)`` bounding the verified raster mask.
    - ``cells``, ``mask``: the raster cell centroids (or samples) and their exact classification.
    - ``linear``: no threshold, so the set is a convex polytope; then ``exact_vertices`` and
      ``exact_area`` (its closure) and ``iou`` (gradient hull vs exact polytope, $n = 3$) are
      filled in, unless the polytope was too large (``exact_skipped``, see ``oversize``).
    - ``consistent``: whether some weight explains everything under the tie rule (a candidate
      that wins nowhere in the open simplex, a tie on an edge where $B = 0$ included, is never
      consistent); if not, ``inconsistency``.
    """

    points: np.ndarray
    area: float
    area_se: float | None
    area_method: str
    boundary: np.ndarray | None
    outline: np.ndarray | None
    cells: np.ndarray
    mask: np.ndarray
    linear: bool
    exact_vertices: np.ndarray | None
    exact_area: float | None
    iou: float | None
    consistent: bool
    inconsistency: Inconsistency | None
    agent_names: tuple[str, ...]
    observations: tuple[str, ...]
    num_starts: int
    exact_skipped: bool = False
    problem: Problem | None = field(default=None, repr=False)

    def to_dict(self, max_points: int = 200) -> dict:
        step = max(1, len(self.points) // max_points) if len(self.points) else 1
        return {
            "agent_names": list(self.agent_names),
            "observations": list(self.observations),
            "consistent": self.consistent,
            "area": self.area,
            "area_se": self.area_se,
            "area_method": self.area_method,
            "linear": self.linear,
            "exact_skipped": self.exact_skipped,
            "exact_area": self.exact_area,
            "iou_gradient_vs_exact": self.iou,
            "exact_vertices": None if self.exact_vertices is None else self.exact_vertices.tolist(),
            "boundary": None if self.boundary is None else self.boundary.tolist(),
            "num_points": int(len(self.points)),
            "num_starts": self.num_starts,
            "points_sample": self.points[::step].tolist(),
            "inconsistency": None if self.inconsistency is None else self.inconsistency.to_dict(),
        }


def classify_cells(problem: Problem, resolution: int, num_samples: int, seed: int):
    """The raster cells ($n = 3$) or uniform samples ($n > 3$) and the area method."""
    if problem.n == 3:
        cells, _, _ = geo.triangle_cells(resolution)
        return np.asarray(cells).astype(problem.dtype), "raster"
    from jaxreasons.weights._simplex import dirichlet_samples

    return np.asarray(
        dirichlet_samples(seed + 1, problem.n, num_samples, dtype=problem.dtype)
    ), "monte-carlo"


def start_count(n: int, num_starts: int, lattice: int) -> int:
    """How many starts a search runs: Dirichlet starts, the lattice and the edge rows."""
    if not lattice:
        return num_starts
    return num_starts + math.comb(lattice + n - 1, n - 1) + math.comb(n, 2) * (8 * lattice + 1)


def preflight(
    problem: Problem,
    *,
    num_starts: int,
    steps: int,
    lattice: int,
    cells: int | None = None,
    cells_field: str = "resolution",
    cells_value: int = 0,
) -> None:
    """Refuse, in one line naming the field, a size whose memory or time would not fit."""
    n, m = problem.n, bucket_rows(problem)
    itemsize = problem.dtype.itemsize
    count = start_bucket(start_count(n, num_starts, lattice))
    _checks.fits_memory("num_starts", num_starts, count * (6 * m + 8 * n) * itemsize)
    seconds = float(count) * steps * m * n * 12 / ASSUMED_FLOPS
    if seconds > MAX_SECONDS:
        raise InputError(
            "steps",
            f"a search estimated under {MAX_SECONDS:g} s",
            f"{steps:,} steps x {count:,} starts x {m} rows: about {seconds:.3g} s",
        )
    if cells is not None:
        total_k = sum(s.scores.shape[0] for s in problem.scenes)
        _checks.fits_memory(cells_field, cells_value, float(cells) * (4 * n + 2) * 8)
        seconds = float(cells) * total_k * n * 4 / ASSUMED_FLOPS
        if seconds > MAX_SECONDS:
            raise InputError(
                cells_field,
                f"a classification estimated under {MAX_SECONDS:g} s",
                f"{cells_value:,} ({cells:,} points x {total_k:,} candidates): "
                f"about {seconds:.3g} s",
            )


def bucket_rows(problem: Problem) -> int:
    return row_bucket(len(problem.row_item)) + len(problem.thr_item)


def exact_polytope_or_skip(problem: Problem, oversize: str):
    """The exact polytope ``(vertices, area)``, or ``None`` when McMullen's bound on its
    vertices exceeds :data:`MAX_EXACT_VERTICES` and ``oversize == "monte-carlo"``."""
    G = problem.G  # already the facets of each scene's region, plus the priors
    estimate = upper_bound_vertices(len(G) + problem.n, problem.n - 1)
    if estimate > MAX_EXACT_VERTICES:
        if oversize == "monte-carlo":
            return None
        raise InputError(
            "oversize",
            f"an exact polytope of at most {MAX_EXACT_VERTICES:,} "
            "vertices (or oversize='monte-carlo')",
            f"up to {estimate:,} vertices from {len(G)} constraints in {problem.n - 1} dimensions",
        )
    return problem.exact_polytope()


def consistent_region(
    agent_scores: Any = None,
    observed: Any = None,
    *,
    scenes: Any = None,
    threshold: Any = None,
    bounds: Any = None,
    orderings: Any = None,
    names: Any = None,
    agent_names: Any = None,
    balance_variant: BalanceVariant = "formula",
    w_star: Any = None,
    num_starts: int = 1024,
    lattice: int = 30,
    steps: int = 400,
    resolution: int = 200,
    num_samples: int = 20_000,
    seed: int = 0,
    phi: str = "mean",
    dtype: Any = None,
    oversize: Oversize = "monte-carlo",
) -> ConsistentRegion:
    r"""Every weight $\mathbf w$ on the simplex under which the observed candidate(s) win.

    **Main arguments:**

    - ``agent_scores``, ``observed``: one scene: $S$ ``(K, n)`` (or a
      :class:`jaxreasons.Scenario`) and the chosen candidate's index or name (``None``: the
      scenario's own observed choice).
    - ``scenes``: instead, any number of scenes, ``[inverse.Scene(scores, observed), ...]``.
    - ``threshold``: $\theta \in [0, 1]$: also require $B(\mathbf w)\,S_o\cdot\mathbf w \ge
      \theta$ (a number, or one per scene). Makes the set non-convex.
    - ``bounds``: ``{agent: (lo, hi)}`` or ``n`` pairs in [0, 1]; ``orderings``: pairs
      ``(i, j)`` meaning $w_i \ge w_j$ (e.g. ``[("cyclist", "driver")]``).

    **Other arguments (keyword-only):**

    - ``names`` (candidate names of the one scene), ``agent_names`` (default the paper's three
      for $n = 3$), ``phi`` (temporal aggregation for scenarios).
    - ``balance_variant``, ``w_star``: the balance $B$ (see :func:`jaxreasons.balance`).
    - ``num_starts`` (Dirichlet starts), ``lattice`` (plus a simplex lattice of this many
      divisions, $n = 3$), ``steps`` (dual-ascent or Adam steps per start), ``seed``.
    - ``resolution``: the raster for $n = 3$ ($D^2$ cells); ``num_samples``: Monte Carlo
      samples for $n > 3$. Sizes whose memory or estimated time do not fit are refused.
    - ``dtype``: the compute dtype (default float64 with x64, else float32).
    - ``oversize``: when the exact polytope could exceed 1,000,000 vertices (McMullen's bound,
      estimated up front): ``"monte-carlo"`` (default) skips it (the area is then the
      uniform-sample estimate with its standard error, and ``exact_skipped`` is true);
      ``"raise"`` refuses in one line naming the bound.

    **Returns:** a :class:`ConsistentRegion`.
    """
    items = scene_list(agent_scores, observed, scenes, names)
    problem, agents = build(
        items,
        agent_names=agent_names,
        threshold=threshold,
        bounds=bounds,
        orderings=orderings,
        balance_variant=balance_variant,
        w_star=w_star,
        phi=phi,
        dtype=dtype,
    )
    mode = _checks.string(oversize, "oversize", choices=("raise", "monte-carlo"))
    n = problem.n
    num_starts = _checks.integer(num_starts, "num_starts")
    steps = _checks.integer(steps, "steps")
    lattice = _checks.integer(lattice, "lattice", minimum=0) if n == 3 else 0
    resolution = _checks.integer(resolution, "resolution")
    num_samples = _checks.integer(num_samples, "num_samples")
    cells_count = resolution**2 if n == 3 else num_samples
    preflight(
        problem,
        num_starts=num_starts,
        steps=steps,
        lattice=lattice,
        cells=cells_count,
        cells_field="resolution" if n == 3 else "num_samples",
        cells_value=resolution if n == 3 else num_samples,
    )
    exact = exact_polytope_or_skip(problem, mode) if problem.linear else None
    start = starts(n, num_starts, seed, problem.dtype, lattice)
    points, loss, ok = search(problem, start, steps)
    verified = points[ok]
    interior = strict_point(problem) if problem.linear else None
    if interior is not None and problem.consistent(interior[None])[0]:
        verified = np.concatenate([verified, interior[None].astype(verified.dtype)])
    cells, method = classify_cells(problem, resolution, num_samples, seed)
    mask = problem.consistent(cells)
    area = float(mask.mean())
    area_se = None if method == "raster" else float(math.sqrt(area * (1 - area) / mask.size))
    boundary = outline = None
    if n == 3:
        outline = geo.raster_outline(mask, resolution)
        if problem.linear and len(verified):
            boundary = geo.convex_hull3(verified)
    exact_vertices = exact_area = iou = None
    if exact is not None:
        exact_vertices, exact_area = exact
        if n == 3:
            iou = geo.polygon_iou3(
                boundary if boundary is not None else np.zeros((0, 3)), exact_vertices
            )
    consistent = bool(len(verified) or mask.any())
    inconsistency = None
    if not consistent:
        inconsistency = diagnose(problem, points, loss, cells, start, steps)
    return ConsistentRegion(
        points=verified,
        area=area,
        area_se=area_se,
        area_method=method,
        boundary=boundary,
        outline=outline,
        cells=np.asarray(cells),
        mask=mask,
        linear=problem.linear,
        exact_vertices=exact_vertices,
        exact_area=exact_area,
        iou=iou,
        consistent=consistent,
        inconsistency=inconsistency,
        agent_names=agents,
        observations=problem.items,
        num_starts=int(start.shape[0]),
        exact_skipped=problem.linear and exact is None,
        problem=problem,
    )
