"""The reason library against the plain-Python references of tests/_reference.py."""

import math

import _reference as ref
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import assert_close

import jaxreasons as jr

DT = 0.2
T = 26


def _arc_line(radius, offset, start=-20.0, stop=140.0, step=1.0):
    """A road line ``offset`` m left of a centre line that is straight to s = 20 m and then
    bends left with ``radius``."""
    s = np.arange(start, stop + 1e-9, step)
    bend = np.maximum(s - 20.0, 0.0)
    x = np.where(s <= 20.0, s, 20.0 + radius * np.sin(bend / radius))
    y = np.where(s <= 20.0, 0.0, radius * (1 - np.cos(bend / radius)))
    h = bend / radius
    return np.stack([x - np.sin(h) * offset, y + np.cos(h) * offset], axis=1)


def _scene(dtype, agents, seed=0, speed_limit=12.0, **kw):
    rng = np.random.default_rng(seed)
    t = np.arange(T) * DT
    candidates = {}
    for k in range(4):
        v = rng.uniform(4.0, 11.0)
        x = rng.uniform(-2.0, 2.0) + v * t + rng.uniform(-0.4, 0.4) * t**2
        y = -1.75 + rng.uniform(0.0, 3.0) * np.sin(np.pi * t / t[-1]) ** 2 + 0.02 * x
        candidates[f"C{k}"] = {"x": x, "y": y}
    valid = t >= 1.0
    entities = {
        "bike_a": {
            "type": "cyclist",
            "length": 1.8,
            "width": 0.6,
            "x": 12.0 + 4.5 * t,
            "y": np.full(T, -2.6),
        },
        "bike_b": {
            "type": "cyclist",
            "length": 1.8,
            "width": 0.6,
            "x": [None if not ok else float(20.0 + 4.0 * u) for u, ok in zip(t, valid)],
            "y": [None if not ok else -2.4 for ok in valid],
            "valid": valid.tolist(),
        },
        "car": {
            "type": "vehicle",
            "length": 4.6,
            "width": 1.9,
            "x": 90.0 - 11.0 * t,
            "y": np.full(T, 1.75),
            "heading": np.full(T, np.pi),
        },
    }
    lines = [
        {"kind": "no_passing", "points": _arc_line(150.0, 0.0, stop=40.0).tolist()},
        {"kind": "lane_line", "points": _arc_line(150.0, 0.0, start=40.0).tolist()},
        {"kind": "road_edge", "points": _arc_line(150.0, -3.2).tolist(), "road_on": "left"},
        {"kind": "road_edge", "points": _arc_line(150.0, 3.5).tolist(), "road_on": "right"},
    ]
    return jr.make_scenario(
        dt=DT,
        lines=lines,
        candidates=candidates,
        entities=entities,
        speed_limit=speed_limit,
        ego_length=4.5,
        ego_width=1.9,
        initial={"t_elapsed": 6.0, "t_follow": {"bike_a": 4.0}},
        agents=agents,
        dtype=dtype,
        **kw,
    )


def _floats(a):
    return np.asarray(a, dtype=np.float64).tolist()


def _ego(s, k):
    c = s.candidates
    return [
        (x, y, h, float(c.length), float(c.width))
        for x, y, h in zip(_floats(c.x[k]), _floats(c.y[k]), _floats(c.heading[k]))
    ]


def _entities(s, idx):
    e = s.entities
    out = []
    for q in idx:
        rows = zip(
            _floats(e.x[q]),
            _floats(e.y[q]),
            _floats(e.heading[q]),
            [float(e.length[q])] * T,
            [float(e.width[q])] * T,
            [v > 0 for v in _floats(e.valid[q])],
        )
        out.append(list(rows))
    return out


def _one_agent(*reasons):
    return (jr.Agent("a", tuple(reasons)),)


def test_safety_comfort_over_entities_matches_reference(dtype):
    reasons = [
        jr.make_reason("safety_comfort"),
        jr.make_reason("safety_comfort", combine="product"),
        jr.make_reason("safety_comfort", distance="gap", parameters={"d_th": 6.0}),
        jr.make_reason("safety_comfort", entities=["bike_b"]),
    ]
    s = _scene(dtype, _one_agent(*reasons))
    got = np.asarray(jr.per_step_values(s))
    p = s.params.as_dict()
    for k in range(4):
        ego = _ego(s, k)
        both = _entities(s, [0, 1])
        assert_close(got[k, 0], ref.safety_comfort_entities(ego, both, DT, p, [4.0, 0.0]), dtype)
        assert_close(
            got[k, 1],
            ref.safety_comfort_entities(ego, both, DT, p, [4.0, 0.0], combine="product"),
            dtype,
        )
        assert_close(
            got[k, 2],
            ref.safety_comfort_entities(ego, both, DT, {**p, "d_th": 6.0}, [4.0, 0.0], mode="gap"),
            dtype,
        )
        assert_close(
            got[k, 3], ref.safety_comfort_entities(ego, _entities(s, [1]), DT, p, [0.0]), dtype
        )


