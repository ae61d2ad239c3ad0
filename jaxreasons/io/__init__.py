"""Files: scenario JSON (load, save, dict form) and atomic output writing."""

from jaxreasons.io._scenario_file import load_scenario as load_scenario
from jaxreasons.io._scenario_file import save_scenario as save_scenario
from jaxreasons.io._scenario_file import scenario_from_dict as scenario_from_dict
from jaxreasons.io._scenario_file import scenario_to_dict as scenario_to_dict

__all__ = ["load_scenario", "save_scenario", "scenario_from_dict", "scenario_to_dict"]
