r"""An online scoring call for a planner inside its cycle: :func:`online_scorer`.

Built once from a template scene (road, agents and reasons, road users' count and types, ego
size, parameters, time step: what stays fixed from one planning cycle to the next), then
called every cycle with arrays only: the candidates ``(K, T)`` ``x``, ``y``, ``heading``
(``v``, ``a`` where the template has them), optionally the road users' ``(Q, T)`` positions,
and the weights. Nothing static is checked again and no scenario, file or dict is built.

The call runs :func:`jaxreasons.evaluate`'s evaluation plan without the per-step values
that ``evaluate`` reports (the same agent scores, weighted sum, balance and choice), on the
template with the new arrays put in (coordinates re-centred on the template's origin in
float64, then cast, as :func:`jaxreasons.make_scenario` does), so its scores and selection
are those of ``evaluate`` on that scene, bit for bit (tests/test_online.py). Candidate
counts are padded
up to the next size of the batch ladder (8, 12, 16, 24, 32, 48, ...) with copies of the last
candidate, which never win (exact ties go to the lowest index) and never set the margin: a
planner whose candidate count changes from cycle to cycle compiles one program per size, once.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks as check
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BALANCE_VARIANTS, PHI_NAMES
from jaxreasons.engine._evaluate import _score_arrays
from jaxreasons.engine._kernels import prepare
from jaxreasons.engine._paths import masked_heading, masked_speed
from jaxreasons.engine._types import Candidates, Entities, Scenario


class OnlineResult(NamedTuple):
    r"""One call's result (NumPy, the call's own ``K``).

    ``scores`` $S = B\,S_w$ ``(K,)``; ``selected`` the index of $T^*$ (lowest on exact ties);
    ``margin`` best minus second-best $S$ (``inf`` for ``K = 1``); ``agent_scores`` $S_i$
    ``(K, n)``; ``weighted`` $S_w$ ``(K,)``; ``balance`` $B$.
    """

    scores: np.ndarray
    selected: int
    margin: float
    agent_scores: np.ndarray
    weighted: np.ndarray
    balance: float


def _ladder(size: int) -> int:
    from jaxreasons.batch._buckets import padded_size

    return padded_size(size)


def _margin(scores: np.ndarray, selected: int) -> float:
    """Best minus second-best score (``inf`` for one candidate), on the host: inside the
    program XLA may fuse a second copy of the scores' arithmetic into the margin."""
    if scores.shape[0] < 2:
        return float("inf")
    others = np.delete(scores, selected)
    return float(scores[selected] - others.max())


def _world(value: Any, field: str, shape: tuple[int, ...]) -> np.ndarray:
    out = np.asarray(value, np.float64)
    if out.shape != shape:
        raise InputError(field, f"an array of shape {shape}", f"shape {out.shape}")
    return out


def _pad_rows(a: np.ndarray, rows: int) -> np.ndarray:
    if a.shape[0] == rows:
        return a
    return np.concatenate([a, np.repeat(a[-1:], rows - a.shape[0], axis=0)])


