"""The overtaking builder: defaults, presets, the history and its trigger, errors, example.json."""

from pathlib import Path

import numpy as np
import pytest

import jaxreasons
from jaxreasons import InputError
from jaxreasons.scenarios import overtaking, overtaking_config

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64


@pytest.fixture(scope="module")
def case():
    return overtaking()


def numpy_history(cfg):
    """The following phase and the paper's reasons, as a plain Python loop."""
    p = cfg.reason_parameters
    n = int(round(cfg.history_max / cfg.dt)) + 1
    t = np.arange(n) * cfg.dt
    ex, ey = cfg.cyclist_speed * t, np.full(n, -cfg.lane_width / 2)
    cx, cy = cfg.follow_distance + cfg.cyclist_speed * t, np.full(n, cfg.cyclist_y)
    f = np.zeros((3, n))
    t_el = t_fo = 0.0
    counters = np.zeros((2, n))
    for step in range(n):
        d_veh = -(ey[step] + cfg.ego_width / 2)  # heading 0: the left corners are nearest
        d_vc = np.hypot(ex[step] - cx[step], ey[step] - cy[step])
        f[0, step] = 1.0 if d_veh > 0 else np.exp(p["k1"] * d_veh)
        far_d = t_el < p["t_driver"] or d_vc > p["d_driver"]
        f[1, step] = 1.0 if far_d else np.exp(-p["k2"] * (t_el - p["t_driver"]))
        r_sa = 1.0 if d_vc > p["d_th"] else np.exp(-p["k3"] * (p["d_th"] - d_vc))
        far_c = t_fo < p["t_th"] or d_vc > p["d_th"]
        r_cp = 1.0 if far_c else np.exp(-p["k4"] * (t_fo - p["t_th"]))
        f[2, step] = r_sa * r_cp
        counters[:, step] = t_el, t_fo
        t_el += cfg.dt if d_vc <= p["d_driver"] else 0.0
        t_fo += cfg.dt if d_vc <= p["d_th"] else 0.0
    return t, f, counters


def first_below(series, thr):
    idx = [step for step, v in enumerate(series) if v < thr]
    return idx[0] if idx else None


def test_paper_defaults(case):
    cfg = case.config
    assert cfg.lane_width == 3.5 and cfg.ego_width == 2.0
    assert cfg.speed_limit == pytest.approx(30 / 3.6)
    assert cfg.cyclist_speed == pytest.approx(5 / 3.6)
    assert cfg.cyclist_y == pytest.approx(-2.75)
    s = case.scenario
    assert s.candidate_names == ("T1", "T2", "T3", "T4")
    assert float(s.road.lane_width) == 3.5
    assert float(s.candidates.width) == 2.0 and float(s.candidates.length) == cfg.ego_length
    np.testing.assert_allclose(np.asarray(s.road.divider)[:, 1], 0.0)
    assert s.num_steps == int(round(cfg.horizon / cfg.dt)) + 1


def test_authors_code_preset():
    cfg = overtaking_config("authors-code")
    assert (cfg.lane_width, cfg.ego_width, cfg.ego_length) == (3.0, 2.0, 3.5)
    assert cfg.trigger == "any-reason" and cfg.trigger_at == 6.7
    assert overtaking_config("authors-code", lane_width=3.2).lane_width == 3.2


def test_trigger_is_the_first_step_below_threshold(case):
    cfg, h = case.config, case.history
    t, f, counters = numpy_history(cfg)
    np.testing.assert_allclose(h.per_step, f, rtol=1e-12, atol=1e-12)
    score_step = f.mean(axis=0)  # equal weights, B = 1
    score_mean = np.cumsum(score_step) / np.arange(1, f.shape[1] + 1)
    reasons_mean = np.cumsum(f, axis=1) / np.arange(1, f.shape[1] + 1)
    expect = {
        "score/step": first_below(score_step, 0.7),
        "score/mean": first_below(score_mean, 0.7),
        "any-reason/step": first_below(f.min(axis=0), 0.7),
        "any-reason/mean": first_below(reasons_mean.min(axis=0), 0.7),
    }
    for rule, step in expect.items():
        got = h.trigger_times[rule]
        assert (got is None) == (step is None)
        if step is not None:
            assert got == pytest.approx(t[step])
    l_star = expect["score/step"]
    assert h.trigger_step == l_star
    assert score_step[l_star] < 0.7 <= score_step[:l_star].min()
    # the counters carried into the candidates are the history's at the trigger
    assert float(case.scenario.initial.t_elapsed) == pytest.approx(counters[0, l_star])
    assert float(case.scenario.initial.t_follow) == pytest.approx(counters[1, l_star])


