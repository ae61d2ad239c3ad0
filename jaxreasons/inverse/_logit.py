r"""The conditional logit in $\mathbf u = \beta\mathbf w$, fitted exactly on the host in float64.

Model: in scene $s$ candidate $a$ (agent-score row $\mathbf x_{s,a}$) is chosen with probability
$\exp(\mathbf u\cdot\mathbf x_{s,a}) / \sum_b \exp(\mathbf u\cdot\mathbf x_{s,b})$. The negative
log-likelihood is convex in $\mathbf u$; its gradient and Hessian are sums over scenes of
$\mathbf x_{s,o} - \mathrm E_p[\mathbf x]$ and $\mathrm{Cov}_p[\mathbf x]$, one pass over the
candidate rows each (:func:`derivatives`). The fit (:func:`newton`) is a damped Newton method
with the exact Hessian whose step solves the quadratic model under the constraints
$\mathbf u \ge 0$ and $\beta_{lo} \le \sum_i u_i \le \beta_{hi}$ (or $\sum_i u_i = \beta$ for a
given $\beta$) exactly, by a primal active-set method on the $n$ parameters
(:func:`_qp_step`); an Armijo backtracking line search keeps every iterate feasible and
decreasing. It stops when the Newton decrement $-\mathbf g\cdot\mathbf d$ is below
``tol`` nats.

The candidate rows of all scenes are stacked into one ``(N, n)`` array with the start of
each scene (:class:`Design`); per-scene sums are ``np.add.reduceat`` over those segments,
so scenes of any size need no padding and nothing is compiled. The per-block derivatives
add up: a fleet's fit sums them over blocks and steps here (:func:`newton` takes any
``derivatives`` callable).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from jaxreasons._errors import InputError


@dataclass(frozen=True, eq=False)
class Design:
    """Scenes stacked for the logit: ``rows`` ``(N, n)`` float64, ``starts`` ``(S,)`` the first
    row of each scene, ``counts`` ``(S,)`` its number of candidates, ``observed`` ``(S,)`` the
    observed candidate's index *within* its scene."""

    rows: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    observed: np.ndarray

    def __post_init__(self) -> None:
        # the rows agent-major, for contiguous passes over the candidates; ``rows`` becomes
        # a view of that one copy
        rows_t = np.ascontiguousarray(np.asarray(self.rows, np.float64).T)
        object.__setattr__(self, "rows_t", rows_t)
        object.__setattr__(self, "rows", rows_t.T)
        object.__setattr__(self, "equal", bool(np.all(self.counts == self.counts[0])))

    rows_t: np.ndarray = dataclasses.field(init=False, repr=False)
    equal: bool = dataclasses.field(init=False, repr=False)

    @property
    def num_scenes(self) -> int:
        return int(self.starts.shape[0])

    @property
    def chosen(self) -> np.ndarray:
        """Global row index of each observed candidate."""
        return self.starts + self.observed

    def subset(self, scenes: np.ndarray) -> Design:
        """The design of the scenes ``scenes`` (indices, in the given order)."""
        scenes = np.asarray(scenes, np.int64)
        counts = self.counts[scenes]
        index = np.concatenate(
            [np.arange(self.starts[s], self.starts[s] + self.counts[s]) for s in scenes]
        )
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        return Design(self.rows[index], starts, counts, self.observed[scenes])

    def columns(self, columns: Sequence[int] | np.ndarray) -> Design:
        """The design restricted to the agent columns ``columns`` (or mixed by a matrix)."""
        cols = np.asarray(columns)
        rows = self.rows @ cols if cols.ndim == 2 else self.rows[:, cols]
        return Design(np.ascontiguousarray(rows), self.starts, self.counts, self.observed)


