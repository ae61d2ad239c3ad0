import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import assert_close, count_compiles
from _reference import d_veh as ref_d_veh
from _reference import reasons as ref_reasons

import jaxreasons as jr
from jaxreasons.engine._types import PARAMETER_DEFAULTS

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64

DIVIDER_STRAIGHT = [[-100.0, 0.0], [300.0, 0.0]]
DIVIDER_BENT = [[-100.0, 0.0], [20.0, 0.0], [60.0, 4.0], [300.0, 10.0]]


def random_scenario(
    seed,
    num_candidates=4,
    num_steps=40,
    divider=DIVIDER_STRAIGHT,
    dtype=None,
    initial=None,
    parameters=None,
):
    rng = np.random.default_rng(seed)
    dt = 0.1
    t = np.arange(num_steps) * dt
    cyc_x = 10.0 + 1.4 * t
    cyc_y = np.full(num_steps, -2.7)
    candidates = {}
    for k in range(num_candidates):
        speed = rng.uniform(1.0, 8.0)
        x = rng.uniform(-5.0, 8.0) + speed * t
        y = -1.75 + np.cumsum(rng.normal(0.0, 0.25, num_steps))
        h = rng.normal(0.0, 0.3, num_steps)
        candidates[f"C{k}"] = {"x": x, "y": y, "heading": h}
    return jr.make_scenario(
        dt=dt,
        divider=divider,
        lane_width=3.5,
        candidates=candidates,
        entities={"cyclist": {"x": cyc_x, "y": cyc_y}},
        ego_length=4.5,
        ego_width=2.0,
        initial=initial or {"t_elapsed": rng.uniform(0, 9), "t_follow": rng.uniform(0, 6)},
        parameters=parameters,
        dtype=dtype,
    )


def reference_per_step(s):
    c, e = s.candidates, s.entities
    p = s.params.as_dict()
    divider = np.asarray(s.road.divider, dtype=float).tolist()
    out = []
    for k in range(c.x.shape[0]):
        traj = (
            np.asarray(c.x[k], float).tolist(),
            np.asarray(c.y[k], float).tolist(),
            np.asarray(c.heading[k], float).tolist(),
        )
        cyc = (np.asarray(e.x[0], float).tolist(), np.asarray(e.y[0], float).tolist())
        out.append(
            ref_reasons(
                traj,
                cyc,
                float(s.dt),
                divider,
                float(c.length),
                float(c.width),
                p,
                float(s.initial.t_elapsed),
                float(s.initial.t_follow),
            )
        )
    return np.asarray(out)


@pytest.mark.parametrize("divider", [DIVIDER_STRAIGHT, DIVIDER_BENT], ids=["straight", "bent"])
def test_kernels_match_plain_python_loop(dtype, divider):
    s = random_scenario(0, divider=divider, dtype=dtype)
    got = np.asarray(jr.per_step_values(s))
    assert got.dtype == dtype
    expected = reference_per_step(
        jr.make_scenario(
            dt=0.1,
            divider=divider,
            lane_width=3.5,
            candidates={
                n: {
                    "x": np.asarray(s.candidates.x[k], float),
                    "y": np.asarray(s.candidates.y[k], float),
                    "heading": np.asarray(s.candidates.heading[k], float),
                }
                for k, n in enumerate(s.candidate_names)
            },
            entities={
                "cyclist": {
                    "x": np.asarray(s.entities.x[0], float),
                    "y": np.asarray(s.entities.y[0], float),
                }
            },
            ego_length=4.5,
            ego_width=2.0,
            initial={
                "t_elapsed": float(s.initial.t_elapsed),
                "t_follow": float(s.initial.t_follow),
            },
            dtype=np.float64,
        )
    )
    if dtype == np.float32:
        # float32 distances can fall on the other side of a threshold; compare where the
        # float64 distance is clear of every gate.
        d_vc = np.asarray(jr.step_inputs(s).d_vc, float)
        clear = np.abs(d_vc[:, None, :] - np.array([12.0, 12.0, 10.0])[None, :, None]) > 1e-3
        np.testing.assert_allclose(got[clear], expected[clear], rtol=1e-4, atol=1e-5)
    else:
        assert_close(got, expected, dtype)


