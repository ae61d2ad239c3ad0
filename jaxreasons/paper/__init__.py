"""The reproduction of the paper's overtaking experiment: results, claims, report and figures."""

from jaxreasons.paper._figures import all_figures as all_figures
from jaxreasons.paper._figures import balance_figure as balance_figure
from jaxreasons.paper._figures import scenario_figure as scenario_figure
from jaxreasons.paper._figures import timeline_figure as timeline_figure
from jaxreasons.paper._figures import weight_map_figure as weight_map_figure
from jaxreasons.paper._reproduce import AUTHORS_TABLE as AUTHORS_TABLE
from jaxreasons.paper._reproduce import Claim as Claim
from jaxreasons.paper._reproduce import Reproduction as Reproduction
from jaxreasons.paper._reproduce import reproduce as reproduce
from jaxreasons.paper._reproduce import write_report as write_report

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
