r"""Held-out checks and model comparison for the logit (noisy-choice) inverse.

:func:`held_out` splits the scenes into ``k`` folds (contiguous by default: for one drive
the scenes are in time order, and neighbouring steps are alike, so a random split would
leak), fits the conditional logit of :mod:`jaxreasons.inverse._likelihood` on the other
folds and scores each held-out scene: its log-loss $-\log P(o_s)$, and whether the observed
candidate is among the top 1 / top 5 by fitted utility. Beside the model it scores
baselines fitted on the same folds: ``uniform`` (every candidate equally likely),
``equal weights`` ($\mathbf w = \mathbf 1/n$ with a fitted $\beta$), and, where the scenes
carry the planner's logged cost of each candidate (``costs``), ``planner cost`` (the
planner's own ranking, with a fitted $\beta$ on $-$cost for its log-loss). One line says how
much the reasons explain: McFadden's pseudo-$R^2$ on held-out scenes,
$1 - \sum \log P_{\text{model}} / \sum \log P_{\text{uniform}}$.

:func:`compare_reasons` fits several reason (agent) sets on the same scenes and lists each
set's log-likelihood, AIC $= 2k - 2\log L$, BIC $= k\log S - 2\log L$ ($k$ parameters:
$n$ with $\beta$ fitted) and held-out log-loss on common folds, with a likelihood-ratio test
$2(\log L_{big} - \log L_{small}) \sim \chi^2_{k_{big} - k_{small}}$ for every nested pair.
With $\mathbf u \ge 0$ the null can sit on the boundary, where the statistic's law is a
mixture of $\chi^2$ of fewer degrees of freedom: the $\chi^2$ p-value is then conservative
(too large).

Ties in the top-k ranks count against the model: the observed candidate is in the top
$k$ when fewer than $k$ others have a utility at least as high.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from jaxreasons import _checks
from jaxreasons._errors import InputError
from jaxreasons.inverse import _logit
from jaxreasons.inverse._likelihood import beta_limits, convex_fit, scene_design
from jaxreasons.inverse._scenes import resolve_scenes, scene_list


def kfold(num_scenes: int, k: int = 5, *, contiguous: bool = True, seed: int = 0) -> list:
    """Test-scene indices of ``k`` folds over ``num_scenes`` scenes: contiguous blocks in
    order (default), or a seeded random partition. Every scene is in exactly one fold."""
    num_scenes = _checks.integer(num_scenes, "num_scenes", minimum=2)
    k = _checks.integer(k, "folds", minimum=2)
    if k > num_scenes:
        raise InputError("folds", f"at most the number of scenes ({num_scenes})", str(k))
    order = np.arange(num_scenes)
    if not contiguous:
        order = np.random.default_rng(seed).permutation(num_scenes)
    return [np.sort(part) for part in np.array_split(order, k)]


@dataclass(frozen=True)
class HeldOutScore:
    """One model's held-out record: mean log-loss (nats per scene), top-1 and top-5
    accuracy, and the summed held-out log-likelihood."""

    name: str
    log_loss: float
    top1: float
    top5: float
    log_likelihood: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class HeldOut:
    """The answer of :func:`held_out`: the model's :class:`HeldOutScore`, the baselines', the
    folds (test scene indices), the fitted weight of each fold and the held-out pseudo-$R^2$."""

    model: HeldOutScore
    baselines: tuple[HeldOutScore, ...]
    folds: tuple[np.ndarray, ...]
    fold_weights: np.ndarray
    pseudo_r2: float
    agent_names: tuple[str, ...]
    contiguous: bool

    def summary(self) -> str:
        """One line: how much of the behaviour the reasons explain, held out."""
        uni = next(b for b in self.baselines if b.name == "uniform")
        return (
            f"held out ({len(self.folds)} {'contiguous' if self.contiguous else 'random'} "
            f"folds): the reasons explain {self.pseudo_r2:.1%} of the log-loss of a uniform "
            f"choice (McFadden R2; log-loss {self.model.log_loss:.4f} vs {uni.log_loss:.4f} "
            f"nats), top-1 {self.model.top1:.1%}, top-5 {self.model.top5:.1%}"
        )

    def to_dict(self) -> dict:
        return {
            "model": self.model.to_dict(),
            "baselines": [b.to_dict() for b in self.baselines],
            "folds": [f.tolist() for f in self.folds],
            "fold_weights": self.fold_weights.tolist(),
            "pseudo_r2": self.pseudo_r2,
            "contiguous": self.contiguous,
            "summary": self.summary(),
        }


def _score(name: str, d: _logit.Design, utility: np.ndarray, lp: np.ndarray) -> tuple:
    """Per-scene log-probability of the choice and top-1/top-5 hits from ``utility`` (N,)."""
    util = _logit.padded(d, utility)
    chosen = util[np.arange(d.num_scenes), d.observed]
    others = (util >= chosen[:, None]).sum(axis=1) - 1
    return lp[d.chosen], others < 1, others < 5


def _summarise(name: str, parts: list[tuple]) -> HeldOutScore:
    lp = np.concatenate([p[0] for p in parts])
    return HeldOutScore(
        name,
        float(-lp.mean()),
        float(np.concatenate([p[1] for p in parts]).mean()),
        float(np.concatenate([p[2] for p in parts]).mean()),
        float(lp.sum()),
    )


def _fit_u(d: _logit.Design, lo: float, hi: float) -> np.ndarray:
    return convex_fit(
        lambda u: _logit.derivatives(d, u),
        lambda u: _logit.log_likelihood(d, u),
        d.rows.shape[1],
        lo,
        hi,
    ).u


def _cost_design(d: _logit.Design, costs: Sequence[Any] | None) -> _logit.Design | None:
    if costs is None:
        return None
    if len(costs) != d.num_scenes:
        raise InputError("costs", f"one cost vector per scene ({d.num_scenes})", str(len(costs)))
    rows = []
    for s, c in enumerate(costs):
        arr = _checks.array(c, f"costs[{s}]", ndim=1)
        if arr.shape[0] != int(d.counts[s]):
            raise InputError(
                f"costs[{s}]", f"{int(d.counts[s])} costs (one per candidate)", str(arr.shape[0])
            )
        if not np.all(np.isfinite(arr)):
            raise InputError(f"costs[{s}]", "finite costs", "NaN or infinite values")
        rows.append(-arr[:, None])
    return _logit.Design(np.concatenate(rows), d.starts, d.counts, d.observed)


def evaluate_folds(
    d: _logit.Design,
    folds: Sequence[np.ndarray],
    lo: float,
    hi: float,
    cost_design: _logit.Design | None = None,
) -> tuple[HeldOutScore, tuple[HeldOutScore, ...], np.ndarray]:
    """Model and baselines scored on every fold, each fitted on the other folds."""
    n = d.rows.shape[1]
    equal = np.full((n, 1), 1.0 / n)
    every = np.arange(d.num_scenes)
    model, uniform, eq, cost, weights = [], [], [], [], []
    for test in folds:
        train = np.setdiff1d(every, test)
        dtr, dte = d.subset(train), d.subset(test)
        u = _fit_u(dtr, lo, hi)
        weights.append(u / u.sum() if u.sum() > 0 else np.full(n, 1.0 / n))
        model.append(_score("model", dte, dte.rows @ u, _logit.log_probabilities(dte, u)))
        uni_lp = -np.log(np.repeat(dte.counts, dte.counts).astype(float))
        # uniform: each candidate equally likely; its expected top-k is min(k, K)/K
        lp0 = uni_lp[dte.chosen]
        k = dte.counts.astype(float)
        uniform.append((lp0, 1.0 / k, np.minimum(5.0, k) / k))
        b = _fit_u(dtr.columns(equal), lo, hi)
        dq = dte.columns(equal)
        eq.append(_score("equal", dq, dq.rows @ b, _logit.log_probabilities(dq, b)))
        if cost_design is not None:
            ctr, cte = cost_design.subset(train), cost_design.subset(test)
            bc = _fit_u(ctr, lo, hi)
            cost.append(_score("cost", cte, cte.rows[:, 0], _logit.log_probabilities(cte, bc)))
    baselines = [_summarise("uniform", uniform), _summarise("equal weights", eq)]
    if cost:
        baselines.append(_summarise("planner cost", cost))
    return _summarise("model", model), tuple(baselines), np.asarray(weights)


def _resolved(agent_scores, observed, scenes, names, agent_names, phi):
    items = scene_list(agent_scores, observed, scenes, names)
    data, agents = resolve_scenes(items, agent_names, phi, prune=False)
    d = scene_design(data)
    _logit.check_identified(d, agents)
    return data, d, agents


def held_out(
    agent_scores: Any = None,
    observed: Any = None,
    *,
    scenes: Any = None,
    folds: int = 5,
    contiguous: bool = True,
    seed: int = 0,
    costs: Sequence[Any] | None = None,
    beta_bounds: tuple[float, float] = (1e-2, 1e4),
    names: Any = None,
    agent_names: Sequence[str] | None = None,
    phi: str = "mean",
) -> HeldOut:
    """k-fold held-out check of the logit fit (module docstring). Scenes as for
    :func:`jaxreasons.inverse.max_likelihood`; ``folds`` (k >= 2), ``contiguous`` (time
    order) or a ``seed``-ed random split; ``costs``: per scene, the planner's logged cost
    of each candidate (lower is preferred), for the ``planner cost`` baseline.

    **Returns:** a :class:`HeldOut`."""
    _, d, agents = _resolved(agent_scores, observed, scenes, names, agent_names, phi)
    lo, hi = beta_limits(None, beta_bounds)
    parts = kfold(d.num_scenes, folds, contiguous=bool(contiguous), seed=seed)
    model, baselines, weights = evaluate_folds(d, parts, lo, hi, _cost_design(d, costs))
    uni = baselines[0]
    r2 = 1.0 - model.log_likelihood / uni.log_likelihood if uni.log_likelihood < 0 else 0.0
    return HeldOut(model, baselines, tuple(parts), weights, float(r2), agents, bool(contiguous))


@dataclass(frozen=True)
class ReasonSetFit:
    """One reason set of :func:`compare_reasons`: its agents, fitted weight and $\\beta$,
    log-likelihood, parameters, AIC, BIC and held-out score."""

    name: str
    agents: tuple[str, ...]
    weight: np.ndarray
    beta: float
    log_likelihood: float
    num_parameters: int
    aic: float
    bic: float
    held_out: HeldOutScore

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "agents": list(self.agents),
            "weight": self.weight.tolist(),
            "beta": self.beta,
            "log_likelihood": self.log_likelihood,
            "num_parameters": self.num_parameters,
            "aic": self.aic,
            "bic": self.bic,
            "held_out": self.held_out.to_dict(),
        }


@dataclass(frozen=True)
class RatioTest:
    """A likelihood-ratio test of the nested set ``small`` inside ``big``."""

    small: str
    big: str
    statistic: float
    df: int
    p_value: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Comparison:
    """The answer of :func:`compare_reasons`: one :class:`ReasonSetFit` per set (given
    order), the nested :class:`RatioTest` pairs, and the folds used."""

    sets: tuple[ReasonSetFit, ...]
    tests: tuple[RatioTest, ...]
    num_scenes: int
    folds: int

    def best(self, by: str = "held_out") -> ReasonSetFit:
        """The set with the least held-out log-loss (``by="held_out"``), AIC or BIC."""
        key = {
            "held_out": lambda r: r.held_out.log_loss,
            "aic": lambda r: r.aic,
            "bic": lambda r: r.bic,
        }
        if by not in key:
            raise InputError("by", "held_out, aic or bic", repr(by))
        return min(self.sets, key=key[by])

    def to_dict(self) -> dict:
        return {
            "sets": [s.to_dict() for s in self.sets],
            "tests": [t.to_dict() for t in self.tests],
            "num_scenes": self.num_scenes,
            "folds": self.folds,
            "best_held_out": self.best().name,
            "best_bic": self.best("bic").name,
        }


def _set_columns(spec: Any, agents: tuple[str, ...], field: str) -> tuple[int, ...]:
    if isinstance(spec, str) or not isinstance(spec, Sequence) or not spec:
        raise InputError(field, f"a non-empty list of agents ({', '.join(agents)})", repr(spec))
    cols = []
    for a in spec:
        if isinstance(a, str) and a in agents:
            cols.append(agents.index(a))
        elif isinstance(a, int | np.integer) and not isinstance(a, bool) and 0 <= a < len(agents):
            cols.append(int(a))
        else:
            raise InputError(field, f"agents among {', '.join(agents)}", repr(a))
    if len(set(cols)) != len(cols):
        raise InputError(field, "each agent once", repr(spec))
    return tuple(cols)


def compare_reasons(
    reason_sets: Mapping[str, Sequence[Any]],
    agent_scores: Any = None,
    observed: Any = None,
    *,
    scenes: Any = None,
    folds: int = 5,
    contiguous: bool = True,
    seed: int = 0,
    beta_bounds: tuple[float, float] = (1e-2, 1e4),
    names: Any = None,
    agent_names: Sequence[str] | None = None,
    phi: str = "mean",
) -> Comparison:
    """Fit each reason set (``{name: [agent, ...]}``, agents by name or column index of the
    scenes' score matrices) on the same scenes and compare them (module docstring).

    **Returns:** a :class:`Comparison`."""
    if not isinstance(reason_sets, Mapping) or not reason_sets:
        raise InputError("reason_sets", "a mapping name -> list of agents", repr(reason_sets))
    _, d, agents = _resolved(agent_scores, observed, scenes, names, agent_names, phi)
    lo, hi = beta_limits(None, beta_bounds)
    parts = kfold(d.num_scenes, folds, contiguous=bool(contiguous), seed=seed)
    fits, columns = [], {}
    for name, spec in reason_sets.items():
        cols = _set_columns(spec, agents, f"reason_sets.{name}")
        columns[name] = set(cols)
        sub = d.columns(list(cols))
        _logit.check_identified(sub, tuple(agents[c] for c in cols))
        cf = convex_fit(
            lambda u, sub=sub: _logit.derivatives(sub, u),
            lambda u, sub=sub: _logit.log_likelihood(sub, u),
            len(cols),
            lo,
            hi,
        )
        ll = cf.result.log_likelihood
        k = len(cols)
        model, _, _ = evaluate_folds(sub, parts, lo, hi)
        fits.append(
            ReasonSetFit(
                str(name),
                tuple(agents[c] for c in cols),
                cf.weight,
                float(cf.u.sum()),
                float(ll),
                k,
                float(2 * k - 2 * ll),
                float(k * math.log(d.num_scenes) - 2 * ll),
                model,
            )
        )
    tests = []
    for small in fits:
        for big in fits:
            if columns[small.name] < columns[big.name]:
                stat = max(0.0, 2.0 * (big.log_likelihood - small.log_likelihood))
                df = big.num_parameters - small.num_parameters
                tests.append(RatioTest(small.name, big.name, stat, df, _logit.chi2_sf(stat, df)))
    return Comparison(tuple(fits), tuple(tests), d.num_scenes, len(parts))
