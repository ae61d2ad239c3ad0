"""The 755-candidate x 31-step scene of the ``view`` workload: the Frenetix planner-log sample
(step 0's logged candidates, rear axle to centre) on a straight two-lane road with a cyclist
ahead, plus lattice alternatives from the ego's state up to 755 candidates, through the
package's own adapter (``jaxreasons.adapters.planner_log.planner_scenes``)."""

from __future__ import annotations

import csv
import tempfile
from pathlib import Path

import numpy as np

from ._common import REPO_ROOT

#: Candidates and steps of the scene.
CANDIDATES = 755
STEPS = 31


def log_folder() -> Path:
    """The planner-log sample of shared/ beside the checkout, else the tests' trimmed copy."""
    shared = REPO_ROOT.parent / "shared" / "data" / "frenetix-log-sample"
    if (shared / "trajectories.csv").is_file():
        return shared
    return REPO_ROOT / "tests" / "data" / "frenetix"


def _rectangle(length: float, width: float):
    """A rectangle shape in either commonroad-io API (2026: RectObstacleShape; 2024:
    Rectangle)."""
    try:
        from commonroad.geometry.obstacle_shapes.rect_obstacle_shape import RectObstacleShape
    except ImportError:
        from commonroad.geometry.shape import Rectangle

        return Rectangle(length, width)
    return RectObstacleShape(width=width, length=length)


def _road_scenario(x0: float, dt: float = 0.1):
    """A straight two-lane road under the logged positions (own lane y in [-3, 0.5], solid
    outer lines, a dashed centre line), a cyclist 8 m ahead of the logged start riding at
    5 m/s (commonroad-io objects, as the planner saw them)."""
    from commonroad.common.common_lanelet import LaneletType, LineMarking
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.lanelet import Lanelet
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.scenario import Scenario, ScenarioID
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory

    sc = Scenario(dt, ScenarioID(map_name="PlannerLog"))
    xs = np.linspace(0.0, 250.0, 26)

    def line(y: float) -> np.ndarray:
        return np.column_stack([xs, 0 * xs + y])

    kind = {LaneletType.URBAN}
    sc.add_objects(
        Lanelet(
            line(0.5),
            line(-1.25),
            line(-3.0),
            1,
            adjacent_left=2,
            adjacent_left_same_direction=True,
            line_marking_left_vertices=LineMarking.SOLID,
            line_marking_right_vertices=LineMarking.SOLID,
            lanelet_type=kind,
        )
    )
    sc.add_objects(
        Lanelet(
            line(4.0),
            line(2.25),
            line(0.5),
            2,
            adjacent_right=1,
            adjacent_right_same_direction=True,
            line_marking_left_vertices=LineMarking.SOLID,
            line_marking_right_vertices=LineMarking.SOLID,
            lanelet_type=kind,
        )
    )
    t = np.arange(60) * dt
    x, y = x0 + 5.0 * t, 0 * t - 1.15
    shape = _rectangle(1.8, 0.6)
    init = InitialState(
        time_step=0,
        position=np.array([x[0], y[0]]),
        orientation=0.0,
        velocity=5.0,
        acceleration=0.0,
        yaw_rate=0.0,
        slip_angle=0.0,
    )
    states = [
        CustomState(
            time_step=i,
            position=np.array([x[i], y[i]]),
            orientation=0.0,
            velocity=5.0,
            acceleration=0.0,
        )
        for i in range(1, len(x))
    ]
    pred = TrajectoryPrediction(Trajectory(1, states), shape)
    sc.add_objects(DynamicObstacle(50, ObstacleType.BICYCLE, shape, init, pred))
    return sc


def _samples(scene: dict, n: int) -> dict:
    """``n`` feasible samples of frenetix's sampler from the logged start (the adapter's
    :func:`frenetix_candidates` on a grid as dense as the planner's: 15 offsets across both
    lanes, 13 target speeds, 5 durations), in the scene's re-centred coordinates."""
    from jaxreasons.adapters._frenetix import frenetix_candidates
    from jaxreasons.adapters.lattice import LatticeStart

    ox, oy = scene["metadata"]["origin"]
    first = next(iter(scene["candidates"].values()))
    v0 = float(first["v"][0])
    xs = np.linspace(0.0, 250.0, 251) - ox
    centre = np.column_stack([xs, np.full_like(xs, -1.25 - oy)])
    start = LatticeStart(float(first["x"][0]), float(first["y"][0]), float(first["heading"][0]), v0)
    found = frenetix_candidates(
        centre,
        start,
        steps=STEPS,
        dt=float(scene["dt"]),
        n=n,
        road=(-1.75, 5.25),
        ego_width=float(scene["ego"]["width"]),
        speed_limit=max(v0 + 6.0, 1.0),
        offsets=np.linspace(-1.0, 4.5, 15),
        speeds=np.clip(v0 + np.linspace(-6.0, 6.0, 13), 0.0, None),
        durations=(1.0, 1.5, 2.0, 2.5, 3.0),
    )
    return found


def planner_scene(candidates: int = CANDIDATES) -> dict:
    """The format-2 scene (a dict) of step 0: the log's feasible candidates and enough lattice
    alternatives for ``candidates`` in all."""
    from jaxreasons.adapters.planner_log import planner_scenes, read_planner_log

    folder = log_folder()
    with open(folder / "logs.csv", newline="") as fh:
        x0 = float(next(csv.DictReader(fh, delimiter=";"))["x_position_vehicle_m"]) + 8.0
    with tempfile.TemporaryDirectory() as tmp:
        # read_planner_log reads logs.csv beside trajectories.csv (the observed choice)
        for name in ("trajectories.csv", "logs.csv"):
            (Path(tmp) / name).write_bytes((folder / name).read_bytes())
        log = read_planner_log(Path(tmp) / "trajectories.csv")
    scene = planner_scenes(_road_scenario(x0), None, log, steps=[0])[0]
    scene["candidates"].update(_samples(scene, candidates - len(scene["candidates"])))
    k = len(scene["candidates"])
    steps = len(next(iter(scene["candidates"].values()))["x"])
    if (k, steps) != (candidates, STEPS):
        raise AssertionError(f"view scene: {k} candidates x {steps} steps")
    return scene
