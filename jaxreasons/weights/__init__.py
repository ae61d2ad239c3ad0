"""Weight-space analyses of the (K, n) agent-score matrix.

Simplex lattices and samplers, dense sweeps, exact winner polytopes, stability radii,
SMAA acceptability indices and reason-parameter maps, all under one tie rule.
"""

from jaxreasons.weights._parameter_maps import ParameterMap as ParameterMap
from jaxreasons.weights._parameter_maps import parameter_grid as parameter_grid
from jaxreasons.weights._parameter_maps import parameter_map as parameter_map
from jaxreasons.weights._parameter_maps import parameter_scores as parameter_scores
from jaxreasons.weights._regions import Acceptability as Acceptability
from jaxreasons.weights._regions import Polytope as Polytope
from jaxreasons.weights._regions import Region as Region
from jaxreasons.weights._regions import StabilityRadius as StabilityRadius
from jaxreasons.weights._regions import rank_acceptability as rank_acceptability
from jaxreasons.weights._regions import simplex_polytope as simplex_polytope
from jaxreasons.weights._regions import stability_radius as stability_radius
from jaxreasons.weights._regions import winner_regions as winner_regions
from jaxreasons.weights._simplex import dirichlet_blocks as dirichlet_blocks
from jaxreasons.weights._simplex import dirichlet_samples as dirichlet_samples
from jaxreasons.weights._simplex import from_plane as from_plane
from jaxreasons.weights._simplex import simplex_grid as simplex_grid
from jaxreasons.weights._simplex import simplex_grid_blocks as simplex_grid_blocks
from jaxreasons.weights._simplex import to_plane as to_plane
from jaxreasons.weights._sweep import SweepResult as SweepResult
from jaxreasons.weights._sweep import SweepSummary as SweepSummary
from jaxreasons.weights._sweep import sweep as sweep
from jaxreasons.weights._sweep import sweep_summary as sweep_summary

__all__ = [
    "Acceptability", "ParameterMap", "Polytope", "Region", "StabilityRadius", "SweepResult",
    "SweepSummary", "dirichlet_blocks", "dirichlet_samples", "from_plane", "parameter_grid",
    "parameter_map", "parameter_scores", "rank_acceptability", "simplex_grid",
    "simplex_grid_blocks", "simplex_polytope", "stability_radius", "sweep", "sweep_summary",
    "to_plane", "winner_regions",
]
