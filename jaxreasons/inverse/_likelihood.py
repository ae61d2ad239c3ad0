r"""Maximum-likelihood weights under a logit (Boltzmann) choice model, for noisy observations.

Model: in scene $s$ the candidate $a$ is chosen with probability

$$P(a \mid \mathbf w, \beta) = \frac{\exp(\beta\,S_s(T_a))}{\sum_b \exp(\beta\,S_s(T_b))},
\qquad S_s(T_a) = B(\mathbf w)\,S_{s,a}\cdot\mathbf w$$

(``include_balance=False`` drops $B$: $S_s(T_a) = S_{s,a}\cdot\mathbf w$). $\beta$ (1/score
unit) is the inverse temperature: $\beta \to \infty$ is the hard argmax of the paper.

Identifiability, precisely. The likelihood sees only the utility differences
$\beta B(\mathbf w)(S_a - S_b)\cdot\mathbf w$. Write $\mathbf u = \beta B(\mathbf w)\mathbf w$;
the data determine at most $\mathbf u$. Because $\mathbf w$ is pinned to the simplex
($\sum_i w_i = 1$), $\mathbf w = \mathbf u / \sum_i u_i$ and $\beta B(\mathbf w) = \sum_i u_i$:
$\beta$ is identifiable *only* through that normalisation. Consequences:

- rescaling every score by $c$ is indistinguishable from $\beta \to c\beta$ (the scale of $S$
  and $\beta$ are not separately identified; $\beta$ is reported in the units of the scores
  given);
- with $B$ included, $\beta$ and $B(\mathbf w)$ enter as one product: the fitted $\beta$ is
  $\sum_i \hat u_i / B(\hat{\mathbf w})$, so it depends on the balance variant and on
  $\mathbf w^*$, while the choice probabilities and $\hat{\mathbf w}$ do not;
- if the observations are perfectly separable (some $\mathbf w$ explains them all), the
  likelihood increases without bound in $\beta$: the fit stops at the upper bound of
  ``beta_bounds`` and says so (``beta_at_bound``); the weight is then a point of the
  consistent region (prefer :func:`jaxreasons.inverse.consistent_region` there).

Method. Without $B$ the model is a conditional logit in $\mathbf u$, a convex problem:
:mod:`jaxreasons.inverse._logit` solves it by damped Newton with the exact Hessian, the
constraints $\mathbf u \ge 0$ and $\beta_{lo} \le \sum_i u_i \le \beta_{hi}$ (or
$\sum_i u_i = \beta$ for a given $\beta$) handled exactly by an active-set step, in float64 on
the host. With $B$ and $\beta$ fitted, every $\mathbf u$ with $B(\mathbf u/\sum u) > 0$ is
reached by exactly one $(\mathbf w, \beta)$, so the two models have the same optimum whenever
$\hat{\mathbf w}$ is interior (every $\hat u_i > 0$) and $\sum_i\hat u_i/B(\hat{\mathbf w})$ lies
in ``beta_bounds``; the convex answer is then exact for the paper's model too. Otherwise
(a weight at zero, where $B = 0$; the bounds binding; or a given $\beta$ with $B$) the
general path runs: projected Adam (optax) over $\mathbf w$ and $\log\beta$, from the convex
solution and ``num_starts - 1`` other starts vmapped in one jit; the best is reported
(``method``).

Uncertainty. The observed information $I = -\nabla^2_{\mathbf u}\log L$ at $\hat{\mathbf u}$
gives $\mathrm{Cov}(\hat{\mathbf u}) = I^{-1}$ (restricted to $\sum_i u_i$ fixed where $\beta$ is
given or at its bound); the delta method maps it to $\mathbf w = \mathbf u/\sum u$:
$\mathrm{Cov}(\hat{\mathbf w}) = J I^{-1} J^\top$, $J = (I_n - \hat{\mathbf w}\mathbf 1^\top)/\sum
\hat u_i$, rank $n - 1$. :meth:`LikelihoodFit.region` is the Wald (Laplace) ellipsoid
$\{(\mathbf w - \hat{\mathbf w})^\top \mathrm{Cov}^+ (\mathbf w - \hat{\mathbf w}) \le
\chi^2_{n-1}(\text{level})\}$ on the simplex, and per-agent intervals
$\hat w_i \pm z\,\sigma_i$ clipped to [0, 1]. It is asymptotic: with few scenes or an estimate
near the simplex's edge it is approximate (the tests compare it with an exact raster posterior
and measure its coverage).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BalanceVariant, balance
from jaxreasons.inverse import _logit
from jaxreasons.inverse._credible import CredibleRegion, wald_region
from jaxreasons.inverse._optim import learning_rate, optimise, project, starts
from jaxreasons.inverse._scenes import (
    SceneData,
    check_variant,
    compute_dtype,
    resolve_scenes,
    scene_list,
)
from jaxreasons.weights._ties import balance_np, winner_margin_np


@dataclass(frozen=True, eq=False)
class LikelihoodFit:
    r"""The maximum-likelihood answer.

    - ``weight`` $\hat{\mathbf w}$ ``(n,)``; ``beta`` $\hat\beta$ (given or fitted, 1/score).
    - ``log_likelihood``: $\sum_s \log P(o_s \mid \hat{\mathbf w}, \hat\beta)$ (nats).
    - ``probabilities``: ``(S,)`` the fitted probability of each observed choice.
    - ``predicted``: ``(S,)`` names of the choice at $\hat{\mathbf w}$ by the one tie rule
      (``"tie"`` where no candidate wins).
    - ``explained``: ``(S,)`` whether that argmax equals the observation.
    - ``beta_fitted``, ``beta_at_bound``: see the module docstring.
    - ``u`` $\hat{\mathbf u} = \hat\beta B(\hat{\mathbf w})\hat{\mathbf w}$: the utility
      weights the choice probabilities depend on.
    - ``information`` ``(n, n)``: the observed information in $\mathbf u$;
      ``covariance_u``, ``covariance`` (of $\hat{\mathbf w}$, by the delta method) and
      ``beta_se``; ``intervals`` ``(n, 2)`` per-agent intervals at ``level``. ``None`` on the
      general path (no Laplace approximation there).
    - ``method``: ``"newton"`` (the convex fit, exact for this model) or ``"adam"`` (the
      general path, warm-started from it); ``iterations``, ``converged`` of the Newton fit.
    - ``num_parameters``: $n$ with $\beta$ fitted, $n - 1$ with it given (for AIC/BIC).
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
    u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    information: np.ndarray | None = None
    covariance_u: np.ndarray | None = None
    covariance: np.ndarray | None = None
    beta_se: float | None = None
    level: float = 0.95
    intervals: np.ndarray | None = None
    method: str = "newton"
    iterations: int = 0
    converged: bool = True
    num_parameters: int = 0

    @property
    def separable(self) -> bool:
        """Whether the observations are (numerically) separable: $\\beta$ stopped at its
        bound, or every observed choice already has probability 1 to within $10^{-6}$ in all
        (the Newton fit stops there, as the remaining gain is below its tolerance). $\\beta$
        and the intervals then mean little: prefer
        :func:`jaxreasons.inverse.consistent_region`."""
        return bool(self.beta_fitted and (self.beta_at_bound or self.log_likelihood > -1e-6))

    def region(self, level: float | None = None) -> CredibleRegion | None:
        """The Wald region of $\\mathbf w$ at ``level`` (default the fit's ``level``);
        ``None`` on the general path."""
        if self.covariance is None:
            return None
        return wald_region(
            self.weight, self.covariance, self.level if level is None else level, self.agent_names
        )

    def to_dict(self) -> dict:
        region = self.region()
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
            "u": self.u.tolist(),
            "information": None if self.information is None else self.information.tolist(),
            "covariance": None if self.covariance is None else self.covariance.tolist(),
            "beta_se": self.beta_se,
            "level": self.level,
            "intervals": None
            if self.intervals is None
            else {
                a: [float(lo), float(hi)] for a, (lo, hi) in zip(self.agent_names, self.intervals)
            },
            "region": None if region is None else region.to_dict(),
            "method": self.method,
            "iterations": self.iterations,
            "converged": self.converged,
            "num_parameters": self.num_parameters,
            "separable": self.separable,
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
    import optax  # here, not at the top: importing optax takes 0.12-0.15 s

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