def test_one_valid_cyclist_is_the_papers_f3(dtype):
    """With one cyclist valid throughout, the entity version equals the paper's reference."""
    s = _scene(
        dtype,
        _one_agent(
            jr.make_reason("safety_comfort", entities=["bike_a"]),
            jr.make_reason("time_efficiency", entities=["bike_a"]),
        ),
    )
    got = np.asarray(jr.per_step_values(s))
    p = s.params.as_dict()
    e = s.entities
    cyc = (_floats(e.x[0]), _floats(e.y[0]))
    for k in range(4):
        c = s.candidates
        traj = (_floats(c.x[k]), _floats(c.y[k]), _floats(c.heading[k]))
        # a divider far to the left: f1 is not compared
        _, f2, f3 = ref.reasons(
            traj,
            cyc,
            DT,
            [[-100.0, 100.0], [300.0, 100.0]],
            float(c.length),
            float(c.width),
            p,
            6.0,
            4.0,
        )
        assert_close(got[k, 0], f3, dtype)
        assert_close(got[k, 1], f2, dtype)


def test_time_efficiency_over_entities_and_headway(dtype):
    s = _scene(dtype, _one_agent(jr.make_reason("time_efficiency"), jr.make_reason("headway")))
    got = np.asarray(jr.per_step_values(s))
    p = s.params.as_dict()
    car_speed = [[11.0] * T]
    for k in range(4):
        ego = _ego(s, k)
        mot = ref.motion(*[list(v) for v in zip(*[e[:3] for e in ego])], DT)
        v_ego = [m[0] for m in mot]
        assert_close(
            got[k, 0], ref.time_efficiency_entities(ego, _entities(s, [0, 1]), DT, p, 6.0), dtype
        )
        assert_close(
            got[k, 1],
            ref.headway(ego, v_ego, _entities(s, [2]), car_speed, p),
            dtype,
            atol=2e-5 if dtype == np.float32 else 1e-11,
        )


def test_kinematic_reasons_match_reference(dtype):
    s = _scene(
        dtype,
        _one_agent(
            jr.make_reason("comfort"),
            jr.make_reason("speed_compliance"),
            jr.make_reason("progress"),
            jr.make_reason("road_edge_compliance"),
            jr.make_reason("lane_compliance"),
        ),
    )
    got = np.asarray(jr.per_step_values(s))
    p = s.params.as_dict()
    road = s.road
    lines = [np.asarray(line, float).tolist() for line in road.lines]
    for k in range(4):
        ego = _ego(s, k)
        xs, ys, hs = ([e[i] for e in ego] for i in range(3))
        mot = ref.motion(xs, ys, hs, DT)
        assert_close(
            got[k, 0], ref.comfort(mot, p), dtype, atol=1e-5 if dtype == np.float32 else 1e-11
        )
        assert_close(
            got[k, 1],
            ref.speed_compliance(mot, 12.0, p),
            dtype,
            atol=1e-5 if dtype == np.float32 else 1e-11,
        )
        arcs = [ref.line_signed(x, y, lines[0])[1] for x, y in zip(xs, ys)]
        assert_close(got[k, 2], ref.progress(arcs, DT, 12.0), dtype)
        edge = [
            min(ref.line_margin(*e, lines[2], side=-1.0), ref.line_margin(*e, lines[3]))
            for e in ego
        ]
        assert_close(got[k, 3], [math.exp(p["k_edge"] * min(m, 0.0)) for m in edge], dtype)
        d_veh = [ref.line_margin(*e, lines[0]) for e in ego]
        assert_close(got[k, 4], [math.exp(p["k1"] * min(m, 0.0)) for m in d_veh], dtype)


def test_given_speed_and_acceleration_are_used(dtype):
    t = np.arange(T) * DT
    line = [{"kind": "no_passing", "points": [[-10.0, 0.0], [200.0, 0.0]]}]
    v = 15.0 + 0.0 * t
    a = np.full(T, -3.0)
    s = jr.make_scenario(
        dt=DT,
        lines=line,
        speed_limit=12.0,
        dtype=dtype,
        candidates={"c": {"x": 10.0 * t, "y": np.full(T, -1.75), "v": v, "a": a}},
        agents=_one_agent(jr.make_reason("speed_compliance"), jr.make_reason("comfort")),
    )
    got = np.asarray(jr.per_step_values(s))[0]
    p = s.params.as_dict()
    assert_close(got[0], [math.exp(-p["k_speed"] * 3.0)] * T, dtype)
    assert_close(got[1], [math.exp(-p["k_comfort"] * (3.0 / p["a_brake_max"]) ** 2)] * T, dtype)


