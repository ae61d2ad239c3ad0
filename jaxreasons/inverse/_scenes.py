r"""Scenes, priors and the constraint problem shared by every inverse query.

A scene is an agent-score matrix $S$ (``(K, n)``: candidates $\times$ agents) and the candidate
$o$ observed to be chosen. The inverse takes scenes in one explicit form: a single scene as
``(agent_scores, observed)``, or any number of them as ``scenes=[Scene(...), ...]``.

Under the paper's model the choice at $\mathbf w$ is $\arg\max_a B(\mathbf w)\,S_a\cdot\mathbf w$,
decided by the package's one tie rule (:func:`jaxreasons.weights.winners_at`): a point where
the best and second-best scores are within the tie tolerance of the compute dtype, or where
$B(\mathbf w) = 0$ (the simplex boundary), has no winner. Scene $(S, o)$ is *explained* at
$\mathbf w$ when $o$ is that winner (and, with a threshold, $B\,S_o\cdot\mathbf w \ge \theta$).

Pruning: a scene's constraints $(S_o - S_b)\cdot\mathbf w \ge 0$ matter only for the rivals
that bound the observed candidate's own region, its facets (all of them on the upper hull of
the rows of $S$). One exact polytope per scene finds them, so several scenes of hundreds of
candidates reduce to a few rows each; a scene whose observed candidate has no
full-dimensional region (it is dominated, under the hull, or a duplicate) is inconsistent by
itself.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jax.numpy as jnp
import numpy as np

from jaxreasons import _checks
from jaxreasons._errors import InputError
from jaxreasons.engine._aggregate import BALANCE_VARIANTS, BalanceVariant
from jaxreasons.engine._types import Scenario
from jaxreasons.weights._hull import WIN_TOL, candidate_margin, undominated
from jaxreasons.weights._polytopes import simplex_polytope

PAPER_AGENT_NAMES = ("policymaker", "driver", "cyclist")


@dataclass(frozen=True)
class Scene:
    """One observation for the inverse queries.

    - ``scores``: the agent scores $S$, a ``(K, n)`` array (scores in [0, 1]) or a
      :class:`jaxreasons.Scenario` (its scores by :func:`jaxreasons.agent_scores`).
    - ``observed``: the chosen candidate, by index or name; ``None`` takes the scenario's
      own observed choice (a scenario file's ``observed`` field).
    - ``names``: candidate names (default the scenario's, or ``T1..TK``).
    - ``label``: how reports name this scene (default ``scene`` for one, ``scene i`` for
      several).
    """

    scores: Any
    observed: Any = None
    names: Sequence[str] | None = None
    label: str | None = None


@dataclass(frozen=True)
class SceneData:
    """A resolved scene: float64 scores, the observed index, names, and its pruning.

    ``rivals`` are the candidates whose rows ``S_o - S_b`` bound the observed candidate's
    region (its facets among the winnable candidates); ``winnable`` is ``False`` when the
    observed candidate can win on no set of positive measure. ``input_dtype``: the float dtype
    the scores came in (a float32 array, or a scenario's scores computed with x64 off, is
    float32; lists and other numbers are float64).
    """

    scores: np.ndarray
    observed: int
    candidate_names: tuple[str, ...]
    label: str
    rivals: np.ndarray
    winnable: bool
    input_dtype: np.dtype = np.dtype(np.float64)


def scene_list(agent_scores: Any, observed: Any, scenes: Any, names: Any) -> list[Scene]:
    """The scenes of a query: ``(agent_scores, observed)`` for one, or ``scenes``."""
    if scenes is None:
        if agent_scores is None:
            raise InputError(
                "agent_scores",
                "a (K, n) score matrix or a Scenario (or scenes=[inverse.Scene(...), ...])",
                "none",
            )
        if isinstance(observed, list | tuple):
            raise InputError(
                "observed",
                "one candidate (index or name); for several scenes "
                "pass scenes=[inverse.Scene(scores, observed), ...]",
                f"a list of {len(observed)}",
            )
        return [Scene(agent_scores, observed, names)]
    if agent_scores is not None or observed is not None or names is not None:
        raise InputError(
            "scenes", "either agent_scores and observed (one scene) or scenes, not both", "both"
        )
    if isinstance(scenes, Scene):
        return [scenes]
    if not isinstance(scenes, Sequence) or isinstance(scenes, str):
        raise InputError("scenes", "a list of inverse.Scene", type(scenes).__name__)
    scenes = list(scenes)
    if not scenes:
        raise InputError("scenes", "a non-empty list of scenes", "an empty list")
    for s, item in enumerate(scenes):
        if not isinstance(item, Scene):
            raise InputError(
                f"scenes[{s}]", "an inverse.Scene(scores, observed)", type(item).__name__
            )
    return scenes


def input_dtype(value: Any) -> np.dtype:
    """The float dtype scores came in: that of a float array (NumPy or JAX) of at least 32
    bits, float32 for narrower floats, else float64 (lists, integers, Python numbers)."""
    dtype = getattr(value, "dtype", None)
    try:
        dtype = np.dtype(dtype) if dtype is not None else None
    except TypeError:
        return np.dtype(np.float64)
    if dtype is None or not np.issubdtype(dtype, np.floating):
        return np.dtype(np.float64)
    return dtype if dtype.itemsize >= 4 else np.dtype(np.float32)


def _scene_scores(item: Any, field: str, phi: str):
    if isinstance(item, Scenario):
        from jaxreasons.engine._evaluate import agent_scores

        raw = agent_scores(item, phi=phi)
        scores = np.asarray(raw, dtype=np.float64)
        return scores, tuple(item.candidate_names), tuple(item.agent_names), input_dtype(raw)
    if isinstance(item, list | tuple) and item and isinstance(item[0], Scenario):
        raise InputError(
            field,
            "one (K, n) score matrix or Scenario; for several scenes pass "
            "scenes=[inverse.Scene(...), ...]",
            f"a list of {len(item)}",
        )
    arr = np.asarray(item) if isinstance(item, np.ndarray) else None
    if arr is not None and arr.ndim == 3:
        raise InputError(
            field,
            "one (K, n) score matrix; for several scenes pass scenes=[inverse.Scene(...), ...]",
            f"shape {arr.shape}",
        )
    return _checks.score_matrix(item, field), None, None, input_dtype(item)


def resolve_observed(observed: Any, names: tuple[str, ...], field: str) -> int:
    """A candidate index from an index or a name (numeric strings are indices)."""
    if isinstance(observed, bool | np.bool_):
        raise InputError(field, "a candidate index or name", repr(observed))
    if isinstance(observed, int | np.integer):
        index = int(observed)
        if not 0 <= index < len(names):
            raise InputError(field, f"a candidate index in 0..{len(names) - 1}", str(index))
        return index
    if isinstance(observed, str):
        if observed in names:
            return names.index(observed)
        if observed.strip().lstrip("-").isdigit():
            return resolve_observed(int(observed), names, field)
        raise InputError(field, f"one of the candidates {', '.join(names)}", repr(observed))
    if observed is None:
        raise InputError(field, "the observed candidate (index or name)", "none")
    raise InputError(field, "a candidate index or name", repr(observed))


def _rivals(scores: np.ndarray, o: int) -> tuple[np.ndarray, bool]:
    r"""The rivals whose rows bound candidate ``o``'s region, and whether ``o`` can win.

    For $n = 3$ one polygon per scene answers both: ``o``'s region
    $\{(S_o - S_b)\cdot\mathbf w \ge 0\}$ is full-dimensional exactly when ``o`` is winnable,
    and its edges name the only rivals that matter. For $n > 3$ (where a polytope's volume is
    costly and not needed here) the margin LP of the hull pass
    (:func:`jaxreasons.weights._hull.candidate_margin`) decides whether ``o`` is winnable, and
    the rivals are those ``o`` does not weakly dominate and no other rival dominates (such a row
    is implied). An identical row ties ``o`` wherever it would win, so ``o`` is then not
    winnable."""
    k, n = scores.shape
    others = np.flatnonzero(np.arange(k) != o)
    if np.any(np.all(scores[others] == scores[o], axis=1)):
        return np.zeros(0, np.int64), False
    others = others[~np.all(scores[o] >= scores[others], axis=1)]
    if len(others) == 0:
        return others.astype(np.int64), True
    if n > 3:
        # a rival dominated by another rival is implied by that one's row
        others = others[undominated(scores[others])]
        return others.astype(np.int64), bool(candidate_margin(scores, o) > WIN_TOL)
    poly = simplex_polytope(scores[o][None] - scores[others], np.zeros(len(others)))
    if poly.empty or poly.dimension < n - 1:
        return np.zeros(0, np.int64), False
    return others[facet_labels(poly)].astype(np.int64), True


def facet_labels(poly) -> np.ndarray:
    """The given constraints that carry a facet of a full-dimensional polytope."""
    return np.unique(np.asarray([lab for lab, _ in poly.facets(labels_only=True)], np.int64))


@functools.lru_cache(maxsize=64)
def default_names(k: int) -> tuple[str, ...]:
    """``T1..TK``, the candidate names of a bare score matrix."""
    return tuple(f"T{a + 1}" for a in range(k))


def _listed(value: Any) -> Any:
    """A NumPy array of names as a list; anything else as it is, for :func:`_checks.names`."""
    return value.tolist() if isinstance(value, np.ndarray) else value


def resolve_scenes(
    items: list[Scene], agent_names: Sequence[str] | None, phi: str, prune: bool = True
) -> tuple[list[SceneData], tuple[str, ...]]:
    """Check every scene, prune its rivals (``prune=False``: none found, every candidate
    kept; the likelihood needs them all), and settle the agent names."""
    out: list[SceneData] = []
    agents: tuple[str, ...] | None = (
        None if agent_names is None else _checks.names(_listed(agent_names), "agent_names")
    )
    n = None
    multi = len(items) > 1
    for s, item in enumerate(items):
        field = f"scenes[{s}]" if multi else "agent_scores"
        scores, scen_names, scen_agents, came_in = _scene_scores(item.scores, field, phi)
        if n is None:
            n = scores.shape[1]
        elif scores.shape[1] != n:
            raise InputError(field, f"{n} agent columns like the first scene", f"{scores.shape[1]}")
        if agents is None and scen_agents is not None:
            agents = scen_agents
        names_field = f"{field}.names" if multi else "names"
        if item.names is not None:
            cand = _checks.names(_listed(item.names), names_field, scores.shape[0])
        else:
            cand = scen_names or default_names(scores.shape[0])
        obs = item.observed
        if obs is None and isinstance(item.scores, Scenario):
            obs = getattr(item.scores, "observed", None)
        index = resolve_observed(obs, cand, f"scenes[{s}].observed" if multi else "observed")
        label = item.label if item.label is not None else (f"scene {s}" if multi else "scene")
        if prune:
            rivals, can_win = _rivals(scores, index)
        else:
            rivals, can_win = np.zeros(0, np.int64), True
        out.append(
            SceneData(scores, index, cand, f"{label}: {cand[index]}", rivals, can_win, came_in)
        )
    if n is None:
        raise InputError("scenes", "a non-empty list of scenes", "an empty list")
    if agents is None:
        agents = PAPER_AGENT_NAMES if n == 3 else tuple(f"agent{i + 1}" for i in range(n))
    agents = _checks.names(list(agents), "agent_names")
    if len(agents) != n:
        raise InputError("agent_names", f"{n} agent names", repr(agents))
    return out, agents


@dataclass(frozen=True)
class Prior:
    """Linear prior constraints ``rows @ w >= offsets``, one label per row."""

    rows: np.ndarray
    offsets: np.ndarray
    labels: tuple[str, ...]


def _agent_index(agent: Any, agents: tuple[str, ...], field: str) -> int:
    if isinstance(agent, int | np.integer) and not isinstance(agent, bool):
        if 0 <= int(agent) < len(agents):
            return int(agent)
    elif isinstance(agent, str) and agent in agents:
        return agents.index(agent)
    raise InputError(field, f"an agent name ({', '.join(agents)}) or index", repr(agent))


def _bound_pairs(bounds: Any, agents: tuple[str, ...]) -> list[tuple[int, Any]]:
    if isinstance(bounds, Mapping):
        return [(_agent_index(k, agents, "bounds"), v) for k, v in bounds.items()]
    try:
        seq = list(bounds)
    except TypeError:
        raise InputError(
            "bounds", "a mapping agent -> (lo, hi) or n (lo, hi) pairs", repr(bounds)
        ) from None
    if len(seq) != len(agents):
        raise InputError("bounds", f"{len(agents)} (lo, hi) pairs", f"{len(seq)}")
    return list(enumerate(seq))


def parse_prior(bounds: Any, orderings: Any, agents: tuple[str, ...]) -> Prior:
    r"""Bounds $l_i \le w_i \le u_i$ (in [0, 1], $l_i \le u_i$) and orderings $w_i \ge w_j$
    as rows ``G w >= h``."""
    n = len(agents)
    rows, offsets, labels = [], [], []
    for i, pair in _bound_pairs(bounds, agents) if bounds is not None else ():
        field = f"bounds.{agents[i]}"
        try:
            lo, hi = pair
        except (TypeError, ValueError):
            raise InputError(field, "a pair (lo, hi)", repr(pair)) from None
        lo = None if lo is None else _checks.number(lo, field, minimum=0.0, maximum=1.0)
        hi = None if hi is None else _checks.number(hi, field, minimum=0.0, maximum=1.0)
        _checks.interval(lo, hi, field)
        for value, sign, text in ((lo, 1.0, ">="), (hi, -1.0, "<=")):
            if value is None:
                continue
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
    return Prior(
        np.asarray(rows, dtype=np.float64).reshape(-1, n),
        np.asarray(offsets, dtype=np.float64),
        tuple(labels),
    )


def parse_thresholds(threshold: Any, count: int) -> np.ndarray | None:
    r"""$\theta$ per scene: a number or one per scene, each in [0, 1] (scores lie there)."""
    if threshold is None:
        return None
    values = [threshold] * count if _checks.is_number(threshold) else threshold
    if not isinstance(values, Sequence | np.ndarray) or len(values) != count:
        raise InputError(
            "threshold",
            f"a number in [0, 1] or {count} of them (one per scene)",
            _checks.plain(threshold),
        )
    return np.asarray([_checks.number(v, "threshold", minimum=0.0, maximum=1.0) for v in values])


def check_variant(variant: Any) -> BalanceVariant:
    _checks.string(variant, "balance_variant", choices=BALANCE_VARIANTS)
    return variant


def compute_dtype(dtype: Any):
    return jnp.dtype(dtype) if dtype is not None else jnp.result_type(float)


def decision_dtype(dtype: Any) -> np.dtype:
    """The dtype whose tie band decides a winner in the hard inverse: ``dtype``, default
    float64 (the work is on small ``(K, n)`` matrices, on the host where x64 is off)."""
    if dtype is None:
        return np.dtype(np.float64)
    try:
        out = np.dtype(jnp.dtype(dtype))
    except TypeError:
        raise InputError("dtype", "float32 or float64", _checks.plain(dtype)) from None
    if out not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise InputError("dtype", "float32 or float64", str(out))
    return out


def reference_weight(reference: Any, n: int) -> np.ndarray:
    """The reference point of a point query: default $1/n$; else ``n`` weights on the
    simplex."""
    if reference is None:
        return np.full(n, 1.0 / n)
    ref = _checks.array(reference, "reference", ndim=1)
    if ref.shape != (n,) or np.any(ref < 0) or abs(ref.sum() - 1.0) > _checks.SIMPLEX_TOLERANCE:
        raise InputError(
            "reference", f"{n} non-negative weights summing to 1", _checks.plain(ref.tolist())
        )
    return ref
