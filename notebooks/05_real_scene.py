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
# # A real scene: scenario format 2
#
# The packaged `real_scene.json` is a curved two-lane road given in UTM-like coordinates: a
# solid centre line (`no_passing`) for the first 50 m, a dashed one (`lane_line`) after it, and
# two road edges. Two cyclists ride ahead in the ego's lane and a car enters the window
# oncoming at t = 1 s. A planner offers five candidates; the file says which one was driven
# (`observed`) and declares four agents with reasons from the library (docs/reasons.md).

# %%
import os
from importlib import resources

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

import jaxreasons as jr

path = resources.files("jaxreasons") / "data" / "real_scene.json"
scene = jr.load_scenario(path)
print("agents:", ", ".join(scene.agent_names))
print("candidates:", ", ".join(scene.candidate_names), "| observed:", scene.observed)
print("entities:", dict(zip(scene.entities.names, scene.entities.types, strict=True)))
print("re-centred by", scene.origin, "m before the cast to", scene.candidates.x.dtype)

# %% [markdown]
# ## Scores at equal weights
#
# Each agent's score is the mean over its reasons of the time-averaged per-step values.

# %%
ev = jr.evaluate(scene)
report = ev.to_dict()
names = list(report["candidates"])
reasons = list(report["candidates"][names[0]]["reasons"])
print(f"{'candidate':16s}" + "".join(f"{a:>17s}" for a in scene.agent_names) + "    score")
for name in names:
    row = report["candidates"][name]
    print(
        f"{name:16s}"
        + "".join(f"{row[a]:17.3f}" for a in scene.agent_names)
        + f"{row['score']:9.3f}"
    )
print("selected at equal weights:", report["selected"])

# %% [markdown]
# ## Which priorities would have chosen the observed candidate?
#
# Random weight vectors on the 4-agent simplex (Dirichlet samples): the share of them under
# which each candidate wins.

# %%
weights = np.asarray(jr.dirichlet_samples(0, len(scene.agent_names), 4000))
S = np.asarray(jr.agent_scores(scene))
winners = np.argmax(weights @ S.T, axis=1)
for k, name in enumerate(scene.candidate_names):
    print(f"{name:16s} wins for {np.mean(winners == k):6.1%} of the sampled weights")
observed = scene.candidate_names.index(scene.observed)
if np.any(winners == observed):
    mean_w = weights[winners == observed].mean(axis=0)
    print(
        "mean weights where the observed candidate wins:",
        {a: round(float(v), 3) for a, v in zip(scene.agent_names, mean_w, strict=True)},
    )

# %% [markdown]
# ## The scene and the reasons

# %%
fig, (ax, bars) = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [3, 2]})
styles = {
    "no_passing": dict(color="k", lw=2),
    "lane_line": dict(color="k", lw=1.5, ls="--"),
    "road_edge": dict(color="0.5", lw=1),
}
for line, kind in zip(scene.road.lines, scene.road.kinds, strict=True):
    pts = np.asarray(line)
    ax.plot(pts[:, 0], pts[:, 1], **styles[kind])
c, e = scene.candidates, scene.entities
for k, name in enumerate(c.names):
    ax.plot(
        np.asarray(c.x[k]),
        np.asarray(c.y[k]),
        lw=2.5 if name == scene.observed else 1.2,
        label=name + (" (observed)" if name == scene.observed else ""),
    )
valid = np.asarray(e.valid) > 0
for q, name in enumerate(e.names):
    ax.plot(np.asarray(e.x[q])[valid[q]], np.asarray(e.y[q])[valid[q]], ":", color="crimson")
    ax.annotate(name, (float(e.x[q][valid[q]][0]), float(e.y[q][valid[q]][0])), fontsize=8)
ax.set_aspect("equal")
ax.set_xlabel(f"x - {scene.origin[0]:.0f} (m)")
ax.set_ylabel(f"y - {scene.origin[1]:.0f} (m)")
ax.legend(fontsize=7, loc="upper left")
F = np.asarray(ev.reason_values)
width = 0.8 / len(names)
for k, name in enumerate(names):
    bars.bar(np.arange(len(reasons)) + k * width, F[k], width, label=name)
bars.set_xticks(
    np.arange(len(reasons)) + 0.4 - width / 2, reasons, rotation=60, ha="right", fontsize=8
)
bars.set_ylabel("trajectory value F (mean over steps)")
bars.set_ylim(0, 1.05)
fig.tight_layout()
fig.savefig("real_scene.png", dpi=120)
print("saved real_scene.png")
