"""jaxreasons: score candidate trajectories against the reasons of the people they affect.

The public API; everything else is private. See README.md and docs/.
"""

import importlib.metadata

from . import inverse as inverse
from . import io as io
from . import scenarios as scenarios
from ._aggregate import balance as balance
from ._aggregate import select as select
from ._aggregate import temporal_aggregate as temporal_aggregate
from ._errors import InputError as InputError
from ._evaluate import Evaluation as Evaluation
from ._evaluate import agent_scores as agent_scores
from ._evaluate import evaluate as evaluate
from ._evaluate import make_scenario as make_scenario
from ._evaluate import per_step_values as per_step_values
from ._evaluate import step_inputs as step_inputs
from ._parameter_maps import ParameterMap as ParameterMap
from ._parameter_maps import parameter_grid as parameter_grid
from ._parameter_maps import parameter_map as parameter_map
from ._parameter_maps import parameter_scores as parameter_scores
from ._reasons import PAPER_AGENTS as PAPER_AGENTS
from ._reasons import Agent as Agent
from ._reasons import Context as Context
from ._reasons import Reason as Reason
from ._reasons import StepInputs as StepInputs
from ._reasons import lane_compliance as lane_compliance
from ._reasons import safety_comfort as safety_comfort
from ._reasons import time_efficiency as time_efficiency
from ._regions import Acceptability as Acceptability
from ._regions import Polytope as Polytope
from ._regions import Region as Region
from ._regions import StabilityRadius as StabilityRadius
from ._regions import rank_acceptability as rank_acceptability
from ._regions import simplex_polytope as simplex_polytope
from ._regions import stability_radius as stability_radius
from ._regions import winner_regions as winner_regions
from ._reproduce import Reproduction as Reproduction
from ._reproduce import reproduce as reproduce
from ._reproduce import write_report as write_report
from ._simplex import dirichlet_blocks as dirichlet_blocks
from ._simplex import dirichlet_samples as dirichlet_samples
from ._simplex import from_plane as from_plane
from ._simplex import simplex_grid as simplex_grid
from ._simplex import simplex_grid_blocks as simplex_grid_blocks
from ._simplex import to_plane as to_plane
from ._sweep import SweepResult as SweepResult
from ._sweep import SweepSummary as SweepSummary
from ._sweep import sweep as sweep
from ._sweep import sweep_summary as sweep_summary
from ._types import Candidates as Candidates
from ._types import Entities as Entities
from ._types import Initial as Initial
from ._types import Params as Params
from ._types import Road as Road
from ._types import Scenario as Scenario
from .io import load_scenario as load_scenario
from .io import save_scenario as save_scenario

try:
    __version__ = importlib.metadata.version("jaxreasons")
except importlib.metadata.PackageNotFoundError:
    __version__ = "0.0.0+unknown"
