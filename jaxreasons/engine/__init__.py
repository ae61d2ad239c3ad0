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
from jaxreasons.engine._geometry import footprint_gap as footprint_gap
from jaxreasons.engine._geometry import line_margin as line_margin
from jaxreasons.engine._kernels import agent_scores as agent_scores
from jaxreasons.engine._kernels import per_step_values as per_step_values
from jaxreasons.engine._kernels import step_inputs as step_inputs
from jaxreasons.engine._library import FORMAT2_AGENTS as FORMAT2_AGENTS
from jaxreasons.engine._library import comfort as comfort
from jaxreasons.engine._library import headway as headway
from jaxreasons.engine._library import make_reason as make_reason
from jaxreasons.engine._library import progress as progress
from jaxreasons.engine._library import reason_names as reason_names
from jaxreasons.engine._library import register_entity_type as register_entity_type
from jaxreasons.engine._library import register_reason as register_reason
from jaxreasons.engine._library import road_edge_compliance as road_edge_compliance
from jaxreasons.engine._library import safety_comfort_entities as safety_comfort_entities
from jaxreasons.engine._library import speed_compliance as speed_compliance
from jaxreasons.engine._library import with_entities as with_entities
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
    "FORMAT2_AGENTS",
    "PAPER_AGENTS",
    "Agent",
    "Candidates",
    "Context",
    "Entities",
    "Evaluation",
    "Initial",
    "Params",
    "Reason",
    "Road",
    "Scenario",
    "StepInputs",
    "agent_scores",
    "balance",
    "comfort",
    "evaluate",
    "footprint_gap",
    "line_margin",
    "headway",
    "lane_compliance",
    "make_reason",
    "make_scenario",
    "per_step_values",
    "progress",
    "reason_names",
    "register_entity_type",
    "register_reason",
    "road_edge_compliance",
    "safety_comfort",
    "safety_comfort_entities",
    "select",
    "speed_compliance",
    "step_inputs",
    "temporal_aggregate",
    "time_efficiency",
    "with_entities",
]
