r"""Frozen pytrees of the data model: road, candidates, entities, counters, parameters, scenario.

Array fields are pytree data (traced under ``jit``); names and indices are static metadata.
Axis order: candidates ``K``, entities ``Q``, time steps ``T = p + 1``, polyline vertices ``V``.
Units: metres, seconds, radians (heading counter-clockwise from the +x axis).

Construct scenarios with :func:`jaxreasons.make_scenario`, which checks shapes, dtypes and
finiteness in Python and names the offending field; the dataclass constructors themselves do
no checking, because JAX rebuilds them from traced leaves.
"""

from __future__ import annotations

import copy
import dataclasses
import typing
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import jax
import jax.numpy as jnp
from jax import Array

_T = typing.TypeVar("_T")


def _static(**kwargs):
    return field(metadata={"static": True}, **kwargs)


@typing.dataclass_transform(frozen_default=True, field_specifiers=(field, _static))
def _pytree(cls: type[_T]) -> type[_T]:
    """A frozen dataclass registered as a pytree (``static`` fields as metadata).

    ``dataclass_transform`` lets type checkers and IDEs see the generated constructor.
    """
    return jax.tree_util.register_dataclass(dataclass(frozen=True)(cls))


LINE_KINDS: tuple[str, ...] = ("no_passing", "lane_line", "road_edge")


@_pytree
class Road:
    """The road: its lines, the lane width and an optional speed limit.

    - ``divider``: ``(V, 2)`` vertices ``[x, y]`` (m, ``V >= 2``) of format 1's dividing line,
      or ``None``. The own lane lies to its right (looking along it); the first and last
      segments extend beyond their end vertices as straight lines.
    - ``lane_width``: width of one lane, m.
    - ``lines``: further polylines ``(V_i, 2)`` in the direction of travel, of kind
      ``kinds[i]`` (``no_passing``, ``lane_line`` or ``road_edge``); they apply only alongside
      themselves (a point beyond an end vertex is not affected).
    - ``speed_limit``: m/s, or ``None``.
    - ``kinds``, ``road_on``: static, one per line; ``road_on[i]`` is ``"left"`` or ``"right"``,
      the side of a ``road_edge`` on which the road lies.
    - ``window``: static half-width $w$ of the bucketed nearest-segment search (each bucket
      of the line's chord coordinate tries $2w + 1$ segments and proves its answer against
      the rest, docs/reasons.md), chosen by :func:`jaxreasons.make_scenario` for its
      candidates; 0 searches every segment.
    """

    divider: Array | None
    lane_width: Array
    lines: tuple[Array, ...] = ()
    speed_limit: Array | None = None
    kinds: tuple[str, ...] = _static(default=())
    road_on: tuple[str, ...] = _static(default=())
    window: int = _static(default=0)

    def lines_of(self, kind: str) -> tuple[Array, ...]:
        return tuple(line for line, k in zip(self.lines, self.kinds, strict=True) if k == kind)


class CandidateMetadata(Mapping[str, Mapping[str, Any]]):
    """Free-form metadata per candidate name (a planner's costs, a sample's parameters), as
    read from ``candidates.NAME.metadata``; candidates without any are absent.

    Carried beside the arrays and never read by the reasons. It compares equal to every
    other :class:`CandidateMetadata` and hashes to one value, so it never keys the ``jit``
    cache: scenarios that differ only in metadata share one compiled kernel.
    """

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, Mapping[str, Any]] | None = None):
        self._items = {str(k): copy.deepcopy(dict(v)) for k, v in (items or {}).items()}

    def __getitem__(self, name: str) -> Mapping[str, Any]:
        return MappingProxyType(self._items[name])

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, CandidateMetadata)

    def __hash__(self) -> int:
        return hash(CandidateMetadata)

    def _program_key(self) -> tuple:
        return ()  # as for jit: never part of a stored program's key

    def __repr__(self) -> str:
        return f"CandidateMetadata({self._items!r})"

    def to_json(self) -> dict[str, dict[str, Any]]:
        """A deep copy as plain dicts."""
        return copy.deepcopy(self._items)


