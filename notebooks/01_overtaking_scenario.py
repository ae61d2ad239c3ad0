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
# # The overtaking scenario: history, trigger, candidates and the results table
#
# This notebook rebuilds the paper's overtaking experiment step by step with
# `jaxreasons.scenarios.overtaking` and reproduces its scenario figure, its score
# timeline and its results table (the same figures `jaxreasons reproduce` writes).
#
# A straight rural road with two 3.5 m lanes and a no-passing line, a 30 km/h limit, a
# cyclist at 5 km/h near the right edge of the lane, and an automated car (2.0 m wide)
# following it. Every value is a parameter of the builder; the defaults and where they
# come from are listed in `docs/overtaking.md`.

# %%
import os

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

import numpy as np

import jaxreasons
from jaxreasons import paper as figs
from jaxreasons.scenarios import overtaking

case = overtaking("paper")
cfg = case.config
print(
    f"lanes {cfg.lane_width} m, limit {3.6 * cfg.speed_limit:.0f} km/h, "
    f"cyclist {3.6 * cfg.cyclist_speed:.0f} km/h at y = {cfg.cyclist_y} m, "
    f"following at {cfg.follow_distance} m"
)

# %% [markdown]
# ## History and the supervision trigger
#
# From t = 0 the car follows the cyclist. At each step the engine computes the three
# reasons; the running score at equal weights is their mean (B = 1 there). The trigger
# fires at the first step where that score drops below 0.7. The history object also
# records when the other rules (the running mean, or the authors' "any reason below 0.7")
# would have fired.

# %%
h = case.history
print(
    f"trigger at t* = {h.trigger_time:.1f} s; counters carried over: "
    f"t_elapsed = {h.trigger_t_elapsed:.1f} s, t_follow = {h.trigger_t_follow:.1f} s"
)
for rule, t in h.trigger_times.items():
    print(f"  {rule:16s} {'never' if t is None else f'{t:.1f} s'}")

# %% [markdown]
# ## Candidates from the trigger state
#
# T1, T2, T3 overtake with 1.0, 1.5 and 2.0 m of lateral clearance; T4 keeps following.
# The generator checks each candidate against the comfort bounds.

# %%
traj = case.trajectories
for k, name in enumerate(traj.names):
    kin = traj.kinematics
    print(
        f"{name}: max speed {kin.max_speed[k]:.2f} m/s, max accel {kin.max_accel[k]:.2f} "
        f"m/s^2, max lateral accel {kin.max_lateral_accel[k]:.2f} m/s^2, "
        f"feasible {bool(traj.feasible[k])}"
    )

# %%
ev = jaxreasons.evaluate(case.scenario)
fig = figs.scenario_figure(case, ev)
fig.savefig("scenario.png", dpi=200, bbox_inches="tight")

# %% [markdown]
# ## The score timeline
#
# Red: the history up to the trigger; blue: the four candidates' per-step scores after it,
# with each candidate's final score S (the mean over its horizon) as a bar on the right.

# %%
fig = figs.timeline_figure(case, ev)
fig.savefig("timeline.png", dpi=200, bbox_inches="tight")

# %% [markdown]
# ## The results table, beside the authors' printed one

# %%
from jaxreasons.paper import AUTHORS_TABLE  # noqa: E402

s_i = np.asarray(ev.agent_scores)
print(f"{'':4}{'P':>7}{'D':>7}{'C':>7}{'S':>7}   authors: P, D, C, S")
for k, name in enumerate(ev.candidate_names):
    mark = "*" if k == ev.selected else " "
    print(
        f"{name}{mark}  "
        + "".join(f"{v:7.3f}" for v in s_i[k])
        + f"{float(ev.scores[k]):7.3f}   {AUTHORS_TABLE[name]}"
    )

# %% [markdown]
# ## Planner scale: a lattice of candidates from the same trigger state
#
# The same generator emits every combination of clearance x peak acceleration x manoeuvre
# duration in one vmapped call; infeasible ones are flagged, not dropped. The engine then
# scores all of them at once.

# %%
from jaxreasons.scenarios import lattice  # noqa: E402

N = int(os.environ.get("JAXREASONS_NOTEBOOK_LATTICE", "20"))
lat = lattice(
    case.start,
    cfg.geometry,
    clearances=np.linspace(1.0, 2.0, N),
    accelerations=[2.0, 2.4],
    durations=np.linspace(1.0, 4.5, N),
    horizon=cfg.horizon,
    dt=cfg.dt,
    limits=cfg.limits,
)
print(f"{len(lat.names)} candidates, {int(lat.feasible.sum())} feasible")
big = jaxreasons.evaluate(case.with_candidates(lat))  # or feasible_only=True
scores = np.where(lat.feasible, np.asarray(big.scores), -np.inf)
k = int(np.argmax(scores))
print(
    f"best feasible at equal weights: clearance {lat.clearance[k]:.2f} m, "
    f"acceleration {lat.acceleration[k]:.1f} m/s^2, duration {lat.duration[k]:.2f} s, "
    f"S = {scores[k]:.3f}"
)
