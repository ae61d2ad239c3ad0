import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import assert_close
from _reference import balance as ref_balance

import jaxreasons as jr

# Float64 references to 1e-12: the whole module runs with x64 on.
pytestmark = pytest.mark.x64


def test_balance_values_quoted_by_the_paper(dtype):
    balance = jax.jit(jr.balance, static_argnames="variant")
    equal = jnp.full(3, 1 / 3, dtype)
    skewed = jnp.asarray([0.2, 0.6, 0.2], dtype)
    assert_close(balance(equal), 1.0, dtype)
    # The printed eq. (6) gives 0.40404...; the paper's text reports 0.487, which is what the
    # formula gives without the division by ||w*||.
    # w - w* = (-2, 4, -2) / 15, so RMS = sqrt(8) / 15 and ||w*|| = 1 / sqrt(3).
    assert_close(balance(skewed), 0.6 * (1 - np.sqrt(24) / 15), dtype)
    assert round(float(balance(skewed)), 5) == 0.40404
    assert_close(balance(skewed, variant="reported"), 0.6 * (1 - np.sqrt(8) / 15), dtype)
    assert round(float(balance(skewed, variant="reported")), 3) == 0.487


@pytest.mark.parametrize("variant", ["formula", "reported"])
def test_balance_against_reference_on_random_weights(variant):
    rng = np.random.default_rng(0)
    for n in (2, 3, 5):
        w = rng.dirichlet(np.ones(n), size=50)
        w_star = rng.dirichlet(np.ones(n) * 3)
        got = jax.jit(jr.balance, static_argnames="variant")(
            jnp.asarray(w), jnp.asarray(w_star), variant
        )
        expected = [ref_balance(list(row), list(w_star), variant == "reported") for row in w]
        assert_close(got, expected, np.float64)


def test_balance_is_zero_on_the_edges_and_one_at_the_ideal():
    for w in itertools.permutations([0.0, 0.3, 0.7]):
        assert float(jr.balance(jnp.asarray(w))) == 0.0
    w_star = jnp.asarray([0.5, 0.3, 0.2])
    assert_close(jr.balance(w_star, w_star), 1.0, np.float64)


def test_balance_variant_is_checked():
    with pytest.raises(jr.InputError, match="balance variant") as info:
        jr.balance(jnp.asarray([0.5, 0.5]), variant="fair")
    assert info.value.field == "variant"


def test_phi_is_checked():
    with pytest.raises(jr.InputError) as info:
        jr.temporal_aggregate(jnp.ones((2, 3)), phi="median")
    assert info.value.field == "phi" and "median" in str(info.value)


def test_select_breaks_exact_ties_by_lowest_index():
    assert int(jr.select(jnp.asarray([0.2, 0.5, 0.5, 0.1]))) == 1
    assert int(jr.select(jnp.zeros(4))) == 0


def test_balance_gradient_is_finite_at_the_ideal():
    for w_star in (None, jnp.asarray([0.5, 0.3, 0.2])):
        w = jnp.full(3, 1 / 3) if w_star is None else w_star
        grad = jax.grad(lambda v: jr.balance(v, w_star))(w)
        assert np.all(np.isfinite(np.asarray(grad)))
