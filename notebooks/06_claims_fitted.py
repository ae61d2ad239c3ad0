# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Under which reason parameters does the paper's figure come out?
#
# With the documented defaults, `jaxreasons reproduce` finds T2 owning about a quarter of the
# weight simplex and T1 losing the driver's corner. `python -m jaxreasons.paper.search`
# searched 14 values the paper leaves open (k1..k4, d_th, t_th, d_driver, t_driver, the
# trigger threshold, the three clearances, the acceleration and the manoeuvre duration), each
# in a documented range, for the setting nearest the defaults under which every
# parameter-dependent claim holds. Its result ships in `jaxreasons/paper/claims_fitted.json`
# and is the preset `claims-fitted`. This notebook draws both maps and the fragility of the
# fitted verdict (docs/overtaking.md has the tables).

# %%
import json
import os

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

from jaxreasons.paper import reproduce
from jaxreasons.paper._fitted_figures import fragility_figure, weight_maps_figure
from jaxreasons.paper.search import FITTED_PATH

DIVISIONS = int(os.environ.get("JAXREASONS_NOTEBOOK_DIVISIONS", "150"))
doc = json.loads(FITTED_PATH.read_text())
s = doc["search"]
print(
    f"found by the {s['found_by']} stage ({' + '.join(s['chain'])}), distance {s['distance']:.3f}"
)
for r in doc["space"]:
    v = s["values"][r["name"]]
    print(
        f"  {r['name']:>18} {v:8.4g}  (default {r['default']:g}, range {r['low']:g}..{r['high']:g})"
    )

# %% [markdown]
# ## Default and fitted weight maps
#
# Exact winner regions; the white dots are the three "strong weight" points (0.8 for one
# agent, 0.1 for the others) where the paper's ternary claims are tested.

# %%
default = reproduce("paper", divisions=DIVISIONS)
fitted = reproduce("claims-fitted", divisions=DIVISIONS)
fig = weight_maps_figure([default, fitted], ["defaults (preset paper)", "preset claims-fitted"])
fig.savefig("claims_fitted_maps.png", dpi=200, bbox_inches="tight")

# %%
for rep in (default, fitted):
    print(rep.preset)
    for c in rep.claims:
        print(f"  [{'holds' if c.holds else 'FAILS'}] {c.statement}")

# %% [markdown]
# ## How fragile is the fitted verdict?
#
# Left: for each value, with the other 13 held, the interval over which every claim keeps its
# verdict (bisection on exact evaluations). Right: central differences of the exact region
# areas (step 1 % of each range), in percentage points of the triangle per 1 % of the range.
# The nearest setting lies on the edge of the set where every claim holds, so some moves of
# a few hundredths of a range already flip a claim.

# %%
fig = fragility_figure(doc)
fig.savefig("claims_fitted_fragility.png", dpi=200, bbox_inches="tight")
for r in doc["fragility"]:
    down = "to the range end" if r["down"] is None else f"-{r['down']:.3g}"
    up = "to the range end" if r["up"] is None else f"+{r['up']:.3g}"
    print(f"{r['name']:>18}: {down} ({r['down_claim']}), {up} ({r['up_claim']})")
