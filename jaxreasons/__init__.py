"""jaxreasons: score candidate trajectories against the reasons of the people they affect.

The public API; everything else is private. See README.md and docs/.
"""

import importlib.metadata

from . import io as io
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
from ._reasons import PAPER_AGENTS as PAPER_AGENTS
from ._reasons import Agent as Agent
from ._reasons import Context as Context
from ._reasons import Reason as Reason
from ._reasons import StepInputs as StepInputs
from ._reasons import lane_compliance as lane_compliance
from ._reasons import safety_comfort as safety_comfort
from ._reasons import time_efficiency as time_efficiency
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
