r"""Frozen pytrees of the data model: road, candidates, entities, counters, parameters, scenario.

Array fields are pytree data (traced under ``jit``); names and indices are static metadata.
Axis order: candidates ``K``, entities ``Q``, time steps ``T = p + 1``, polyline vertices ``V``.
Units: metres, seconds, radians (heading counter-clockwise from the +x axis).

Construct scenarios with :func:`jaxreasons.make_scenario`, which checks shapes, dtypes and
finiteness in Python and names the offending field; the dataclass constructors themselves do
no checking, because JAX rebuilds them from traced leaves.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
from jax import Array


def _pytree(cls):
    return jax.tree_util.register_dataclass(dataclass(frozen=True)(cls))


def _static(**kwargs):
    return field(metadata={"static": True}, **kwargs)


@_pytree
class Road:
    """The road: a dividing line (polyline in the direction of travel) and the lane width.

    The ego's own lane lies to the right of ``divider`` (looking along it).

    - ``divider``: ``(V, 2)`` vertices ``[x, y]``, m, ``V >= 2``. The first and last segments
      extend beyond their end vertices as straight lines.
    - ``lane_width``: width of one lane, m.
    """

    divider: Array
    lane_width: Array


@_pytree
class Candidates:
    r"""Candidate ego trajectories $T_1..T_K$, each with $p+1$ states at $t_l = l\,\Delta t$.

    - ``x``, ``y``: ``(K, T)`` centre of the ego footprint, m.
    - ``heading``: ``(K, T)`` rad, counter-clockwise from the +x axis.
    - ``length``, ``width``: footprint size, m.
    - ``names``: static, one name per candidate.
    """

    x: Array
    y: Array
    heading: Array
    length: Array
    width: Array
    names: tuple[str, ...] = _static()


@_pytree
class Entities:
    r"""Dynamic entities $E_1..E_Q$ (positions at the same time steps as the candidates).

    - ``x``, ``y``: ``(Q, T)`` reference points, m.
    - ``names``: static, one name per entity.
    """

    x: Array
    y: Array
    names: tuple[str, ...] = _static()


@_pytree
class Initial:
    r"""Follow-time counters at $t_0$, carried over from the history before the candidates.

    - ``t_elapsed``: driver's follow time $t_{\text{elapsed},0}$, s.
    - ``t_follow``: cyclist's follow time $t_{\text{follow},0}$, s.
    """

    t_elapsed: Array
    t_follow: Array


PARAMETER_NAMES: tuple[str, ...] = (
    "k1", "k2", "k3", "k4", "d_th", "t_th", "d_driver", "t_driver",
)
PARAMETER_DEFAULTS: dict[str, float] = {
    "k1": 0.2, "k2": 0.2, "k3": 0.2, "k4": 0.2,
    "d_th": 10.0, "t_th": 5.0, "d_driver": 12.0, "t_driver": 8.0,
}
PARAMETER_UNITS: dict[str, str] = {
    "k1": "1/m", "k2": "1/s", "k3": "1/m", "k4": "1/s",
    "d_th": "m", "t_th": "s", "d_driver": "m", "t_driver": "s",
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
    """

    k1: Array
    k2: Array
    k3: Array
    k4: Array
    d_th: Array
    t_th: Array
    d_driver: Array
    t_driver: Array

    @classmethod
    def default(cls, dtype=None, **overrides: float) -> Params:
        """The defaults (k = 0.2, d_th = 10 m, t_th = 5 s, d_driver = 12 m, t_driver = 8 s)."""
        from jaxreasons._checks import check_parameters

        values = check_parameters({**PARAMETER_DEFAULTS, **overrides}, "parameters")
        dtype = dtype or jnp.result_type(float)
        return cls(**{k: jnp.asarray(values[k], dtype=dtype) for k in PARAMETER_NAMES})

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
    - ``cyclist``: static index of the entity the paper's reasons measure $d_{vc}$ to.
    - ``agents``: static agent model (names, reasons and $\alpha$), see :class:`jaxreasons.Agent`.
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

    @property
    def agent_names(self) -> tuple[str, ...]:
        return tuple(agent.name for agent in self.agents)

    @property
    def candidate_names(self) -> tuple[str, ...]:
        return self.candidates.names

    @property
    def num_steps(self) -> int:
        """$T = p + 1$, the number of time steps."""
        return int(self.candidates.x.shape[-1])

    def replace(self, **changes) -> Scenario:
        return dataclasses.replace(self, **changes)
