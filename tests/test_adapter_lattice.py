"""The route lattice (jaxreasons.adapters.lattice) against closed forms and hand bounds."""

import math

import numpy as np
import pytest

from jaxreasons import InputError
from jaxreasons.adapters.lattice import LatticeStart, lattice_candidates
from jaxreasons.scenarios import ComfortLimits

DT = 0.1
STEPS = 51  # 5 s
ROAD = (-1.75, 5.25)  # right and left edges from the own lane's centre, m
LIMITS = ComfortLimits(speed_limit=13.9)
STRAIGHT = np.array([[-50.0, -1.75], [250.0, -1.75]])


def sigma5(u):
    u = np.clip(u, 0, 1)
    return u**3 * (10 - 15 * u + 6 * u**2)


def sigma5_integral(u):
    uc = np.clip(u, 0, 1)
    return np.where(u < 1, uc**4 * (2.5 - 3 * uc + uc**2), 0.5 + (u - 1))


def generate(**kw):
    args = dict(steps=STEPS, dt=DT, n=1000, road=ROAD, ego_width=1.8, limits=LIMITS)
    args.update(kw)
    start = args.pop("start", LatticeStart(10.0, -1.75, 0.0, 8.0))
    line = args.pop("line", STRAIGHT)
    return lattice_candidates(line, start, **args)


def test_closed_form_on_a_straight_road():
    # 8 -> 11 m/s in 3 s: peak acceleration 1.875 * 3 / 3 = 1.875 m/s^2, within 2.40
    cands = generate(offsets=[0.0, 3.5], speeds=[8.0, 11.0], durations=[3.0, 4.0])
    t = np.arange(STEPS) * DT
    assert len(cands) == 8
    for name, c in cands.items():
        m = c["metadata"]
        d1, v1, tau = m["target_offset"], m["target_speed"], m["duration"]
        assert name == f"alt_d{d1:+.2f}_v{v1:.2f}_t{tau:g}"
        s = 8.0 * t + (v1 - 8.0) * tau * sigma5_integral(t / tau)
        np.testing.assert_allclose(c["x"], 10.0 + s, atol=1e-6)
        np.testing.assert_allclose(c["y"], -1.75 + d1 * sigma5(t / tau), atol=1e-6)
        vx = 8.0 + (v1 - 8.0) * sigma5(t / tau)
        u = np.clip(t / tau, 0, 1)
        vy = d1 / tau * 30 * u**2 * (1 - u) ** 2
        np.testing.assert_allclose(c["v"], np.hypot(vx, vy), atol=1e-6)
        np.testing.assert_allclose(c["heading"], np.arctan2(vy, vx), atol=1e-6)


def test_lateral_acceleration_bound():
    """Peak lateral acceleration of a quintic move of 3.5 m in tau s: 3.5 * 10 / sqrt(3) / tau^2:
    5.05 m/s^2 for 2 s (above 4.89), 2.24 for 3 s."""
    assert 3.5 * 10 / math.sqrt(3) / 4 > LIMITS.lateral_accel_max
    cands = generate(offsets=[3.5], speeds=[8.0], durations=[2.0, 3.0])
    assert list(cands) == ["alt_d+3.50_v8.00_t3"]


def test_speed_acceleration_and_road_bounds():
    # 8 -> 13.9 m/s in 2 s: peak acceleration 1.875 * 5.9 / 2 = 5.53 m/s^2, above 2.40
    assert not generate(offsets=[0.0], speeds=[13.9], durations=[2.0])
    assert generate(offsets=[0.0], speeds=[13.9], durations=[5.0])
    # above the limit
    assert not generate(offsets=[0.0], speeds=[14.5], durations=[5.0])
    # a footprint beyond the right edge (1.75 - 0.9 = 0.85 m of room)
    assert not generate(offsets=[-0.9], speeds=[8.0], durations=[4.0])
    assert generate(offsets=[-0.85], speeds=[8.0], durations=[4.0])


