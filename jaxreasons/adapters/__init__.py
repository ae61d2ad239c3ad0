"""Adapters: real scenes and planners' candidates as format-2 scenes.

- :mod:`jaxreasons.adapters.commonroad`: CommonRoad scenario files (the ``commonroad`` extra,
  ``pip install "jaxreasons[commonroad]"``).
- :mod:`jaxreasons.adapters.planner_log`: a sampling planner's per-step candidate log (the
  Frenetix CSV layout), one scene per planner step.
- :mod:`jaxreasons.adapters.lattice`: the project's own candidate lattice from a recorded state
  along a route's centre line.

Importing these modules imports neither commonroad-io nor frenetix; the functions that read a
CommonRoad file import it then, and say which extra to install when it is missing.
"""

from jaxreasons.adapters import commonroad as commonroad
from jaxreasons.adapters import lattice as lattice
from jaxreasons.adapters import planner_log as planner_log

__all__ = ["commonroad", "lattice", "planner_log"]