@dataclass(frozen=True, eq=False)
class ConvexFit:
    """The conditional-logit fit in ``u`` (no balance): the Newton result, the covariance of
    ``u`` (on the free directions) and of ``w``, and whether the sum bound is active."""

    result: _logit.NewtonResult
    covariance_u: np.ndarray
    covariance_w: np.ndarray
    at_upper: bool
    at_lower: bool

    @property
    def u(self) -> np.ndarray:
        return self.result.u

    @property
    def weight(self) -> np.ndarray:
        return self.result.u / self.result.u.sum()


def beta_limits(beta: float | None, beta_bounds: Any) -> tuple[float, float]:
    """``(lo, hi)`` of the checked ``beta_bounds`` (both ``beta`` where it is given)."""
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
    return lo, hi


def convex_fit(
    derivs: Any,
    value: Any,
    n: int,
    lo: float,
    hi: float,
    *,
    u0: np.ndarray | None = None,
    tol: float = 1e-11,
) -> ConvexFit:
    """The Newton fit of :mod:`jaxreasons.inverse._logit` under ``lo <= sum(u) <= hi`` with its
    covariances. ``derivs(u) -> (ll, grad, info)`` and ``value(u) -> ll`` may sum over blocks
    held anywhere (the fleet's map-reduce)."""
    c = _logit.Constraints(n, lo, hi)
    res = _logit.newton(derivs, value, c, u0=u0, tol=tol)
    total = float(res.u.sum())
    at_upper = lo < hi and total >= hi * (1 - 1e-9)
    at_lower = lo < hi and total <= lo * (1 + 1e-9)
    # the covariance ignores the bounds u >= 0 (a weight at zero gets its two-sided Wald
    # spread, clipped to the simplex by the region) and keeps sum(u) fixed where beta is
    # given or at one of its bounds
    null = None
    if lo == hi or at_upper or at_lower:
        null = _logit.free_directions(np.ones((1, n)))
    cov_u = _logit.reduced_covariance(res.information, null)
    cov_w = _logit.simplex_covariance(res.u, cov_u) if total > 0 else np.zeros((n, n))
    return ConvexFit(res, cov_u, cov_w, at_upper, at_lower)


