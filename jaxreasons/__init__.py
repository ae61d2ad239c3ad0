"""jaxreasons: score candidate trajectories against the reasons of the people they affect.

The public API; everything else is private. See README.md and docs/.
"""

import importlib.metadata

from jaxreasons import engine as engine
from jaxreasons import inverse as inverse
from jaxreasons import io as io
from jaxreasons import paper as paper
from jaxreasons import scenarios as scenarios
from jaxreasons import weights as weights
from jaxreasons._compile_cache import enable as enable_compile_cache
from jaxreasons._errors import InputError as InputError
from jaxreasons.engine._aggregate import balance as balance
from jaxreasons.engine._aggregate import select as select
from jaxreasons.engine._aggregate import temporal_aggregate as temporal_aggregate
from jaxreasons.engine._construct import make_scenario as make_scenario
from jaxreasons.engine._evaluate import Evaluation as Evaluation
from jaxreasons.engine._evaluate import evaluate as evaluate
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
from jaxreasons.engine._online import OnlineResult as OnlineResult
from jaxreasons.engine._online import OnlineScorer as OnlineScorer
from jaxreasons.engine._online import online_scorer as online_scorer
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
from jaxreasons.io import load_scenario as load_scenario
from jaxreasons.io import save_scenario as save_scenario
from jaxreasons.weights._acceptability import Acceptability as Acceptability
from jaxreasons.weights._acceptability import rank_acceptability as rank_acceptability
from jaxreasons.weights._hull import prune as prune
from jaxreasons.weights._hull import winnable as winnable
from jaxreasons.weights._parameter_maps import ParameterMap as ParameterMap
from jaxreasons.weights._parameter_maps import parameter_grid as parameter_grid
from jaxreasons.weights._parameter_maps import parameter_map as parameter_map
from jaxreasons.weights._parameter_maps import parameter_scores as parameter_scores
from jaxreasons.weights._polytopes import Polytope as Polytope
from jaxreasons.weights._polytopes import simplex_polytope as simplex_polytope
from jaxreasons.weights._regions import Region as Region
from jaxreasons.weights._regions import winner_regions as winner_regions
from jaxreasons.weights._simplex import dirichlet_blocks as dirichlet_blocks
from jaxreasons.weights._simplex import dirichlet_samples as dirichlet_samples
from jaxreasons.weights._simplex import from_plane as from_plane
from jaxreasons.weights._simplex import simplex_grid as simplex_grid
from jaxreasons.weights._simplex import simplex_grid_blocks as simplex_grid_blocks
from jaxreasons.weights._simplex import to_plane as to_plane
from jaxreasons.weights._stability import StabilityRadius as StabilityRadius
from jaxreasons.weights._stability import stability_radius as stability_radius
from jaxreasons.weights._sweep import SweepResult as SweepResult
from jaxreasons.weights._sweep import SweepSummary as SweepSummary
from jaxreasons.weights._sweep import sweep as sweep
from jaxreasons.weights._sweep import sweep_summary as sweep_summary
from jaxreasons.weights._sweep_scenario import sweep_scenario as sweep_scenario

__all__ = [
    "Acceptability",
    "Agent",
    "Candidates",
    "Context",
    "Entities",
    "Evaluation",
    "Initial",
    "InputError",
    "OnlineResult",
    "OnlineScorer",
    "PAPER_AGENTS",
    "ParameterMap",
    "Params",
    "Polytope",
    "Reason",
    "Region",
    "Road",
    "Scenario",
    "StabilityRadius",
    "StepInputs",
    "SweepResult",
    "SweepSummary",
    "__version__",
    "agent_scores",
    "balance",
    "dirichlet_blocks",
    "dirichlet_samples",
    "engine",
    "evaluate",
    "from_plane",
    "inverse",
    "io",
    "lane_compliance",
    "load_scenario",
    "make_scenario",
    "online_scorer",
    "enable_compile_cache",
    "paper",
    "parameter_grid",
    "parameter_map",
    "parameter_scores",
    "prune",
    "per_step_values",
    "rank_acceptability",
    "safety_comfort",
    "save_scenario",
    "scenarios",
    "select",
    "simplex_grid",
    "simplex_grid_blocks",
    "simplex_polytope",
    "stability_radius",
    "step_inputs",
    "sweep",
    "sweep_scenario",
    "sweep_summary",
    "temporal_aggregate",
    "time_efficiency",
    "comfort",
    "headway",
    "make_reason",
    "progress",
    "reason_names",
    "register_entity_type",
    "register_reason",
    "road_edge_compliance",
    "safety_comfort_entities",
    "speed_compliance",
    "with_entities",
    "FORMAT2_AGENTS",
    "to_plane",
    "weights",
    "winnable",
    "winner_regions",
]

try:
    __version__ = importlib.metadata.version("jaxreasons")
except importlib.metadata.PackageNotFoundError:
    __version__ = "0.0.0+unknown"
