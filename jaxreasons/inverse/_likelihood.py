r"""Maximum-likelihood weights under a logit (Boltzmann) choice model, for noisy observations.

Model: in scene $s$ the candidate $a$ is chosen with probability

$$P(a \mid \mathbf w, \beta) = \frac{\exp(\beta\,S_s(T_a))}{\sum_b \exp(\beta\,S_s(T_b))},
\qquad S_s(T_a) = B(\mathbf w)\,S_{s,a}\cdot\mathbf w$$

(``include_balance=False`` drops $B$: $S_s(T_a) = S_{s,a}\cdot\mathbf w$). $\beta$ (1/score
unit) is the inverse temperature: $\beta \to \infty$ is the hard argmax of the paper.

Identifiability, precisely. The likelihood sees only the utility differences
$\beta B(\mathbf w)(S_a - S_b)\cdot\mathbf w$. Write $\mathbf u = \beta B(\mathbf w)\mathbf w$;
the data determine at most $\mathbf u$ (and only its components along the span of the
observed differences $S_a - S_b$). Because $\mathbf w$ is pinned to the simplex
($\sum_i w_i = 1$), $\mathbf w = \mathbf u / \sum_i u_i$ and $\beta B(\mathbf w) = \sum_i u_i$:
$\beta$ is identifiable *only* through that normalisation. Consequences:

- rescaling every score by $c$ is indistinguishable from $\beta \to c\beta$ (the scale of $S$
  and $\beta$ are not separately identified; $\beta$ is reported in the units of the scores
  given);
- with $B$ included, $\beta$ and $B(\mathbf w)$ enter as one product: the fitted $\beta$ is the
  effective $\beta B(\hat{\mathbf w})$ divided by $B(\hat{\mathbf w})$, so it depends on the
  balance variant and on $\mathbf w^*$, while the choice probabilities do not;
- if the observations are perfectly separable (some $\mathbf w$ explains them all), the
  likelihood increases without bound in $\beta$: the fit stops at the upper bound of
  ``beta_bounds`` and says so (``beta_at_bound``); the weight is then a point of the
  consistent region (prefer :func:`jaxreasons.inverse.consistent_region` there).

Method: projected Adam (optax) on $-\frac1S\sum_s \log P(o_s \mid \mathbf w, \beta)$ over
$\mathbf w$ (projected onto the simplex after each step) and $\log\beta$ (clipped to the bounds),
from ``num_starts`` starts vmapped in one jit; the best start is reported. There is no exact
counterpart; the tests compare with a brute-force grid.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxreasons import _checks
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BalanceVariant, balance
from jaxreasons.inverse._optim import learning_rate, optimise, project, starts
from jaxreasons.inverse._scenes import check_variant, compute_dtype, resolve_scenes, scene_list
from jaxreasons.weights._ties import winners_at


@dataclass(frozen=True)
class LikelihoodFit:
    r"""The maximum-likelihood answer.

    - ``weight`` $\hat{\mathbf w}$ ``(n,)``; ``beta`` $\hat\beta$ (given or fitted, 1/score).
    - ``log_likelihood``: $\sum_s \log P(o_s \mid \hat{\mathbf w}, \hat\beta)$ (nats).
    - ``probabilities``: ``(S,)`` the fitted probability of each observed choice.
    - ``predicted``: ``(S,)`` names of the choice at $\hat{\mathbf w}$ by the one tie rule
      (``"tie"`` where no candidate wins).
    - ``explained``: ``(S,)`` whether that argmax equals the observation.
    - ``beta_fitted``, ``beta_at_bound``: see the module docstring.
    """

    weight: np.ndarray
    beta: float
    log_likelihood: float
    probabilities: np.ndarray
    predicted: tuple[str, ...]
    explained: np.ndarray
    beta_fitted: bool
    beta_at_bound: bool
    include_balance: bool
    balance_variant: BalanceVariant
    agent_names: tuple[str, ...]
    observations: tuple[str, ...]

    def to_dict(self) -> dict:
        return {
            "weight": self.weight.tolist(),
            "beta": self.beta,
            "log_likelihood": self.log_likelihood,
            "probabilities": self.probabilities.tolist(),
            "predicted": list(self.predicted),
            "explained": self.explained.tolist(),
            "beta_fitted": self.beta_fitted,
            "beta_at_bound": self.beta_at_bound,
            "include_balance": self.include_balance,
            "balance_variant": self.balance_variant,
            "agent_names": list(self.agent_names),
            "observations": list(self.observations),
        }


def _log_probs(w, log_beta, scores, valid, w_star, variant, include_balance):
    b = balance(w, w_star, variant) if include_balance else 1.0
    logits = jnp.exp(log_beta) * b * (scores @ w)  # (S, K)
    logits = jnp.where(valid, logits, -jnp.inf)
    return jax.nn.log_softmax(logits, axis=-1)


@functools.partial(jax.jit, static_argnames=("variant", "include_balance", "steps", "fit_beta"))
def _fit(
    w0s,
    lb0s,
    scores,
    valid,
    observed,
    w_star,
    lb_lo,
    lb_hi,
    variant,
    include_balance,
    steps,
    fit_beta,
):
    rows = jnp.arange(scores.shape[0])

    def nll(params):
        w, lb = params
        lp = _log_probs(w, lb, scores, valid, w_star, variant, include_balance)
        return -jnp.mean(lp[rows, observed])

    schedule = optax.exponential_decay(0.05, transition_steps=steps, decay_rate=2e-4)
    opt = optax.adam(learning_rate(schedule, w0s.dtype))

    def grad(p):
        g = jax.grad(nll)(p)
        return g if fit_beta else (g[0], jnp.zeros_like(g[1]))

    def post(p):
        return project(p[0]), jnp.clip(p[1], lb_lo, lb_hi)

    def one(w0, lb0):
        w, lb = optimise(opt, grad, post((w0, lb0.astype(w0.dtype))), steps, post)
        return w, lb, nll((w, lb))

    return jax.vmap(one)(w0s, lb0s)


def max_likelihood(
    agent_scores: Any = None,
    observed: Any = None,
    *,
    scenes: Any = None,
    beta: float | None = None,
    include_balance: bool = True,
    balance_variant: BalanceVariant = "formula",
    w_star: Any = None,
    beta_bounds: tuple[float, float] = (1e-2, 1e4),
    names: Any = None,
    agent_names: Sequence[str] | None = None,
    num_starts: int = 16,
    steps: int = 1500,
    seed: int = 0,
    phi: str = "mean",
    dtype: Any = None,
) -> LikelihoodFit:
    r"""Maximum-likelihood $\hat{\mathbf w}$ (and $\hat\beta$ unless ``beta`` is given) under the
    logit choice model of the module docstring.

    **Main arguments:** ``agent_scores`` and ``observed`` (one scene) or ``scenes`` (a list
    of :class:`jaxreasons.inverse.Scene`; repeated scenes with different observed choices are
    allowed: that is what noisy data look like); ``beta`` (given, 1/score; ``None`` fits it
    within ``beta_bounds``); ``include_balance`` (multiply the scores by $B(\mathbf w)$ as the
    paper's $S$ does).

    **Other arguments (keyword-only):** ``balance_variant``, ``w_star``, ``beta_bounds``,
    ``names``, ``agent_names``, ``num_starts``, ``steps``, ``seed``, ``phi``, ``dtype``, as
    for :func:`jaxreasons.inverse.consistent_region`.

    **Returns:** a :class:`LikelihoodFit`.
    """
    items = scene_list(agent_scores, observed, scenes, names)
    scenes, agents = resolve_scenes(items, agent_names, phi)
    variant = check_variant(balance_variant)
    dtype = compute_dtype(dtype)
    num_starts = _checks.integer(num_starts, "num_starts")
    steps = _checks.integer(steps, "steps")
    n = agents.__len__()
    try:
        lo, hi = (float(x) for x in beta_bounds)
    except (TypeError, ValueError):
        raise InputError(
            "beta_bounds", "a pair (lo, hi) with 0 < lo <= hi", repr(beta_bounds)
        ) from None
    if not (0 < lo <= hi and math.isfinite(hi)):
        raise InputError("beta_bounds", "a pair (lo, hi) with 0 < lo <= hi", repr(beta_bounds))
    if beta is not None:
        beta = float(beta)
        if not (beta > 0 and math.isfinite(beta)):
            raise InputError("beta", "a positive number (1/score)", repr(beta))
        lo = hi = beta
    star = _checks.w_star(w_star, n)
    k_max = max(s.scores.shape[0] for s in scenes)
    scores = np.zeros((len(scenes), k_max, n))
    valid = np.zeros((len(scenes), k_max), bool)
    for i, s in enumerate(scenes):
        scores[i, : s.scores.shape[0]] = s.scores
        valid[i, : s.scores.shape[0]] = True
    obs = np.asarray([s.observed for s in scenes])
    w0s = starts(n, int(num_starts), seed, dtype)
    lb0s = jnp.linspace(math.log(lo), math.log(hi), int(num_starts), dtype=dtype)
    lb0s = jnp.asarray(np.random.default_rng(seed).permutation(np.asarray(lb0s)), dtype)
    w, lb, loss = _fit(
        w0s,
        lb0s,
        jnp.asarray(scores, dtype),
        jnp.asarray(valid),
        jnp.asarray(obs),
        jnp.asarray(star, dtype),
        jnp.asarray(math.log(lo), dtype),
        jnp.asarray(math.log(hi), dtype),
        variant,
        bool(include_balance),
        int(steps),
        beta is None,
    )
    loss = np.asarray(loss)
    best = int(np.nanargmin(loss))
    weight = np.asarray(w[best], np.float64)
    log_beta = float(lb[best])
    lp = np.asarray(
        _log_probs(
            jnp.asarray(weight),
            jnp.asarray(log_beta),
            jnp.asarray(scores),
            jnp.asarray(valid),
            jnp.asarray(star),
            variant,
            bool(include_balance),
        )
    )
    probs = np.exp(lp[np.arange(len(scenes)), obs])
    predicted, explained = [], []
    for s in scenes:
        choice = int(
            winners_at(s.scores.astype(dtype), weight[None], w_star=star, variant=variant)[0]
        )
        predicted.append(s.candidate_names[choice] if choice >= 0 else "tie")
        explained.append(choice == s.observed)
    at_bound = beta is None and log_beta >= math.log(hi) - 1e-6
    return LikelihoodFit(
        weight,
        float(math.exp(log_beta)),
        float(np.sum(np.log(probs))),
        probs,
        tuple(predicted),
        np.asarray(explained),
        beta is None,
        bool(at_bound),
        bool(include_balance),
        variant,
        agents,
        tuple(s.label for s in scenes),
    )
