r"""The static facts of an agent model, built once per model and shared.

Axis order: reasons ``R`` (flat, in agent order), agents ``n``.

:func:`agent_model` derives, from a tuple of :class:`~jaxreasons.engine.Agent`, the flat reasons,
the agent that owns each, the flat $\alpha$ (each agent's own, or equal over its reasons), the
names and the reason-to-agent membership $M$ (``(R, n)``, $\alpha_{ib}$ in its agent's column,
so $S_i = F M$). The result is hashable and cached on the agents (themselves hashable), so
:func:`jaxreasons.evaluate`, :func:`jaxreasons.agent_scores`, :func:`jaxreasons.sweep_scenario`,
batch, the paper's figures and the history read one object instead of re-deriving it.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from jaxreasons.engine._reasons import Agent, Reason, default_alpha, flat_reasons


class AgentModel(NamedTuple):
    """Static facts of an agent model (hashable; see the module docstring)."""

    reasons: tuple[Reason, ...]
    owner: tuple[int, ...]
    alpha: tuple[float, ...]
    reason_names: tuple[str, ...]
    agent_names: tuple[str, ...]

    @property
    def num_agents(self) -> int:
        return len(self.agent_names)

    @property
    def one_per_agent(self) -> bool:
        """One reason per agent, in agent order (the paper's model): $S_i = \\alpha_i F_i$."""
        return self.owner == tuple(range(self.num_agents))

    def membership(self) -> np.ndarray:
        r"""$M$ ``(R, n)`` float64 with $S_i = F M$: each reason's $\alpha_{ib}$ in its agent's
        column (a new array each call: callers may cast it)."""
        m = np.zeros((len(self.reasons), self.num_agents))
        m[np.arange(len(self.reasons)), list(self.owner)] = self.alpha
        return m


@functools.lru_cache(maxsize=256)
def agent_model(agents: tuple[Agent, ...]) -> AgentModel:
    """The :class:`AgentModel` of ``agents`` (cached: built once per model)."""
    reasons, owner = flat_reasons(agents)
    return AgentModel(
        reasons,
        owner,
        tuple(float(a) for a in default_alpha(agents)),
        tuple(r.name for r in reasons),
        tuple(a.name for a in agents),
    )
