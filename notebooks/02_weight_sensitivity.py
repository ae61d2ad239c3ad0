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
# # Weight sensitivity: which trajectory wins where on the weight simplex
#
# The paper swept the weights on a 0.02 grid (1,326 points, one Python loop per point).
# Here the agent scores S (a 4 x 3 matrix) are computed once; a sweep is then a matrix
# product scaled by the balance function B, and the winner regions are computed exactly
# as polygons. The checks of the paper's claims are those `jaxreasons reproduce` prints.

# %%
import os

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

import numpy as np

from jaxreasons import paper as figs
from jaxreasons.paper import reproduce

# a dense lattice by default; the test suite sets a coarse one to stay fast
DIVISIONS = int(os.environ.get("JAXREASONS_NOTEBOOK_DIVISIONS", "300"))
rep = reproduce("paper", divisions=DIVISIONS)
print(f"{rep.weights.shape[0]} weight points")

# %% [markdown]
# ## Exact winner regions
#
# Because S_w is linear in w and B scales every candidate alike, each candidate's region is
# a convex polygon. Its area is the share of weight space where it is selected.

# %%
for r in rep.regions:
    print(f"{r.name}: area {r.area:.1%}, can win: {r.can_win}")

# %%
fig = figs.weight_map_figure(rep)
fig.savefig("weight_map.png", dpi=200, bbox_inches="tight")

# %% [markdown]
# ## The paper's claims
#
# Each claim is tested by a rule fixed in advance ("strong" weight: that agent 0.8, the
# others 0.1). The verdicts below are what this scenario gives; nothing is tuned to them.

# %%
for c in rep.claims:
    print(f"[{'holds' if c.holds else 'FAILS'}] {c.statement}\n        {c.detail}")

# %%
edge = np.any(rep.weights == 0, axis=1)
print(f"largest score on the edges: {np.abs(np.asarray(rep.sweep.scores)[edge]).max():g}")
