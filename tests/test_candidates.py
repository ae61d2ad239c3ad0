"""The candidate generator: kinematic bounds (checked by finite differences), road, divider."""

import numpy as np
import pytest

from jaxreasons import InputError
from jaxreasons.scenarios import (
    ComfortLimits,
    Geometry,
    ManoeuvreStart,
    following,
    lattice,
    overtakes,
)

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64

START = ManoeuvreStart(
    ego_x=10.0,
    ego_y=-1.75,
    ego_speed=5 / 3.6,
    cyclist_x=18.0,
    cyclist_y=-2.75,
    cyclist_speed=5 / 3.6,
)
GEOM = Geometry(
    ego_length=4.5, ego_width=2.0, cyclist_length=1.8, cyclist_width=0.6, lane_width=3.5
)
LIMITS = ComfortLimits()
DT = 0.1
HORIZON = 10.0


def corners_y(x, y, heading, length, width):
    """Lateral coordinates of the four footprint corners, plain NumPy, (..., 4)."""
    hl, hw = length / 2, width / 2
    lx = np.array([hl, hl, -hl, -hl])
    ly = np.array([hw, -hw, -hw, hw])
    return y[..., None] + np.sin(heading)[..., None] * lx + np.cos(heading)[..., None] * ly


def finite_difference_kinematics(x, y):
    """Speed, longitudinal/lateral acceleration from the samples alone (central differences)."""
    vx, vy = np.gradient(x, DT), np.gradient(y, DT)
    ax, ay = np.gradient(vx, DT), np.gradient(vy, DT)
    v = np.hypot(vx, vy)
    a_lon = (vx * ax + vy * ay) / v
    a_lat = (vx * ay - vy * ax) / v
    return v, a_lon, a_lat


@pytest.fixture(scope="module")
def three():
    return overtakes(
        START,
        GEOM,
        clearance=np.array([1.0, 1.5, 2.0]),
        acceleration=2.0,
        duration=3.0,
        horizon=HORIZON,
        dt=DT,
        names=["T1", "T2", "T3"],
    )


def test_overtakes_respect_bounds_by_finite_differences(three):
    assert three.feasible.all()
    for k in range(3):
        x, y = three.x[k], three.y[k]
        # the speed between samples (a chord is shorter than the arc): never above the limit
        chord = np.hypot(np.diff(x), np.diff(y)) / DT
        assert chord.max() <= LIMITS.speed_limit + 1e-9
        v, a_lon, a_lat = finite_difference_kinematics(x, y)
        inner = slice(2, -2)
        assert a_lon[inner].max() <= LIMITS.accel_max + 0.05
        assert a_lon[inner].min() >= -LIMITS.decel_max - 0.05
        assert np.abs(a_lat[inner]).max() <= LIMITS.lateral_accel_max + 0.05
        # the generator's own worst cases agree with the finite differences
        assert three.kinematics.max_accel[k] == pytest.approx(a_lon[inner].max(), abs=0.05)
        assert three.kinematics.max_lateral_accel[k] == pytest.approx(
            np.abs(a_lat[inner]).max(), abs=0.1
        )
        # heading is the direction of motion
        h = np.arctan2(np.gradient(y, DT), np.gradient(x, DT))
        np.testing.assert_allclose(three.heading[k][1:-1], h[1:-1], atol=0.02)
        # jerk bound (finite differences of the acceleration)
        jx = np.gradient(np.gradient(np.gradient(x, DT), DT), DT)
        jy = np.gradient(np.gradient(np.gradient(y, DT), DT), DT)
        assert np.hypot(jx, jy)[3:-3].max() <= LIMITS.jerk_max + 0.3


def test_overtakes_cross_the_divider_stay_on_road_and_return(three):
    for k in range(3):
        cy = corners_y(three.x[k], three.y[k], three.heading[k], GEOM.ego_length, GEOM.ego_width)
        assert cy.max() > 0.0, "an overtake reaches across the dividing line"
        assert cy.max() <= GEOM.lane_width and cy.min() >= -GEOM.lane_width
        assert cy[-1].max() < 0.0 and abs(three.heading[k, -1]) < 1e-9  # back in lane
        assert three.y[k, -1] == pytest.approx(START.ego_y)