def test_d_veh_matches_reference_on_bent_divider():
    rng = np.random.default_rng(3)
    x, y, h = rng.uniform(-20, 120, 200), rng.uniform(-6, 12, 200), rng.uniform(-3, 3, 200)
    from jaxreasons.engine._geometry import lane_margin

    got = jax.jit(lane_margin)(
        jnp.asarray(x),
        jnp.asarray(y),
        jnp.asarray(h),
        jnp.asarray(4.5),
        jnp.asarray(2.0),
        jnp.asarray(DIVIDER_BENT),
    )
    expected = [ref_d_veh(a, b, c, 4.5, 2.0, DIVIDER_BENT) for a, b, c in zip(x, y, h)]
    assert_close(got, expected, np.float64, atol=1e-9)


def single_step_scenario(ego_xy, cyc_xy, heading=0.0, initial=None, num_steps=1, dtype=None):
    x, y = ego_xy
    cx, cy = cyc_xy
    return jr.make_scenario(
        dt=0.1,
        divider=DIVIDER_STRAIGHT,
        lane_width=3.5,
        candidates={
            "A": {"x": [x] * num_steps, "y": [y] * num_steps, "heading": [heading] * num_steps}
        },
        entities={"cyclist": {"x": [cx] * num_steps, "y": [cy] * num_steps}},
        ego_length=4.0,
        ego_width=2.0,
        initial=initial,
        dtype=dtype,
    )


def test_hand_computed_lane_compliance(dtype):
    inside = single_step_scenario((0.0, -1.75), (100.0, -2.7), dtype=dtype)
    assert float(jr.per_step_values(inside)[0, 0, 0]) == 1.0
    # Footprint spans y in [-1.5, 0.5]: it reaches 0.5 m across the divider.
    across = single_step_scenario((0.0, -0.5), (100.0, -2.7), dtype=dtype)
    assert_close(jr.per_step_values(across)[0, 0, 0], math.exp(-0.2 * 0.5), dtype)
    # Heading pi/2 turns the 4 m x 2 m box: it spans y in [-3.75, 0.25].
    turned = single_step_scenario((0.0, -1.75), (100.0, -2.7), heading=math.pi / 2, dtype=dtype)
    assert_close(jr.per_step_values(turned)[0, 0, 0], math.exp(-0.2 * 0.25), dtype, atol=1e-6)


def test_counters_follow_the_papers_order(dtype):
    # Ego 6 m behind the cyclist: d_vc = 6 <= d_th = 10 and <= d_driver = 12 at every step.
    s = single_step_scenario(
        (0.0, -1.75),
        (6.0, -1.75),
        num_steps=4,
        initial={"t_elapsed": 7.9, "t_follow": 4.9},
        dtype=dtype,
    )
    f = np.asarray(jr.per_step_values(s), float)[0]
    k = 0.2
    # Driver: t_l = 7.9, 8.0, 8.1, 8.2 -> 1 below t_driver = 8, then exp(-k (t - 8)).
    assert_close(f[1], [1.0, 1.0, math.exp(-k * 0.1), math.exp(-k * 0.2)], dtype, atol=2e-6)
    # Cyclist: R_sa = exp(-k (10 - 6)); t_follow = 4.9, 5.0, 5.1, 5.2 against t_th = 5.
    r_sa = math.exp(-k * 4.0)
    assert_close(
        f[2], [r_sa, r_sa, r_sa * math.exp(-k * 0.1), r_sa * math.exp(-k * 0.2)], dtype, atol=2e-6
    )


def test_distance_gates_are_inclusive(dtype):
    # d_vc exactly at d_driver = 12 m counts as close; just beyond does not.
    t0 = {"t_elapsed": 9.0, "t_follow": 0.0}
    at = single_step_scenario((0.0, -1.0), (12.0, -1.0), initial=t0, dtype=dtype)
    beyond = single_step_scenario((0.0, -1.0), (12.5, -1.0), initial=t0, dtype=dtype)
    assert_close(jr.per_step_values(at)[0, 1, 0], math.exp(-0.2 * 1.0), dtype)
    assert float(jr.per_step_values(beyond)[0, 1, 0]) == 1.0
    # The counter only moves while close: two steps beyond keep t_elapsed at 9 for good.
    s = single_step_scenario(
        (0.0, -1.0),
        (12.5, -1.0),
        num_steps=3,
        initial={"t_elapsed": 0.0, "t_follow": 4.95},
        dtype=dtype,
    )
    assert np.all(np.asarray(jr.per_step_values(s))[0, 1:] == 1.0)