@dataclass(frozen=True)
class OnlineScorer:
    """What :func:`online_scorer` returns: call it with a cycle's arrays (see there)."""

    template: Scenario
    phi: str
    discount: float
    balance_variant: str
    w_star: Any
    temperature: float | None
    dt: float
    _prepared: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_prepared", prepare(self.template))

    @property
    def num_steps(self) -> int:
        return self.template.num_steps

    def __call__(
        self,
        x: Any,
        y: Any,
        heading: Any,
        v: Any = None,
        a: Any = None,
        *,
        entities: Mapping[str, Any] | None = None,
        weights: Any = None,
    ) -> OnlineResult:
        r"""Score the candidates ``(K, T)`` (world coordinates, m, rad; ``v`` m/s and ``a``
        m/s^2 exactly where the template has them) against the template's reasons.

        - ``entities``: ``{"x", "y"}`` and optionally ``"heading"``, ``"valid"`` as
          ``(Q, T)`` arrays in the template's road-user order (default: the template's road
          users). Positions at invalid steps are ignored; a missing heading is derived from
          the path as a scene file's would be (where the template's road users have a size).
        - ``weights``: $\mathbf w$ ``(n,)`` in agent order (default: the template's).

        Only shapes are checked: the values are the planner's own.
        """
        anon, selection, overrides = self._prepared
        template = self.template
        c = anon.candidates
        dtype = np.dtype(c.x.dtype)
        T = template.num_steps
        ox, oy = template.origin
        xs = np.asarray(x, np.float64)
        if xs.ndim != 2 or xs.shape[1] != T or xs.shape[0] < 1:
            raise InputError("x", f"an array of shape (K, {T}) with K >= 1", f"shape {xs.shape}")
        K = xs.shape[0]
        rows = _ladder(K)
        given = {"v": v, "a": a}
        for key, kept in (("v", c.v), ("a", c.a)):
            if (given[key] is None) != (kept is None):
                raise InputError(
                    key,
                    f"an array of shape ({K}, {T}) (the template has one)"
                    if kept is not None
                    else "nothing (the template's candidates have none)",
                    "nothing" if given[key] is None else "an array",
                )

        def cand(value, field, shift=0.0):
            if value is None:
                return None
            out = _world(value, field, (K, T))
            return _pad_rows(out - shift if shift else out, rows).astype(dtype)

        candidates = Candidates(
            cand(xs, "x", ox),
            cand(y, "y", oy),
            cand(heading, "heading"),
            c.length,
            c.width,
            (),
            cand(v, "v"),
            cand(a, "a"),
        )
        e = anon.entities
        if entities is not None:
            e = self._entities(entities, e, dtype)
        if weights is None:
            w = jnp.asarray(template.weights, dtype)
        else:
            w = jnp.asarray(check.simplex_weights(weights, template.agent_names, "weights"), dtype)
        scenario = Scenario(
            anon.dt,
            anon.road,
            candidates,
            e,
            anon.initial,
            anon.params,
            anon.weights,
            anon.cyclist,
            anon.agents,
        )
        s_i, s_w, b, scores, selected = _score_arrays(
            scenario,
            selection,
            overrides,
            w,
            None,
            self.phi,
            self.discount,
            self.balance_variant,
            self.w_star,
            self.temperature,
        )
        scores = np.asarray(scores)[:K]
        chosen = int(selected)
        return OnlineResult(
            scores,
            chosen,
            _margin(scores, chosen),
            np.asarray(s_i)[:K],
            np.asarray(s_w)[:K],
            float(b),
        )

    def _entities(self, given: Mapping[str, Any], e: Entities, dtype) -> Any:
        ox, oy = self.template.origin
        Q, T = e.x.shape
        unknown = set(given) - {"x", "y", "heading", "valid"}
        if unknown:
            raise InputError(
                f"entities.{sorted(unknown)[0]}", "only x, y, heading and valid", "an unknown key"
            )
        for key in ("x", "y"):
            if key not in given:
                raise InputError(f"entities.{key}", f"an array of shape ({Q}, {T})", "nothing")
        ex = _world(given["x"], "entities.x", (Q, T))
        ey = _world(given["y"], "entities.y", (Q, T))
        if given.get("valid") is None:
            valid = np.ones((Q, T), bool)
        else:
            valid = np.asarray(given["valid"]) > 0
            if valid.shape != (Q, T):
                raise InputError(
                    "entities.valid", f"an array of shape ({Q}, {T})", str(valid.shape)
                )
        # the nearest valid step's value at every invalid step, as make_scenario fills them
        step = np.arange(T)
        nearest = np.empty((Q, T), np.intp)
        for q in range(Q):
            idx = np.flatnonzero(valid[q])
            nearest[q] = (
                idx[np.clip(np.searchsorted(idx, step), 0, len(idx) - 1)] if idx.size else step
            )

        def fill(a):
            return np.where(valid, a, np.take_along_axis(a, nearest, axis=1))

        ex, ey = fill(ex), fill(ey)
        if given.get("heading") is not None:
            eh = fill(_world(given["heading"], "entities.heading", (Q, T)))
        elif e.length is not None:
            eh = (
                np.stack(
                    [
                        masked_heading(ex[q], ey[q], valid[q], f"entities[{q}].heading")
                        for q in range(Q)
                    ]
                )
                if Q
                else np.zeros((0, T))
            )
        else:
            eh = np.zeros((Q, T))
        dt = self.dt
        ev = (
            np.stack([masked_speed(ex[q], ey[q], valid[q], dt) for q in range(Q)])
            if Q
            else np.zeros((0, T))
        )
        new: Any = Entities
        return new(
            (ex - ox).astype(dtype),
            (ey - oy).astype(dtype),
            (),
            eh.astype(dtype),
            e.length,
            e.width,
            valid.astype(dtype),
            (),
            ev.astype(dtype),
        )


def online_scorer(
    template: Scenario,
    *,
    phi: str = "mean",
    discount: float = 0.95,
    balance_variant: str = "formula",
    w_star: Any = None,
    temperature: float | None = None,
    dt: float | None = None,
) -> OnlineScorer:
    r"""A scoring call for a planner's cycle, built once from ``template`` (a
    :class:`jaxreasons.Scenario`, e.g. the first cycle's scene from
    :func:`jaxreasons.make_scenario` or :func:`jaxreasons.load_scenario`).

    The options are those of :func:`jaxreasons.evaluate`, checked here once. ``dt`` is the
    time step (s) as the scene gave it, for the road users' speeds derived from new positions
    (as :func:`jaxreasons.make_scenario` derives them, in float64); default: the shortest
    decimal that gives the template's ``dt`` in its dtype (``0.1`` for a float32 ``0.1``).
    The returned
    :class:`OnlineScorer` is called as ``scorer(x, y, heading, v, a, entities=..., weights=...)``
    and gives an :class:`OnlineResult` (scores, selection, margin). See docs/performance.md.
    """
    if not isinstance(template, Scenario):
        raise InputError("template", "a jaxreasons.Scenario", type(template).__name__)
    if phi not in PHI_NAMES:
        raise InputError("phi", f"one of {', '.join(PHI_NAMES)}", repr(phi))
    if balance_variant not in BALANCE_VARIANTS:
        raise InputError(
            "balance_variant", f"one of {', '.join(BALANCE_VARIANTS)}", repr(balance_variant)
        )
    dtype = template.candidates.x.dtype
    names = template.agent_names
    if w_star is not None:
        if isinstance(w_star, Mapping):
            w_star = check.simplex_weights(w_star, names, "w_star")
        w_star = jnp.asarray(check.w_star(w_star, len(names), "w_star"), dtype)
    if temperature is not None:
        temperature = check.number(temperature, "temperature", positive=True)
    if dt is None:
        value = np.asarray(template.dt)
        dt = float(str(value.dtype.type(value)))  # the shortest decimal that gives it
    dt = check.number(dt, "dt", positive=True)
    return OnlineScorer(template, phi, discount, balance_variant, w_star, temperature, dt)