def test_clearance_while_alongside_is_the_requested_one(three):
    t = np.arange(three.x.shape[1]) * DT
    cx = START.cyclist_x + START.cyclist_speed * t
    for k, c in enumerate([1.0, 1.5, 2.0]):
        alongside = np.abs(three.x[k] - cx) < 0.5 * (GEOM.ego_length + GEOM.cyclist_length)
        assert alongside.any()
        cy = corners_y(three.x[k], three.y[k], three.heading[k], GEOM.ego_length, GEOM.ego_width)
        gap = cy.min(axis=1) - (START.cyclist_y + GEOM.cyclist_width / 2)
        assert gap[alongside].min() >= c - 1e-3
        assert gap[alongside].min() <= c + 0.05


def test_following_never_crosses_the_divider():
    f = following(START, GEOM, horizon=HORIZON, dt=DT)
    assert f.feasible.all() and f.names == ("T4",)
    cy = corners_y(f.x[0], f.y[0], f.heading[0], GEOM.ego_length, GEOM.ego_width)
    assert cy.max() < 0.0
    np.testing.assert_allclose(np.diff(f.x[0]) / DT, START.cyclist_speed, rtol=1e-12)


def test_lattice_is_the_vmapped_generator():
    c, a, d = [0.8, 1.5, 2.5], [1.0, 2.4], [1.0, 3.0, 4.5]
    lat = lattice(START, GEOM, clearances=c, accelerations=a, durations=d, horizon=HORIZON, dt=DT)
    assert lat.x.shape == (18, int(HORIZON / DT) + 1)
    grid = np.array(np.meshgrid(c, a, d, indexing="ij")).reshape(3, -1).T
    np.testing.assert_allclose(np.c_[lat.clearance, lat.acceleration, lat.duration], grid)
    k = 10
    one = overtakes(
        START,
        GEOM,
        clearance=grid[k, 0],
        acceleration=grid[k, 1],
        duration=grid[k, 2],
        horizon=HORIZON,
        dt=DT,
    )
    np.testing.assert_allclose(lat.x[k], one.x[0], rtol=1e-12)
    np.testing.assert_allclose(lat.y[k], one.y[0], rtol=1e-12)
    # a 1 s lateral move of 2.5 m clearance is far too violent: flagged, with reasons
    bad = int(np.nonzero((grid[:, 0] == 2.5) & (grid[:, 2] == 1.0))[0][0])
    assert not lat.feasible[bad]
    assert lat.violations(LIMITS, bad)
    # feasible ones pass the independent finite-difference speed check
    for k in np.nonzero(lat.feasible)[0]:
        chord = np.hypot(np.diff(lat.x[k]), np.diff(lat.y[k])) / DT
        assert chord.max() <= LIMITS.speed_limit + 1e-9


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"clearance": -1.0}, "clearance"),
        ({"acceleration": 0.0}, "acceleration"),
        ({"duration": float("nan")}, "duration"),
    ],
)
def test_generator_rejects_bad_values(kwargs, field):
    args = {"clearance": 1.0, "acceleration": 2.0, "duration": 3.0, **kwargs}
    with pytest.raises(InputError, match=f"^{field}:"):
        overtakes(START, GEOM, horizon=HORIZON, dt=DT, **args)


def test_generator_rejects_bad_start():
    with pytest.raises(InputError, match="^start.ego_speed:"):
        overtakes(
            START._replace(ego_speed=-1.0),
            GEOM,
            clearance=1.0,
            acceleration=2.0,
            duration=3.0,
            horizon=HORIZON,
            dt=DT,
        )
    with pytest.raises(InputError, match="^start.cyclist_x:"):
        following(START._replace(cyclist_x=0.0), GEOM, horizon=HORIZON, dt=DT)
    with pytest.raises(InputError, match="^limits.jerk_max:"):
        ComfortLimits(jerk_max=-1.0)
