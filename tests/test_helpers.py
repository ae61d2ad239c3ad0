"""The shared test helpers can fail: the tolerance helper and the recompile guard."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import TOLERANCES, assert_close, count_compiles


def test_assert_close_uses_the_tolerance_of_the_dtype():
    one = np.float64(1.0)
    assert_close(np.float32(1.0) + np.float32(1e-5), one)  # float32: rtol 2e-5
    with pytest.raises(AssertionError):
        assert_close(np.float64(1.0) + 1e-5, one)  # float64: rtol 1e-11
    with pytest.raises(AssertionError):
        assert_close(np.float32(1.0) + np.float32(1e-5), one, np.float64)
    assert set(TOLERANCES) == {np.dtype("float32"), np.dtype("float64")}


def test_assert_close_walks_pytrees_and_lists():
    assert_close([1.0, 2.0], np.array([1.0, 2.0]))
    assert_close({"a": jnp.ones(2), "b": (1.0, 2.0)}, {"a": np.ones(2), "b": (1.0, 2.0)})
    with pytest.raises(AssertionError, match="structures differ"):
        assert_close({"a": 1.0}, {"b": 1.0})
    with pytest.raises(AssertionError):
        assert_close({"a": jnp.ones(2)}, {"a": np.zeros(2)})


def test_count_compiles_sees_a_new_shape_and_not_a_new_value():
    @jax.jit
    def double_sum(x):
        return 2.0 * jnp.sum(x)

    x = jnp.arange(5.0)
    with count_compiles() as first:
        double_sum(x).block_until_ready()
    assert first.traces >= 1 and first.compiles >= 1
    assert first.of("double_sum") >= 2, first.names
    y = x + 1.0
    with count_compiles() as again:
        double_sum(y).block_until_ready()  # same shape and dtype, new values
    assert again.traces == 0 and again.compiles == 0, again.names
    with count_compiles() as reshaped:
        double_sum(jnp.arange(7.0)).block_until_ready()
    assert reshaped.of("double_sum") >= 2, reshaped.names
    # The listener is gone after the block.
    with count_compiles() as outer:
        pass
    double_sum(jnp.arange(9.0)).block_until_ready()
    assert outer.traces == 0 and outer.compiles == 0
