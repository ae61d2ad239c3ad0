"""The engine: scenario -> per-step reason values -> trajectory values -> (K, n) agent scores.

Types (frozen pytrees), scenario construction, geometry, the reason library, aggregation
(Phi, alpha, B, selection) and the jitted kernels behind :func:`evaluate` and :func:`agent_scores`.
"""

from jaxreasons.engine._aggregate import balance as balance
from jaxreasons.engine._aggregate import select as select
from jaxreasons.engine._aggregate import temporal_aggregate as temporal_aggregate
from jaxreasons.engine._construct import make_scenario as make_scenario
from jaxreasons.engine._evaluate import Evaluation as Evaluation
from jaxreasons.engine._evaluate import evaluate as evaluate
from jaxreasons.engine._kernels import agent_scores as agent_scores
from jaxreasons.engine._kernels import per_step_values as per_step_values
from jaxreasons.engine._kernels import step_inputs as step_inputs
from jaxreasons.engine._reasons import PAPER_AGENTS as PAPER_AGENTS
from jaxreasons.engine._reasons import Agent as Agent
from jaxreasons.engine._reasons import Context as Context
from jaxreasons.engine._reasons import Reason as Reason
from jaxreasons.engine._reasons import StepInputs as StepInputs
from jaxreasons.engine._reasons import lane_compliance as lane_compliance
from jaxreasons.engine._reasons import safety_comfort as safety_comfort
from jaxreasons.engine._reasons import time_efficiency as time_efficiency
from jaxreasons.engine._types import Candidates as Candidates
from jaxreasons.engine._types import Entities as Entities
from jaxreasons.engine._types import Initial as Initial
from jaxreasons.engine._types import Params as Params
from jaxreasons.engine._types import Road as Road
from jaxreasons.engine._types import Scenario as Scenario

__all__ = [
    "PAPER_AGENTS", "Agent", "Candidates", "Context", "Entities", "Evaluation", "Initial",
    "Params", "Reason", "Road", "Scenario", "StepInputs", "agent_scores", "balance", "evaluate",
    "lane_compliance", "make_scenario", "per_step_values", "safety_comfort", "select",
    "step_inputs", "temporal_aggregate", "time_efficiency",
]
