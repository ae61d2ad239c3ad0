r"""From a scenario to its weight map in one call: the reasons, then the sweep, one dispatch.

:func:`sweep_scenario` returns what ``sweep(agent_scores(scenario), weights)`` returns, computed
by one jit-compiled program: the agent scores never leave the device and no result is read
back to the host between the two steps. Axis order: weight points ``W``, candidates ``K``,
agents ``n``.

**Checks, once.** Everything that needs no array values is checked on the host at each call
(names of the options, the weight matrix's shape). The weights' values are checked on the host
too, without reading anything back from the device: a NumPy or list input is checked at each
call; a JAX array (immutable) is checked the first time it is seen and remembered by identity,
so a sweep repeated on the same grid pays for no check and no device-to-host copy. A call
repeated on the same scenario and the same JAX weight array, with the default reason settings
and options, goes straight to the compiled program with the arguments of the first call
(remembered by identity, weakly, like the rest). Rows off
the simplex raise :class:`~jaxreasons.InputError`, as in :func:`jaxreasons.sweep`. Inside a
caller's own ``jax.jit`` or ``vmap`` the weights are tracers and cannot be checked on the
host: there a row off the simplex gives NaN scores, margin, best and $B$ and winner ``-1``.

**One call, few arguments.** Each argument of a jitted call costs host time at every call
(the paper's scenario has 36 arrays and a pytree structure holding the agent model). The
first call on a scenario object packs its small arrays (and its reasons' parameter
overrides) into one vector, remembered by identity like the weights, and numbers its
structure; a repeated call then passes that vector, the weights and two option arrays, and a
number as the static key. The jitted program unpacks the vector (slices at static offsets)
and computes exactly what the unpacked scenario gives.

**Traced and static.** Weights, reason parameters (``params`` and each reason's own), $\alpha$,
$\mathbf w^*$, ``tie_tol``, ``discount`` and the temperature are traced: new values never
recompile. The shapes, ``phi``, ``balance_variant`` and ``keep_scores`` are static.
"""

from __future__ import annotations

import functools
import math
import weakref
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons._stored_programs import stored
from jaxreasons.engine._aggregate import PHI_NAMES, BalanceVariant
from jaxreasons.engine._kernels import agent_scores_jit, prepare
from jaxreasons.engine._types import Params, Scenario
from jaxreasons.weights._sweep import SweepResult
from jaxreasons.weights._sweep_kernels import (
    _array_kernel,
    _array_mode,
    _balance_constants,
    _chunk_outputs,
    _columnwise,
    _light_of_full,
    _masked,
)
from jaxreasons.weights._ties import check_tie_tol

#: Scenarios already prepared, by identity: their arrays packed for the call (:func:`_pack`).
#: An entry leaves when its scenario is garbage-collected.
_PREPARED: dict[int, tuple[weakref.ref, Any]] = {}
#: JAX weight arrays already checked to lie on the simplex, by identity (they are immutable).
#: Keyed by ``(id, n, dtype)``, the check's inputs; an entry leaves with its array.
_CHECKED: dict[tuple, weakref.ref] = {}
_CACHE_LIMIT = 256
#: The arguments of a repeated call (the same scenario and JAX weight array, by identity, with
#: the default reason settings and options), so that it goes straight to the compiled program.
#: Keyed by the identities and the options; an entry leaves with its scenario or weights.
_PLANS: dict[tuple, tuple] = {}  # (ref(scenario), ref(weights), before, after, static)

#: The static part of a packed scenario (pytree structure, where each leaf lies, entity
#: selection), by a number that keys the jit cache: a number hashes and compares at no cost
#: at each call, the structure (it holds the agent model) does not. Numbers are never reused.
_LAYOUTS: dict[Any, int] = {}
_LAYOUT_OF: list[Any] = []
#: Leaves of the compute dtype with at most this many elements travel in one packed vector
#: (each argument of a jitted call costs host time at every call); larger ones as they are,
#: so that a large scene is not copied.
_PACK_MAX = 4096