def test_vmap_over_candidates_equals_loop(dtype):
    s = random_scenario(1, num_candidates=4, dtype=dtype)
    batched = np.asarray(jr.agent_scores(s))
    for k in range(4):
        c = s.candidates
        one = s.replace(
            candidates=type(c)(
                c.x[k : k + 1],
                c.y[k : k + 1],
                c.heading[k : k + 1],
                c.length,
                c.width,
                (c.names[k],),
            )
        )
        assert_close(jr.agent_scores(one)[0], batched[k], dtype)


def test_scores_in_unit_interval_and_selection():
    for seed in range(3):
        s = random_scenario(seed, num_candidates=6)
        result = jr.evaluate(s)
        for values in (result.per_step, result.reason_values, result.agent_scores, result.scores):
            v = np.asarray(values)
            assert np.all((v >= 0) & (v <= 1))
        assert result.selected == int(np.argmax(np.asarray(result.scores)))


def test_agent_permutation_equivariance():
    s = random_scenario(4)
    w = np.array([0.5, 0.3, 0.2])
    base = jr.evaluate(s, w)
    order = [2, 0, 1]
    permuted = s.replace(agents=tuple(s.agents[i] for i in order))
    out = jr.evaluate(permuted, w[order])
    assert_close(out.agent_scores, np.asarray(base.agent_scores)[:, order], np.float32)
    assert_close(out.scores, base.scores, np.float32)
    assert out.selected == base.selected


def test_weighted_and_balanced_scores_against_numpy():
    s = random_scenario(5)
    w = [0.2, 0.6, 0.2]
    result = jr.evaluate(s, w)
    s_i = np.asarray(result.agent_scores, float)
    assert_close(result.weighted, s_i @ np.array(w), np.float32)
    assert_close(result.scores, 0.6 * (1 - np.sqrt(24) / 15) * (s_i @ np.array(w)), np.float32)


@pytest.mark.parametrize("phi", ["mean", "min", "discounted", "trapezoid"])
def test_temporal_aggregation_against_numpy(phi):
    s = random_scenario(6, dtype=np.float64)
    f = np.asarray(jr.per_step_values(s))
    got = np.asarray(jr.evaluate(s, phi=phi, discount=0.9).reason_values)
    if phi == "mean":
        expected = f.mean(-1)
    elif phi == "min":
        expected = f.min(-1)
    elif phi == "discounted":
        g = 0.9 ** np.arange(f.shape[-1])
        expected = (f * g).sum(-1) / g.sum()
    else:
        expected = np.trapezoid(f, dx=1.0, axis=-1) / (f.shape[-1] - 1)
    assert_close(got, expected, np.float64)


def test_user_reason_and_several_reasons_per_agent():
    def near_centre(carry, x, ctx):
        return carry, jnp.exp(-jnp.abs(x.ego[1] + 1.75))

    def slow_counter_init(ctx):
        return jnp.zeros((), ctx.dt.dtype)

    def slow_counter(carry, x, ctx):
        value = jnp.exp(-0.1 * carry)
        return carry + ctx.dt, value

    centre = jr.Reason("near_centre", None, near_centre)
    counter = jr.Reason("time_penalty", slow_counter_init, slow_counter)
    agents = (
        jr.Agent("policymaker", (jr.lane_compliance, centre), alpha=(0.25, 0.75)),
        jr.Agent("driver", (jr.time_efficiency,)),
        jr.Agent("cyclist", (jr.safety_comfort,)),
        jr.Agent("passenger", (counter,)),
    )
    base = random_scenario(7, dtype=np.float64)
    s = base.replace(agents=agents, weights=jnp.full(4, 0.25))
    result = jr.evaluate(s)
    f = np.asarray(result.reason_values)
    y = np.asarray(s.candidates.y)
    assert_close(f[:, 1], np.exp(-np.abs(y + 1.75)).mean(-1), np.float64)
    t = np.arange(y.shape[1]) * 0.1
    assert_close(f[:, 4], np.exp(-0.1 * t).mean() * np.ones(y.shape[0]), np.float64)
    s_i = np.asarray(result.agent_scores)
    assert_close(s_i[:, 0], 0.25 * f[:, 0] + 0.75 * f[:, 1], np.float64)
    assert result.reason_names == (
        "lane_compliance",
        "near_centre",
        "time_efficiency",
        "safety_comfort",
        "time_penalty",
    )
    assert_close(result.scores, s_i.mean(-1), np.float64)


