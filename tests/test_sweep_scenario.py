"""sweep_scenario: the reasons and the sweep in one jitted call, identical to agent_scores then
sweep, with no recompile for new weights, parameters or options, and its input checks."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import assert_close, count_compiles

from jaxreasons import PAPER_AGENTS, InputError, Params, load_scenario
from jaxreasons.engine._construct import scenario_with_dtype
from jaxreasons.engine._kernels import agent_scores
from jaxreasons.weights import sweep, sweep_scenario
from jaxreasons.weights._simplex import simplex_grid


@pytest.fixture(scope="module")
def example(example_path):
    return load_scenario(example_path)


def paper(example, dtype):
    return scenario_with_dtype(example, dtype)


def assert_identical(one, two):
    """Every field of two SweepResults equal, bit for bit (None where a field is dropped)."""
    for name, a, b in zip(one._fields, one, two, strict=True):
        if a is None or b is None:
            assert a is None and b is None, name
            continue
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=name)


def test_identical_to_agent_scores_then_sweep(example, dtype):
    scenario = paper(example, dtype)
    grid = simplex_grid(3, 50, dtype=dtype)
    one = sweep_scenario(scenario, grid)
    assert one.scores.shape == (1326, 4) and one.scores.dtype == dtype
    assert_identical(one, sweep(agent_scores(scenario), grid))
    light = sweep_scenario(scenario, grid, keep_scores=False)
    assert_identical(light, sweep(agent_scores(scenario), grid, keep_scores=False))
    for field in ("winner", "margin", "best"):
        np.testing.assert_array_equal(
            np.asarray(getattr(light, field)), np.asarray(getattr(one, field))
        )
    # An independent check of the sweep step: eq. (6) and the scores in plain NumPy.
    S = np.asarray(agent_scores(scenario), np.float64)
    w = np.asarray(grid, np.float64)
    rms = np.sqrt(np.mean((w - 1 / 3) ** 2, axis=1))
    balance = (1 - rms / np.sqrt(3 / 9)) * w.min(axis=1) * 3
    assert_close(one.balance, balance, dtype)
    assert_close(one.scores, balance[:, None] * (w @ S.T), dtype, atol=4 * np.finfo(dtype).eps)


def test_options_and_reason_settings_match(example, dtype):
    scenario = paper(example, dtype)
    w = np.random.default_rng(3).dirichlet(np.ones(3), size=257).astype(dtype)
    params = Params.default(dtype).replace(k1=jnp.asarray(2.5, dtype), d_th=jnp.asarray(3.0, dtype))
    settings = [
        {},
        {"params": params},
        {"phi": "min"},
        {"phi": "discounted", "discount": 0.8},
        {"temperature": 0.3},
        {"alpha": jnp.ones(3, dtype)},
    ]
    options = [
        {},
        {"balance_variant": "reported"},
        {"w_star": np.array([0.2, 0.5, 0.3])},
        {"tie_tol": 0.0},
        {"tie_tol": 1e-3},
    ]
    # Each setting with the default options, each option with the default settings.
    for reason_settings, opts in [(x, {}) for x in settings] + [({}, o) for o in options[1:]]:
        expected = sweep(agent_scores(scenario, **reason_settings), w, **opts)
        assert_identical(sweep_scenario(scenario, w, **reason_settings, **opts), expected)


@pytest.mark.x64
def test_many_candidates_and_per_reason_parameters(example):
    # 40 candidates: beyond the column-wise kernel's K <= 32, the vectorised form; and a reason
    # with its own parameter value (an override, traced like the scenario-wide ones).
    rng = np.random.default_rng(7)
    example = paper(example, np.float64)
    c = example.candidates
    jitter = rng.normal(scale=0.3, size=(10,) + c.y.shape)
    reps = lambda a: jnp.asarray(np.concatenate([np.asarray(a)] * 10))  # noqa: E731
    lane, *rest = PAPER_AGENTS
    agents = (lane._replace(reasons=(lane.reasons[0]._replace(parameters=(("k1", 3.0),)),)),)
    scenario = example.replace(
        candidates=dataclasses.replace(
            c,
            x=reps(c.x),
            y=jnp.asarray(np.concatenate(np.asarray(c.y)[None] + jitter)),
            heading=reps(c.heading),
            names=tuple(f"c{k}" for k in range(40)),
        ),
        agents=agents + tuple(rest),
    )
    w = rng.dirichlet(np.ones(3), size=300)
    assert_identical(sweep_scenario(scenario, w), sweep(agent_scores(scenario), w))


def test_new_values_never_recompile(example, dtype):
    scenario = paper(example, dtype)
    grid = simplex_grid(3, 50, dtype=dtype)
    sweep_scenario(scenario, grid, temperature=0.2, params=Params.default(dtype))
    sweep_scenario(scenario, grid, tie_tol=1e-3)
    sweep_scenario(scenario, grid, tie_tol=1e-3, w_star=np.array([0.2, 0.5, 0.3]))
    rng = np.random.default_rng(0)
    other = jnp.asarray(rng.dirichlet(np.ones(3), size=1326), dtype)
    params = Params.default(dtype).replace(k3=jnp.asarray(0.7, dtype))
    with count_compiles() as seen:
        sweep_scenario(scenario, other)
        sweep_scenario(scenario, np.asarray(other)[::-1])
        sweep_scenario(scenario, grid, temperature=0.35, params=params)
        sweep_scenario(scenario, grid, tie_tol=2e-3)
        sweep_scenario(scenario, grid, tie_tol=2e-3, w_star=np.array([0.3, 0.3, 0.4]))
        # A new scenario object with the same shapes and new values.
        moved = scenario.replace(dt=jnp.asarray(0.11, dtype))
        jax.block_until_ready(sweep_scenario(moved, grid))
    assert seen.compiles == 0 and seen.traces == 0, seen.names


def test_inside_jit_and_vmap(example):
    scenario = paper(example, np.float32)
    grid = simplex_grid(3, 20, dtype=jnp.float32)
    eager = sweep_scenario(scenario, grid)
    # Weights traced by the caller's jit: not checkable on the host, so a row off the simplex
    # gives NaN and winner -1 there, and the other rows are unchanged.
    bad = grid.at[5].set(jnp.array([0.5, 0.5, 0.5], jnp.float32))
    # (The scenario is an argument: closed over, XLA would fold its reasons at compile time.)
    inside = jax.jit(sweep_scenario)(scenario, bad)
    rows = np.arange(grid.shape[0]) != 5
    assert int(inside.winner[5]) == -1
    assert np.isnan(np.asarray(inside.margin[5])) and np.isnan(np.asarray(inside.scores[5])).all()
    for a, b in zip(inside, eager, strict=True):
        np.testing.assert_array_equal(np.asarray(a)[rows], np.asarray(b)[rows])
    # Batched reason parameters: vmap equals the loop.
    k1 = jnp.asarray([1.0, 2.0, 4.0], jnp.float32)
    params = Params.default(jnp.float32)
    batched = jax.vmap(lambda k: sweep_scenario(scenario, grid, params=params.replace(k1=k)))(k1)
    for i in range(3):
        one = sweep_scenario(scenario, grid, params=params.replace(k1=k1[i]))
        assert_identical(jax.tree.map(lambda a, i=i: a[i], batched), one)


def test_bad_input_is_one_clear_error(example):
    scenario = paper(example, np.float32)
    grid = simplex_grid(3, 10, dtype=jnp.float32)
    with pytest.raises(InputError, match=r"weights.*\(W, 3\) array") as err:
        sweep_scenario(scenario, grid[:, :2])
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match="weights"):
        sweep_scenario(scenario, grid[:0])
    with pytest.raises(InputError, match="weights"):
        sweep_scenario(scenario, "0.3, 0.3, 0.4")
    off = np.asarray(grid).copy()
    off[3] = [0.6, 0.6, 0.1]
    off[7] = np.nan
    for bad in (off, jnp.asarray(off)):
        with pytest.raises(InputError, match=r"weights\[3\]: expected weights on the simplex"):
            sweep_scenario(scenario, bad)
    # A JAX array that failed is not remembered as checked: it fails again.
    bad = jnp.asarray(off)
    for _ in range(2):
        with pytest.raises(InputError, match="on the simplex"):
            sweep_scenario(scenario, bad)
    with pytest.raises(InputError, match="balance_variant"):
        sweep_scenario(scenario, grid, balance_variant="printed")
    with pytest.raises(InputError, match="phi"):
        sweep_scenario(scenario, grid, phi="median")
    with pytest.raises(InputError, match="w_star"):
        sweep_scenario(scenario, grid, w_star=np.array([0.5, 0.5, 0.5]))
    with pytest.raises(InputError, match="tie_tol"):
        sweep_scenario(scenario, grid, tie_tol=-1.0)
    with pytest.raises(InputError, match="temperature"):
        sweep_scenario(scenario, grid, temperature=0.0)


def _scene_with_entities(dtype, num_candidates, d_th):
    """Format-2 agents with entity selections and a per-reason parameter value."""
    import jaxreasons as jr

    rng = np.random.default_rng(11)
    steps = 90
    t = np.arange(steps) * 0.1
    candidates = {
        f"c{k}": {
            "x": rng.uniform(-3.0, 3.0) + rng.uniform(3.0, 9.0) * t,
            "y": -1.75 + rng.uniform(0.0, 3.5) * np.sin(np.pi * t / t[-1]) ** 2,
        }
        for k in range(num_candidates)
    }
    entities = {
        "cyclist": {"type": "cyclist", "x": 9.0 + 1.4 * t, "y": np.full(steps, -2.6)},
        "bike_b": {"type": "cyclist", "x": 15.0 + 2.0 * t, "y": np.full(steps, -2.4)},
    }
    agents = (
        jr.Agent("policymaker", (jr.make_reason("lane_compliance"),)),
        jr.Agent("driver", (jr.make_reason("time_efficiency"),)),
        jr.Agent(
            "cyclist",
            (jr.make_reason("safety_comfort", entities=["bike_b"], parameters={"d_th": d_th}),),
        ),
    )
    return jr.make_scenario(
        dt=0.1,
        divider=[[-100.0, 0.0], [300.0, 0.0]],
        lane_width=3.5,
        candidates=candidates,
        entities=entities,
        ego_length=4.5,
        ego_width=2.0,
        initial={"t_elapsed": 7.0, "t_follow": 4.0},
        agents=agents,
        dtype=dtype,
    )


@pytest.mark.parametrize("num_candidates", [4, 48], ids=["packed", "large-leaves"])
def test_selections_overrides_and_large_leaves(dtype, num_candidates):
    # The first call packs the scenario's small arrays into one argument; with 48 candidates of
    # 90 steps the trajectories (4,320 values each) pass as they are beside the packed rest.
    w = np.random.default_rng(5).dirichlet(np.ones(3), size=200).astype(dtype)
    scenario = _scene_with_entities(dtype, num_candidates, d_th=6.0)
    one = sweep_scenario(scenario, w)
    assert_identical(one, sweep(agent_scores(scenario), w))
    # Another scenario object, same structure, a new per-reason value: no recompile, and the
    # value reaches the reasons.
    other = _scene_with_entities(dtype, num_candidates, d_th=9.0)
    with count_compiles() as seen:
        two = sweep_scenario(other, w)
        jax.block_until_ready(two)
    assert seen.compiles == 0 and seen.traces == 0, seen.names
    assert not np.array_equal(np.asarray(one.scores), np.asarray(two.scores))
    assert_identical(two, sweep(agent_scores(other), w))


def test_checked_weights_are_checked_again_for_another_model(example):
    # A JAX array checked once is remembered for its number of agents and dtype only.
    from jaxreasons import Agent, lane_compliance

    scenario = paper(example, np.float32)
    grid = simplex_grid(3, 10, dtype=jnp.float32)
    sweep_scenario(scenario, grid)
    four = scenario.replace(
        agents=PAPER_AGENTS + (Agent("passenger", (lane_compliance,)),),
        weights=jnp.full(4, 0.25, jnp.float32),
    )
    with pytest.raises(InputError, match=r"weights.*\(W, 4\) array"):
        sweep_scenario(four, grid)
    sweep_scenario(four, jnp.full((2, 4), 0.25, jnp.float32))


def test_repeated_calls_reuse_their_arguments_and_never_a_stale_plan(example, dtype):
    import gc

    from jaxreasons.weights import _sweep_scenario as one_call

    scenario = paper(example, dtype)
    rng = np.random.default_rng(9)
    first = jnp.asarray(rng.dirichlet(np.ones(3), size=500), dtype)
    second = jnp.asarray(rng.dirichlet(np.ones(3), size=500), dtype)
    S = agent_scores(scenario)
    for w in (first, second, first):
        for keep in (True, False):
            for _ in range(2):  # the second call goes through the remembered arguments
                assert_identical(
                    sweep_scenario(scenario, w, keep_scores=keep), sweep(S, w, keep_scores=keep)
                )
    # Other options are never answered from a plan made for the defaults.
    assert_identical(
        sweep_scenario(scenario, first, balance_variant="reported"),
        sweep(S, first, balance_variant="reported"),
    )
    assert_identical(
        sweep_scenario(scenario, first, phi="min"), sweep(agent_scores(scenario, phi="min"), first)
    )
    before = len(one_call._PLANS)
    assert before >= 2
    del first, second
    gc.collect()
    assert all(
        ref() is not None and w_ref() is not None for ref, w_ref, *_ in one_call._PLANS.values()
    )
    assert len(one_call._PLANS) < before
