r"""The result type :class:`Evaluation` and :func:`evaluate`: scores, balance and $T^*$.

Axis order: candidates ``K``, reasons ``R``, agents ``n``, time steps ``T = p + 1``.
Weights and $\mathbf w^*$ are traced, so new values never retrace.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons._stored_programs import stored
from jaxreasons.engine._aggregate import (
    PHI_NAMES,
    balance,
    select,
    weighted_score,
)
from jaxreasons.engine._fold import reason_jobs
from jaxreasons.engine._kernels import agent_scores as agent_scores
from jaxreasons.engine._kernels import per_step_time_major, prepare, trajectory_scores
from jaxreasons.engine._model import agent_model
from jaxreasons.engine._types import Params, Scenario
from jaxreasons.weights._ties import decide

# agent_scores is re-exported here for the inverse (jaxreasons/inverse/, another branch's
# files), which still imports it from this path; every other module imports _kernels.


class UninformativeReasonWarning(UserWarning):
    """:func:`evaluate`: a reason has the same value for every candidate of the scene, so it
    cannot tell them apart (e.g. the paper's ``time_efficiency`` on a 3 s planner horizon,
    where no candidate follows the cyclist longer than ``t_driver`` = 8 s)."""


def constant_reasons(reason_values, reasons, owner, agent_names) -> list[str]:
    """``"NAME (agent AGENT) is VALUE"`` for every reason whose value $F$ is exactly the same
    for all candidates (none with fewer than two candidates)."""
    values = np.asarray(reason_values, dtype=float)
    if values.ndim != 2 or values.shape[0] < 2:
        return []
    out = []
    for j, reason in enumerate(reasons):
        column = values[:, j]
        if np.all(np.isfinite(column)) and np.all(column == column[0]):
            out.append(f"{reason.name} (agent {agent_names[owner[j]]}) is {column[0]:.6g}")
    return out


@functools.partial(jax.jit, static_argnames=("phi", "balance_variant", "selection"))
def _evaluate_arrays(
    scenario,
    selection,
    overrides,
    weights,
    params,
    phi,
    discount,
    balance_variant,
    w_star,
    temperature,
):
    # f for the report; F and S_i by the one evaluation plan (as agent_scores: same bits)
    jobs = reason_jobs(scenario, selection, overrides, params, temperature)
    time_major = per_step_time_major(scenario, selection, overrides, params, temperature, jobs)
    per_step = time_major.transpose(2, 0, 1)
    reason_values, s_i = trajectory_scores(
        scenario,
        selection,
        overrides,
        params,
        phi,
        discount,
        temperature,
        None,
        jobs=jobs,
        per_step=time_major,
    )
    s_w, b, scores, selected = _decision(s_i, weights, w_star, balance_variant)
    # The one decision of weight space (jaxreasons.weights._ties.decide) says whether the
    # selection is a tie; the selection itself stays the first index of the best score.
    tie = decide(s_i, weights.astype(s_i.dtype)) < 0
    return per_step, reason_values, s_i, s_w, b, scores, selected, tie


def _decision(s_i, weights, w_star, balance_variant):
    w = weights.astype(s_i.dtype)
    s_w = weighted_score(s_i, w)
    b = balance(w, w_star, balance_variant)
    scores = b * s_w
    return s_w, b, scores, select(scores)


@functools.partial(jax.jit, static_argnames=("phi", "balance_variant", "selection"))
def _score_arrays(
    scenario,
    selection,
    overrides,
    weights,
    params,
    phi,
    discount,
    balance_variant,
    w_star,
    temperature,
):
    """``(S_i, S_w, B, S, selected)`` of :func:`_evaluate_arrays` by the same plan (so the
    same bits), without the per-step values $f$ and the tie flag: the online call's program."""
    _, s_i = trajectory_scores(
        scenario, selection, overrides, params, phi, discount, temperature, None
    )
    return (s_i, *_decision(s_i, weights, w_star, balance_variant))


_evaluate_program = stored(_evaluate_arrays, ("phi", "balance_variant", "selection"))


