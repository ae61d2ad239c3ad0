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
# # The balance function B over the weight simplex
#
# Eq. (6) of the paper:
# B(w, w*) = (1 - RMS(w - w*) / ||w*||_2) * min_i(w_i / w*_i), with uniform w*.
# It is 1 at equal weights and 0 on the edges. The paper quotes B = 0.487 at
# w = (0.2, 0.6, 0.2); the printed formula gives 0.40404 there, and 0.487 is what the
# formula gives without the division by ||w*||_2 (the engine's `"reported"` variant).

# %%
import os

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

import numpy as np

import jaxreasons
from jaxreasons import paper as figs

w = np.array([0.2, 0.6, 0.2])
print(f"B(1/3, 1/3, 1/3) = {float(jaxreasons.balance(np.full(3, 1 / 3))):.5f}")
print(f"B(0.2, 0.6, 0.2) = {float(jaxreasons.balance(w)):.5f} (eq. 6 as printed)")
print(
    f"                 = {float(jaxreasons.balance(w, variant='reported')):.5f} "
    "(without the division by ||w*||)"
)

# %% [markdown]
# A plain NumPy check of the printed formula:

# %%
w_star = np.full(3, 1 / 3)
rms = np.sqrt(np.mean((w - w_star) ** 2))
print((1 - rms / np.linalg.norm(w_star)) * np.min(w / w_star))

# %%
DIVISIONS = int(os.environ.get("JAXREASONS_NOTEBOOK_DIVISIONS", "150"))
fig = figs.balance_figure(divisions=DIVISIONS)
fig.savefig("balance.png", dpi=200, bbox_inches="tight")