def _pack(anon, selection, overrides):
    """``(packed vector, loose leaves, layout number)`` of a prepared scenario and its
    reasons' parameter overrides (cast to the compute dtype, as the kernels do)."""
    dtype = anon.candidates.x.dtype
    overrides = tuple({k: jnp.asarray(v, dtype) for k, v in o.items()} for o in overrides)
    leaves, treedef = jax.tree_util.tree_flatten((anon, overrides))
    parts, loose, where = [], [], []
    offset = 0
    for leaf in leaves:
        aval = leaf.aval if isinstance(leaf, jax.Array) else None  # one property read per leaf
        size = math.prod(aval.shape) if aval is not None else _PACK_MAX + 1
        if size <= _PACK_MAX and aval.dtype == dtype and not aval.weak_type:
            where.append((offset, aval.shape))
            parts.append(leaf)
            offset += size
        else:
            where.append(len(loose))
            loose.append(leaf)
    try:
        packed = _concatenate(tuple(parts)) if parts else jnp.zeros((0,), dtype)
    except ValueError:  # arrays on different devices: each passes as it is
        packed, loose, where = jnp.zeros((0,), dtype), leaves, list(range(len(leaves)))
    static = (treedef, tuple(where), selection)
    if static not in _LAYOUTS:
        _LAYOUTS[static] = len(_LAYOUT_OF)
        _LAYOUT_OF.append(static)
    return packed, tuple(loose), _LAYOUTS[static]


@jax.jit
def _concatenate(parts):
    """The leaves raveled and joined: one dispatch, however many leaves."""
    return jnp.concatenate([part.ravel() for part in parts])


def _unpack(packed, loose, layout: int):
    """``(scenario, selection, overrides)`` inside the jitted call, from :func:`_pack`."""
    treedef, where, selection = _LAYOUT_OF[layout]
    leaves = [
        loose[w] if isinstance(w, int) else packed[w[0] : w[0] + math.prod(w[1])].reshape(w[1])
        for w in where
    ]
    anon, overrides = jax.tree_util.tree_unflatten(treedef, leaves)
    return anon, selection, overrides


def _prepared(scenario: Scenario):
    """``(packed vector, loose leaves, layout number)`` of ``scenario``, or ``None`` for a
    scenario being traced (a caller's ``jit`` or ``vmap``: nothing to remember)."""
    if isinstance(scenario.candidates.x, jax.core.Tracer):
        return None
    key = id(scenario)
    hit = _PREPARED.get(key)
    if hit is not None and hit[0]() is scenario:
        return hit[1]
    out = _pack(*prepare(scenario))
    if len(_PREPARED) >= _CACHE_LIMIT:
        _PREPARED.clear()

    def forget(_: object, key: int = key) -> None:
        _PREPARED.pop(key, None)

    _PREPARED[key] = (weakref.ref(scenario, forget), out)
    return out


@functools.lru_cache(maxsize=64)
def _default_options(n: int, dtype, balance_variant: str, tie_tol):
    """Device constants for ``w_star=None``: :func:`_balance_constants` and the tie tolerance."""
    dtype = np.dtype(dtype)
    consts = _balance_constants(np.full(n, 1.0 / n), balance_variant, dtype)
    tol = check_tie_tol(tie_tol, dtype)
    return jnp.asarray(consts), jnp.asarray(tol, dtype)


def _options(n: int, dtype, balance_variant, w_star, tie_tol):
    check.balance_variant(balance_variant)
    if w_star is None and (tie_tol is None or type(tie_tol) is float):
        return _default_options(n, dtype, balance_variant, tie_tol)
    consts = _balance_constants(check.w_star(w_star, n, "w_star"), balance_variant, dtype)
    return jnp.asarray(consts), jnp.asarray(check_tie_tol(tie_tol, dtype), dtype)


