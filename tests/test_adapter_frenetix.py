"""frenetix's sampler as the generator of --alternatives (the frenetix extra)."""

import math

import numpy as np
import pytest

pytest.importorskip(
    "frenetix", reason='needs the frenetix extra (pip install "jaxreasons[frenetix]")'
)

from jaxreasons.adapters._frenetix import frenetix_candidates  # noqa: E402
from jaxreasons.adapters.lattice import LatticeStart  # noqa: E402

DT = 0.1
STEPS = 31
LINE = np.array([[-50.0, -1.75], [250.0, -1.75]])


def sample(**kw):
    args = dict(steps=STEPS, dt=DT, n=1000, road=(-1.75, 5.25), ego_width=1.8, speed_limit=13.9)
    args.update(kw)
    start = args.pop("start", LatticeStart(10.0, -1.75, 0.0, 8.0))
    return frenetix_candidates(args.pop("line", LINE), start, **args)


def test_keep_lane_at_constant_speed_is_straight():
    (c,) = sample(offsets=[0.0], speeds=[8.0], durations=[3.0]).values()
    t = np.arange(STEPS) * DT
    np.testing.assert_allclose(c["x"], 10.0 + 8.0 * t, atol=1e-6)
    np.testing.assert_allclose(c["y"], -1.75, atol=1e-6)
    np.testing.assert_allclose(c["heading"], 0.0, atol=1e-9)
    np.testing.assert_allclose(c["v"], 8.0, atol=1e-9)
    assert c["metadata"] == {
        "sampler": "frenetix",
        "target_offset": 0.0,
        "target_speed": 8.0,
        "duration": 3.0,
    }


def test_targets_are_reached_and_the_start_is_the_recorded_centre():
    cands = sample(offsets=[3.5], speeds=[10.0], durations=[2.0, 3.0])
    assert set(cands) == {"fx_d+3.50_v10.00_t2", "fx_d+3.50_v10.00_t3"}
    for c in cands.values():
        tau = int(round(c["metadata"]["duration"] / DT))
        assert c["x"][0] == pytest.approx(10.0, abs=1e-9)
        assert c["y"][0] == pytest.approx(-1.75, abs=1e-9)
        np.testing.assert_allclose(c["y"][tau:], -1.75 + 3.5, atol=1e-6)
        np.testing.assert_allclose(c["v"][tau:], 10.0, atol=1e-6)
        np.testing.assert_allclose(c["heading"][tau:], 0.0, atol=1e-6)


def test_infeasible_and_off_road_samples_are_dropped():
    # 7 m sideways in 1 s breaks frenetix's curvature-rate limit; -1 m puts the footprint
    # 0.15 m beyond the right edge
    assert not sample(offsets=[7.0], speeds=[8.0], durations=[1.0])
    assert not sample(offsets=[-1.0], speeds=[8.0], durations=[3.0])


def test_heading_start_on_a_curve():
    radius = 60.0
    phi = np.linspace(0, 2.0, 300)
    line = np.column_stack([radius * np.sin(phi), radius * (1 - np.cos(phi))])
    start = LatticeStart(float(line[30, 0]), float(line[30, 1]), float(phi[30]), 8.0)
    (c,) = sample(line=line, start=start, offsets=[0.0], speeds=[8.0], durations=[3.0]).values()
    r = np.hypot(np.asarray(c["x"]), np.asarray(c["y"]) - radius)
    # frenetix steers the rear axle (1.42 m behind the centre, 1.7 cm inside the lane centre
    # at the start) onto the target offset: the centre stays within a decimetre of the arc
    assert r[0] == pytest.approx(radius, abs=1e-4)
    np.testing.assert_allclose(r, radius, atol=0.1)
    assert c["heading"][0] == pytest.approx(phi[30], abs=1e-4)  # recomputed from (s, d)
    assert c["heading"][-1] == pytest.approx(phi[30] + 8.0 * 3.0 / radius, abs=0.02)
    assert math.isclose(c["v"][-1], 8.0, abs_tol=1e-6)
