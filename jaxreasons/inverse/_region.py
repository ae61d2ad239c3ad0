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
from jaxreasons.inverse import _geometry as geo
from jaxreasons.inverse._optim import start_bucket, starts
from jaxreasons.inverse._problem import (
    Problem,
    row_bucket,
    upper_bound_vertices,
)
from jaxreasons.inverse._query import REGION_FIELDS, QueryOptions, check, merged
from jaxreasons.inverse._search import Inconsistency, diagnose, search, strict_point
from jaxreasons.inverse._search import resolution as judge_resolution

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
    - ``consistent``: whether some weight explains everything under the tie rule of ``dtype``
      (a candidate that wins nowhere in the open simplex, a tie on an edge where $B = 0$
      included, is never consistent).
    - ``status``: ``"consistent"``; ``"unresolvable"`` when nothing is consistent in ``dtype``
      but some weight (at least $10^{-4}$ inside the simplex, ``unresolved_weight``) has
      every observed candidate ahead, tied or behind by less than the tie band of
      ``resolution``: the scores as given cannot tell, so this is no inconsistency; or
      ``"inconsistent"``, with ``inconsistency`` (least-violating weight, minimal conflicting
      set).
    - ``dtype``: the dtype whose tie band decided (default float64); ``resolution``: the
      precision the scores came in (the coarser of the scores' dtype and ``dtype``).
    - ``unresolved``: the observations that ``resolution`` cannot resolve: consistent, they
      lead by less than its tie band at every consistent weight where the others lead by
      more; unresolvable, they need the band. Empty when every observation is resolved.
    - ``note``: one sentence for reports when ``unresolved`` is not empty.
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
    status: str = ""
    dtype: str = "float64"
    resolution: str = "float64"
    unresolved: tuple[str, ...] = ()
    unresolved_weight: np.ndarray | None = None

    def __post_init__(self):
        if not self.status:
            status = "consistent" if self.consistent else "inconsistent"
            object.__setattr__(self, "status", status)

    @property
    def note(self) -> str | None:
        """A sentence for reports on what the scores' precision cannot resolve."""
        if not self.unresolved and self.status != "unresolvable":
            return None
        which = "; ".join(self.unresolved) or "some"
        res = self.resolution
        if self.status == "unresolvable":
            return (
                f"unresolvable in {res} (the precision the scores came in): no weight explains "
                f"every observation in {self.dtype}, but at the unresolved weight every "
                f"observation is explained or within {res}'s tie band, {which} only within it; "
                "the scores as given cannot tell, so this is not an inconsistency"
            )
        return (
            f"unresolvable in {res} (the precision the scores came in): consistent in "
            f"{self.dtype} arithmetic on the given scores, but {which} lead by less than "
            f"{res}'s tie band wherever the other observations are resolved"
        )

    def to_dict(self, max_points: int = 200) -> dict:
        step = max(1, len(self.points) // max_points) if len(self.points) else 1
        return {
            "agent_names": list(self.agent_names),
            "observations": list(self.observations),
            "consistent": self.consistent,
            "status": self.status,
            "dtype": self.dtype,
            "resolution": self.resolution,
            "unresolved": list(self.unresolved),
            "unresolved_weight": None
            if self.unresolved_weight is None
            else np.asarray(self.unresolved_weight).tolist(),
            "note": self.note,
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
        dirichlet_samples(seed + 1, problem.n, num_samples, dtype=problem.search_dtype)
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
    itemsize = problem.search_dtype.itemsize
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
    options: QueryOptions | None = None,
    **keywords: Any,
) -> ConsistentRegion:
    r"""Every weight $\mathbf w$ on the simplex under which the observed candidate(s) win.

    **Main arguments:**

    - ``agent_scores``, ``observed``: one scene: $S$ ``(K, n)`` (or a
      :class:`jaxreasons.Scenario`) and the chosen candidate's index or name (``None``: the
      scenario's own observed choice).
    - ``scenes``: instead, any number of scenes, ``[inverse.Scene(scores, observed), ...]``.
    - ``options``: an :class:`~jaxreasons.inverse.QueryOptions`; or its fields as keywords
      (``threshold``, ``bounds``, ``orderings``, ``names``, ``agent_names``,
      ``balance_variant``, ``w_star``, ``phi``, ``dtype``, ``num_starts`` (default 1,024),
      ``steps`` (default 400), ``seed``, ``lattice``, ``resolution``, ``num_samples``,
      ``oversize``), each overriding the field of ``options``.

    The region is decided in ``dtype`` (default float64). The scores are also judged at the
    precision they came in (float32 arrays, or a scenario's scores with x64 off): an
    observation whose chosen candidate leads its runner-up by less than that dtype's tie band
    at every consistent weight is named in ``unresolved``; where nothing is consistent but
    every observation is explained within that band, the answer is ``status =
    "unresolvable"``, never ``"inconsistent"`` (see :class:`ConsistentRegion`).

    Sizes whose memory or estimated time do not fit are refused. ``oversize``: when the exact
    polytope could exceed 1,000,000 vertices (McMullen's bound, estimated up front):
    ``"monte-carlo"`` (default) skips it (the area is then the uniform-sample estimate with
    its standard error, and ``exact_skipped`` is true); ``"raise"`` refuses in one line naming
    the bound.

    **Returns:** a :class:`ConsistentRegion`.
    """
    opts = merged("consistent_region", REGION_FIELDS, options, keywords)
    q = check("region", agent_scores, observed, scenes, opts)
    problem, agents = q.problem, q.agents
    mode = _checks.string(opts.oversize, "oversize", choices=("raise", "monte-carlo"))
    n = problem.n
    num_starts, steps, seed = q.num_starts, q.steps, q.seed
    lattice = _checks.integer(opts.lattice, "lattice", minimum=0) if n == 3 else 0
    resolution = _checks.integer(opts.resolution, "resolution")
    num_samples = _checks.integer(opts.num_samples, "num_samples")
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
    start = starts(n, num_starts, seed, problem.search_dtype, lattice)
    interior = strict_point(problem) if problem.linear else None
    cells, method = classify_cells(problem, resolution, num_samples, seed)
    if problem.linear and interior is None:
        # the margin program proves that nothing wins anywhere: no search, no raster to
        # classify (the resolution check below still looks within the tie band)
        points = np.zeros((0, n), problem.dtype)
        loss = np.zeros(0)
        ok = np.zeros(0, bool)
        mask = np.zeros(len(cells), bool)
    else:
        points, loss, ok = search(problem, start, steps)
        points = np.asarray(points)
        mask = problem.consistent(cells)
    verified = np.asarray(points[np.asarray(ok, bool)]).astype(problem.dtype)
    if interior is not None and problem.consistent(interior[None])[0]:
        verified = np.concatenate([verified, interior[None].astype(problem.dtype)])
    consistent = bool(len(verified) or mask.any())
    judged = judge_resolution(problem, consistent)
    if not consistent and judged.weight is not None:
        extra = judged.weight[None].astype(problem.dtype)
        if problem.consistent(extra)[0]:  # a set too thin for the searches and the raster
            verified, consistent = extra, True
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
    status = "consistent" if consistent else "inconsistent"
    inconsistency = unresolved_weight = None
    if not consistent and judged.within_band:
        status, unresolved_weight = "unresolvable", judged.weight
    elif not consistent:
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
        status=status,
        dtype=problem.dtype.name,
        resolution=judged.dtype.name,
        unresolved=tuple(problem.items[s] for s in judged.unresolved),
        unresolved_weight=unresolved_weight,
    )