def _weights(weights, n: int, dtype):
    """``(weights as passed to the kernel, whether rows must be masked in the kernel)``."""
    key = (id(weights), n, dtype)
    seen = _CHECKED.get(key)
    if seen is not None and seen() is weights:
        return weights, False  # a JAX array already checked (shape and rows) for n and dtype
    traced = isinstance(weights, jax.core.Tracer)
    if not isinstance(weights, (jax.Array, np.ndarray)):
        try:
            weights = np.asarray(weights, dtype=dtype)
        except (TypeError, ValueError):
            raise InputError(
                "weights", f"a (W, {n}) array of numbers", type(weights).__name__
            ) from None
    if weights.ndim != 2 or weights.shape[1] != n or weights.shape[0] < 1:
        raise InputError(
            "weights",
            f"a (W, {n}) array with W >= 1, one column per agent (n = {n})",
            f"shape {tuple(weights.shape)}",
        )
    if traced:
        return weights, True
    check.simplex_array(weights, "weights", n, ndim=(2,))
    if isinstance(weights, jax.Array):

        def forget(_: object, key: tuple = key) -> None:
            _CHECKED.pop(key, None)

        _CHECKED[key] = weakref.ref(weights, forget)
    return weights, False


@functools.partial(jax.jit, static_argnames=("layout", "phi", "balance_variant", "mode", "mask"))
def _packed_sweep(
    packed,
    loose,
    params,
    discount,
    temperature,
    alpha,
    weights,
    consts,
    tie_tol,
    *,
    layout,
    phi,
    balance_variant,
    mode,
    mask,
):
    anon, selection, overrides = _unpack(packed, loose, layout)
    return _scenario_sweep(
        anon,
        selection,
        overrides,
        params,
        discount,
        temperature,
        alpha,
        weights,
        consts,
        tie_tol,
        phi=phi,
        balance_variant=balance_variant,
        mode=mode,
        mask=mask,
        table=True,  # the scenario's scalars are slices of ``packed`` here (_fold_stateful)
    )


@functools.partial(
    jax.jit, static_argnames=("selection", "phi", "balance_variant", "mode", "mask", "table")
)
def _scenario_sweep(
    scenario,
    selection,
    overrides,
    params,
    discount,
    temperature,
    alpha,
    weights,
    consts,
    tie_tol,
    *,
    phi,
    balance_variant,
    mode,
    mask,
    table=False,
):
    S = agent_scores_jit(
        scenario, selection, overrides, params, phi, discount, temperature, alpha, table=table
    )
    # S is materialised before the sweep: fused into the sweep's loops, the agent sums could be
    # contracted (multiply-add) differently than in sweep(agent_scores(...)), moving last bits.
    S = jax.lax.optimization_barrier(S)
    w = weights.astype(S.dtype)
    if _columnwise(*S.shape):
        out = _array_kernel(S, w, consts, tie_tol, variant=balance_variant, mode=mode)[:-1]
    else:
        valid = jnp.ones(w.shape[:1], bool)
        out = _chunk_outputs(S, w, valid, consts, tie_tol, balance_variant, mode)[:-1]
    return _masked(out, w, S.dtype, mode) if mask else out


_packed_sweep_program = stored(_packed_sweep, ("layout", "phi", "balance_variant", "mode", "mask"))
_scenario_sweep_program = stored(
    _scenario_sweep, ("selection", "phi", "balance_variant", "mode", "mask", "table")
)