def design(scores: Sequence[np.ndarray], observed: Sequence[int]) -> Design:
    """Stack ``(K_s, n)`` score matrices and observed indices into a :class:`Design`."""
    counts = np.asarray([s.shape[0] for s in scores], np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    # built agent-major at once (one copy): Design keeps rows_t and views rows from it
    rows_t = np.concatenate([np.asarray(s, np.float64).T for s in scores], axis=1)
    return Design(rows_t.T, starts, counts, np.asarray(observed, np.int64))


def padded(d: Design, values: np.ndarray, fill: float = -np.inf) -> np.ndarray:
    """``(N,)`` per-candidate values as an ``(S, K_max)`` array, ``fill`` past each scene."""
    if d.equal:
        return values.reshape(d.num_scenes, int(d.counts[0]))
    out = np.full((d.num_scenes, int(d.counts.max())), fill)
    mask = np.arange(out.shape[1]) < d.counts[:, None]
    out[mask] = values
    return out


def _per_scene(d: Design, values: np.ndarray, op=np.add) -> np.ndarray:
    """Reduce ``values`` (``(..., N)``) over each scene's candidates: ``(..., S)``."""
    k = int(d.counts[0])
    if d.equal:
        shaped = values.reshape(values.shape[:-1] + (d.num_scenes, k))
        return shaped.max(axis=-1) if op is np.maximum else shaped.sum(axis=-1)
    return op.reduceat(values, d.starts, axis=-1)


def _segments(d: Design, u: np.ndarray):
    z = d.rows @ u
    m = _per_scene(d, z, np.maximum)
    e = np.exp(z - np.repeat(m, d.counts))
    den = _per_scene(d, e)
    return z, m, e, den


def log_probabilities(d: Design, u: np.ndarray) -> np.ndarray:
    """``(N,)`` the log choice probability of every candidate row at ``u``."""
    z, m, _, den = _segments(d, u)
    return z - np.repeat(m + np.log(den), d.counts)


def log_likelihood(d: Design, u: np.ndarray) -> float:
    """$\\sum_s \\log P(o_s \\mid \\mathbf u)$ (nats)."""
    z, m, _, den = _segments(d, u)
    return float(np.sum(z[d.chosen]) - np.sum(m + np.log(den)))


def derivatives(d: Design, u: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """``(log-likelihood, gradient, information)`` at ``u``: the information is minus the
    Hessian of the log-likelihood, $\\sum_s \\mathrm{Cov}_{p_s}[\\mathbf x]$."""
    z, m, e, den = _segments(d, u)
    ll = float(np.sum(z[d.chosen]) - np.sum(m + np.log(den)))
    p = e / np.repeat(den, d.counts)
    px = d.rows_t * p
    mean = _per_scene(d, px)  # (n, S)
    grad = d.rows_t[:, d.chosen].sum(axis=1) - mean.sum(axis=1)
    info = px @ d.rows - mean @ mean.T
    return ll, grad, 0.5 * (info + info.T)


@dataclass(frozen=True)
class Constraints:
    r"""$\mathbf u \ge 0$ and ``lo`` $\le \sum_i u_i \le$ ``hi`` (``lo == hi``: an equality)."""

    n: int
    lo: float
    hi: float

    def matrix(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows ``A u >= b`` and which rows are equalities."""
        n = self.n
        if self.lo == self.hi:
            a = np.vstack([np.eye(n), np.ones((1, n))])
            b = np.concatenate([np.zeros(n), [self.lo]])
            eq = np.concatenate([np.zeros(n, bool), [True]])
        else:
            a = np.vstack([np.eye(n), np.ones((1, n)), -np.ones((1, n))])
            b = np.concatenate([np.zeros(n), [self.lo, -self.hi]])
            eq = np.zeros(n + 2, bool)
        return a, b, eq

    def start(self) -> np.ndarray:
        total = min(max(1.0, self.lo), self.hi)
        return np.full(self.n, total / self.n)


def _independent(rows: np.ndarray, candidates: list[int]) -> list[int]:
    kept: list[int] = []
    for j in candidates:
        trial = rows[kept + [j]]
        if np.linalg.matrix_rank(trial, tol=1e-10) == len(kept) + 1:
            kept.append(j)
    return kept


def _qp_step(
    h: np.ndarray, g: np.ndarray, a: np.ndarray, slack: np.ndarray, eq: np.ndarray
) -> tuple[np.ndarray, list[int]]:
    r"""Minimise $\mathbf g\cdot\mathbf d + \frac12\mathbf d^\top H\mathbf d$ subject to
    $A\mathbf d \ge -\text{slack}$ (equality rows ``eq``), from the feasible $\mathbf d = 0$:
    a primal active-set method (Nocedal and Wright, Algorithm 16.3). Returns the step and
    the working set at the solution."""
    n = h.shape[0]
    tol = 1e-12 * max(1.0, float(np.abs(slack).max(initial=0.0)))
    active0 = [j for j in range(a.shape[0]) if eq[j] or slack[j] <= tol]
    work = _independent(a, [j for j in active0 if eq[j]] + [j for j in active0 if not eq[j]])
    d = np.zeros(n)
    for _ in range(8 * (a.shape[0] + n) + 20):
        c = g + h @ d
        aw = a[work]
        m = len(work)
        kkt = np.zeros((n + m, n + m))
        kkt[:n, :n] = h
        kkt[:n, n:] = -aw.T
        kkt[n:, :n] = aw
        rhs = np.concatenate([-c, np.zeros(m)])
        try:
            sol = np.linalg.solve(kkt, rhs)
        except np.linalg.LinAlgError:
            sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
        p, lam = sol[:n], sol[n:]
        if np.abs(p).max(initial=0.0) <= 1e-13 * max(1.0, float(np.abs(d).max(initial=0.0))):
            free = [i for i, j in enumerate(work) if not eq[j]]
            if not free or min(lam[i] for i in free) >= -1e-12:
                return d, work
            drop = min(free, key=lambda i: lam[i])
            work = work[:drop] + work[drop + 1 :]
            continue
        step, block = 1.0, None
        ap = a @ p
        room = a @ d + slack
        for j in range(a.shape[0]):
            if j in work or ap[j] >= -1e-15:
                continue
            t = room[j] / -ap[j]
            if t < step:
                step, block = max(t, 0.0), j
        d = d + step * p
        if block is not None:
            work = work + [block]
    return d, work


@dataclass(frozen=True)
class NewtonResult:
    """The fitted ``u``, its log-likelihood, gradient and information there, the constraint
    rows active at the solution (indices into :meth:`Constraints.matrix`), iterations, and
    whether the decrement fell below the tolerance."""

    u: np.ndarray
    log_likelihood: float
    gradient: np.ndarray
    information: np.ndarray
    active: tuple[int, ...]
    iterations: int
    converged: bool


def newton(
    derivs: Callable[[np.ndarray], tuple[float, np.ndarray, np.ndarray]],
    value: Callable[[np.ndarray], float],
    constraints: Constraints,
    *,
    u0: np.ndarray | None = None,
    tol: float = 1e-11,
    max_iter: int = 200,
) -> NewtonResult:
    """Maximise the log-likelihood (``derivs(u) -> (ll, grad, info)``, ``value(u) -> ll``)
    under ``constraints`` by the projected damped Newton method of the module docstring."""
    a, b, eq = constraints.matrix()
    u = constraints.start() if u0 is None else _feasible(np.asarray(u0, float), constraints)
    ll, g, info = derivs(u)
    work: list[int] = []
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        scale = max(1.0, float(np.abs(np.diag(info)).max(initial=0.0)))
        h = info + 1e-12 * scale * np.eye(len(u))
        d, work = _qp_step(h, -g, a, a @ u - b, eq)
        decrement = float(g @ d)
        if decrement <= tol:
            converged = True
            break
        t = 1.0
        trial = _clean(u + d, u)
        new_ll, full_g, new_info = derivs(trial)  # the full step is taken almost always
        new_g: np.ndarray | None = full_g
        while not (new_ll >= ll + 1e-4 * t * decrement) and t >= 1e-12:
            t *= 0.5
            trial = _clean(u + t * d, u)
            new_ll = value(trial)
            new_g = None
        if t < 1e-12:
            converged = decrement <= 1e3 * tol
            break
        u = trial
        if new_g is None:
            ll, g, info = derivs(u)
        else:
            ll, g, info = new_ll, new_g, new_info
    active = tuple(int(j) for j in range(a.shape[0]) if eq[j] or abs(a[j] @ u - b[j]) <= 1e-12)
    return NewtonResult(u, float(ll), g, info, active, it, converged)


def _clean(trial: np.ndarray, u: np.ndarray) -> np.ndarray:
    """A step's end point with round-off below zero set to zero."""
    trial = np.where(np.abs(trial) < 1e-15 * max(1.0, float(np.abs(u).max())), 0.0, trial)
    return np.maximum(trial, 0.0)


def _feasible(u: np.ndarray, c: Constraints) -> np.ndarray:
    u = np.maximum(u, 0.0)
    total = u.sum()
    if total <= 0:
        return c.start()
    target = min(max(total, c.lo), c.hi)
    return u * (target / total)


def reduced_covariance(info: np.ndarray, null: np.ndarray | None) -> np.ndarray:
    r"""$Z(Z^\top I Z)^{-1}Z^\top$: the covariance on the free directions $Z$ (all of
    them when ``null`` is ``None``)."""
    if null is None:
        return np.linalg.pinv(info, hermitian=True)
    if null.shape[1] == 0:
        return np.zeros_like(info)
    inner = null.T @ info @ null
    return null @ np.linalg.pinv(inner, hermitian=True) @ null.T


def free_directions(active_rows: np.ndarray) -> np.ndarray | None:
    """An orthonormal basis of the null space of the active constraint rows."""
    if active_rows.shape[0] == 0:
        return None
    _, s, vt = np.linalg.svd(active_rows)
    rank = int(np.sum(s > 1e-10))
    return vt[rank:].T


def simplex_covariance(u: np.ndarray, cov_u: np.ndarray) -> np.ndarray:
    r"""Delta-method covariance of $\mathbf w = \mathbf u / \sum_i u_i$."""
    total = float(u.sum())
    w = u / total
    jac = (np.eye(len(u)) - np.outer(w, np.ones(len(u)))) / total
    cov = jac @ cov_u @ jac.T
    return 0.5 * (cov + cov.T)


def check_identified(d: Design, agents: Sequence[str]) -> None:
    """One line where an agent column carries no information (constant over the candidates
    of every scene), or the columns are linearly dependent within scenes."""
    if d.rows.shape[0] == d.num_scenes:
        raise InputError("scenes", "scenes with at least two candidates", "one candidate each")
    # the within-scene scatter of the columns, sum_s sum_a (x - mean_s)(x - mean_s)^T
    raw = d.rows_t @ d.rows
    sums = _per_scene(d, d.rows_t)  # (n, S)
    scatter = raw - (sums / d.counts) @ sums.T
    scatter = 0.5 * (scatter + scatter.T)
    scale = np.maximum(np.diag(raw), 1e-300)
    for i, name in enumerate(agents):
        if scatter[i, i] <= 1e-12 * scale[i]:
            raise InputError(
                f"agent_scores[:, {i}] ({name})",
                "scores that differ between the candidates of some scene (a column constant "
                "over every scene's candidates carries no information: its weight is not "
                "identified)",
                "a constant column",
            )
    norm = np.sqrt(np.diag(scatter))
    ev = np.linalg.eigvalsh(scatter / np.outer(norm, norm))
    if ev[0] <= 1e-10:
        raise InputError(
            "agent_scores",
            "agent columns that are not linearly dependent over the candidates (their weights "
            "are then not identified)",
            f"columns {', '.join(agents)} of rank {int(np.sum(ev > 1e-10))}",
        )


def z_value(level: float) -> float:
    """The two-sided normal quantile of ``level`` (scipy.special: scipy.stats costs seconds
    to import)."""
    from scipy.special import erfinv

    return float(math.sqrt(2.0) * erfinv(level))


def chi2_quantile(level: float, df: int) -> float:
    """The ``level`` quantile of the chi-square law with ``df`` degrees of freedom."""
    from scipy.special import gammaincinv

    return float(2.0 * gammaincinv(df / 2.0, level))


def chi2_sf(statistic: float, df: int) -> float:
    """$P(\\chi^2_{df} > $ ``statistic``$)$."""
    from scipy.special import gammaincc

    return float(gammaincc(df / 2.0, statistic / 2.0))


def check_level(level: float) -> float:
    try:
        value = float(level)
    except (TypeError, ValueError):
        raise InputError("level", "a probability in (0, 1), e.g. 0.95", repr(level)) from None
    if not (0.0 < value < 1.0) or math.isnan(value):
        raise InputError("level", "a probability in (0, 1), e.g. 0.95", repr(level))
    return value
