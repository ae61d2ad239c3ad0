"""Scenarios: the paper's overtaking experiment and a kinematically feasible candidate generator.

- :func:`overtaking` builds the experiment (history, 0.7 trigger, candidates T1-T4 from the
  trigger state); :func:`overtaking_config` gives its checked values; ``PRESETS`` names them.
- :func:`follow_history` runs the history phase and finds the trigger.
- :func:`overtakes`, :func:`following`, :func:`lattice` generate candidates (vmapped in JAX);
  :class:`ComfortLimits` holds the kinematic bounds they are checked against.
"""

from jaxreasons.scenarios._candidates import ComfortLimits as ComfortLimits
from jaxreasons.scenarios._candidates import Geometry as Geometry
from jaxreasons.scenarios._candidates import Kinematics as Kinematics
from jaxreasons.scenarios._candidates import ManoeuvreStart as ManoeuvreStart
from jaxreasons.scenarios._candidates import Trajectories as Trajectories
from jaxreasons.scenarios._candidates import concatenate as concatenate
from jaxreasons.scenarios._candidates import following as following
from jaxreasons.scenarios._candidates import lattice as lattice
from jaxreasons.scenarios._candidates import overtakes as overtakes
from jaxreasons.scenarios._history import History as History
from jaxreasons.scenarios._history import follow_history as follow_history
from jaxreasons.scenarios._overtaking import CANDIDATE_NAMES as CANDIDATE_NAMES
from jaxreasons.scenarios._overtaking import PRESETS as PRESETS
from jaxreasons.scenarios._overtaking import RUNNING as RUNNING
from jaxreasons.scenarios._overtaking import TRIGGERS as TRIGGERS
from jaxreasons.scenarios._overtaking import Overtaking as Overtaking
from jaxreasons.scenarios._overtaking import OvertakingConfig as OvertakingConfig
from jaxreasons.scenarios._overtaking import overtaking as overtaking
from jaxreasons.scenarios._overtaking import overtaking_config as overtaking_config

__all__ = [
    "CANDIDATE_NAMES",
    "PRESETS",
    "RUNNING",
    "TRIGGERS",
    "ComfortLimits",
    "Geometry",
    "History",
    "Kinematics",
    "ManoeuvreStart",
    "Overtaking",
    "OvertakingConfig",
    "Trajectories",
    "concatenate",
    "follow_history",
    "following",
    "lattice",
    "overtakes",
    "overtaking",
    "overtaking_config",
]
