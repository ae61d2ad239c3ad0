"""Inverse interpretability: the weights consistent with observed choices (see docs/inverse.md).

Gradient-based searches with optax, verified by exact forward evaluation, with exact
counterparts (polytope, projection) wherever the problem is linear.
"""

from ._calibration import Calibration as Calibration
from ._calibration import calibrate as calibrate
from ._inverse import ConsistentRegion as ConsistentRegion
from ._inverse import Inconsistency as Inconsistency
from ._inverse import PointAnswer as PointAnswer
from ._inverse import consistent_region as consistent_region
from ._inverse import minimal_shift as minimal_shift
from ._inverse import most_balanced as most_balanced
from ._inverse_report import InverseReport as InverseReport
from ._inverse_report import inverse_report as inverse_report
from ._inverse_report import plot_region as plot_region
from ._likelihood import LikelihoodFit as LikelihoodFit
from ._likelihood import max_likelihood as max_likelihood

__all__ = [
    "Calibration", "ConsistentRegion", "Inconsistency", "InverseReport", "LikelihoodFit",
    "PointAnswer", "calibrate", "consistent_region", "inverse_report", "max_likelihood",
    "minimal_shift", "most_balanced", "plot_region",
]
