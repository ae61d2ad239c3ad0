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
# # A CommonRoad scene: convert, score, and ask why the recorded car overtook
#
# This notebook builds a small CommonRoad scenario with commonroad-io, converts it into a
# jaxreasons scene with `jaxreasons.adapters.commonroad`, scores the recorded manoeuvre
# against generated alternatives, and asks the inverse question: under which weights of the
# policymaker, the driver and the cyclist would the recorded choice have been the best one?
#
# Needs the `commonroad` extra: `pip install "jaxreasons[commonroad]"`. The scene is the
# paper's dilemma on a CommonRoad map: a two-lane road with a solid centre line and a
# 50 km/h limit, a cyclist riding at 4 m/s in the own lane, an oncoming car, and a recorded
# car that follows the cyclist for 3 s and then overtakes across the solid line.

# %%
import os

import matplotlib

if not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from commonroad.common.common_lanelet import LaneletType, LineMarking
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.planning.planning_problem import PlanningProblemSet
from commonroad.prediction.prediction import TrajectoryPrediction
from commonroad.scenario.lanelet import Lanelet
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
from commonroad.scenario.scenario import Scenario, ScenarioID
from commonroad.scenario.state import CustomState, InitialState
from commonroad.scenario.traffic_sign import TrafficSign, TrafficSignElement, TrafficSignIDZamunda
from commonroad.scenario.trajectory import Trajectory

import jaxreasons
from jaxreasons.adapters import commonroad as cr_adapter

try:  # commonroad-io 2026
    from commonroad.common.util import FileFormat
    from commonroad.geometry.obstacle_shapes.rect_obstacle_shape import RectObstacleShape

    def rectangle(length, width):
        return RectObstacleShape(width=width, length=length)

    WRITE_FORMAT = {"file_format": FileFormat.XML}
except ImportError:  # commonroad-io 2024
    from commonroad.geometry.shape import Rectangle

    def rectangle(length, width):
        return Rectangle(length, width)

    WRITE_FORMAT = {}

# %% [markdown]
# ## The road: two lanelets sharing a solid centre line
#
# Lanelet 1 runs east (the own lane, y from -3.5 to 0); lanelet 2 runs west (the oncoming
# lane). In CommonRoad a lanelet's left bound is on its left in its own direction of travel,
# so both lanelets have the centre line as their left bound and are each other's left
# neighbour in the opposite direction. A MAX_SPEED sign (m/s) sets the limit.

# %%
W, DT = 3.5, 0.1
sc = Scenario(DT, ScenarioID(map_name="CyclistOvertake"))
xs = np.linspace(0.0, 200.0, 41)


def line_at(y):
    return np.column_stack([xs, np.full_like(xs, y)])


urban = {LaneletType.URBAN}
sc.add_objects(
    Lanelet(
        line_at(0.0),
        line_at(-W / 2),
        line_at(-W),
        1,
        adjacent_left=2,
        adjacent_left_same_direction=False,
        line_marking_left_vertices=LineMarking.SOLID,
        line_marking_right_vertices=LineMarking.SOLID,
        lanelet_type=urban,
    )
)
sc.add_objects(
    Lanelet(
        line_at(0.0)[::-1],
        line_at(W / 2)[::-1],
        line_at(W)[::-1],
        2,
        adjacent_left=1,
        adjacent_left_same_direction=False,
        line_marking_left_vertices=LineMarking.SOLID,
        line_marking_right_vertices=LineMarking.SOLID,
        lanelet_type=urban,
    )
)
sc.add_objects(
    TrafficSign(
        10,
        [TrafficSignElement(TrafficSignIDZamunda.MAX_SPEED, ["13.89"])],
        {1},
        np.array([0.0, -4.0]),
    ),
    {1},
)

# %% [markdown]
# ## Road users: the recorded car, the cyclist, the oncoming car
#
# The recorded car (id 100) follows the cyclist 8 m behind at 4 m/s until t = 3 s, then moves
# out across the centre line while speeding up to 8 m/s, passes, and is back by t = 11 s.
# The oncoming car (id 300) enters the recording at t = 4 s and leaves at t = 12 s.


