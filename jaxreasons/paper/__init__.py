"""The reproduction of the paper's overtaking experiment: results, claims, report and figures."""

from jaxreasons.paper._claims import AUTHORS_TABLE as AUTHORS_TABLE
from jaxreasons.paper._claims import Claim as Claim
from jaxreasons.paper._figures import all_figures as all_figures
from jaxreasons.paper._figures import balance_figure as balance_figure
from jaxreasons.paper._figures import scenario_figure as scenario_figure
from jaxreasons.paper._figures import timeline_figure as timeline_figure
from jaxreasons.paper._figures import weight_map_figure as weight_map_figure
from jaxreasons.paper._reproduce import reproduce as reproduce
from jaxreasons.paper._reproduce import write_report as write_report
from jaxreasons.paper._result import Reproduction as Reproduction

__all__ = [
    "AUTHORS_TABLE",
    "Claim",
    "Reproduction",
    "all_figures",
    "balance_figure",
    "reproduce",
    "scenario_figure",
    "timeline_figure",
    "weight_map_figure",
    "write_report",
]
