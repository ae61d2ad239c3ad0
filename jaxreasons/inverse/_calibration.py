r"""Calibration: recover reason parameters (the $k$'s, thresholds) together with the weights from
observed choices across scenes.

The parameters enter the agent scores non-linearly and through hard distance gates
$[d_{vc} \le d]$, whose gradient is zero almost everywhere. For the fit the gates are relaxed to
sigmoids with a temperature $\tau$ (m; the core's ``temperature`` argument of
:func:`jaxreasons.agent_scores`); the reported results are evaluated exactly
(``temperature=None``).

Fit: minimise the mean negative log-likelihood of the observed choices under the logit model
$P(a) \propto \exp(\beta\,B(\mathbf w)\,S_a(\boldsymbol\theta, \tau)\cdot\mathbf w)$ with a
fixed, large $\beta$ (a smooth surrogate of "the observed candidate wins"), over the chosen
parameters (in log space, so they stay positive) and $\mathbf w$ (projected onto the simplex).
Adam (optax) runs ``num_starts`` starts (jittered parameters, uniform weights) vmapped inside one
jit; scenes with the same array shapes are stacked and vmapped. Argmax choices identify the
parameters only up to the set that reproduces them: with few or uninformative scenes expect an
interval, not a point (the exact agreement rate is reported).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BalanceVariant, balance
from jaxreasons.engine._types import PARAMETER_NAMES, Params, Scenario
from jaxreasons.inverse._optim import learning_rate as as_learning_rate
from jaxreasons.inverse._optim import optimise, project, starts
from jaxreasons.inverse._scenes import check_variant, compute_dtype, resolve_observed
from jaxreasons.weights._ties import winners_at


@dataclass(frozen=True)
class Calibration:
    r"""The result of :func:`calibrate`.

    - ``params``: the fitted parameters (all eight, the unfitted ones as given), ``{name: value}``.
    - ``weights``: fitted (or given) $\mathbf w$ ``(n,)``.
    - ``explained``: ``(S,)`` whether each observation is reproduced under *exact* evaluation
      at the fitted values; ``accuracy`` its mean.
    - ``loss``: the relaxed objective at the optimum (mean NLL, nats).
    - ``fitted``: the names of the fitted parameters; ``temperature``, ``beta``: the relaxation.
    """

    params: dict[str, float]
    weights: np.ndarray
    explained: np.ndarray
    accuracy: float
    loss: float
    fitted: tuple[str, ...]
    fit_weights: bool
    temperature: float
    beta: float
    agent_names: tuple[str, ...]

    def to_dict(self) -> dict:
        return {
            "params": self.params,
            "weights": self.weights.tolist(),
            "accuracy": self.accuracy,
            "explained": self.explained.tolist(),
            "loss": self.loss,
            "fitted": list(self.fitted),
            "fit_weights": self.fit_weights,
            "temperature": self.temperature,
            "beta": self.beta,
            "agent_names": list(self.agent_names),
        }


def _groups(scenarios: Sequence[Any]) -> list[tuple[list[int], Any]]:
    """Stack scenarios with identical structure and shapes: ``[(indices, stacked scenario)]``."""
    keyed: dict[Any, list[int]] = {}
    for i, scen in enumerate(scenarios):
        leaves, treedef = jax.tree_util.tree_flatten(scen)
        key = (treedef, tuple(np.shape(x) for x in leaves))
        keyed.setdefault(key, []).append(i)
    groups = []
    for idx in keyed.values():
        stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[scenarios[i] for i in idx])
        groups.append((idx, stacked))
    return groups


def _scores_all(groups, params, temperature, num_scenes, k_max, n):
    from jaxreasons.engine._evaluate import agent_scores

    out = jnp.zeros((num_scenes, k_max, n), dtype=params.k1.dtype)
    for idx, stacked in groups:
        s = jax.vmap(lambda sc: agent_scores(sc, params, temperature=temperature))(stacked)
        k = s.shape[1]
        out = out.at[jnp.asarray(idx), :k].set(s.astype(out.dtype))
    return out


def calibrate(
    scenarios: Sequence[Any],
    observed: Sequence[Any],
    *,
    fit: Sequence[str] = ("d_th",),
    init: Any = None,
    weights: Any = None,
    temperature: float = 0.5,
    beta: float = 200.0,
    balance_variant: BalanceVariant = "formula",
    num_starts: int = 4,
    steps: int = 300,
    learning_rate: float = 0.03,
    jitter: float = 0.3,
    seed: int = 0,
    dtype: Any = None,
) -> Calibration:
    r"""Fit reason parameters (and weights) to observed choices across scenes.

    **Arguments:**

    - ``scenarios``: a non-empty list of :class:`jaxreasons.Scenario` (same agents).
    - ``observed``: the chosen candidate of each, by index or name.
    - ``fit``: the parameter names to fit (from ``k1, k2, k3, k4, d_th, t_th, d_driver,
      t_driver``); the others stay at ``init``.
    - ``init``: a :class:`jaxreasons.Params` or ``{name: value}`` starting point (default the
      first scenario's parameters).
    - ``weights``: fixed $\mathbf w$; ``None`` fits them too.
    - ``temperature``: $\tau$ (m) of the sigmoid gates during the fit; ``beta``: the logit
      sharpness (1/score) of the surrogate likelihood.
    - ``num_starts``, ``steps``, ``learning_rate``, ``jitter`` (log-space spread of the
      parameter starts), ``seed``.

    **Returns:** a :class:`Calibration`, evaluated exactly at the fitted values.
    """
    scenarios = list(scenarios)
    if not scenarios:
        raise InputError("scenarios", "a non-empty list of scenarios", "an empty list")
    for i, scen in enumerate(scenarios):
        if not isinstance(scen, Scenario):
            raise InputError(f"scenarios[{i}]", "a jaxreasons.Scenario", type(scen).__name__)
    observed = list(observed)
    if len(observed) != len(scenarios):
        raise InputError(
            "observed", f"one observation per scenario ({len(scenarios)})", f"{len(observed)}"
        )
    agents = scenarios[0].agent_names
    for i, scen in enumerate(scenarios):
        if scen.agent_names != agents:
            raise InputError(
                f"scenarios[{i}].agents",
                f"the agents {', '.join(agents)}",
                ", ".join(scen.agent_names),
            )
    obs = np.asarray(
        [
            resolve_observed(o, tuple(s.candidate_names), f"observed[{i}]")
            for i, (o, s) in enumerate(zip(observed, scenarios))
        ]
    )
    fit = tuple(fit)
    for name in fit:
        if name not in PARAMETER_NAMES:
            raise InputError(
                "fit", f"parameter names from {', '.join(PARAMETER_NAMES)}", repr(name)
            )
    if len(set(fit)) != len(fit):
        raise InputError("fit", "distinct parameter names", repr(fit))
    variant = check_variant(balance_variant)
    dtype = compute_dtype(dtype)
    if init is None:
        base = scenarios[0].params
    elif isinstance(init, Params):
        base = init
    elif isinstance(init, Mapping):
        base = Params.default(dtype=dtype, **dict(init))
    else:
        raise InputError("init", "a Params or a mapping of parameter values", repr(init))
    base = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), base)
    n = len(agents)
    fixed_w = None
    if weights is not None:
        fixed_w = np.asarray(weights, np.float64).reshape(-1)
        if fixed_w.shape != (n,) or np.any(fixed_w < 0) or abs(fixed_w.sum() - 1) > 1e-6:
            raise InputError("weights", f"{n} non-negative weights summing to 1", repr(weights))
    for value, name in (
        (temperature, "temperature"),
        (beta, "beta"),
        (learning_rate, "learning_rate"),
    ):
        if not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
            raise InputError(name, "a positive number", repr(value))
    groups = _groups(
        [
            jax.tree_util.tree_map(
                lambda x: (
                    jnp.asarray(x, dtype)
                    if jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating)
                    else x
                ),
                s,
            )
            for s in scenarios
        ]
    )
    k_max = max(s.candidates.x.shape[0] for s in scenarios)
    valid = np.zeros((len(scenarios), k_max), bool)
    for i, s in enumerate(scenarios):
        valid[i, : s.candidates.x.shape[0]] = True
    valid_j, obs_j = jnp.asarray(valid), jnp.asarray(obs)
    log0 = jnp.asarray([math.log(float(getattr(base, k))) for k in fit], dtype)
    rng = np.random.default_rng(seed)
    jit0 = jnp.asarray(rng.normal(0.0, jitter, (int(num_starts), len(fit))), dtype)
    jit0 = jit0.at[0].set(0.0)
    theta0 = log0[None, :] + jit0
    if fixed_w is None:
        w0 = jnp.concatenate(
            [jnp.full((1, n), 1.0 / n, dtype), starts(n, max(int(num_starts) - 1, 1), seed, dtype)]
        )[: int(num_starts)]
    else:
        w0 = jnp.broadcast_to(jnp.asarray(fixed_w, dtype), (int(num_starts), n))
    index = tuple(tuple(idx) for idx, _ in groups)
    stacked = tuple(st for _, st in groups)
    theta_f, w_f, losses = _calibrate_jit(
        theta0,
        w0,
        stacked,
        base,
        valid_j,
        obs_j,
        jnp.asarray(temperature, dtype),
        jnp.asarray(beta, dtype),
        jnp.asarray(learning_rate, dtype),
        fit,
        int(steps),
        fixed_w is None,
        variant,
        index,
        k_max,
    )
    losses = np.asarray(losses)
    best = int(np.nanargmin(losses))
    theta, w = theta_f[best], np.asarray(w_f[best], np.float64)
    fitted_params = _params_of(base, fit, theta)
    # Exact evaluation of the reported result.
    exact = np.asarray(_scores_all(groups, fitted_params, None, len(scenarios), k_max, n))
    choice = np.asarray(
        [winners_at(exact[i, valid[i]], w[None], variant=variant)[0] for i in range(len(scenarios))]
    )
    explained = choice == obs
    values = {k: float(getattr(fitted_params, k)) for k in PARAMETER_NAMES}
    return Calibration(
        values,
        w,
        explained,
        float(explained.mean()),
        float(losses[best]),
        fit,
        fixed_w is None,
        float(temperature),
        float(beta),
        tuple(agents),
    )


def _params_of(base, fit, theta):
    return base.replace(**{k: jnp.exp(theta[i]) for i, k in enumerate(fit)})


@functools.partial(jax.jit, static_argnames=("fit", "steps", "fit_w", "variant", "index", "k_max"))
def _calibrate_jit(
    theta0,
    w0,
    stacked,
    base,
    valid,
    obs,
    temperature,
    beta,
    lr,
    fit,
    steps,
    fit_w,
    variant,
    index,
    k_max,
):
    """All starts of the fit in one compiled call (vmapped starts, fori_loop of Adam steps)."""
    import optax  # here, not at the top: importing optax takes 0.12-0.15 s

    groups = list(zip(index, stacked))
    num_scenes, n = valid.shape[0], w0.shape[-1]
    rows = jnp.arange(num_scenes)
    w_star = jnp.full((n,), 1.0 / n, w0.dtype)

    def loss(p):
        theta, w = p
        s = _scores_all(groups, _params_of(base, fit, theta), temperature, num_scenes, k_max, n)
        logits = beta * balance(w, w_star, variant) * (s @ w)
        logits = jnp.where(valid, logits, -jnp.inf)
        return -jnp.mean(jax.nn.log_softmax(logits, axis=-1)[rows, obs])

    opt = optax.adam(as_learning_rate(optax.cosine_decay_schedule(lr, steps, alpha=0.01), w0.dtype))

    def grad(p):
        g = jax.grad(loss)(p)
        return g if fit_w else (g[0], jnp.zeros_like(g[1]))

    def post(p):
        return (p[0], project(p[1])) if fit_w else p

    def one(t0, w_init):
        p = optimise(opt, grad, post((t0.astype(w0.dtype), w_init.astype(w0.dtype))), steps, post)
        return p[0], p[1], loss(p)

    return jax.vmap(one)(theta0, w0)
