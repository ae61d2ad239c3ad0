r"""The options every hard-inverse query takes, in one frozen object, and the one body that
checks them and builds the query's problem.

:func:`~jaxreasons.inverse.consistent_region`, :func:`~jaxreasons.inverse.minimal_shift` and
:func:`~jaxreasons.inverse.most_balanced` take the scenes (``agent_scores`` and ``observed``, or
``scenes``) and then either ``options=QueryOptions(...)`` or the same fields as keywords (a
keyword overrides the field of ``options``). Each query reads the fields it needs
(:data:`REGION_FIELDS`, :data:`POINT_FIELDS`); a keyword that it does not read is refused as
Python refuses an unknown keyword, while an options object may carry every field and be
passed to all three.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from jaxreasons import _checks
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BalanceVariant
from jaxreasons.inverse._problem import Problem, build
from jaxreasons.inverse._scenes import scene_list

#: Default distance of a point answer from the simplex boundary (weight units).
EDGE_MARGIN = 1e-4


@dataclass(frozen=True)
class QueryOptions:
    r"""The options of the hard-inverse queries (every field keyword-only, all optional).

    **The question:**

    - ``threshold``: $\theta \in [0, 1]$: also require $B(\mathbf w)\,S_o\cdot\mathbf w \ge
      \theta$ (a number, or one per scene). Makes the set non-convex.
    - ``bounds``: ``{agent: (lo, hi)}`` or ``n`` pairs in [0, 1]; ``orderings``: pairs
      ``(i, j)`` meaning $w_i \ge w_j$ (e.g. ``[("cyclist", "driver")]``).
    - ``names`` (candidate names of the one scene), ``agent_names`` (default the paper's three
      for $n = 3$), ``phi`` (temporal aggregation for scenarios).
    - ``balance_variant``, ``w_star``: the balance $B$ (see :func:`jaxreasons.balance`).
    - ``dtype``: the dtype whose tie band decides a winner. Default float64: weight-space work
      is on small ``(K, n)`` matrices, so it runs in float64 (NumPy and SciPy on the host; the
      JAX searches in float64 where ``jax_enable_x64`` is on, else in float32, every end point
      then checked in float64). Whatever it is, the scores are also judged at the precision
      they came in (see :class:`~jaxreasons.inverse.ConsistentRegion`, ``unresolved``).

    **The searches:** ``num_starts`` (Dirichlet starts; default 1,024 for the region, 64 for
    the point queries), ``steps`` (dual-ascent or Adam steps per start; default 400 for the
    region, 1,500 for the point queries), ``seed``.

    **The region only:** ``lattice`` (plus a simplex lattice of this many divisions, $n = 3$),
    ``resolution`` (the raster for $n = 3$, $D^2$ cells), ``num_samples`` (Monte Carlo samples
    for $n > 3$), ``oversize`` (``"monte-carlo"`` or ``"raise"``: when the exact polytope could
    exceed 1,000,000 vertices).

    **The point queries only:** ``reference`` ($\mathbf r$, ``n`` weights summing to 1,
    default $1/n$), ``edge_margin`` ($m$, weight units, default $10^{-4}$).
    """

    threshold: Any = None
    bounds: Any = None
    orderings: Any = None
    names: Any = None
    agent_names: Any = None
    balance_variant: BalanceVariant = "formula"
    w_star: Any = None
    phi: str = "mean"
    dtype: Any = None
    num_starts: int | None = None
    steps: int | None = None
    seed: int = 0
    lattice: int = 30
    resolution: int = 200
    num_samples: int = 20_000
    oversize: str = "monte-carlo"
    reference: Any = None
    edge_margin: float = EDGE_MARGIN


_COMMON = (
    "threshold",
    "bounds",
    "orderings",
    "names",
    "agent_names",
    "balance_variant",
    "w_star",
    "phi",
    "dtype",
    "num_starts",
    "steps",
    "seed",
)
#: The fields :func:`~jaxreasons.inverse.consistent_region` reads.
REGION_FIELDS = _COMMON + ("lattice", "resolution", "num_samples", "oversize")
#: The fields :func:`~jaxreasons.inverse.minimal_shift` and
#: :func:`~jaxreasons.inverse.most_balanced` read.
POINT_FIELDS = _COMMON + ("reference", "edge_margin")
#: The search defaults ``(num_starts, steps)`` of each kind of query.
DEFAULTS = {"region": (1024, 400), "point": (64, 1500)}


@dataclass(frozen=True)
class Checked:
    """A query's checked options and its problem: what every query body starts from."""

    problem: Problem
    agents: tuple[str, ...]
    options: QueryOptions
    num_starts: int
    steps: int
    seed: int


def merged(
    query: str, fields: tuple[str, ...], options: QueryOptions | None, keywords: dict
) -> QueryOptions:
    """``options`` (default all defaults) with ``keywords`` over it; a keyword the query does
    not read is a ``TypeError``, as for any Python function."""
    if options is None:
        options = QueryOptions()
    elif not isinstance(options, QueryOptions):
        raise InputError("options", "an inverse.QueryOptions", type(options).__name__)
    for key in keywords:
        if key not in fields:
            raise TypeError(f"{query}() got an unexpected keyword argument {key!r}")
    return dataclasses.replace(options, **keywords) if keywords else options


def check(
    kind: str, agent_scores: Any, observed: Any, scenes: Any, options: QueryOptions
) -> Checked:
    """The one body of every query's input side: the scenes, the priors, the balance and the
    dtypes resolved into a :class:`Problem`, and the search sizes checked."""
    items = scene_list(agent_scores, observed, scenes, options.names)
    problem, agents = build(
        items,
        agent_names=options.agent_names,
        threshold=options.threshold,
        bounds=options.bounds,
        orderings=options.orderings,
        balance_variant=options.balance_variant,
        w_star=options.w_star,
        phi=options.phi,
        dtype=options.dtype,
    )
    default_starts, default_steps = DEFAULTS[kind]
    num_starts = options.num_starts if options.num_starts is not None else default_starts
    steps = options.steps if options.steps is not None else default_steps
    return Checked(
        problem,
        agents,
        options,
        _checks.integer(num_starts, "num_starts"),
        _checks.integer(steps, "steps"),
        _checks.integer(options.seed, "seed", minimum=0),
    )