# %%
def smooth5(u):
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def add_obstacle(oid, kind, size, first_step, x, y, heading, speed):
    init = InitialState(
        time_step=first_step,
        position=np.array([x[0], y[0]]),
        orientation=float(heading[0]),
        velocity=float(speed[0]),
        acceleration=0.0,
        yaw_rate=0.0,
        slip_angle=0.0,
    )
    states = [
        CustomState(
            time_step=first_step + i,
            position=np.array([x[i], y[i]]),
            orientation=float(heading[i]),
            velocity=float(speed[i]),
            acceleration=0.0,
        )
        for i in range(1, len(x))
    ]
    pred = TrajectoryPrediction(Trajectory(first_step + 1, states), rectangle(*size))
    sc.add_objects(DynamicObstacle(oid, kind, rectangle(*size), init, pred))


t = np.arange(141) * DT
v_long = 4.0 + 4.0 * smooth5((t - 3.0) / 3.0)
ego_x = 17.0 + np.concatenate([[0.0], np.cumsum(0.5 * (v_long[1:] + v_long[:-1]) * DT)])
ego_y = -W / 2 + W * (smooth5((t - 3.0) / 3.0) - smooth5((t - 8.0) / 3.0))
v_lat = np.gradient(ego_y, t)
add_obstacle(
    100,
    ObstacleType.CAR,
    (4.5, 1.8),
    0,
    ego_x,
    ego_y,
    np.arctan2(v_lat, v_long),
    np.hypot(v_long, v_lat),
)
add_obstacle(
    200,
    ObstacleType.BICYCLE,
    (1.8, 0.6),
    0,
    25.0 + 4.0 * t,
    np.full_like(t, -W / 2),
    np.zeros_like(t),
    np.full_like(t, 4.0),
)
tc = t[40:121]
add_obstacle(
    300,
    ObstacleType.CAR,
    (4.6, 1.9),
    40,
    200.0 - 10.0 * (tc - 4.0),
    np.full_like(tc, W / 2),
    np.full_like(tc, np.pi),
    np.full_like(tc, 10.0),
)

path = "cyclist_overtake.xml"
CommonRoadFileWriter(
    sc,
    PlanningProblemSet(),
    author="jaxreasons",
    affiliation="example",
    source="notebooks/04_commonroad.py",
    tags=set(),
    decimal_precision=6,
    **WRITE_FORMAT,
).write_to_file(path, OverwriteExistingFile.ALWAYS)
print("wrote", path)

# %% [markdown]
# ## Convert: the decision at t = 3 s, with 120 generated alternatives
#
# The same as `jaxreasons convert commonroad cyclist_overtake.xml --ego 100 --at 3
# --horizon 8 --alternatives 120 --out scene.json`. The recorded trajectory from 3 s on is the
# candidate `recorded` (the scene's observed choice); the alternatives come from the project's
# lattice (target lateral offsets across the road x target speeds x durations, kinematically
# checked; `JAXREASONS_NOTEBOOK_ALTERNATIVES` sets how many, the tests use 12). The 3 s of
# following become the initial follow-time counters.

# %%
N_ALT = int(os.environ.get("JAXREASONS_NOTEBOOK_ALTERNATIVES", "120"))
scene = cr_adapter.convert(path, ego=100, at=3.0, horizon=8.0, alternatives=N_ALT)
print(f"{len(scene['candidates'])} candidates, entities {sorted(scene['entities'])}")
print(
    "road lines:",
    [ln["kind"] for ln in scene["road"]["lines"]],
    f"speed limit {scene['road']['speed_limit']} m/s",
)
print("initial counters:", scene["initial"])
car = scene["entities"]["vehicle_300"]
print(f"the oncoming car is in the window at {sum(car['valid'])} of {len(car['valid'])} steps")

# %% [markdown]
# ## Score every candidate
#
# `jaxreasons.io.scenario_from_dict` loads the dict as `evaluate` and `inverse` load a file;
# the default agents are the paper's three (lane compliance against the solid line, the
# driver's time efficiency, the cyclist's safety and comfort).

# %%
scenario = jaxreasons.io.scenario_from_dict(scene)
names = list(scene["candidates"])
result = jaxreasons.evaluate(scenario, [0.2, 0.6, 0.2])
report = result.to_dict()
print(f"selected at (0.2, 0.6, 0.2): {report['selected']}")
S = np.asarray(jaxreasons.agent_scores(scenario), dtype=float)
order = np.argsort(-S.mean(axis=1))
print(f"{'candidate':26s} policymaker driver cyclist")
for k in [names.index("recorded"), *order[:5]]:
    print(f"{names[k]:26s} {S[k, 0]:11.3f} {S[k, 1]:6.3f} {S[k, 2]:7.3f}")

# %% [markdown]
# ## The inverse question: which weights make the recorded overtake the best choice?