@pytest.mark.x64
def test_gradients_with_temperature_match_finite_differences_of_reference():
    """d/d(d_th) of the smooth safety_comfort over entities vs central differences of the
    plain-Python reference with the same sigmoid gates."""
    if True:
        s = _scene(
            np.float64,
            _one_agent(jr.make_reason("safety_comfort"), jr.make_reason("time_efficiency")),
        )
        tau = 0.5

        def total(d_th, d_driver):
            params = s.params.replace(d_th=d_th, d_driver=d_driver)
            return jnp.sum(jr.per_step_values(s, params, temperature=tau))

        g = jax.grad(total, argnums=(0, 1))(
            jnp.asarray(10.0, jnp.float64), jnp.asarray(12.0, jnp.float64)
        )
        p = s.params.as_dict()

        def reference(d_th, d_driver):
            q = {**p, "d_th": d_th, "d_driver": d_driver}
            out = 0.0
            for k in range(4):
                ego = _ego(s, k)
                both = _entities(s, [0, 1])
                out += sum(ref.safety_comfort_entities(ego, both, DT, q, [4.0, 0.0], tau=tau))
                out += sum(ref.time_efficiency_entities(ego, both, DT, q, 6.0, tau=tau))
            return out

        h = 1e-5
        fd = (
            (reference(10.0 + h, 12.0) - reference(10.0 - h, 12.0)) / (2 * h),
            (reference(10.0, 12.0 + h) - reference(10.0, 12.0 - h)) / (2 * h),
        )
        assert abs(float(g[0]) - fd[0]) < 1e-6 * max(1.0, abs(fd[0]))
        assert abs(float(g[1]) - fd[1]) < 1e-6 * max(1.0, abs(fd[1]))
        assert abs(fd[0]) > 1e-3 and abs(fd[1]) > 1e-4


@pytest.mark.x64
def test_gap_distance_matches_reference():
    from jaxreasons.engine import footprint_gap

    rng = np.random.default_rng(3)
    low = [-3, -3, -3.2, 0.5, 0.3]
    high = [3, 3, 3.2, 5, 2.5]
    a = rng.uniform(low, high, size=(200, 5))
    b = rng.uniform(low, high, size=(200, 5))
    # one vmapped call under jit: 200 eager calls cost seconds of dispatch
    got = np.asarray(jax.jit(jax.vmap(footprint_gap))(*jnp.asarray(np.hstack([a, b]).T)))
    want = [ref.rect_gap(tuple(a[i]), tuple(b[i])) for i in range(200)]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_windowed_search_equals_exhaustive_reference(dtype):
    """A 200-vertex line: the windowed nearest-segment search gives the exhaustive margins."""
    s = _scene(
        dtype, _one_agent(jr.make_reason("lane_compliance"), jr.make_reason("road_edge_compliance"))
    )
    assert s.road.window > 0
    got = np.asarray(jr.step_inputs(s).d_edge)
    lines = [np.asarray(line, float).tolist() for line in s.road.lines]
    for k in range(4):
        want = [
            min(ref.line_margin(*e, lines[2], side=-1.0), ref.line_margin(*e, lines[3]))
            for e in _ego(s, k)
        ]
        assert_close(got[k], want, dtype, atol=2e-5 if dtype == np.float32 else 1e-10)


def test_per_reason_parameters_do_not_recompile():
    from jaxreasons.engine import _kernels

    s1 = _scene(np.float32, _one_agent(jr.make_reason("safety_comfort", parameters={"d_th": 7.0})))
    jr.agent_scores(s1)
    size = _kernels.agent_scores_jit._cache_size()
    s2 = _scene(np.float32, _one_agent(jr.make_reason("safety_comfort", parameters={"d_th": 9.0})))
    a1, a2 = jr.agent_scores(s1), jr.agent_scores(s2)
    assert _kernels.agent_scores_jit._cache_size() == size
    assert not np.allclose(np.asarray(a1), np.asarray(a2))


def test_registered_reason_by_name():
    def centred(carry, x, ctx):
        return carry, jnp.exp(-jnp.abs(x.ego[1] + 1.75))

    name = "test_centred_lane"
    jr.register_reason(name, jr.Reason(name, None, centred), replace=True)
    s = _scene(np.float32, _one_agent(jr.make_reason(name)))
    got = np.asarray(jr.per_step_values(s))[:, 0]
    want = np.exp(-np.abs(np.asarray(s.candidates.y, float) + 1.75))
    assert_close(got, want, np.float32)
    assert name in jr.reason_names()