@_pytree
class Candidates:
    r"""Candidate ego trajectories $T_1..T_K$, each with $p+1$ states at $t_l = l\,\Delta t$.

    - ``x``, ``y``: ``(K, T)`` centre of the ego footprint, m.
    - ``heading``: ``(K, T)`` rad, counter-clockwise from the +x axis.
    - ``length``, ``width``: footprint size, m.
    - ``names``: static, one name per candidate.
    - ``v``, ``a``: ``(K, T)`` speed (m/s) and longitudinal acceleration (m/s^2), or ``None``
      to derive them from the positions (central differences, one-sided at the ends).
    - ``metadata``: static :class:`CandidateMetadata` (``candidates.NAME.metadata`` of a
      file), never read by the reasons and never a cause of recompiles.
    """

    x: Array
    y: Array
    heading: Array
    length: Array
    width: Array
    names: tuple[str, ...] = _static()
    v: Array | None = None
    a: Array | None = None
    metadata: CandidateMetadata = _static(default=CandidateMetadata())


@_pytree
class Entities:
    r"""Dynamic entities $E_1..E_Q$ (positions at the same time steps as the candidates).

    - ``x``, ``y``: ``(Q, T)`` reference points (footprint centres), m.
    - ``names``: static, one name per entity.
    - ``heading``: ``(Q, T)`` rad, or ``None`` (0).
    - ``length``, ``width``: ``(Q,)`` footprint size, m, or ``None`` (points).
    - ``valid``: ``(Q, T)`` 1 where the road user is in the scene, 0 where not, or ``None``
      (always); positions at invalid steps are finite placeholders that no reason reads.
    - ``types``: static, one type per entity (``cyclist``, ``pedestrian``, ``vehicle``, ...).
    - ``v``: ``(Q, T)`` speed, m/s, or ``None`` (derived from the positions).
    """

    x: Array
    y: Array
    names: tuple[str, ...] = _static()
    heading: Array | None = None
    length: Array | None = None
    width: Array | None = None
    valid: Array | None = None
    types: tuple[str, ...] = _static(default=())
    v: Array | None = None


@_pytree
class Initial:
    r"""Follow-time counters at $t_0$, carried over from the history before the candidates.

    - ``t_elapsed``: driver's follow time $t_{\text{elapsed},0}$, s.
    - ``t_follow``: cyclist's follow time $t_{\text{follow},0}$, s: a scalar (every entity)
      or ``(Q,)``, one counter per entity.
    """

    t_elapsed: Array
    t_follow: Array


PARAMETER_NAMES: tuple[str, ...] = (
    "k1",
    "k2",
    "k3",
    "k4",
    "d_th",
    "t_th",
    "d_driver",
    "t_driver",
    "k_edge",
    "k_speed",
    "k_comfort",
    "a_accel_max",
    "a_brake_max",
    "a_lat_max",
    "jerk_max",
    "k_headway",
    "t_headway",
    "t_ttc",
)
#: Parameters that divide (the comfort bounds): they must be > 0; every other one is >= 0.
POSITIVE_PARAMETERS: tuple[str, ...] = ("a_accel_max", "a_brake_max", "a_lat_max", "jerk_max")
PARAMETER_DEFAULTS: dict[str, float] = {
    "k1": 0.2,
    "k2": 0.2,
    "k3": 0.2,
    "k4": 0.2,
    "d_th": 10.0,
    "t_th": 5.0,
    "d_driver": 12.0,
    "t_driver": 8.0,
    "k_edge": 1.0,
    "k_speed": 0.3,
    "k_comfort": 0.5,
    "a_accel_max": 2.40,
    "a_brake_max": 4.05,
    "a_lat_max": 4.89,
    "jerk_max": 8.37,
    "k_headway": 0.5,
    "t_headway": 1.8,
    "t_ttc": 3.0,
}
PARAMETER_UNITS: dict[str, str] = {
    "k1": "1/m",
    "k2": "1/s",
    "k3": "1/m",
    "k4": "1/s",
    "d_th": "m",
    "t_th": "s",
    "d_driver": "m",
    "t_driver": "s",
    "k_edge": "1/m",
    "k_speed": "s/m",
    "k_comfort": "1",
    "a_accel_max": "m/s^2",
    "a_brake_max": "m/s^2",
    "a_lat_max": "m/s^2",
    "jerk_max": "m/s^3",
    "k_headway": "1/s",
    "t_headway": "s",
    "t_ttc": "s",
}