# %%
observed = names.index("recorded")
region = jaxreasons.inverse.consistent_region(S, observed, names=names, resolution=60)
print(f"recorded overtake consistent with some weights: {region.consistent}")
dominating = [
    names[k]
    for k in range(len(names))
    if k != observed and np.all(S[k] >= S[observed]) and np.any(S[k] > S[observed])
]
print(f"candidates at least as good for every agent: {len(dominating)}, e.g. {dominating[:3]}")

# %% [markdown]
# The recorded overtake crosses the solid line (the policymaker's score drops) and passes
# close to the cyclist, while the generated alternatives that slow down behind the cyclist
# are at least as good for all three agents: under the paper's three reasons no weights
# explain the recorded choice. The three reasons do not see speed or progress, which is what
# the recorded driver gained; that is the finding the inverse question is for.
#
# A narrower question has an answer: once the car has decided to overtake, which weights make
# the recorded way of overtaking the best among the candidates that also get past the cyclist
# (ending ahead of it, the footprints never overlapping)? That is the consistent region of
# `recorded` in that subset, and the smallest shift from equal weights that makes it win there.

# %%
cyclist = scene["entities"]["cyclist_200"]
half_length = 0.5 * (scene["ego"]["length"] + cyclist["length"])
half_width = 0.5 * (scene["ego"]["width"] + cyclist["width"])
cx, cy = np.asarray(cyclist["x"]), np.asarray(cyclist["y"])


def gets_past(name):
    """Ends ahead of the cyclist without the footprints ever overlapping (straight road)."""
    c = scene["candidates"][name]
    x, y = np.asarray(c["x"]), np.asarray(c["y"])
    overlap = (np.abs(x - cx) < half_length) & (np.abs(y - cy) < half_width)
    return x[-1] > cx[-1] + half_length and not overlap.any()


past = [k for k, n in enumerate(names) if gets_past(n)]
sub_names = [names[k] for k in past]
print(f"{len(past)} candidates get past the cyclist: {sub_names}")
sub = S[past]
obs = sub_names.index("recorded")
region_past = jaxreasons.inverse.consistent_region(sub, obs, names=sub_names, resolution=60)
print(
    f"recorded overtake best among them for some weights: {region_past.consistent}, "
    f"area {region_past.area:.3f} of the simplex"
)
if region_past.consistent:
    shift = jaxreasons.inverse.minimal_shift(sub, obs, names=sub_names)
    w = np.asarray(shift.weight)
    print(
        f"nearest weights to equal: policymaker {w[0]:.3f}, driver {w[1]:.3f}, "
        f"cyclist {w[2]:.3f} (distance {shift.distance:.3f})"
    )

# %% [markdown]
# ## The scene

# %%
fig, ax = plt.subplots(figsize=(10, 3.2))
ox, oy = scene["metadata"]["origin"]
styles = {"no_passing": ("k", "-"), "lane_line": ("k", "--"), "road_edge": ("0.4", "-")}
for line in scene["road"]["lines"]:
    p = np.asarray(line["points"]) + [ox, oy]
    colour, style = styles[line["kind"]]
    ax.plot(p[:, 0], p[:, 1], color=colour, linestyle=style, lw=1.2)
for n in names:
    c = scene["candidates"][n]
    x, y = np.asarray(c["x"]) + ox, np.asarray(c["y"]) + oy
    if n == "recorded":
        ax.plot(x, y, color="C3", lw=2.2, label="recorded overtake", zorder=3)
    elif names.index(n) in past:
        ax.plot(x, y, color="C0", lw=1.2, alpha=0.8, zorder=2)
    else:
        ax.plot(x, y, color="C0", lw=0.6, alpha=0.35)
for n, e in scene["entities"].items():
    x = np.array([np.nan if v is None else v for v in e["x"]]) + ox
    y = np.array([np.nan if v is None else v for v in e["y"]]) + oy
    ax.plot(x, y, color="C2" if e["type"] == "cyclist" else "C1", lw=1.5, label=n)
ax.plot([], [], color="C0", lw=1.2, label="alternatives that get past the cyclist")
ax.plot([], [], color="C0", lw=0.6, alpha=0.35, label="other alternatives")
ax.set_xlim(20, 200)
ax.set_ylim(-4.5, 4.5)
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.set_title("decision at t = 3 s: recorded overtake, lattice alternatives, road users (3-11 s)")
ax.legend(loc="lower right", fontsize=7, ncol=3)
fig.tight_layout()
fig.savefig("04_commonroad.png", dpi=120)