def _predicted(scenes: list[SceneData], d, weight, star, variant, include_balance, dtype):
    r"""The argmax at ``weight`` of every scene under the one tie rule (as
    :func:`jaxreasons.weights.winners_at`: float64 scores of the ``dtype``-rounded inputs,
    the tie band of ``dtype``), all scenes in one pass. Without $B$ the model ranks by
    $S\mathbf w$ alone (B would tie every scene on the simplex's boundary)."""
    rows = d.rows.astype(dtype).astype(np.float64)
    sw = _logit.padded(d, rows @ weight)
    if include_balance:
        sw = float(balance_np(weight, star, variant)) * sw
    choice, _, _ = winner_margin_np(sw, _tie_tol(dtype))
    if include_balance and not np.all(weight > 0):
        choice = np.full_like(choice, -1)
    predicted = tuple(
        s.candidate_names[c] if c >= 0 else "tie" for s, c in zip(scenes, choice.tolist())
    )
    return predicted, choice == d.observed


def _tie_tol(dtype) -> float:
    from jaxreasons.weights._ties import tie_tolerance

    return tie_tolerance(dtype)


def scene_design(scenes: list[SceneData]) -> _logit.Design:
    return _logit.design([s.scores for s in scenes], [s.observed for s in scenes])


def _beta_se(cf: ConvexFit, star, variant) -> float | None:
    """Delta-method standard error of $\\beta = \\sum u / B(\\mathbf u / \\sum u)$ (central
    differences of $B$, which is smooth away from $\\mathbf w^*$ and its min's kinks)."""
    u = cf.u
    n = len(u)

    def beta_of(v):
        return float(v.sum() / balance_np(v / v.sum(), star, variant))

    step = 1e-6 * max(1.0, float(np.abs(u).max()))
    grad = np.zeros(n)
    for i in range(n):
        e = np.zeros(n)
        e[i] = step
        if u[i] - step <= 0:
            return None
        grad[i] = (beta_of(u + e) - beta_of(u - e)) / (2 * step)
    var = float(grad @ cf.covariance_u @ grad)
    return math.sqrt(max(var, 0.0))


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
    level: float = 0.95,
) -> LikelihoodFit:
    r"""Maximum-likelihood $\hat{\mathbf w}$ (and $\hat\beta$ unless ``beta`` is given) under the
    logit choice model of the module docstring, with its observed information, covariance
    and a Wald region at ``level``.

    **Main arguments:** ``agent_scores`` and ``observed`` (one scene) or ``scenes`` (a list
    of :class:`jaxreasons.inverse.Scene`; repeated scenes with different observed choices are
    allowed: that is what noisy data look like); ``beta`` (given, 1/score; ``None`` fits it
    within ``beta_bounds``); ``include_balance`` (multiply the scores by $B(\mathbf w)$ as the
    paper's $S$ does; the fit is the same as without it except where the module docstring
    says); ``level`` of the intervals and region (default 0.95).

    **Other arguments (keyword-only):** ``balance_variant``, ``w_star``, ``beta_bounds``,
    ``names``, ``agent_names``, ``phi``, ``dtype`` (of the tie rule of ``predicted`` and of
    the general path; the Newton fit is float64), as for
    :func:`jaxreasons.inverse.consistent_region`; ``num_starts``, ``steps``, ``seed``: the
    general path's search.

    **Returns:** a :class:`LikelihoodFit`. Raises :class:`jaxreasons.InputError` for a
    column constant over every scene's candidates, or linearly dependent columns (their
    weights are not identified).
    """
    items = scene_list(agent_scores, observed, scenes, names)
    scenes, agents = resolve_scenes(items, agent_names, phi, prune=False)
    variant = check_variant(balance_variant)
    dtype = compute_dtype(dtype)
    num_starts = _checks.integer(num_starts, "num_starts")
    steps = _checks.integer(steps, "steps")
    level = _logit.check_level(level)
    n = len(agents)
    lo, hi = beta_limits(beta, beta_bounds)
    star = _checks.w_star(w_star, n)
    d = scene_design(scenes)
    _logit.check_identified(d, agents)
    include_balance = bool(include_balance)
    if include_balance and beta is None:
        # beta = sum(u) / B with B <= 1: sum(u) <= hi is necessary; lo is checked after
        cf = convex_fit(
            lambda v: _logit.derivatives(d, v), lambda v: _logit.log_likelihood(d, v), n, 0.0, hi
        )
    else:
        cf = convex_fit(
            lambda v: _logit.derivatives(d, v), lambda v: _logit.log_likelihood(d, v), n, lo, hi
        )
    u = cf.u
    weight = cf.weight
    total = float(u.sum())
    method = "newton"
    cov_w: np.ndarray | None = cf.covariance_w
    cov_u: np.ndarray | None = cf.covariance_u
    info: np.ndarray | None = cf.result.information
    beta_se: float | None = None
    if not include_balance:
        beta_hat = total if beta is None else float(beta)
        if beta is None and not (cf.at_upper or cf.at_lower):
            beta_se = math.sqrt(max(float(np.sum(cf.covariance_u)), 0.0))
        at_bound = beta is None and cf.at_upper
        ll = cf.result.log_likelihood
    else:
        b_hat = float(balance_np(weight, star, variant)) if np.all(u > 0) else 0.0
        exact = beta is None and b_hat > 0 and lo <= total / b_hat <= hi and not cf.at_upper
        if exact:
            beta_hat = total / b_hat
            beta_se = _beta_se(cf, star, variant)
            at_bound = False
            ll = cf.result.log_likelihood
        else:
            weight, beta_hat, ll = _general(
                scenes,
                d,
                weight,
                total,
                star,
                lo,
                hi,
                variant,
                beta,
                num_starts,
                steps,
                seed,
                dtype,
            )
            u = beta_hat * float(balance_np(weight, star, variant)) * weight
            at_bound = beta is None and beta_hat >= hi * (1 - 1e-6)
            method = "adam"
            cov_w = cov_u = info = None
    lp = _logit.log_probabilities(d, u)
    probs = np.exp(lp[d.chosen])
    if method == "newton":
        ll = float(np.sum(lp[d.chosen]))
    predicted, explained = _predicted(scenes, d, weight, star, variant, include_balance, dtype)
    intervals = None
    if cov_w is not None:
        intervals = wald_region(weight, cov_w, level, agents).intervals
    return LikelihoodFit(
        weight,
        float(beta_hat),
        float(ll),
        probs,
        predicted,
        explained,
        beta is None,
        bool(at_bound),
        include_balance,
        variant,
        agents,
        tuple(s.label for s in scenes),
        u=u,
        information=info,
        covariance_u=cov_u,
        covariance=cov_w,
        beta_se=beta_se,
        level=level,
        intervals=intervals,
        method=method,
        iterations=cf.result.iterations,
        converged=cf.result.converged,
        num_parameters=n if beta is None else n - 1,
    )