def test_finite_gradients_wrt_trajectory():
    s = random_scenario(8, num_candidates=2, num_steps=20, dtype=np.float64)

    def total(x, y, heading, temperature=None):
        c = s.candidates
        scen = s.replace(candidates=type(c)(x, y, heading, c.length, c.width, c.names))
        return jnp.sum(jr.agent_scores(scen, temperature=temperature))

    c = s.candidates
    for temperature in (None, 0.5):
        grads = jax.grad(total, argnums=(0, 1, 2))(c.x, c.y, c.heading, temperature)
        for g in grads:
            assert np.all(np.isfinite(np.asarray(g)))
        assert np.any(np.asarray(grads[1]) != 0)
    from jax.test_util import check_grads

    check_grads(lambda y: total(c.x, y, c.heading, 0.5), (c.y,), order=1, modes=("rev",), eps=1e-4)


def test_gradient_reaches_thresholds_only_with_temperature():
    s = random_scenario(9, dtype=np.float64, initial={"t_elapsed": 9.0, "t_follow": 6.0})

    def loss(d_driver, temperature):
        return jnp.sum(
            jr.agent_scores(s, s.params.replace(d_driver=d_driver), temperature=temperature)
        )

    exact = jax.grad(loss)(jnp.asarray(12.0), None)
    smooth = jax.grad(loss)(jnp.asarray(12.0), 1.0)
    assert float(exact) == 0.0
    assert np.isfinite(float(smooth)) and float(smooth) != 0.0


def test_new_weights_and_parameters_do_not_retrace():
    s = random_scenario(10, dtype=np.float32)
    jr.evaluate(s, [0.2, 0.3, 0.5])
    jr.agent_scores(s, s.params.replace(d_th=jnp.asarray(9.0, jnp.float32)))
    weights = ([0.6, 0.3, 0.1], [0.1, 0.1, 0.8])
    thresholds = [jnp.asarray(d, jnp.float32) for d in (7.0, 11.0, 13.5)]
    k3 = jnp.asarray(0.3, jnp.float32)
    jnp.asarray(weights[0], jnp.float32)  # the eager conversion's own program, once
    with count_compiles() as seen:
        for w in weights:
            jr.evaluate(s, w)
        for d_th in thresholds:
            jr.agent_scores(s, s.params.replace(d_th=d_th, k3=k3))
    assert seen.traces == 0 and seen.compiles == 0, seen.names


def test_vmap_over_parameters_equals_loop():
    s = random_scenario(11, dtype=np.float64, initial={"t_elapsed": 7.0, "t_follow": 4.0})
    values = jnp.linspace(6.0, 14.0, 5)
    batched = jax.vmap(lambda d: jr.agent_scores(s, s.params.replace(d_th=d)))(values)
    for i, d in enumerate(values):
        assert_close(batched[i], jr.agent_scores(s, s.params.replace(d_th=d)), np.float64)


def test_default_parameters_are_the_papers():
    paper = {
        "k1": 0.2,
        "k2": 0.2,
        "k3": 0.2,
        "k4": 0.2,
        "d_th": 10.0,
        "t_th": 5.0,
        "d_driver": 12.0,
        "t_driver": 8.0,
    }
    assert {k: PARAMETER_DEFAULTS[k] for k in paper} == paper


@pytest.mark.parametrize("phi", ["mean", "min", "discounted", "trapezoid"])
@pytest.mark.parametrize("temperature", [None, 0.5])
def test_agent_scores_fold_equals_per_step_values(dtype, phi, temperature):
    s = random_scenario(12, dtype=dtype)
    f = np.asarray(jr.per_step_values(s, temperature=temperature), float)
    if phi == "mean":
        expected = f.mean(-1)
    elif phi == "min":
        expected = f.min(-1)
    elif phi == "discounted":
        gamma = 0.95 ** np.arange(f.shape[-1])
        expected = (f * gamma).sum(-1) / gamma.sum()
    else:
        expected = np.trapezoid(f, dx=1.0, axis=-1) / (f.shape[-1] - 1)
    got = jr.agent_scores(s, phi=phi, temperature=temperature)
    assert got.dtype == dtype
    assert_close(got, expected, dtype)