@_pytree
class Params:
    r"""Reason parameters, all traced scalars (a new value never recompiles).

    - ``k1``: policymaker penalty rate $k_1$, 1/m.
    - ``k2``: driver impatience rate $k_2$, 1/s.
    - ``k3``: cyclist safety rate $k_3$, 1/m.
    - ``k4``: cyclist comfort rate $k_4$, 1/s.
    - ``d_th``: cyclist distance threshold $d_{th}$, m.
    - ``t_th``: cyclist time threshold $t_{th}$, s.
    - ``d_driver``: driver distance threshold $d_{driver}$, m.
    - ``t_driver``: driver time threshold $t_{driver}$, s.
    - ``k_edge`` (1/m), ``k_speed`` (s/m), ``k_comfort`` (dimensionless), ``a_accel_max``,
      ``a_brake_max``, ``a_lat_max`` (m/s^2), ``jerk_max`` (m/s^3), ``k_headway`` (1/s),
      ``t_headway``, ``t_ttc`` (s): the reason library's, see docs/reasons.md.
    """

    k1: Array
    k2: Array
    k3: Array
    k4: Array
    d_th: Array
    t_th: Array
    d_driver: Array
    t_driver: Array
    k_edge: Array
    k_speed: Array
    k_comfort: Array
    a_accel_max: Array
    a_brake_max: Array
    a_lat_max: Array
    jerk_max: Array
    k_headway: Array
    t_headway: Array
    t_ttc: Array

    @classmethod
    def default(cls, dtype=None, **overrides: float) -> Params:
        """The defaults (:data:`PARAMETER_DEFAULTS`; the paper's: k = 0.2, d_th = 10 m,
        t_th = 5 s, d_driver = 12 m, t_driver = 8 s)."""
        return cls.checked(overrides, dtype or jnp.result_type(float), jnp.asarray)

    @classmethod
    def checked(cls, overrides: dict[str, float], dtype, leaf) -> Params:
        """The defaults with ``overrides``, checked, each made a leaf by ``leaf(value,
        dtype=dtype)`` (``jnp.asarray``, or ``np.asarray`` for host leaves)."""
        from jaxreasons._checks import check_parameters

        values = check_parameters({**PARAMETER_DEFAULTS, **overrides}, "parameters")
        return cls(**{k: leaf(values[k], dtype=dtype) for k in PARAMETER_NAMES})

    def replace(self, **changes) -> Params:
        """A copy with some parameters changed (values may be traced)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        return {k: float(getattr(self, k)) for k in PARAMETER_NAMES}


@_pytree
class Scenario:
    r"""Everything one evaluation needs.

    - ``dt``: time step $\Delta t$, s.
    - ``road``, ``candidates``, ``entities``, ``initial``, ``params``: as above.
    - ``weights``: agent weights $\mathbf w$, ``(n,)``, on the simplex.
    - ``cyclist``: static index of the entity the paper's reasons measure $d_{vc}$ to
      (-1: none, $d_{vc} = \infty$).
    - ``agents``: static agent model (names, reasons and $\alpha$), see :class:`jaxreasons.Agent`.
    - ``observed``: static, the name of the candidate that was actually chosen, or ``None``.
    - ``origin``: static ``(x, y)``, m (float64): the shift subtracted from every coordinate
      before the cast to the compute dtype (:func:`jaxreasons.make_scenario` re-centres).
    """

    dt: Array
    road: Road
    candidates: Candidates
    entities: Entities
    initial: Initial
    params: Params
    weights: Array
    cyclist: int = _static()
    agents: tuple = _static()
    observed: str | None = _static(default=None)
    origin: tuple[float, float] = _static(default=(0.0, 0.0))

    @property
    def agent_names(self) -> tuple[str, ...]:
        return tuple(agent.name for agent in self.agents)

    @property
    def candidate_names(self) -> tuple[str, ...]:
        return self.candidates.names

    @property
    def candidate_metadata(self) -> CandidateMetadata:
        """``candidates.NAME.metadata`` by candidate name (read-only)."""
        return self.candidates.metadata

    @property
    def num_steps(self) -> int:
        """$T = p + 1$, the number of time steps."""
        return int(self.candidates.x.shape[-1])

    def replace(self, **changes) -> Scenario:
        return dataclasses.replace(self, **changes)
