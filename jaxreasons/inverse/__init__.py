"""Inverse interpretability: the weights consistent with observed choices (see docs/inverse.md).

Gradient-based searches with optax, verified by exact forward evaluation under the package's
one tie rule, with exact counterparts (polytope, projection) wherever the problem is linear.
One scene is ``(agent_scores, observed)``; several are ``scenes=[Scene(scores, observed), ...]``.
"""

from jaxreasons.inverse._calibration import Calibration as Calibration
from jaxreasons.inverse._calibration import calibrate as calibrate
from jaxreasons.inverse._costs import CostCriteria as CostCriteria
from jaxreasons.inverse._costs import cost_criteria as cost_criteria
from jaxreasons.inverse._credible import CredibleRegion as CredibleRegion
from jaxreasons.inverse._heldout import Comparison as Comparison
from jaxreasons.inverse._heldout import HeldOut as HeldOut
from jaxreasons.inverse._heldout import HeldOutScore as HeldOutScore
from jaxreasons.inverse._heldout import RatioTest as RatioTest
from jaxreasons.inverse._heldout import ReasonSetFit as ReasonSetFit
from jaxreasons.inverse._heldout import compare_reasons as compare_reasons
from jaxreasons.inverse._heldout import held_out as held_out
from jaxreasons.inverse._heldout import kfold as kfold
from jaxreasons.inverse._likelihood import LikelihoodFit as LikelihoodFit
from jaxreasons.inverse._likelihood import max_likelihood as max_likelihood
from jaxreasons.inverse._minimal_shift import minimal_shift as minimal_shift
from jaxreasons.inverse._most_balanced import most_balanced as most_balanced
from jaxreasons.inverse._points import EDGE_MARGIN as EDGE_MARGIN
from jaxreasons.inverse._points import PointAnswer as PointAnswer
from jaxreasons.inverse._query import QueryOptions as QueryOptions
from jaxreasons.inverse._region import ConsistentRegion as ConsistentRegion
from jaxreasons.inverse._region import consistent_region as consistent_region
from jaxreasons.inverse._report import InverseReport as InverseReport
from jaxreasons.inverse._report import inverse_report as inverse_report
from jaxreasons.inverse._report import plot_region as plot_region
from jaxreasons.inverse._scenes import Scene as Scene
from jaxreasons.inverse._search import Inconsistency as Inconsistency

__all__ = [
    "EDGE_MARGIN",
    "Calibration",
    "Comparison",
    "CostCriteria",
    "CredibleRegion",
    "ConsistentRegion",
    "HeldOut",
    "HeldOutScore",
    "Inconsistency",
    "InverseReport",
    "LikelihoodFit",
    "PointAnswer",
    "QueryOptions",
    "RatioTest",
    "ReasonSetFit",
    "Scene",
    "calibrate",
    "compare_reasons",
    "cost_criteria",
    "consistent_region",
    "held_out",
    "inverse_report",
    "kfold",
    "max_likelihood",
    "minimal_shift",
    "most_balanced",
    "plot_region",
]