def _general(
    scenes, d, w_convex, total, star, lo, hi, variant, beta, num_starts, steps, seed, dtype
):
    """The balance model's fit where it differs from the convex one: projected Adam over
    ``(w, log beta)`` from the convex solution (moved off the boundary, where B = 0) and
    ``num_starts - 1`` other starts. Returns ``(weight, beta, log-likelihood)``."""
    n = len(w_convex)
    k_max = int(d.counts.max())
    scores = np.zeros((len(scenes), k_max, n))
    valid = np.zeros((len(scenes), k_max), bool)
    for i, s in enumerate(scenes):
        scores[i, : s.scores.shape[0]] = s.scores
        valid[i, : s.scores.shape[0]] = True
    obs = np.asarray([s.observed for s in scenes])
    w0s = np.asarray(starts(n, max(int(num_starts), 2), seed, dtype), np.float64)
    w0s[0] = 0.98 * w_convex + 0.02 / n
    lb0s = np.linspace(math.log(lo), math.log(hi), len(w0s))
    lb0s = np.random.default_rng(seed).permutation(lb0s)
    b0 = float(balance_np(w0s[0], star, variant))
    lb0s[0] = math.log(min(max(total / max(b0, 1e-12), lo), hi))
    w, lb, loss = _fit(
        jnp.asarray(w0s, dtype),
        jnp.asarray(lb0s, dtype),
        jnp.asarray(scores, dtype),
        jnp.asarray(valid),
        jnp.asarray(obs),
        jnp.asarray(star, dtype),
        jnp.asarray(math.log(lo), dtype),
        jnp.asarray(math.log(hi), dtype),
        variant,
        True,
        int(steps),
        beta is None,
    )
    best = int(np.nanargmin(np.asarray(loss)))
    weight = np.asarray(w[best], np.float64)
    beta_hat = float(math.exp(float(lb[best])))
    u = beta_hat * float(balance_np(weight, star, variant)) * weight
    return weight, beta_hat, _logit.log_likelihood(d, u)
