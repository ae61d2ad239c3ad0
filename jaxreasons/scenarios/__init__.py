"""Scenarios: the paper's overtaking experiment and a kinematically feasible candidate generator.

- :func:`overtaking` builds the experiment (history, 0.7 trigger, candidates T1-T4 from the
  trigger state); :func:`overtaking_config` gives its checked values; ``PRESETS`` names them.
- :func:`follow_history` runs the history phase and finds the trigger.
- :func:`overtakes`, :func:`following`, :func:`lattice` generate candidates (vmapped in JAX);
  :class:`ComfortLimits` holds the kinematic bounds they are checked against.
"""

from ._candidates import ComfortLimits as ComfortLimits
from ._candidates import Geometry as Geometry
from ._candidates import Kinematics as Kinematics
from ._candidates import ManoeuvreStart as ManoeuvreStart
from ._candidates import Trajectories as Trajectories
from ._candidates import concatenate as concatenate
from ._candidates import following as following
from ._candidates import lattice as lattice
from ._candidates import overtakes as overtakes
from ._history import History as History
from ._history import follow_history as follow_history
from ._overtaking import CANDIDATE_NAMES as CANDIDATE_NAMES
from ._overtaking import PRESETS as PRESETS
from ._overtaking import RUNNING as RUNNING
from ._overtaking import TRIGGERS as TRIGGERS
from ._overtaking import Overtaking as Overtaking
from ._overtaking import OvertakingConfig as OvertakingConfig
from ._overtaking import overtaking as overtaking
from ._overtaking import overtaking_config as overtaking_config

__all__ = [
    "CANDIDATE_NAMES", "PRESETS", "RUNNING", "TRIGGERS", "ComfortLimits", "Geometry", "History",
    "Kinematics", "ManoeuvreStart", "Overtaking", "OvertakingConfig", "Trajectories",
    "concatenate", "follow_history", "following", "lattice", "overtakes", "overtaking",
    "overtaking_config",
]