def test_only_the_overtakes_cross_the_dividing_line(case):
    import jax

    from jaxreasons.engine._geometry import lane_margin

    c = case.scenario.candidates
    d_veh = np.asarray(
        jax.jit(lane_margin)(c.x, c.y, c.heading, c.length, c.width, case.scenario.road.divider)
    )
    names = case.scenario.candidate_names
    assert (d_veh[names.index("T4")] > 0).all(), "T4 never crosses"
    for name in ("T1", "T2", "T3"):
        row = d_veh[names.index(name)]
        assert row.min() < 0 and row[0] > 0 and row[-1] > 0, name
    assert (np.abs(np.asarray(c.y)) <= case.config.lane_width).all()


def test_lattice_from_the_trigger_state_contains_t1_t2_t3(case):
    from jaxreasons.scenarios import lattice

    cfg = case.config
    lat = lattice(
        case.start,
        cfg.geometry,
        clearances=[1.0, 1.5, 2.0],
        accelerations=[2.0, 2.4],
        durations=[1.0, 3.0, 4.5],
        horizon=cfg.horizon,
        dt=cfg.dt,
        limits=cfg.limits,
    )
    scen = case.with_candidates(lat)
    assert scen.num_steps == case.scenario.num_steps and len(scen.candidate_names) == 18
    big = np.asarray(jaxreasons.evaluate(scen).agent_scores)
    small = np.asarray(jaxreasons.evaluate(case.scenario).agent_scores)
    for k, c in enumerate([1.0, 1.5, 2.0]):
        row = int(
            np.nonzero((lat.clearance == c) & (lat.acceleration == 2.0) & (lat.duration == 3.0))[0][
                0
            ]
        )
        np.testing.assert_allclose(big[row], small[k], rtol=1e-12)
    feasible = case.with_candidates(lat, feasible_only=True)
    assert len(feasible.candidate_names) == int(lat.feasible.sum()) < 18


def test_candidates_start_from_the_trigger_state(case):
    h = case.history
    step = h.trigger_step
    c = case.scenario.candidates
    np.testing.assert_allclose(np.asarray(c.x)[:, 0], h.ego_x[step])
    np.testing.assert_allclose(np.asarray(c.y)[:, 0], h.ego_y[step])
    ent = case.scenario.entities
    assert float(ent.x[0, 0]) == pytest.approx(h.cyclist_x[step])


def test_other_trigger_rules_and_forced_time():
    mean = overtaking(running="mean")
    assert mean.trigger_time == pytest.approx(mean.history.trigger_times["score/mean"])
    forced = overtaking(trigger_at=3.0)
    assert forced.trigger_time == pytest.approx(3.0) and forced.history.forced
    assert float(forced.scenario.initial.t_follow) == pytest.approx(3.0)


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"cyclist_speed": -1.0}, "cyclist_speed"),
        ({"speed_limit": -5.0}, "speed_limit"),
        ({"clearances": (1.0, 1.5, 9.0)}, "clearances[2]"),
        ({"clearances": (2.0, 1.5, 1.0)}, "clearances"),
        ({"ego_width": 4.0}, "ego_width"),
        ({"follow_distance": 1.0}, "follow_distance"),
        ({"trigger": "sometimes"}, "trigger"),
        ({"horizon": 10.05}, "horizon"),
        ({"parameters": {"k9": 1.0}}, "parameters.k9"),
        ({"wheels": 4}, "wheels"),
        ({"comfort": {"jerk_max": -1.0}}, "comfort.jerk_max"),
        ({"comfort": {"grip": 1.0}}, "comfort.grip"),
    ],
)
def test_bad_arguments_name_the_field(overrides, field):
    with pytest.raises(InputError) as err:
        overtaking_config(**overrides)
    assert str(err.value).startswith(f"{field}: expected")


def test_bad_preset_and_infeasible_horizon():
    with pytest.raises(InputError, match="^preset:"):
        overtaking("tesla")
    with pytest.raises(InputError, match="^horizon:"):
        overtaking(acceleration=0.4)  # too slow to pass and be back in lane in 10 s
    with pytest.raises(InputError, match="^clearances\\[2\\]:.*yaw rate"):
        overtaking(comfort={"yaw_rate_max": 0.6})  # T3 turns out at 0.73 rad/s
    with pytest.raises(InputError, match="^history_max:"):
        overtaking(follow_distance=30.0)  # never close enough for the trigger to fire


def test_example_json_is_the_builders_output(case):
    path = Path(jaxreasons.__file__).parent / "data" / "example.json"
    ex = jaxreasons.load_scenario(path)
    s = case.scenario
    assert ex.candidate_names == s.candidate_names
    for attr in ("x", "y", "heading"):
        np.testing.assert_allclose(
            getattr(ex.candidates, attr), getattr(s.candidates, attr), rtol=1e-12, atol=1e-12
        )
    np.testing.assert_allclose(ex.entities.x, s.entities.x, rtol=1e-12)
    assert float(ex.initial.t_elapsed) == pytest.approx(float(s.initial.t_elapsed))
    assert float(ex.initial.t_follow) == pytest.approx(float(s.initial.t_follow))
