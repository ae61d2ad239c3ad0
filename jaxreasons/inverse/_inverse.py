r"""Inverse interpretability: which agent weights $\mathbf w$ are consistent with observed choices.

A scene is an agent-score matrix $S$ (``(K, n)``: candidates $\times$ agents) and the candidate
$o$ that was observed to be chosen. Under the paper's model the choice at $\mathbf w$ is
$T^* = \arg\max_a B(\mathbf w)\,S_a\cdot\mathbf w$ (lowest index on exact ties), so $o$ is
*explained* by $\mathbf w$ when $B(\mathbf w) > 0$ and $o$ wins. Optional extras: the chosen score
must clear a threshold, $B(\mathbf w)\,S_o\cdot\mathbf w \ge \theta$ (this brings $B$ in and makes
the set non-convex); prior bounds $l_i \le w_i \le u_i$; orderings $w_i \ge w_j$.

What is gradient-based and what is exact:

- **Gradient-based (optax).** Every search runs many starts at once: ``jax.vmap`` over the
  starts of a ``lax.fori_loop`` of optax steps, inside one ``jax.jit``. The weight is kept on the
  simplex by Euclidean projection (``optax.projections.projection_simplex``, on the simplex
  shrunk by a floor of $10^{-7}$ so that $B > 0$). Constraints use *normalised* margins
  $g_b(\mathbf w) = (S_o - S_b)\cdot\mathbf w / \lVert P(S_o - S_b)\rVert$ ($P$ removes the
  component along $\mathbf 1$, so $g_b$ is the signed Euclidean distance to the tie plane
  within the simplex), the threshold term $B S_o\cdot\mathbf w - \theta$ and the priors, each
  asked to reach a small target margin $\delta$. Linear sets: each start is projected onto the
  set by projected gradient ascent on the dual of the projection problem (SGD with Nesterov
  momentum). Non-convex (threshold) sets: squared-hinge descent with Adam, and an augmented
  Lagrangian for the point queries.
- **Exact.** Every returned point is verified by exact forward evaluation (the argmax of
  $B\,S_w$, the threshold test, the priors) and discarded if it fails. The area comes from a
  raster of equal-area cells ($n = 3$) or uniform Monte Carlo samples ($n > 3$), each classified
  by the same exact evaluation. Without a threshold the set is the convex polytope
  $\{\mathbf w \in \Delta : (S_o - S_b)\cdot\mathbf w \ge 0\ \forall b,\ \text{priors}\}$: it is
  computed exactly (vertices, area) and compared with the gradient-recovered region (the
  convex hull of the verified points) by intersection over union; the minimal shift is checked
  against the exact Euclidean projection onto it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax import lax

from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BALANCE_VARIANTS, balance
from jaxreasons.inverse import _geometry as geo
from jaxreasons.weights._sweep import sweep

PAPER_AGENT_NAMES = ("policymaker", "driver", "cyclist")
_FLOOR = 1e-7  # every w_i >= _FLOOR during the searches, so that B(w) > 0
_TARGET = 1e-5  # target margin delta of the hinge terms (normalised units, i.e. distance in w)


# --------------------------------------------------------------------------------------------
# Input: scenes, observations, priors
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """One observation: agent scores ``scores`` (K, n), the observed candidate index, names."""

    scores: np.ndarray
    observed: int
    candidate_names: tuple[str, ...]
    label: str

    @property
    def observed_name(self) -> str:
        return self.candidate_names[self.observed]


def _is_scenario(x: Any) -> bool:
    from jaxreasons.engine._types import Scenario

    return isinstance(x, Scenario)


def _scene_scores(item: Any, field_name: str, phi: str) -> tuple[np.ndarray, tuple | None,
                                                                 tuple | None]:
    if _is_scenario(item):
        from jaxreasons.engine._evaluate import agent_scores

        scores = np.asarray(agent_scores(item, phi=phi), dtype=np.float64)
        return scores, tuple(item.candidate_names), tuple(item.agent_names)
    try:
        scores = np.asarray(item, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(field_name, "a (K, n) array of agent scores or a Scenario",
                         type(item).__name__) from None
    if scores.ndim != 2 or scores.shape[0] < 1 or scores.shape[1] < 2:
        raise InputError(field_name, "a (K, n) array of agent scores with K >= 1, n >= 2",
                         f"shape {scores.shape}")
    if not np.all(np.isfinite(scores)):
        raise InputError(field_name, "finite agent scores", "NaN or infinite values")
    return scores, None, None


def _resolve_observed(observed: Any, names: tuple[str, ...], field_name: str) -> int:
    if isinstance(observed, (bool, np.bool_)):
        raise InputError(field_name, "a candidate index or name", repr(observed))
    if isinstance(observed, (int, np.integer)):
        index = int(observed)
        if not 0 <= index < len(names):
            raise InputError(field_name, f"a candidate index in 0..{len(names) - 1}", str(index))
        return index
    if isinstance(observed, str):
        if observed in names:
            return names.index(observed)
        if observed.strip().lstrip("-").isdigit():
            return _resolve_observed(int(observed), names, field_name)
        raise InputError(field_name, f"one of the candidates {', '.join(names)}", repr(observed))
    raise InputError(field_name, "a candidate index or name", repr(observed))


def parse_scenes(agent_scores: Any, observed: Any, *, names: Any = None,
                 agent_names: Sequence[str] | None = None, scene_names: Sequence[str] | None = None,
                 phi: str = "mean") -> tuple[list[Scene], tuple[str, ...]]:
    """Normalise the inputs of every query into a list of :class:`Scene` and the agent names.

    One scene: ``agent_scores`` is a ``(K, n)`` array (or a :class:`jaxreasons.Scenario`) and
    ``observed`` one index or name. Several: ``observed`` is a list (one per scene) and
    ``agent_scores`` a list of the same length. ``names`` are the candidate names (a tuple, or a
    list of tuples, one per scene; default ``T1..TK`` or the scenario's).
    """
    multi = isinstance(observed, (list, tuple))
    if multi:
        if isinstance(agent_scores, np.ndarray) or _is_scenario(agent_scores) or not isinstance(
                agent_scores, Sequence):
            raise InputError("agent_scores", "a list of scenes (one per observation)",
                             type(agent_scores).__name__)
        items = list(agent_scores)
        observations = list(observed)
        if not items:
            raise InputError("agent_scores", "a non-empty list of scenes", "an empty list")
        if len(items) != len(observations):
            raise InputError("observed", f"one observation per scene ({len(items)})",
                             f"{len(observations)} observations")
        if names is None:
            per_scene_names = [None] * len(items)
        elif len(names) == len(items) and all(isinstance(x, (list, tuple)) for x in names):
            per_scene_names = [tuple(x) for x in names]
        else:
            per_scene_names = [tuple(names)] * len(items)
    else:
        if isinstance(agent_scores, (list, tuple)) and len(agent_scores) == 0:
            raise InputError("agent_scores", "a non-empty list of scenes", "an empty list")
        items, observations = [agent_scores], [observed]
        per_scene_names = [None if names is None else tuple(names)]
    scenes: list[Scene] = []
    agents: tuple[str, ...] | None = tuple(agent_names) if agent_names is not None else None
    n = None
    for s, (item, obs, cand_names) in enumerate(zip(items, observations, per_scene_names)):
        field_name = f"agent_scores[{s}]" if multi else "agent_scores"
        scores, scen_names, scen_agents = _scene_scores(item, field_name, phi)
        if n is None:
            n = scores.shape[1]
        elif scores.shape[1] != n:
            raise InputError(field_name, f"{n} agent columns like the first scene",
                             f"{scores.shape[1]}")
        if agents is None and scen_agents is not None:
            agents = scen_agents
        cand = cand_names or scen_names or tuple(f"T{a + 1}" for a in range(scores.shape[0]))
        if len(cand) != scores.shape[0] or not all(isinstance(c, str) for c in cand):
            raise InputError("names", f"{scores.shape[0]} candidate names", repr(cand))
        index = _resolve_observed(obs, tuple(cand), f"observed[{s}]" if multi else "observed")
        if scene_names is not None:
            label = str(scene_names[s])
        else:
            label = f"scene {s}" if multi else "scene"
        scenes.append(Scene(scores, index, tuple(cand), f"{label}: {cand[index]}"))
    assert n is not None
    if agents is None:
        agents = PAPER_AGENT_NAMES if n == 3 else tuple(f"agent{i + 1}" for i in range(n))
    if len(agents) != n:
        raise InputError("agent_names", f"{n} agent names", repr(agents))
    return scenes, tuple(agents)


def _agent_index(agent: Any, agents: tuple[str, ...], field_name: str) -> int:
    if isinstance(agent, (int, np.integer)) and not isinstance(agent, bool):
        if 0 <= int(agent) < len(agents):
            return int(agent)
    elif isinstance(agent, str) and agent in agents:
        return agents.index(agent)
    raise InputError(field_name, f"an agent name ({', '.join(agents)}) or index", repr(agent))


@dataclass(frozen=True)
class Prior:
    """Linear prior constraints ``rows @ w >= offsets``, one label per row."""

    rows: np.ndarray
    offsets: np.ndarray
    labels: tuple[str, ...]


def parse_prior(bounds: Any, orderings: Any, agents: tuple[str, ...]) -> Prior:
    r"""Bounds $l_i \le w_i \le u_i$ and orderings $w_i \ge w_j$ as rows ``G w >= h``.

    ``bounds``: a mapping agent -> ``(lo, hi)`` (either may be ``None``) or a sequence of ``n``
    pairs. ``orderings``: pairs ``(i, j)`` (names or indices) meaning $w_i \ge w_j$.
    """
    n = len(agents)
    rows, offsets, labels = [], [], []
    if bounds is not None:
        if isinstance(bounds, Mapping):
            pairs = [(_agent_index(k, agents, "bounds"), v) for k, v in bounds.items()]
        else:
            try:
                seq = list(bounds)
            except TypeError:
                raise InputError("bounds", "a mapping agent -> (lo, hi) or n (lo, hi) pairs",
                                 repr(bounds)) from None
            if len(seq) != n:
                raise InputError("bounds", f"{n} (lo, hi) pairs", f"{len(seq)}")
            pairs = list(enumerate(seq))
        for i, pair in pairs:
            try:
                lo, hi = pair
            except (TypeError, ValueError):
                raise InputError(f"bounds.{agents[i]}", "a pair (lo, hi)", repr(pair)) from None
            for value, sign, text in ((lo, 1.0, ">="), (hi, -1.0, "<=")):
                if value is None:
                    continue
                value = float(value)
                if not math.isfinite(value) or not 0.0 <= value <= 1.0:
                    raise InputError(f"bounds.{agents[i]}", "bounds in [0, 1]", repr(value))
                row = np.zeros(n)
                row[i] = sign
                rows.append(row)
                offsets.append(sign * value)
                labels.append(f"w_{agents[i]} {text} {value:g}")
    for pair in orderings or ():
        try:
            a, b = pair
        except (TypeError, ValueError):
            raise InputError("orderings", "pairs (a, b) meaning w_a >= w_b", repr(pair)) from None
        i, j = _agent_index(a, agents, "orderings"), _agent_index(b, agents, "orderings")
        if i == j:
            raise InputError("orderings", "two different agents", repr(pair))
        row = np.zeros(n)
        row[i], row[j] = 1.0, -1.0
        rows.append(row)
        offsets.append(0.0)
        labels.append(f"w_{agents[i]} >= w_{agents[j]}")
    return Prior(np.asarray(rows, dtype=np.float64).reshape(-1, n),
                 np.asarray(offsets, dtype=np.float64), tuple(labels))


def _thresholds(threshold: Any, count: int) -> np.ndarray | None:
    if threshold is None:
        return None
    values = np.broadcast_to(np.asarray(threshold, dtype=np.float64), (count,)) if np.ndim(
        threshold) == 0 else np.asarray(threshold, dtype=np.float64)
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise InputError("threshold", f"a number or {count} numbers (one per scene)",
                         repr(threshold))
    return np.array(values)


def _check_variant(variant: str) -> str:
    if variant not in BALANCE_VARIANTS:
        raise InputError("balance_variant", f"one of {', '.join(BALANCE_VARIANTS)}",
                         repr(variant))
    return variant


def _dtype(dtype: Any):
    return jnp.dtype(dtype) if dtype is not None else jnp.result_type(float)


# --------------------------------------------------------------------------------------------
# The problem as arrays: normalised constraints g(w) >= 0 with an `active` mask
# --------------------------------------------------------------------------------------------


class Problem:
    """All constraints of a query; ``items`` name the things that can conflict (scenes, priors).

    Linear rows ``A w >= c`` (normalised) and raw rows ``G w >= h`` (for the exact polytope),
    each tagged with the item it belongs to; threshold rows ``B(w) T w >= theta``.
    """

    def __init__(self, scenes: list[Scene], prior: Prior, thresholds: np.ndarray | None,
                 variant: str, w_star: np.ndarray | None):
        n = scenes[0].scores.shape[1]
        self.n = n
        self.scenes = scenes
        self.prior = prior
        self.variant = variant
        self.w_star = None if w_star is None else np.asarray(w_star, np.float64)
        self.thresholds = thresholds
        self.items = tuple(s.label for s in scenes) + prior.labels
        raw, offs, item = [], [], []
        for s, scene in enumerate(scenes):
            others = [b for b in range(scene.scores.shape[0]) if b != scene.observed]
            for b in others:
                raw.append(scene.scores[scene.observed] - scene.scores[b])
                offs.append(0.0)
                item.append(s)
        for r in range(prior.rows.shape[0]):
            raw.append(prior.rows[r])
            offs.append(prior.offsets[r])
            item.append(len(scenes) + r)
        self.G = np.asarray(raw, np.float64).reshape(-1, n)
        self.h = np.asarray(offs, np.float64)
        self.row_item = np.asarray(item, np.int64)
        # Normalise: on the simplex g.w - h = (Pg).w - (h - mean(g)); divide by |Pg|.
        centred = self.G - self.G.mean(axis=1, keepdims=True)
        norms = np.linalg.norm(centred, axis=1)
        constant = norms < 1e-12
        scale = np.where(constant, 1.0, norms)
        self.A = np.where(constant[:, None], 0.0, centred) / scale[:, None]
        self.c = (self.h - self.G.mean(axis=1)) / scale
        if thresholds is not None:
            self.T = np.stack([s.scores[s.observed] for s in scenes])
            self.theta = thresholds
            self.thr_item = np.arange(len(scenes))
        else:
            self.T = np.zeros((0, n))
            self.theta = np.zeros((0,))
            self.thr_item = np.zeros((0,), np.int64)

    @property
    def linear(self) -> bool:
        return self.thresholds is None

    def arrays(self, dtype, active_items: np.ndarray | None = None) -> dict[str, jax.Array]:
        """The traced arrays for the kernels; ``active_items`` (bool per item) masks rows."""
        if active_items is None:
            active_items = np.ones(len(self.items), bool)
        w_star = (np.full(self.n, 1.0 / self.n) if self.w_star is None else self.w_star)
        lin_on = active_items[self.row_item] if len(self.row_item) else np.zeros(0, bool)
        thr_on = active_items[self.thr_item] if len(self.thr_item) else np.zeros(0, bool)
        # Pad the row counts to buckets (inactive rows), so that queries of similar size and
        # the deletion filter reuse one compiled kernel.
        m, m_pad = len(lin_on), _bucket(len(lin_on))
        l, l_pad = len(thr_on), _bucket(len(thr_on)) if len(thr_on) else 0
        return {
            "A": jnp.asarray(np.pad(self.A, ((0, m_pad - m), (0, 0))), dtype),
            "c": jnp.asarray(np.pad(self.c, (0, m_pad - m)), dtype),
            "lin_on": jnp.asarray(np.pad(lin_on, (0, m_pad - m))),
            "T": jnp.asarray(np.pad(self.T, ((0, l_pad - l), (0, 0))), dtype),
            "theta": jnp.asarray(np.pad(self.theta, (0, l_pad - l)), dtype),
            "thr_on": jnp.asarray(np.pad(thr_on, (0, l_pad - l))),
            "w_star": jnp.asarray(w_star, dtype),
        }

    # ---- exact forward evaluation ----------------------------------------------------------

    def explained(self, points: Any) -> tuple[np.ndarray, np.ndarray]:
        r"""Exact check of points ``(W, n)``: ``(explained (W, scenes), prior_ok (W, priors))``.

        Scene $s$ is explained at $\mathbf w$ when $B(\mathbf w) > 0$, the argmax of
        $B\,S\mathbf w$ (lowest index on ties) is the observed candidate and, with a threshold,
        $B\,S_o\cdot\mathbf w \ge \theta_s$.
        """
        w = jnp.asarray(points)
        if w.ndim != 2 or w.shape[1] != self.n:
            raise InputError("points", f"an array (W, {self.n})", f"shape {tuple(w.shape)}")
        return _explained_kernel(self, w)

    def consistent(self, points: Any, active_items: np.ndarray | None = None) -> np.ndarray:
        """Exact: every active item (scene and prior) holds at each point, ``(W,)`` bool."""
        scene_ok, prior_ok = self.explained(points)
        ok = np.concatenate([scene_ok, prior_ok], axis=1)
        if active_items is not None:
            ok = ok[:, np.asarray(active_items, bool)]
        return np.all(ok, axis=1)

    def exact_polytope(self, active_items: np.ndarray | None = None):
        """The exact polytope (linear case): ``(vertices, area)``, by
        :func:`jaxreasons.simplex_polytope` (any $n$)."""
        rows = np.ones(len(self.row_item), bool)
        if active_items is not None:
            rows = np.asarray(active_items, bool)[self.row_item]
        return _exact_polytope(self.G[rows], self.h[rows], self.n)


def _bucket(m: int) -> int:
    """The padded row count: at least 8, then the next power of two."""
    return max(8, 1 << max(m - 1, 0).bit_length())


def _start_bucket(m: int) -> int:
    """The padded start count of the vmapped searches: :func:`_bucket` up to 512, then the next
    multiple of 256 (few compiles, and at most 256 wasted starts instead of up to half)."""
    return _bucket(m) if m <= 512 else -(-m // 256) * 256


def forward_padded(points, scores, w_star, variant: str):
    """Exact forward evaluation at points ``(W, n)``: ``B (W,)``, ``B S_w (W, K)`` and the
    winner (lowest index on exact ties), through :func:`jaxreasons.sweep`."""
    points = np.asarray(points)
    dtype = (jax.dtypes.canonicalize_dtype(points.dtype) if np.issubdtype(points.dtype, np.floating)
             else jnp.result_type(float))
    result = sweep(np.asarray(scores, dtype), points.astype(dtype, copy=False),
                   balance_variant=variant, w_star=w_star)
    final = np.asarray(result.scores)
    return np.asarray(result.balance), final, np.argmax(final, axis=-1)


def _explained_kernel(problem: Problem, w: jax.Array) -> tuple[np.ndarray, np.ndarray]:
    cols = []
    for s, scene in enumerate(problem.scenes):
        b, scores, winner = forward_padded(w, scene.scores, problem.w_star, problem.variant)
        ok = (winner == scene.observed) & (b > 0)
        if problem.thresholds is not None:
            ok = ok & (scores[:, scene.observed] >= problem.thresholds[s])
        cols.append(ok)
    scene_ok = np.stack(cols, axis=1)
    if problem.prior.rows.shape[0]:
        prior_vals = np.asarray(w, np.float64) @ problem.prior.rows.T - problem.prior.offsets
        prior_ok = prior_vals >= -1e-12
    else:
        prior_ok = np.zeros((w.shape[0], 0), bool)
    return scene_ok, prior_ok


def _exact_polytope(G: np.ndarray, h: np.ndarray, n: int):
    r"""``(vertices (V, n), area)`` of $\{\mathbf w \in \Delta : G\mathbf w \ge \mathbf h\}$ by
    :func:`jaxreasons.simplex_polytope`; ``(0, n)`` vertices and area 0 when empty."""
    from jaxreasons.weights._regions import simplex_polytope

    poly = simplex_polytope(np.asarray(G, np.float64).reshape(-1, n), np.asarray(h, np.float64))
    if poly.empty:
        return np.zeros((0, n)), 0.0
    return np.asarray(poly.vertices, np.float64), float(poly.area)


# --------------------------------------------------------------------------------------------
# The gradient machinery: vmapped starts, fori_loop over Adam steps, one jit
# --------------------------------------------------------------------------------------------


def _project(w: jax.Array) -> jax.Array:
    """Euclidean projection onto the simplex shrunk by the floor: w_i >= _FLOOR, sum 1."""
    n = w.shape[-1]
    room = 1.0 - n * _FLOOR
    out = _FLOOR + room * optax.projections.projection_simplex((w - _FLOOR) / room)
    return out.astype(w.dtype)


def _constraints(w: jax.Array, arrays: dict, variant: str) -> tuple[jax.Array, jax.Array]:
    """Normalised constraint values ``g(w)`` (>= 0 when satisfied) and their activity mask."""
    lin = arrays["A"] @ w - arrays["c"]
    thr = balance(w, arrays["w_star"], variant) * (arrays["T"] @ w) - arrays["theta"]
    return jnp.concatenate([lin, thr]), jnp.concatenate([arrays["lin_on"], arrays["thr_on"]])


def _violation(w: jax.Array, arrays: dict, variant: str, target) -> jax.Array:
    g, on = _constraints(w, arrays, variant)
    return 0.5 * jnp.sum(jnp.where(on, jax.nn.relu(target - g) ** 2, 0.0))


def _cast_like(tree, like):
    """``tree`` with every leaf cast to the dtype of the matching leaf of ``like``."""
    return jax.tree_util.tree_map(lambda x, y: jnp.asarray(x).astype(jnp.result_type(y)),
                                  tree, like)


def _learning_rate(value, dtype):
    """A learning rate (a number or an optax schedule) whose values are ``dtype`` scalars."""
    if callable(value):
        return lambda count: jnp.asarray(value(count)).astype(dtype)
    return jnp.asarray(value).astype(dtype)


def _optimise(opt, grad_fn, p0, steps, post=lambda p: p):
    """``steps`` optax steps from ``p0`` in one ``lax.fori_loop``:
    ``p <- post(apply_updates(p, update(grad_fn(p))))``.

    The loop carry keeps the dtypes of ``p0`` and of ``opt.init(p0)``: gradients, updates, the
    new parameters and the new optimiser state are cast back to them, so a float32 search
    traces with ``jax_enable_x64`` on (where a Python-float hyperparameter or a default-float
    intermediate would otherwise promote part of the state to float64 and change the carry)."""
    state0 = opt.init(p0)

    def body(_, carry):
        p, s = carry
        grad = _cast_like(grad_fn(p), p)
        updates, s_new = opt.update(grad, s, p)
        p_new = post(optax.apply_updates(p, _cast_like(updates, p)))
        return _cast_like(p_new, p), _cast_like(s_new, s)

    p, _ = lax.fori_loop(0, steps, body, (p0, state0))
    return p


def _adam_descent(loss, w0: jax.Array, steps: int, lr_init: float, lr_final: float):
    schedule = optax.exponential_decay(lr_init, transition_steps=steps,
                                       decay_rate=lr_final / lr_init)
    opt = optax.adam(_learning_rate(schedule, w0.dtype))
    return _optimise(opt, jax.grad(loss), _project(w0), steps, _project)


@jax.jit
def _dual_projection_jit(w0s, offsets, arrays, step, steps, target):
    r"""Euclidean projection of every start onto a linear set (vmapped over starts).

    $\min_{\mathbf w \in \Delta} \tfrac12\lVert\mathbf w - \mathbf w_0\rVert^2$ s.t.
    $A\mathbf w \ge \mathbf c + \delta$ (``offsets`` $\mathbf c$ per start, ``(N, M)``) by
    projected gradient ascent on the concave dual: $\mathbf w(\boldsymbol\lambda) =
    \Pi_\Delta(\mathbf w_0 + A^\top\boldsymbol\lambda)$, dual gradient $\mathbf c + \delta -
    A\mathbf w(\boldsymbol\lambda)$ (Danskin), optax SGD with Nesterov momentum and step
    $1/\lVert A\rVert_2^2$, then projection onto $\boldsymbol\lambda \ge 0$. The dual is
    smooth, so this converges to the exact projection.
    """
    on = arrays["lin_on"]
    A = jnp.where(on[:, None], arrays["A"], 0.0)
    opt = optax.sgd(_learning_rate(step, A.dtype), momentum=0.9, nesterov=True)

    def one(w0, c):
        w0 = w0.astype(A.dtype)

        def neg_dual_gradient(lam):
            w = _project(w0 + A.T @ lam)
            return jnp.where(on, A @ w - c - target, 0.0)

        lam = _optimise(opt, neg_dual_gradient, jnp.zeros(A.shape[0], A.dtype), steps,
                        optax.projections.projection_non_negative)
        w = _project(w0 + A.T @ lam)
        return w, 0.5 * jnp.sum(jnp.where(on, jax.nn.relu(c - A @ w) ** 2, 0.0))

    return jax.vmap(one)(w0s, offsets)


def _dual_projection(w0s, offsets, arrays, step, steps, target):
    """:func:`_dual_projection_jit` with the start count padded to a bucket (few compiles)."""
    w0s, offsets = np.asarray(w0s), np.asarray(offsets)
    count = w0s.shape[0]
    pad = _start_bucket(count) - count
    w0s = np.concatenate([w0s, np.repeat(w0s[:1], pad, axis=0)])
    offsets = np.concatenate([offsets, np.repeat(offsets[:1], pad, axis=0)])
    w, loss = _dual_projection_jit(jnp.asarray(w0s), jnp.asarray(offsets), arrays, step, steps,
                                   target)
    return np.asarray(w)[:count], np.asarray(loss)[:count]


def _penalty_search(w0s, arrays, variant, steps, target):
    """:func:`_penalty_search_jit` with the start count padded (to at least 512)."""
    w0s = np.asarray(w0s)
    count = w0s.shape[0]
    pad = max(512, _start_bucket(count)) - count
    w0s = np.concatenate([w0s, np.repeat(w0s[:1], pad, axis=0)])
    w, loss = _penalty_search_jit(jnp.asarray(w0s), arrays, variant, steps, target)
    return np.asarray(w)[:count], np.asarray(loss)[:count]


@functools.partial(jax.jit, static_argnames=("variant", "steps"))
def _penalty_search_jit(w0s, arrays, variant, steps, target):
    """Push every start into the (possibly non-convex) set by squared-hinge descent (Adam)."""

    def one(w0):
        w = _adam_descent(lambda w: _violation(w, arrays, variant, target), w0, steps, 0.05, 1e-6)
        return w, _violation(w, arrays, variant, 0.0)

    return jax.vmap(one)(w0s)


def _dual_step(problem: Problem, active: np.ndarray | None) -> float:
    rows = np.ones(len(problem.row_item), bool) if active is None else np.asarray(
        active, bool)[problem.row_item]
    A = problem.A[rows]
    norm2 = float(np.linalg.norm(A, 2) ** 2) if A.size else 1.0
    return 1.0 / max(norm2, 1e-12)


@functools.partial(jax.jit, static_argnames=("variant", "outer", "inner", "objective"))
def _augmented_lagrangian(w0s, arrays, variant, reference, target, objective, outer=25,
                          inner=120, rho=10.0):
    r"""Local solves of $\min f(\mathbf w)$ s.t. $g(\mathbf w) \ge \delta$ on the simplex by the
    augmented Lagrangian method (vmapped over starts): outer multiplier updates
    $\lambda \leftarrow \max(0, \lambda - \rho(g - \delta))$, inner projected Adam on
    $f + \tfrac1{2\rho}\sum[\max(0, \lambda - \rho(g - \delta))^2 - \lambda^2]$ with a learning
    rate shrinking by 0.7 per outer step. For the non-convex (threshold) point queries."""

    def objective_fn(w):
        if objective == "nearest":
            return 0.5 * jnp.sum((w - reference) ** 2)
        return -balance(w, arrays["w_star"], variant)

    def lagrangian(w, lam):
        g, on = _constraints(w, arrays, variant)
        psi = jnp.where(on, jax.nn.relu(lam - rho * (g - target)) ** 2 - lam**2, 0.0)
        return objective_fn(w) + jnp.sum(psi) / (2.0 * rho)

    def one(w0):
        w = _project(w0.astype(arrays["A"].dtype))
        lam = jnp.zeros_like(_constraints(w, arrays, variant)[0])

        def outer_body(k, carry):
            w, lam = carry
            opt = optax.adam(_learning_rate(0.02 * 0.7 ** k.astype(w.dtype), w.dtype))
            w = _optimise(opt, lambda w: jax.grad(lagrangian)(w, lam), w, inner, _project)
            g, on = _constraints(w, arrays, variant)
            lam = jnp.where(on, jax.nn.relu(lam - rho * (g - target)), 0.0).astype(lam.dtype)
            return w, lam

        w, _ = lax.fori_loop(0, outer, outer_body, (w, lam))
        return w

    return jax.vmap(one)(w0s)


def _starts(n: int, num: int, seed: int, dtype, lattice: int = 0) -> np.ndarray:
    """``num`` uniform Dirichlet starts (``seed``), plus for ``lattice`` > 0 a simplex lattice
    and finer rows along the edges; ``(N, n)`` in ``dtype``. Cached (read-only): the same
    arguments give the same starts, so repeated queries skip the host-side construction."""
    return _starts_cached(int(n), int(num), int(seed), jax.dtypes.canonicalize_dtype(dtype).name,
                          int(lattice))


@functools.lru_cache(maxsize=32)
def _starts_cached(n: int, num: int, seed: int, dtype: str, lattice: int) -> np.ndarray:
    from jaxreasons.weights._simplex import dirichlet_samples, simplex_grid

    # draw a bucketed number of samples and keep the first `num`: one compile for many sizes
    parts = [np.asarray(dirichlet_samples(seed, n, _bucket(max(num, 256)), dtype=dtype))[:num]]
    if lattice:
        parts.append(simplex_grid(n, lattice, dtype=dtype))
        # A finer row of starts along every edge of the simplex: regions that touch the
        # boundary get their boundary faces covered (starts inside stay where they are).
        t = np.linspace(0.0, 1.0, 8 * lattice + 1)
        for i in range(n):
            for j in range(i + 1, n):
                edge = np.zeros((t.size, n))
                edge[:, i], edge[:, j] = t, 1.0 - t
                parts.append(edge)
    out = np.concatenate([np.asarray(p) for p in parts], axis=0).astype(dtype)
    out.flags.writeable = False
    return out


# --------------------------------------------------------------------------------------------
# consistent_region
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Inconsistency:
    """Why no weight explains every observation.

    - ``least_violating``: the weight that explains the most observations (ties: the smallest
      total squared-hinge violation), ``(n,)``.
    - ``violated``: the observations (and priors) it does not explain.
    - ``conflicts``: a minimal conflicting set (an irreducible infeasible subset, found by a
      deletion filter): these observations cannot all be explained, but any of them can be
      dropped to resolve this particular conflict.
    """

    least_violating: np.ndarray
    violated: tuple[str, ...]
    conflicts: tuple[str, ...]
    explained_fraction: float

    def to_dict(self) -> dict:
        return {"least_violating": self.least_violating.tolist(), "violated": list(self.violated),
                "conflicts": list(self.conflicts),
                "explained_fraction": self.explained_fraction}


@dataclass(frozen=True)
class ConsistentRegion:
    r"""The set of weights consistent with the observations, as recovered and, where possible,
    exactly.

    - ``points``: ``(N, n)`` gradient-recovered weights, each verified consistent by exact
      forward evaluation.
    - ``area``: fraction of the simplex, from the verified raster ($n = 3$, ``area_method =
      "raster"``, $D^2$ equal-area cells) or uniform samples (``"monte-carlo"``, with standard
      error ``area_se``).
    - ``boundary``: $n = 3$: without a threshold the convex hull of ``points`` (``(V, 3)``
      polygon, the gradient-recovered region); with a threshold ``None`` (see ``outline``).
    - ``outline``: $n = 3$: segments ``(E, 2, 3)`` bounding the verified raster mask.
    - ``cells``, ``mask``: the raster cell centroids (or samples) and their exact classification.
    - ``linear``: no threshold, so the set is a convex polytope; then ``exact_vertices``,
      ``exact_area`` and ``iou`` (gradient hull vs exact polytope, $n = 3$) are filled in.
    - ``consistent``: whether any weight explains everything; if not, ``inconsistency``.
    """

    points: np.ndarray
    area: float
    area_se: float | None
    area_method: str
    boundary: np.ndarray | None
    outline: np.ndarray | None
    cells: np.ndarray
    mask: np.ndarray
    linear: bool
    exact_vertices: np.ndarray | None
    exact_area: float | None
    iou: float | None
    consistent: bool
    inconsistency: Inconsistency | None
    agent_names: tuple[str, ...]
    observations: tuple[str, ...]
    num_starts: int
    problem: Problem = field(repr=False)

    def to_dict(self, max_points: int = 200) -> dict:
        step = max(1, len(self.points) // max_points) if len(self.points) else 1
        return {
            "agent_names": list(self.agent_names),
            "observations": list(self.observations),
            "consistent": self.consistent,
            "area": self.area, "area_se": self.area_se, "area_method": self.area_method,
            "linear": self.linear,
            "exact_area": self.exact_area, "iou_gradient_vs_exact": self.iou,
            "exact_vertices": None if self.exact_vertices is None else
            self.exact_vertices.tolist(),
            "boundary": None if self.boundary is None else self.boundary.tolist(),
            "num_points": int(len(self.points)), "num_starts": self.num_starts,
            "points_sample": self.points[::step].tolist(),
            "inconsistency": None if self.inconsistency is None else
            self.inconsistency.to_dict(),
        }


def _classify_cells(problem: Problem, n: int, resolution: int, num_samples: int, seed: int,
                    dtype):
    if n == 3:
        cells, _, _ = geo.triangle_cells(resolution)
        cells = cells.astype(dtype)
        method = "raster"
    else:
        from jaxreasons.weights._simplex import dirichlet_samples

        cells = dirichlet_samples(seed + 1, n, num_samples, dtype=dtype)
        method = "monte-carlo"
    return cells, method


def _build(agent_scores, observed, names, agent_names, threshold, bounds, orderings,
           balance_variant, w_star, scene_names, phi):
    scenes, agents = parse_scenes(agent_scores, observed, names=names, agent_names=agent_names,
                                  scene_names=scene_names, phi=phi)
    prior = parse_prior(bounds, orderings, agents)
    thresholds = _thresholds(threshold, len(scenes))
    variant = _check_variant(balance_variant)
    if w_star is not None:
        w_star = np.asarray(w_star, np.float64)
        if w_star.shape != (len(agents),) or np.any(w_star <= 0):
            raise InputError("w_star", f"{len(agents)} positive reference weights",
                             repr(w_star.tolist()))
    return Problem(scenes, prior, thresholds, variant, w_star), agents


def _search(problem: Problem, starts, dtype, steps, active=None):
    """Move every start into the consistent set: the exact dual projection where the set is
    linear, squared-hinge Adam descent where a threshold makes it non-convex."""
    arrays = problem.arrays(dtype, active)
    if problem.linear:
        offsets = np.broadcast_to(np.asarray(arrays["c"]), (starts.shape[0],) + arrays["c"].shape)
        points, loss = _dual_projection(starts, offsets, arrays,
                                        jnp.asarray(_dual_step(problem, active), dtype),
                                        jnp.asarray(steps), jnp.asarray(_TARGET, dtype))
    else:
        points, loss = _penalty_search(starts, arrays, problem.variant, steps,
                                       jnp.asarray(_TARGET, dtype))
    ok = problem.consistent(points, active)
    return np.asarray(points), np.asarray(loss), ok


def _feasible(problem: Problem, active: np.ndarray, starts, dtype, steps) -> bool:
    _, _, ok = _search(problem, starts, dtype, steps, active)
    if ok.any():
        return True
    if problem.linear:
        vertices, area = problem.exact_polytope(active)
        if vertices is not None:
            return bool(area > 0)
    return False


def _diagnose(problem: Problem, points, loss, cells, starts, dtype, steps) -> Inconsistency:
    pool = np.concatenate([points, np.asarray(cells)], axis=0)
    pool_loss = np.concatenate([loss, np.full(len(cells), np.inf)])
    scene_ok, prior_ok = problem.explained(pool)
    ok = np.concatenate([scene_ok, prior_ok], axis=1)
    count = ok.sum(axis=1)
    order = np.lexsort((pool_loss, -count))
    best = order[0]
    violated = tuple(problem.items[i] for i in np.flatnonzero(~ok[best]))
    # Deletion filter: drop every item whose removal keeps the rest infeasible.
    active = np.ones(len(problem.items), bool)
    for i in range(len(problem.items)):
        active[i] = False
        if _feasible(problem, active, starts, dtype, steps):
            active[i] = True
    conflicts = tuple(problem.items[i] for i in np.flatnonzero(active))
    return Inconsistency(np.asarray(pool[best], np.float64), violated, conflicts,
                         float(count[best]) / len(problem.items))


def consistent_region(agent_scores: Any, observed: Any, *, names: Any = None,
                      agent_names: Sequence[str] | None = None, threshold: Any = None,
                      bounds: Any = None, orderings: Any = None,
                      balance_variant: str = "formula", w_star: Any = None,
                      num_starts: int = 1024, lattice: int = 30, steps: int = 400,
                      resolution: int = 200, num_samples: int = 20_000, seed: int = 0,
                      scene_names: Sequence[str] | None = None, phi: str = "mean",
                      dtype: Any = None) -> ConsistentRegion:
    r"""Every weight $\mathbf w$ on the simplex under which the observed candidate(s) win.

    **Arguments:**

    - ``agent_scores``: $S$ ``(K, n)`` (or a :class:`jaxreasons.Scenario`), or a list of them,
      one per scene.
    - ``observed``: the chosen candidate's index or name, or a list (one per scene).
    - ``names``: candidate names (default ``T1..TK``, or the scenario's); ``agent_names``
      (default the paper's three for $n = 3$).
    - ``threshold``: $\theta$: also require $B(\mathbf w)\,S_o\cdot\mathbf w \ge \theta$
      (a number, or one per scene). Makes the set non-convex.
    - ``bounds``: ``{agent: (lo, hi)}`` or ``n`` pairs; ``orderings``: pairs ``(i, j)`` meaning
      $w_i \ge w_j$ (e.g. ``[("cyclist", "driver")]``).
    - ``balance_variant``, ``w_star``: the balance $B$ used (see :func:`jaxreasons.balance`).
    - ``num_starts`` (uniform Dirichlet starts), ``lattice`` (plus a simplex lattice of this
      many divisions), ``steps`` (Adam steps per start), ``seed``: the gradient search.
    - ``resolution``: the raster for $n = 3$ ($D^2$ cells); ``num_samples``: the Monte Carlo
      samples for $n > 3$.

    **Returns:** a :class:`ConsistentRegion`.
    """
    problem, agents = _build(agent_scores, observed, names, agent_names, threshold, bounds,
                             orderings, balance_variant, w_star, scene_names, phi)
    n = problem.n
    dtype = _dtype(dtype)
    for value, name in ((num_starts, "num_starts"), (steps, "steps"), (resolution, "resolution"),
                        (num_samples, "num_samples")):
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise InputError(name, "an integer >= 1", repr(value))
    starts = _starts(n, int(num_starts), seed, dtype, lattice if n == 3 else 0)
    points, loss, ok = _search(problem, starts, dtype, int(steps))
    verified = points[ok]
    cells, method = _classify_cells(problem, n, int(resolution), int(num_samples), seed, dtype)
    mask = problem.consistent(cells)
    area = float(mask.mean())
    area_se = None if method == "raster" else float(math.sqrt(area * (1 - area) / mask.size))
    boundary = outline = None
    if n == 3:
        outline = geo.raster_outline(mask, int(resolution))
        if problem.linear and len(verified):
            boundary = geo.convex_hull3(verified)
    exact_vertices = exact_area = iou = None
    if problem.linear:
        exact_vertices, exact_area = problem.exact_polytope()
        if n == 3 and exact_vertices is not None:
            iou = geo.polygon_iou3(boundary if boundary is not None else np.zeros((0, 3)),
                                   exact_vertices)
    consistent = bool(len(verified) or mask.any())
    inconsistency = None
    if not consistent:
        inconsistency = _diagnose(problem, points, loss, cells, starts, dtype, int(steps))
    return ConsistentRegion(
        points=verified, area=area, area_se=area_se, area_method=method, boundary=boundary,
        outline=outline, cells=np.asarray(cells), mask=mask, linear=problem.linear,
        exact_vertices=exact_vertices, exact_area=exact_area, iou=iou, consistent=consistent,
        inconsistency=inconsistency, agent_names=agents, observations=problem.items,
        num_starts=int(starts.shape[0]), problem=problem)


# --------------------------------------------------------------------------------------------
# Point answers: minimal shift, most balanced
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointAnswer:
    r"""A consistent weight answering a point query.

    - ``weight``: ``(n,)``, verified consistent (``verified``) by exact forward evaluation.
    - ``distance``: $\lVert \mathbf w - \mathbf r \rVert_2$ to ``reference`` (Euclidean in
      $\mathbb R^n$, on the simplex).
    - ``balance``: $B(\mathbf w)$ under ``balance_variant``.
    - ``exact_weight``, ``exact_distance``: the exact counterpart where one exists (linear
      problems: the Euclidean projection onto the exact polytope's closure), else ``None``.
    - ``consistent``: ``False`` when nothing is consistent; then ``weight`` is the least-violating
      weight of the gradient search and ``verified`` is ``False``.
    """

    query: str
    weight: np.ndarray
    distance: float
    balance: float
    balance_variant: str
    reference: np.ndarray
    verified: bool
    consistent: bool
    exact_weight: np.ndarray | None
    exact_distance: float | None
    exact_balance: float | None
    agent_names: tuple[str, ...]

    def to_dict(self) -> dict:
        def opt(x):
            return None if x is None else np.asarray(x).tolist()

        return {"query": self.query, "weight": self.weight.tolist(), "distance": self.distance,
                "balance": self.balance, "balance_variant": self.balance_variant,
                "reference": self.reference.tolist(), "verified": self.verified,
                "consistent": self.consistent, "exact_weight": opt(self.exact_weight),
                "exact_distance": self.exact_distance, "exact_balance": self.exact_balance,
                "agent_names": list(self.agent_names)}


def _reference(reference: Any, n: int) -> np.ndarray:
    if reference is None:
        return np.full(n, 1.0 / n)
    ref = np.asarray(reference, np.float64).reshape(-1)
    if ref.shape != (n,) or not np.all(np.isfinite(ref)) or np.any(ref < 0) or abs(
            ref.sum() - 1.0) > 1e-6:
        raise InputError("reference", f"{n} non-negative weights summing to 1",
                         repr(np.asarray(reference).tolist()))
    return ref


def _balance_levels(problem: Problem, arrays: dict, w_star: np.ndarray, levels: np.ndarray,
                    dtype, steps: int) -> np.ndarray:
    r"""For each level $t$: the projection of $\mathbf w^*$ onto the linear set intersected with
    $\{w_i \ge t\,w^*_i\}$, all levels in one vmapped dual-ascent call."""
    n = problem.n
    centred = np.eye(n) - 1.0 / n
    norm = np.linalg.norm(centred, axis=1)
    extra_A = centred / norm[:, None]
    # w_i >= t w*_i  <=>  (e_i - 1/n) . w >= t w*_i - 1/n  on the simplex
    extra_c = (levels[:, None] * w_star[None, :] - 1.0 / n) / norm[None, :]
    ext = dict(arrays)
    ext["A"] = jnp.concatenate([arrays["A"], jnp.asarray(extra_A, dtype)])
    ext["lin_on"] = jnp.concatenate([arrays["lin_on"], jnp.ones(n, bool)])
    offsets = jnp.concatenate([jnp.broadcast_to(arrays["c"], (len(levels),) + arrays["c"].shape),
                               jnp.asarray(extra_c, dtype)], axis=1)
    rows = np.concatenate([problem.A, extra_A])
    step = 1.0 / max(float(np.linalg.norm(rows, 2) ** 2), 1e-12)
    starts = jnp.broadcast_to(jnp.asarray(w_star, dtype), (len(levels), n))
    found, _ = _dual_projection(starts, offsets, ext, jnp.asarray(step, dtype),
                                jnp.asarray(steps), jnp.asarray(_TARGET, dtype))
    return np.asarray(found)


def _point_query(objective: str, agent_scores, observed, reference, *, names, agent_names,
                 threshold, bounds, orderings, balance_variant, w_star, num_starts, steps, seed,
                 scene_names, phi, dtype) -> PointAnswer:
    problem, agents = _build(agent_scores, observed, names, agent_names, threshold, bounds,
                             orderings, balance_variant, w_star, scene_names, phi)
    n = problem.n
    dtype = _dtype(dtype)
    for value, name in ((num_starts, "num_starts"), (steps, "steps")):
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise InputError(name, "an integer >= 1", repr(value))
    ref = _reference(reference, n)
    star = np.full(n, 1.0 / n) if problem.w_star is None else problem.w_star
    arrays = problem.arrays(dtype)

    def score(points):
        points = np.asarray(points)
        if objective == "nearest":
            return np.linalg.norm(points - ref[None], axis=1)
        dummy = np.zeros((1, n))
        return -forward_padded(points, dummy, problem.w_star, problem.variant)[0]

    if problem.linear and objective == "nearest":
        # Convex: the projection of the reference is unique; the dual ascent finds it.
        found, _ = _dual_projection(jnp.asarray(ref[None], dtype), arrays["c"][None], arrays,
                                    jnp.asarray(_dual_step(problem, None), dtype),
                                    jnp.asarray(int(steps)), jnp.asarray(_TARGET, dtype))
        found = np.asarray(found)
    elif problem.linear:
        # max B = max over levels t of (1 - c dist(t)) t, with dist(t) the distance from w* to
        # the set intersected with {w >= t w*}: a 1-D search over vmapped projections.
        lo, hi, found = 0.0, 1.0, []
        for _ in range(3):
            levels = np.linspace(lo, hi, 65)[1:]
            pts = _balance_levels(problem, arrays, star, levels, dtype, int(steps))
            good = problem.consistent(pts)
            found.append(pts[good])
            if not good.any():
                break
            vals = np.where(good, -score(pts), -np.inf)
            # B(w_t) is flat for levels below the unconstrained optimum's min(w/w*): break
            # ties toward the larger level so the refinement zooms in on the peak.
            best = levels[len(levels) - 1 - int(np.argmax(vals[::-1]))]
            width = (hi - lo) / 64.0
            lo, hi = max(best - 2 * width, 0.0), min(best + 2 * width, 1.0)
        found = np.concatenate(found, axis=0) if found else np.zeros((0, n))
        if problem.consistent(jnp.asarray(star[None], dtype))[0]:
            found = np.concatenate([found, star[None]], axis=0)
    else:
        # Non-convex (threshold): seed from the best verified cells of a raster / samples, then
        # polish each by projected Adam on objective + stiff penalty.
        cells, _ = _classify_cells(problem, n, 120, 20_000, seed, dtype)
        cells = np.asarray(cells)
        good = problem.consistent(cells)
        # plus the verified ends of a feasibility search (finds regions smaller than a cell)
        probes = jnp.concatenate([jnp.asarray(np.stack([ref, star / star.sum()]), dtype),
                                  _starts(n, 256, seed, dtype)])
        probes, _ = _penalty_search(probes, arrays, problem.variant, 400,
                                    jnp.asarray(_TARGET, dtype))
        probes = np.asarray(probes)
        pool = np.concatenate([cells[good], probes[problem.consistent(probes)]])
        if objective == "nearest":
            pool = np.concatenate([ref[None], pool])
        else:
            pool = np.concatenate([star[None], pool])
        order = np.argsort(score(pool))
        seeds = pool[order[: int(num_starts)]]
        if len(seeds) < int(num_starts):
            extra = np.asarray(_starts(n, int(num_starts) - len(seeds), seed, dtype))
            seeds = np.concatenate([seeds, extra])
        polished = np.asarray(_augmented_lagrangian(
            jnp.asarray(seeds, dtype), arrays, problem.variant, jnp.asarray(ref, dtype),
            jnp.asarray(_TARGET, dtype), objective))
        found = np.concatenate([polished, pool[order[: int(num_starts)]]], axis=0)
    found = np.asarray(found, np.float64).reshape(-1, n)
    if objective == "nearest" and problem.consistent(jnp.asarray(ref[None], dtype))[0]:
        found = ref[None].copy()
    ok = problem.consistent(found) if len(found) else np.zeros(0, bool)
    if ok.any():
        key = np.where(ok, score(found), np.inf)
        best = int(np.argmin(key))
        consistent = True
    else:
        # Nothing consistent: report the least-violating weight of a penalty search.
        starts = _starts(n, int(num_starts), seed, dtype)
        found, viol = _penalty_search(starts, arrays, problem.variant, 400,
                                      jnp.asarray(_TARGET, dtype))
        found, best = np.asarray(found, np.float64), int(np.argmin(np.asarray(viol)))
        ok = np.zeros(len(found), bool)
        consistent = False
    weight = found[best]
    b_best = float(forward_padded(weight[None], np.zeros((1, n)), problem.w_star,
                                  problem.variant)[0][0])
    exact_weight = exact_distance = exact_balance = None
    if problem.linear:
        if objective == "nearest":
            exact_weight = geo.nearest_in_polytope(problem.G, problem.h, ref)
            if exact_weight is not None:
                exact_distance = float(np.linalg.norm(exact_weight - ref))
        elif n == 3:
            vertices, _ = problem.exact_polytope()
            if vertices is not None and len(vertices):
                exact_weight, exact_balance = _max_balance_on_polygon(vertices, problem)
    return PointAnswer(objective, weight, float(np.linalg.norm(weight - ref)), b_best,
                       problem.variant, ref, bool(ok[best]), consistent, exact_weight,
                       exact_distance, exact_balance, agents)


def _max_balance_on_polygon(vertices: np.ndarray, problem: Problem,
                            divisions: int = 400) -> tuple[np.ndarray, float]:
    """Reference maximum of B over the exact polygon: a fine barycentric lattice over the
    polygon (a triangle fan), refined once around the best point. Accurate to ~1e-5 in B."""
    pts = []
    centre = vertices.mean(axis=0)
    u = np.linspace(0.0, 1.0, divisions // 4 + 1)
    uu, vv = np.meshgrid(u, u)
    sel = uu + vv <= 1.0
    uu, vv = uu[sel], vv[sel]
    for i in range(len(vertices)):
        a, b = vertices[i], vertices[(i + 1) % len(vertices)]
        pts.append(centre + uu[:, None] * (a - centre) + vv[:, None] * (b - centre))
    pts = np.concatenate(pts)
    dummy = np.zeros((1, problem.n))
    values = forward_padded(pts, dummy, problem.w_star, problem.variant)[0]
    best = pts[int(np.argmax(values))]
    scale = 2.0 / divisions
    local = best[None] + scale * np.stack([uu - 0.5, vv - 0.5, -(uu - 0.5) - (vv - 0.5)], 1)
    inside = np.all(local @ problem.G.T - problem.h >= 0, axis=1) & np.all(local >= 0, axis=1)
    local = local[inside]
    if len(local):
        lv = forward_padded(local, dummy, problem.w_star, problem.variant)[0]
        if lv.max() > values.max():
            return local[int(np.argmax(lv))], float(lv.max())
    return best, float(values.max())


def minimal_shift(agent_scores: Any, observed: Any, reference: Any = None, *,
                  names: Any = None, agent_names: Sequence[str] | None = None,
                  threshold: Any = None, bounds: Any = None, orderings: Any = None,
                  balance_variant: str = "formula", w_star: Any = None, num_starts: int = 64,
                  steps: int = 1500, seed: int = 0, scene_names: Sequence[str] | None = None,
                  phi: str = "mean", dtype: Any = None) -> PointAnswer:
    r"""The consistent weight nearest ``reference`` (default equal weights $1/n$).

    $\min_{\mathbf w} \lVert \mathbf w - \mathbf r\rVert_2$ over the consistent set.
    Linear problems (no threshold): the projection of $\mathbf r$ by projected gradient ascent on
    the dual (optax SGD with Nesterov momentum, ``steps`` iterations), checked against the exact
    projection onto the polytope (face enumeration: ``exact_weight``, ``exact_distance``).
    With a threshold the set is not convex: seeds are the nearest verified raster cells and the
    verified ends of a vmapped feasibility search, each refined by an augmented Lagrangian with
    projected Adam; the nearest verified point wins (no exact counterpart). The returned point
    lies a margin $\delta = 10^{-5}$ inside the set, so ``distance`` exceeds the exact infimum
    by at most about $\delta$. Arguments as for :func:`consistent_region`; ``num_starts``
    bounds the seeds of the non-convex case.
    """
    return _point_query("nearest", agent_scores, observed, reference, names=names,
                        agent_names=agent_names, threshold=threshold, bounds=bounds,
                        orderings=orderings, balance_variant=balance_variant, w_star=w_star,
                        num_starts=num_starts, steps=steps, seed=seed,
                        scene_names=scene_names, phi=phi, dtype=dtype)


def most_balanced(agent_scores: Any, observed: Any, *, reference: Any = None, names: Any = None,
                  agent_names: Sequence[str] | None = None, threshold: Any = None,
                  bounds: Any = None, orderings: Any = None, balance_variant: str = "formula",
                  w_star: Any = None, num_starts: int = 64, steps: int = 1500, seed: int = 0,
                  scene_names: Sequence[str] | None = None, phi: str = "mean",
                  dtype: Any = None) -> PointAnswer:
    r"""The consistent weight with the largest balance $B(\mathbf w, \mathbf w^*)$.

    $B$ is the product of two non-negative concave functions of $\mathbf w$, so it is
    quasi-concave. Linear problems: for a level $t$ the best weight with
    $\min_i w_i/w^*_i \ge t$ is the projection of $\mathbf w^*$ onto the set intersected with
    $\{w_i \ge t\,w^*_i\}$; 64 levels are projected in one vmapped dual-ascent call and the
    best level is refined twice. For $n = 3$, ``exact_weight``/``exact_balance`` give a
    dense-lattice reference maximum over the exact polygon. With a threshold: augmented
    Lagrangian refinement of the best verified raster cells and feasibility-search points.
    ``reference`` only sets the point ``distance`` is measured to (default $1/n$). Run it once
    per ``balance_variant`` to compare both variants.
    """
    return _point_query("balanced", agent_scores, observed, reference, names=names,
                        agent_names=agent_names, threshold=threshold, bounds=bounds,
                        orderings=orderings, balance_variant=balance_variant, w_star=w_star,
                        num_starts=num_starts, steps=steps, seed=seed,
                        scene_names=scene_names, phi=phi, dtype=dtype)