@dataclass(frozen=True)
class Evaluation:
    r"""The result of :func:`evaluate`.

    - ``per_step``: $f$, ``(K, R, T)``; ``reason_values``: $F$, ``(K, R)``;
      ``agent_scores``: $S_i$, ``(K, n)``; ``weighted``: $S_w$, ``(K,)``;
      ``balance``: $B(\mathbf w, \mathbf w^*)$; ``scores``: $S = B\,S_w$, ``(K,)``;
      ``selected``: index of $T^*$ (exact ties go to the lowest index); ``tie``: whether
      that choice is a tie under the one decision of weight space (docs/sensitivity.md: best
      and second-best $S_w$ within the band of the compute dtype, or some $w_i = 0$);
      ``weights``: $\mathbf w$, ``(n,)``; the names of candidates, agents and reasons;
      the settings used (``phi``, ``balance_variant``).
    """

    per_step: Array
    reason_values: Array
    agent_scores: Array
    weighted: Array
    balance: Array
    scores: Array
    selected: int
    weights: Array
    candidate_names: tuple[str, ...]
    agent_names: tuple[str, ...]
    reason_names: tuple[str, ...]
    phi: str = "mean"
    balance_variant: str = "formula"
    tie: bool = False

    @property
    def selected_name(self) -> str:
        return self.candidate_names[self.selected]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable report (plain floats, names as keys, candidate order kept)."""
        s_i = np.asarray(self.agent_scores, dtype=float)
        f = np.asarray(self.reason_values, dtype=float)
        s_w = np.asarray(self.weighted, dtype=float)
        s = np.asarray(self.scores, dtype=float)
        candidates = {}
        for k, name in enumerate(self.candidate_names):
            entry: dict[str, Any] = {a: float(s_i[k, i]) for i, a in enumerate(self.agent_names)}
            entry["weighted"] = float(s_w[k])
            entry["score"] = float(s[k])
            entry["reasons"] = {r: float(f[k, j]) for j, r in enumerate(self.reason_names)}
            candidates[name] = entry
        return {
            "candidates": candidates,
            "weights": {
                a: float(v) for a, v in zip(self.agent_names, np.asarray(self.weights), strict=True)
            },
            "balance": float(self.balance),
            "balance_variant": self.balance_variant,
            "phi": self.phi,
            "selected": self.selected_name,
            "selected_index": self.selected,
            "tie": self.tie,
        }


def evaluate(
    scenario: Scenario,
    weights: Any = None,
    *,
    params: Params | None = None,
    phi: str = "mean",
    discount: float = 0.95,
    balance_variant: str = "formula",
    w_star: Any = None,
    temperature: float | None = None,
) -> Evaluation:
    r"""Score every candidate of ``scenario`` and select $T^* = \arg\max_a B\,S_w(T_a)$.

    **Arguments:**

    - ``weights``: $\mathbf w$, by agent name or in agent order (default ``scenario.weights``).
    - ``params``: reason parameters overriding ``scenario.params``.
    - ``phi``: temporal aggregation $\Phi$: ``"mean"`` (the paper's), ``"min"``,
      ``"discounted"`` (per-step factor ``discount``) or ``"trapezoid"``.
    - ``balance_variant``: ``"formula"`` (eq. 6 as printed) or ``"reported"`` (reproduces
      the paper's B = 0.487), see :func:`jaxreasons.balance`.
    - ``w_star``: the ideal weights $\mathbf w^*$ (default uniform).
    - ``temperature``: $\tau$ (m) for smooth gates; ``None`` for the exact reasons.

    **Returns:** an :class:`Evaluation`. A reason that has the same value for every
    candidate is named in one :class:`UninformativeReasonWarning`.
    """
    if isinstance(scenario.candidates.x, jax.core.Tracer) or isinstance(weights, jax.core.Tracer):
        raise InputError(
            "scenario",
            "concrete arrays: evaluate reads its choice on the host, so it cannot run inside "
            "jax.jit, vmap or grad (agent_scores, sweep and sweep_scenario can)",
            "traced arrays",
        )
    if phi not in PHI_NAMES:
        raise InputError("phi", f"one of {', '.join(PHI_NAMES)}", repr(phi))
    check.balance_variant(balance_variant)
    dtype = scenario.candidates.x.dtype
    names = scenario.agent_names
    if weights is None:
        w = jnp.asarray(scenario.weights, dtype)
    else:
        w = jnp.asarray(check.simplex_weights(weights, names, "weights"), dtype)
    if w_star is not None:
        if isinstance(w_star, Mapping):  # by agent name: put in agent order first
            w_star = check.simplex_weights(w_star, names, "w_star")
        w_star = jnp.asarray(check.w_star(w_star, len(names), "w_star"), dtype)
    if temperature is not None:
        temperature = check.number(temperature, "temperature", positive=True)
    anon, selection, overrides = prepare(scenario)
    out = _evaluate_program(
        anon, selection, overrides, w, params, phi, discount, balance_variant, w_star, temperature
    )
    per_step, reason_values, s_i, s_w, b, scores, selected, tie = out
    if np.isnan(np.asarray(scores)[int(selected)]):  # on the host: no program per shape
        raise InputError(
            "scenario",
            "inputs that give a finite score to some candidate",
            "NaN for every candidate",
        )
    model = agent_model(scenario.agents)
    constant = constant_reasons(reason_values, model.reasons, model.owner, names)
    if constant:
        warnings.warn(
            f"{', '.join(constant)} for every candidate: "
            + ("it carries" if len(constant) == 1 else "they carry")
            + " no information about the choice",
            UninformativeReasonWarning,
            stacklevel=2,
        )
    return Evaluation(
        per_step,
        reason_values,
        s_i,
        s_w,
        b,
        scores,
        int(selected),
        w,
        scenario.candidate_names,
        names,
        agent_model(scenario.agents).reason_names,
        phi,
        balance_variant,
        bool(tie),
    )