def test_default_grid_is_feasible_and_subsampled():
    cands = generate()
    assert len(cands) > 50
    t = np.arange(STEPS) * DT
    for c in cands.values():
        v = np.asarray(c["v"])
        assert v.max() <= LIMITS.speed_limit + 1e-6
        y = np.asarray(c["y"]) + 1.75
        assert y.min() - 0.9 >= ROAD[0] - 1e-6 and y.max() + 0.9 <= ROAD[1] + 1e-6
        assert len(c["x"]) == len(t)
    few = generate(n=5)
    names = list(cands)
    idx = np.linspace(0, len(names) - 1, 5).round().astype(int)
    assert list(few) == [names[i] for i in idx]


def test_curved_centre_line():
    radius = 80.0
    phi = np.linspace(0, 2.0, 400)
    line = np.column_stack([radius * np.sin(phi), radius * (1 - np.cos(phi))])
    start = LatticeStart(float(line[40, 0]), float(line[40, 1]), float(phi[40]), 8.0)
    cands = generate(line=line, start=start, offsets=[0.0], speeds=[8.0], durations=[3.0])
    (c,) = cands.values()
    r = np.hypot(np.asarray(c["x"]), np.asarray(c["y"]) - radius)
    # the path is resampled every 0.5 m and smoothed by three (1/4, 1/2, 1/4) passes (variance
    # 3 * 0.125 m^2), which moves it inwards by about 0.375 / (2 R) = 2.3 mm; chords add 0.3 mm
    np.testing.assert_allclose(r, radius, atol=3e-3)
    arc = np.unwrap(np.arctan2(np.asarray(c["x"]), radius - np.asarray(c["y"])))
    np.testing.assert_allclose(np.diff(arc) * radius, 8.0 * DT, rtol=2e-3)
    np.testing.assert_allclose(c["heading"], arc, atol=2e-3)


def test_stopped_start_has_the_lane_heading():
    start = LatticeStart(10.0, -1.75, 0.3, 0.0)
    cands = generate(start=start, offsets=[0.0], speeds=[0.0], durations=[3.0])
    (c,) = cands.values()
    np.testing.assert_allclose(c["x"], 10.0)
    np.testing.assert_allclose(c["heading"], 0.0, atol=1e-12)


def test_bad_count():
    with pytest.raises(InputError, match="--alternatives"):
        generate(n=0)


def test_out_and_back_manoeuvre():
    """Out by 2 m over 2.5 s, back at once over 2.5 s:
    y = -1.75 + 2 (s5(t / 2.5) - s5((t - 2.5) / 2.5)). The peak jerk of a quintic move is
    60 |dd| / tau^3: 7.68 m/s^3 here (within 8.37), 15 m/s^3 over 2 s."""
    cands = generate(offsets=[2.0], speeds=[8.0], durations=[2.5], holds=[None, 0.0, 1.0])
    # 2 * 2.5 + 1 = 6 s > the 5 s horizon: no return after a 1 s hold
    assert list(cands) == ["alt_d+2.00_v8.00_t2.5", "alt_d+2.00_v8.00_t2.5_h0"]
    c = cands["alt_d+2.00_v8.00_t2.5_h0"]
    t = np.arange(STEPS) * DT
    np.testing.assert_allclose(
        c["y"], -1.75 + 2.0 * (sigma5(t / 2.5) - sigma5((t - 2.5) / 2.5)), atol=1e-6
    )
    np.testing.assert_allclose(c["x"], 10.0 + 8.0 * t, atol=1e-6)
    assert c["metadata"]["hold"] == 0.0
    assert not generate(offsets=[2.0], speeds=[8.0], durations=[2.0], holds=[None, 0.0])


def test_no_return_for_a_small_move():
    assert list(generate(offsets=[0.3], speeds=[8.0], durations=[2.0], holds=[None, 1.0])) == [
        "alt_d+0.30_v8.00_t2"
    ]
