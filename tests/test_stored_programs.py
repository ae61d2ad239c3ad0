"""Traced programs kept on disk (jaxreasons._stored_programs): a stored program gives the bits
of the plain jit function and skips its trace; a damaged or stale entry is never used; a call
the key cannot describe runs the plain function and stores nothing.

References: the plain ``jax.jit`` functions behind the public entry points (the results must
be bit for bit theirs), JAX's trace events (whether a trace happened), and the folder's files.
"""

from __future__ import annotations

import functools
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _helpers import count_compiles

import jaxreasons as jr
from jaxreasons import _compile_cache, _stored_programs
from jaxreasons.engine import _evaluate, _kernels
from jaxreasons.io import scenario_from_dict

STATIC = ("phi", "balance_variant", "selection")


@pytest.fixture
def store(tmp_path, monkeypatch):
    """A program store of its own, in an empty folder."""
    checked = _compile_cache._cache_class()(tmp_path / "programs", 1 << 30)
    monkeypatch.setitem(_compile_cache._state, "programs", checked)
    return checked


@pytest.fixture(scope="module")
def scene(example_path):
    return jr.load_scenario(example_path)


def _arguments(scenario, weights=None):
    anon, selection, overrides = _kernels.prepare(scenario)
    w = jnp.asarray(scenario.weights if weights is None else weights, scenario.candidates.x.dtype)
    return (anon, selection, overrides, w, None, "mean", 0.95, "formula", None, None)


def _entries(store):
    return sorted(store.path.glob("jaxreasons-program-*-cache"))


def _assert_same_bits(a, b):
    a_leaves, b_leaves = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(a_leaves) == len(b_leaves)
    for x, y in zip(a_leaves, b_leaves, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), strict=True)


def test_a_stored_program_skips_the_trace_and_gives_the_plain_bits(store, scene):
    args = _arguments(scene)
    plain = _evaluate._evaluate_arrays(*args)
    first = _stored_programs.stored(_evaluate._evaluate_arrays, STATIC)
    _assert_same_bits(first(*args), plain)
    assert len(_entries(store)) == 1
    later = _stored_programs.stored(_evaluate._evaluate_arrays, STATIC)  # a new process's
    with count_compiles() as seen:
        loaded = later(*args)
    # read back and run as the exported program (its `call`), not exported again
    assert "trace call" in seen.names and seen.of("traced_for_store") == 0, seen.names
    _assert_same_bits(loaded, plain)
    other = _arguments(scene, [0.5, 0.3, 0.2])  # a new weight: the same program, no trace
    with count_compiles() as seen:
        moved = later(*other)
    assert seen.traces == 0 and seen.compiles == 0, seen.names
    _assert_same_bits(moved, _evaluate._evaluate_arrays(*other))


def test_a_damaged_entry_is_never_used(store, scene):
    args = _arguments(scene)
    plain = _evaluate._evaluate_arrays(*args)
    _stored_programs.stored(_evaluate._evaluate_arrays, STATIC)(*args)
    (path,) = _entries(store)
    key = path.name.removesuffix("-cache")
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x10
    path.write_bytes(bytes(data))
    with count_compiles() as seen:
        out = _stored_programs.stored(_evaluate._evaluate_arrays, STATIC)(*args)
    assert seen.of("traced_for_store") >= 1  # exported again, not loaded
    _assert_same_bits(out, plain)
    assert store.get(key) is not None  # and written anew
    # A checksummed entry whose body is not a program: exported again as well.
    store.put(key, _stored_programs._FORMAT + b"*\n" + b"not a program")
    with count_compiles() as seen:
        out = _stored_programs.stored(_evaluate._evaluate_arrays, STATIC)(*args)
    assert seen.of("traced_for_store") >= 1
    _assert_same_bits(out, plain)
    assert store.get(key).startswith(_stored_programs._FORMAT + b"(")


def test_the_key_follows_the_source_the_statics_and_the_shapes(
    store, scene, example_path, monkeypatch
):
    args = _arguments(scene)
    program = _stored_programs.stored(_evaluate._evaluate_arrays, STATIC)
    program(*args)
    program(*args[:5], "min", *args[6:])  # another static argument
    other_weights = jnp.asarray([0.5, 0.3, 0.2], args[3].dtype)  # same shape and dtype
    program(*args[:3], other_weights, *args[4:])
    assert len(_entries(store)) == 2
    data = json.loads(example_path.read_text())
    del data["candidates"]["T4"]
    program(*_arguments(scenario_from_dict(data)))  # other shapes
    assert len(_entries(store)) == 3
    edited = _stored_programs._environment() + "|one source file edited"
    monkeypatch.setattr(_stored_programs, "_environment", lambda: edited)
    _stored_programs.stored(_evaluate._evaluate_arrays, STATIC)(*args)
    assert len(_entries(store)) == 4  # a stale entry is not found, not reused


