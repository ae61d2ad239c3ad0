"""Inverse interpretability: the weights consistent with observed choices (see docs/inverse.md).

Gradient-based searches with optax, verified by exact forward evaluation, with exact
counterparts (polytope, projection) wherever the problem is linear.
"""

from jaxreasons.inverse._calibration import Calibration as Calibration
from jaxreasons.inverse._calibration import calibrate as calibrate
from jaxreasons.inverse._inverse import ConsistentRegion as ConsistentRegion
from jaxreasons.inverse._inverse import Inconsistency as Inconsistency
from jaxreasons.inverse._inverse import PointAnswer as PointAnswer
from jaxreasons.inverse._inverse import consistent_region as consistent_region
from jaxreasons.inverse._inverse import minimal_shift as minimal_shift
from jaxreasons.inverse._inverse import most_balanced as most_balanced
from jaxreasons.inverse._likelihood import LikelihoodFit as LikelihoodFit
from jaxreasons.inverse._likelihood import max_likelihood as max_likelihood
from jaxreasons.inverse._report import InverseReport as InverseReport
from jaxreasons.inverse._report import inverse_report as inverse_report
from jaxreasons.inverse._report import plot_region as plot_region

__all__ = [
    "Calibration", "ConsistentRegion", "Inconsistency", "InverseReport", "LikelihoodFit",
    "PointAnswer", "calibrate", "consistent_region", "inverse_report", "max_likelihood",
    "minimal_shift", "most_balanced", "plot_region",
]