@pytest.mark.parametrize(
    "bad, field",
    [
        (lambda: jr.make_reason("no_such_reason"), "reason"),
        (lambda: jr.make_reason("safety_comfort", combine="max"), "reason.combine"),
        (lambda: jr.make_reason("safety_comfort", distance="edge"), "reason.distance"),
        (lambda: jr.make_reason("comfort", entities=["car"]), "reason.entities"),
        (lambda: jr.make_reason("comfort", colour="red"), "reason.colour"),
        (lambda: jr.make_reason("headway", entities={"type": "tram"}), "reason.entities.type"),
        (lambda: jr.make_reason("headway", parameters={"k9": 1.0}), "reason.parameters.k9"),
    ],
)
def test_bad_reason_specs_name_the_field(bad, field):
    with pytest.raises(jr.InputError) as err:
        bad()
    assert err.value.field == field


def test_speed_limit_required_by_speed_reasons():
    with pytest.raises(jr.InputError) as err:
        _scene(np.float32, _one_agent(jr.make_reason("progress")), speed_limit=None)
    assert err.value.field == "road.speed_limit"


def test_unknown_entity_in_selector_is_refused():
    with pytest.raises(jr.InputError) as err:
        _scene(np.float32, _one_agent(jr.make_reason("headway", entities=["bus"])))
    assert "entities" in err.value.field


def test_long_format1_divider_uses_the_window_and_matches_reference(dtype):
    """A 201-vertex format-1 divider (ends extended): windowed search, exhaustive reference."""
    t = np.arange(31) * 0.1
    xs = np.linspace(-50.0, 150.0, 201)
    divider = np.stack([xs, 0.002 * (xs + 50.0) ** 2], axis=1)
    rng = np.random.default_rng(5)
    candidates = {}
    for k in range(3):
        x = rng.uniform(0, 20) + rng.uniform(5, 12) * t
        candidates[f"C{k}"] = {
            "x": x,
            "y": 0.002 * (x + 50.0) ** 2 - 1.0 + rng.uniform(-0.8, 1.2) * np.sin(np.pi * t / t[-1]),
        }
    s = jr.make_scenario(
        dt=0.1,
        divider=divider.tolist(),
        lane_width=3.5,
        candidates=candidates,
        dtype=dtype,
        entities={"cyclist": {"x": 30 + 4 * t, "y": np.full(31, 5.0)}},
    )
    assert s.road.window > 0
    got = np.asarray(jr.step_inputs(s).d_veh)
    line = np.asarray(s.road.divider, float).tolist()
    c = s.candidates
    for k in range(3):
        want = [
            ref.d_veh(x, y, h, float(c.length), float(c.width), line)
            for x, y, h in zip(_floats(c.x[k]), _floats(c.y[k]), _floats(c.heading[k]))
        ]
        assert_close(got[k], want, dtype, atol=2e-5 if dtype == np.float32 else 1e-10)


@pytest.mark.parametrize("phi", ["mean", "min"])
def test_sweep_scenario_with_per_entity_counters_equals_the_two_calls(dtype, phi):
    # Counters per entity ((K, Q) loop state) and per-reason overrides through sweep_scenario's
    # packed, one-loop program: the same bits as agent_scores then sweep; and the scores
    # themselves against the plain-Python reference of each reason's mean.
    agents = (
        jr.Agent(
            "a",
            (
                jr.make_reason("safety_comfort"),
                jr.make_reason("safety_comfort", entities=["bike_b"], parameters={"d_th": 6.0}),
            ),
        ),
        jr.Agent("b", (jr.make_reason("time_efficiency"), jr.make_reason("headway"))),
    )
    s = _scene(dtype, agents)
    w = np.random.default_rng(5).dirichlet(np.ones(2), size=64).astype(dtype)
    one = jr.sweep_scenario(s, w, phi=phi)
    two = jr.sweep(jr.agent_scores(s, phi=phi), w)
    for name, a, b in zip(one._fields, one, two, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=name)
    if phi == "mean":
        p = s.params.as_dict()
        ego0 = _ego(s, 0)
        both = _entities(s, [0, 1])
        f_all = ref.safety_comfort_entities(ego0, both, DT, p, [4.0, 0.0])
        f_b = ref.safety_comfort_entities(ego0, _entities(s, [1]), DT, {**p, "d_th": 6.0}, [0.0])
        expected = (np.mean(f_all) + np.mean(f_b)) / 2  # agent a's two reasons, equal alpha
        assert_close(np.asarray(jr.agent_scores(s))[0, 0], expected, dtype)