def test_a_function_from_outside_the_package_is_keyed_by_its_file(store, tmp_path):
    # The package's source is in every key; a function defined elsewhere (a test's helper)
    # brings its own file's text, so editing that file is another program, never the stale one.
    import importlib.util

    def load(text, name):
        path = tmp_path / f"{name}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return _stored_programs.stored(jax.jit(module.f))

    x = jnp.arange(3.0)
    first = load("def f(x):\n    return x + 1.0\n", "outside_a")
    np.testing.assert_array_equal(np.asarray(first(x)), [1.0, 2.0, 3.0])
    assert len(_entries(store)) == 1
    edited = load("def f(x):\n    return x + 2.0\n", "outside_a")  # the same name, edited
    np.testing.assert_array_equal(np.asarray(edited(x)), [2.0, 3.0, 4.0])
    assert len(_entries(store)) == 2
    again = load("def f(x):\n    return x + 2.0\n", "outside_a")
    np.testing.assert_array_equal(np.asarray(again(x)), [2.0, 3.0, 4.0])
    assert len(_entries(store)) == 2  # the same text: the stored program


def test_closures_with_other_values_are_other_programs():
    def make(threshold):
        def step(x):
            return x > threshold

        return step

    a, b, c = make(1.0), make(1.0), make(2.0)
    for fn in (a, b, c):
        fn.__module__ = "jaxreasons.engine._reasons"  # as a reason of the package
    assert _stored_programs.canonical(a) == _stored_programs.canonical(b)
    assert _stored_programs.canonical(a) != _stored_programs.canonical(c)
    assert _stored_programs.canonical(functools.partial(a, 1)) != _stored_programs.canonical(
        functools.partial(a, 2)
    )


def test_what_the_key_cannot_describe_is_refused():
    def outside(x):  # a function of this test module, not of the package
        return x

    for obj in (outside, object(), jnp.zeros(3), {1: object()}):
        with pytest.raises(_stored_programs._Unkeyable):
            _stored_programs.canonical(obj)
    with pytest.raises(TypeError, match="phii"):  # a static name the function does not have
        _stored_programs.stored(_evaluate._evaluate_arrays, ("phii", "selection"))


def test_unkeyable_and_traced_calls_run_the_plain_function(store, scene):
    @functools.partial(jax.jit, static_argnames=("fn",))
    def apply(x, fn):
        return fn(x) * 2.0

    program = _stored_programs.stored(apply, ("fn",))
    x = jnp.arange(4.0)
    np.testing.assert_array_equal(np.asarray(program(x, fn=jnp.sin)), np.asarray(jnp.sin(x) * 2))
    assert not _entries(store)  # jnp.sin is not a function of the package
    scores = _stored_programs.stored(_kernels.agent_scores_jit, ("phi", "selection", "table"))
    anon, selection, overrides = _kernels.prepare(scene)

    def at(d_th):
        params = anon.params.replace(d_th=d_th)
        return scores(anon, selection, overrides, params, "mean", 0.95, None, None)

    batched = jax.vmap(at)(jnp.asarray([9.0, 12.0], anon.params.d_th.dtype))
    assert not _entries(store)  # traced arguments: the plain jit function ran
    for i, d_th in enumerate((9.0, 12.0)):
        params = anon.params.replace(d_th=jnp.asarray(d_th, anon.params.d_th.dtype))
        expected = _kernels.agent_scores_jit(
            anon, selection, overrides, params, "mean", 0.95, None, None
        )
        np.testing.assert_allclose(np.asarray(batched[i]), np.asarray(expected), rtol=1e-6)


def test_output_structures_round_trip_through_their_text():
    for example in (0, (0, 0), (0, (0, None), [0, 0]), [], (), [None], ((0,),)):
        tree = jax.tree.structure(example)
        assert _stored_programs._parse_spec(_stored_programs._out_spec(tree)) == tree
    with pytest.raises(_stored_programs._Unkeyable):
        _stored_programs._out_spec(jax.tree.structure({"a": 0}))


def test_without_the_cache_nothing_is_stored(tmp_path, monkeypatch, scene):
    monkeypatch.setitem(_compile_cache._state, "programs", None)
    args = _arguments(scene)
    out = _stored_programs.stored(_evaluate._evaluate_arrays, STATIC)(*args)
    _assert_same_bits(out, _evaluate._evaluate_arrays(*args))
    assert not list(tmp_path.rglob("jaxreasons-program-*"))