def sweep_scenario(
    scenario: Scenario,
    weights,
    *,
    params: Params | None = None,
    phi: str = "mean",
    discount=0.95,
    temperature=None,
    alpha=None,
    balance_variant: BalanceVariant = "formula",
    w_star=None,
    tie_tol: float | None = None,
    keep_scores: bool = True,
) -> SweepResult:
    r"""Balanced scores, winners and margins of ``scenario``'s candidates at ``W`` weight points.

    The same result as ``sweep(agent_scores(scenario, ...), weights, ...)``, in one
    jit-compiled call (module docstring: what is checked where, what is traced).

    **Main arguments:**

    - ``scenario``: a :class:`jaxreasons.Scenario` of ``K`` candidates and ``n`` agents.
    - ``weights``: $\mathbf w$, ``(W, n)`` rows on the simplex, in agent order (for example
      :func:`jaxreasons.simplex_grid`). Streams of blocks go through :func:`jaxreasons.sweep`.

    **Other arguments** (keyword-only; those of :func:`jaxreasons.agent_scores` and
    :func:`jaxreasons.sweep`):

    - ``params``, ``phi``, ``discount``, ``temperature``, ``alpha``: the reasons' parameters,
      temporal aggregation, discount per step, gate temperature $\tau$ (m) and reason weights.
    - ``balance_variant``, ``w_star``, ``tie_tol``, ``keep_scores``: as in :func:`sweep`.

    **Returns:** a :class:`jaxreasons.SweepResult` (its arrays stay on the device).
    """
    repeatable = (
        params is None
        and temperature is None
        and alpha is None
        and w_star is None
        and tie_tol is None
        and type(discount) is float
    )
    if repeatable:
        key = (id(scenario), id(weights), phi, discount, balance_variant, keep_scores)
        plan = _PLANS.get(key)
        if plan is not None and plan[0]() is scenario and plan[1]() is weights:
            _, _, before, after, static = plan
            out = _packed_sweep_program(*before, weights, *after, **static)
            return _result(out, keep_scores, static["mode"])
    if phi not in PHI_NAMES:
        raise InputError("phi", f"one of {', '.join(PHI_NAMES)}", repr(phi))
    if temperature is not None and not isinstance(temperature, jax.core.Tracer):
        temperature = check.number(temperature, "temperature", positive=True)
    prepared = _prepared(scenario)
    dtype = scenario.candidates.x.dtype
    n = len(scenario.agents)
    consts, tol = _options(n, dtype, balance_variant, w_star, tie_tol)
    w, mask = _weights(weights, n, dtype)
    mode = "full" if keep_scores else "light"
    if _columnwise(scenario.candidates.x.shape[0], n):
        mode = _array_mode(mode, int(w.shape[0]))
    # The mean and the min never read the discount: not passing it saves a transfer per call.
    discount = None if phi in ("mean", "min") else discount
    options = dict(phi=phi, balance_variant=balance_variant, mode=mode, mask=mask)
    if prepared is None:
        anon, selection, overrides = prepare(scenario)
        out = _scenario_sweep_program(
            anon,
            selection,
            overrides,
            params,
            discount,
            temperature,
            alpha,
            w,
            consts,
            tol,
            **options,
        )
    else:
        packed, loose, layout = prepared
        before, after = (packed, loose, params, discount, temperature, alpha), (consts, tol)
        static = dict(layout=layout, **options)
        out = _packed_sweep_program(*before, w, *after, **static)
        if repeatable and not mask and w is weights and isinstance(weights, jax.Array):
            _remember_plan(key, scenario, weights, (before, after, static))
    return _result(out, keep_scores, mode)


def _result(out, keep_scores: bool, mode: str) -> SweepResult:
    if keep_scores:
        return SweepResult(*out)
    winner, margin, best = _light_of_full(out) if mode == "full" else out
    return SweepResult(None, winner, margin, best, None)


def _remember_plan(key, scenario, weights, arguments) -> None:
    """Keep a repeated call's other arguments (:data:`_PLANS`) until its scenario or weights
    go: only weak references to those two, so the plan keeps neither alive."""
    if len(_PLANS) >= _CACHE_LIMIT:
        _PLANS.clear()

    def forget(_: object, key: tuple = key) -> None:
        _PLANS.pop(key, None)

    before, after, static = arguments
    _PLANS[key] = (
        weakref.ref(scenario, forget),
        weakref.ref(weights, forget),
        before,
        after,
        static,
    )
