"""Every figure: ternary weight maps, fields, exact regions, acceptability, parameter maps,
consistent regions; one palette and style.

Ternary axes come from mpltern; matplotlib and mpltern are imported inside the functions (Agg
when ``MPLBACKEND`` is unset), so importing this namespace stays cheap.
"""

from jaxreasons.plot._figures import acceptability_figure as acceptability_figure
from jaxreasons.plot._figures import field_figure as field_figure
from jaxreasons.plot._figures import parameter_map_figure as parameter_map_figure
from jaxreasons.plot._figures import polygons_figure as polygons_figure
from jaxreasons.plot._figures import winner_map_figure as winner_map_figure
from jaxreasons.plot._inverse import likelihood_figure as likelihood_figure
from jaxreasons.plot._inverse import region_figure as region_figure
from jaxreasons.plot._style import OKABE_ITO as OKABE_ITO
from jaxreasons.plot._style import PALETTE as PALETTE
from jaxreasons.plot._style import TIE_COLOUR as TIE_COLOUR
from jaxreasons.plot._style import candidate_colour as candidate_colour
from jaxreasons.plot._ternary import plot_contours as plot_contours
from jaxreasons.plot._ternary import plot_field as plot_field
from jaxreasons.plot._ternary import plot_points as plot_points
from jaxreasons.plot._ternary import plot_polygon as plot_polygon
from jaxreasons.plot._ternary import plot_winner_map as plot_winner_map
from jaxreasons.plot._ternary import ternary_axes as ternary_axes
from jaxreasons.plot._ternary import ternary_title as ternary_title

__all__ = [
    "OKABE_ITO",
    "PALETTE",
    "TIE_COLOUR",
    "acceptability_figure",
    "candidate_colour",
    "field_figure",
    "parameter_map_figure",
    "plot_contours",
    "plot_field",
    "plot_points",
    "plot_polygon",
    "plot_winner_map",
    "polygons_figure",
    "likelihood_figure",
    "region_figure",
    "ternary_axes",
    "ternary_title",
    "winner_map_figure",
]
