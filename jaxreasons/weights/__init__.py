"""Weight-space analyses of the (K, n) agent-score matrix.

Simplex lattices and samplers, dense sweeps, hull pruning, exact winner polytopes, stability
radii, SMAA acceptability indices and reason-parameter maps, all under one tie rule
(:func:`winner_margin`, documented in docs/sensitivity.md).
"""

from jaxreasons.weights._acceptability import Acceptability as Acceptability
from jaxreasons.weights._acceptability import rank_acceptability as rank_acceptability
from jaxreasons.weights._hull import prune as prune
from jaxreasons.weights._hull import winnable as winnable
from jaxreasons.weights._parameter_maps import ParameterMap as ParameterMap
from jaxreasons.weights._parameter_maps import parameter_grid as parameter_grid
from jaxreasons.weights._parameter_maps import parameter_map as parameter_map
from jaxreasons.weights._parameter_maps import parameter_scores as parameter_scores
from jaxreasons.weights._polytopes import Polytope as Polytope
from jaxreasons.weights._polytopes import clip_simplex_polygon as clip_simplex_polygon
from jaxreasons.weights._polytopes import polygon_area3 as polygon_area3
from jaxreasons.weights._polytopes import polygon_centroid3 as polygon_centroid3
from jaxreasons.weights._polytopes import simplex_polytope as simplex_polytope
from jaxreasons.weights._regions import Region as Region
from jaxreasons.weights._regions import winner_regions as winner_regions
from jaxreasons.weights._simplex import dirichlet_blocks as dirichlet_blocks
from jaxreasons.weights._simplex import dirichlet_samples as dirichlet_samples
from jaxreasons.weights._simplex import from_plane as from_plane
from jaxreasons.weights._simplex import simplex_grid as simplex_grid
from jaxreasons.weights._simplex import simplex_grid_blocks as simplex_grid_blocks
from jaxreasons.weights._simplex import to_plane as to_plane
from jaxreasons.weights._stability import StabilityRadius as StabilityRadius
from jaxreasons.weights._stability import stability_radius as stability_radius
from jaxreasons.weights._sweep import SweepResult as SweepResult
from jaxreasons.weights._sweep import SweepSummary as SweepSummary
from jaxreasons.weights._sweep import sweep as sweep
from jaxreasons.weights._sweep import sweep_summary as sweep_summary
from jaxreasons.weights._sweep_scenario import sweep_scenario as sweep_scenario
from jaxreasons.weights._ties import tie_tolerance as tie_tolerance
from jaxreasons.weights._ties import winner_margin as winner_margin
from jaxreasons.weights._ties import winner_margin_np as winner_margin_np
from jaxreasons.weights._ties import winners_at as winners_at

__all__ = [
    "Acceptability",
    "ParameterMap",
    "Polytope",
    "Region",
    "StabilityRadius",
    "SweepResult",
    "SweepSummary",
    "clip_simplex_polygon",
    "dirichlet_blocks",
    "dirichlet_samples",
    "from_plane",
    "parameter_grid",
    "parameter_map",
    "parameter_scores",
    "polygon_area3",
    "polygon_centroid3",
    "prune",
    "rank_acceptability",
    "simplex_grid",
    "simplex_grid_blocks",
    "simplex_polytope",
    "stability_radius",
    "sweep",
    "sweep_scenario",
    "sweep_summary",
    "tie_tolerance",
    "to_plane",
    "winnable",
    "winner_margin",
    "winner_margin_np",
    "winner_regions",
    "winners_at",
]
