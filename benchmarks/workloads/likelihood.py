"""The noisy-choice (logit) inverse: ``inverse.max_likelihood`` on planted data, beside a plain
NumPy Newton and statsmodels' ``ConditionalLogit`` on the same matrices, and the coverage of
its 95 % Wald region over repeated planted data sets."""

from __future__ import annotations

import importlib
import time

import numpy as np

from .._harness import Ceilings, Timing, fmt_time, repeat_timer, time_python
from ._common import Config, Row, Section, Target

#: The issue's target for S = 200, K = 750, n = 6 (s, steady).
TARGET_S = 0.2
#: S = 10^4 scenes x 750 x n = 8 in-process (s).
FLEET_TARGET_S = 30.0


def planted(seed: int, s: int, k: int, w: np.ndarray, beta: float):
    """``s`` scenes of ``k`` uniform candidates, choices drawn from the logit at ``beta w``."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (s, k, len(w)))
    z = beta * x @ w
    p = np.exp(z - z.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    obs = np.minimum((rng.uniform(size=(s, 1)) > p.cumsum(axis=1)).sum(axis=1), k - 1)
    return x, obs


def numpy_newton(x: np.ndarray, obs: np.ndarray, iters: int = 50) -> np.ndarray:
    """What a user would write: unconstrained Newton on u with dense (S, K, n) arrays."""
    s, _, n = x.shape
    u = np.zeros(n)
    chosen = x[np.arange(s), obs]
    for _ in range(iters):
        z = x @ u
        p = np.exp(z - z.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        mean = np.einsum("sk,skn->sn", p, x)
        g = (chosen - mean).sum(axis=0)
        h = np.einsum("sk,skn,skm->nm", p, x, x) - mean.T @ mean
        step = np.linalg.solve(h, g)
        u += step
        if np.abs(step).max() < 1e-12 * max(1.0, np.abs(u).max()):
            break
    return u


def _statsmodels(x: np.ndarray, obs: np.ndarray):
    try:
        from statsmodels.discrete.conditional_models import ConditionalLogit
    except ImportError:
        return None
    s, k, n = x.shape
    y = np.zeros((s, k))
    y[np.arange(s), obs] = 1.0
    model = ConditionalLogit(y.ravel(), x.reshape(-1, n), groups=np.repeat(np.arange(s), k))
    return model.fit(method="newton", maxiter=100, disp=0, tol=1e-12)


def _coverage(reps: int, s: int, k: int, w: np.ndarray, beta: float) -> tuple[int, float]:
    from jaxreasons.inverse import _likelihood, _logit

    names = tuple(f"a{i}" for i in range(len(w)))
    hits = 0
    t0 = time.perf_counter()
    for rep in range(reps):
        x, obs = planted(10_000 + rep, s, k, w, beta)
        d = _logit.design(list(x), obs)
        cf = _likelihood.convex_fit(
            lambda u, d=d: _logit.derivatives(d, u),
            lambda u, d=d: _logit.log_likelihood(d, u),
            len(w),
            1e-2,
            1e4,
        )
        region = _likelihood.wald_region(cf.weight, cf.covariance_w, 0.95, names)
        hits += bool(region.contains(w))
    return hits, time.perf_counter() - t0


def _cpu_time(call, repeat: int) -> float:
    best = float("inf")
    for _ in range(max(repeat, 1)):
        t0 = time.process_time()
        call()
        best = min(best, time.process_time() - t0)
    return best


def _fleet(s: int, k: int, n: int, repeat: int) -> list[Row]:
    """The map-reduce fit of ``batch inverse --likelihood`` in this process: ``s`` planted
    scenes in blocks of 256, each block generated on its own (the fleet is never one array)."""
    from jaxreasons.batch._cluster import InProcess
    from jaxreasons.batch._likelihood import fit_blocks
    from jaxreasons.inverse import _logit

    w = np.random.default_rng(99).dirichlet(np.full(n, 3.0))
    designs = []
    for b, start in enumerate(range(0, s, 256)):
        x, obs = planted(500 + b, min(256, s - start), k, w, 8.0)
        designs.append(_logit.design(list(x), obs))
    names = tuple(f"a{i}" for i in range(n))
    out = {}

    def call():
        out["fit"] = fit_blocks(designs, names, InProcess())[0]

    t0 = time.perf_counter()
    call()
    first = time.perf_counter() - t0
    steady, median, count = repeat_timer(call, repeat=repeat, warmup=0, budget_s=60.0)
    cpu = _cpu_time(call, 1)
    fit = out["fit"]
    err = float(np.abs(fit.weight - w).max())
    sd = float(np.sqrt(np.diag(fit.covariance_w)).max())
    rows = [
        Row(
            f"S = {s:,}, K = {k}, n = {n} (blocks of 256, map-reduce in-process)",
            s * k,
            Timing(steady, median, max(first - steady, 0.0), count),
            extra={
                "CPU time": fmt_time(cpu),
                "iterations": str(fit.result.iterations),
                "agreement": f"planted w within {err:.1e} (largest sd {sd:.1e})",
                "log-likelihood": f"{fit.result.log_likelihood:.1f}",
            },
        )
    ]
    try:
        import distributed  # noqa: F401
    except ImportError:
        return rows
    from jaxreasons.batch._cluster import runner

    pool = runner(workers=2)
    try:
        # the workers import the package first (not timed: a worker does it once)
        pool.client.run(importlib.import_module, "jaxreasons.batch._likelihood")
        t0 = time.perf_counter()
        there, sums = fit_blocks(designs, names, pool)
        spent = time.perf_counter() - t0
    finally:
        pool.close()
    diff = float(np.abs(there.u - fit.u).max() / np.abs(fit.u).max())
    if diff > 1e-9:
        raise AssertionError(f"likelihood fleet: the cluster's u differs by {diff:.1e}")
    rows.append(
        Row(
            f"S = {s:,}, K = {k}, n = {n} (the same on a 2-worker local Dask cluster)",
            s * k,
            Timing(spent, spent, None, 1),
            extra={
                "CPU time": "-",
                "iterations": f"{there.result.iterations} ({sums.calls} map rounds)",
                "agreement": f"u equal to the in-process fit to {diff:.0e} (relative)",
                "log-likelihood": f"{there.result.log_likelihood:.1f}",
            },
        )
    )
    return rows


def run(config: Config, ceilings: Ceilings) -> Section:
    from jaxreasons import inverse

    sizes = [(50, 50, 3), (200, 200, 4), (200, 750, 6)] if not config.quick else [(20, 30, 3)]
    section = Section(
        "likelihood",
        "likelihood",
        "Noisy-choice inverse: the logit fit",
        "`inverse.max_likelihood(scenes=..., include_balance=False)` on planted logit data "
        "(S scenes of K uniform candidates, planted Dirichlet weight, beta 8): the whole call "
        "(scene checks, the float64 projected Newton fit, covariance, region, predictions). "
        "*bare kernel*: the Newton fit alone on the stacked design. NumPy baseline: a plain "
        "unconstrained Newton on dense (S, K, n) arrays (what a user would write). In this "
        "section the *authors' loop* column holds statsmodels' `ConditionalLogit` (Newton, "
        "tol 1e-12, one call) where installed. "
        "*agreement*: the largest difference in w from statsmodels (else the NumPy Newton).",
    )
    repeat = min(config.repeat, 5)
    for i, (s, k, n) in enumerate(sizes):
        rng = np.random.default_rng(i)
        w = rng.dirichlet(np.full(n, 3.0))
        x, obs = planted(i, s, k, w, 8.0)
        scenes = [inverse.Scene(a, int(o)) for a, o in zip(x, obs)]

        def call(scenes=scenes):
            return inverse.max_likelihood(scenes=scenes, include_balance=False)

        t0 = time.perf_counter()
        fit = call()
        first = time.perf_counter() - t0
        steady, median, count = repeat_timer(call, repeat=repeat, warmup=0, budget_s=10.0)
        engine = Timing(steady, median, max(first - steady, 0.0), count)
        cpu = _cpu_time(call, repeat)
        from jaxreasons.inverse import _likelihood, _logit

        d = _logit.design(list(x), obs)
        bare = time_python(
            lambda d=d, n=n: _likelihood.convex_fit(
                lambda u: _logit.derivatives(d, u),
                lambda u: _logit.log_likelihood(d, u),
                n,
                1e-2,
                1e4,
            ),
            repeat=repeat,
            budget_s=10.0,
        )
        u_np = numpy_newton(x, obs)
        numpy_t = time_python(
            lambda x=x, obs=obs: numpy_newton(x, obs), repeat=repeat, budget_s=10.0
        )
        agree = float(np.abs(fit.weight - u_np / u_np.sum()).max())
        sm_t = None
        ref = "NumPy"
        if not config.quick or i == 0:
            t1 = time.perf_counter()
            sm = _statsmodels(x, obs)
            if sm is not None:
                sm_t = Timing(time.perf_counter() - t1, time.perf_counter() - t1, None, 1)
                params = np.asarray(sm.params)
                agree = float(np.abs(fit.weight - params / params.sum()).max())
                ref = "statsmodels"
        if agree > 1e-4:
            raise AssertionError(f"likelihood S={s} K={k} n={n}: w differs by {agree:.2e} ({ref})")
        section.rows.append(
            Row(
                f"S = {s}, K = {k}, n = {n}",
                s * k,
                engine,
                numpy_t,
                sm_t,
                None,
                bare,
                {
                    "CPU time": fmt_time(cpu),
                    "iterations": str(fit.iterations),
                    "agreement": f"{agree:.1e} ({ref})",
                    "log-likelihood": f"{fit.log_likelihood:.4f}",
                },
            )
        )
        if (s, k, n) == (200, 750, 6):
            section.targets.append(
                Target(
                    f"S = 200, K = 750, n = 6 planted: max_likelihood under {TARGET_S:g} s steady",
                    f"{fmt_time(steady)} steady ({fmt_time(bare.steady)} the fit alone, "
                    f"{fmt_time(cpu)} CPU time), {fmt_time(first)} first",
                    steady < TARGET_S,
                    "" if steady < TARGET_S else "the passes over the 150,000 candidate rows",
                )
            )
    if not config.quick:
        fleet_rows = _fleet(10_000, 750, 8, repeat=2)
        section.rows.extend(fleet_rows)
        fleet = fleet_rows[0].jax.steady
        section.targets.append(
            Target(
                f"S = 10^4 scenes x 750 x n = 8 in-process under {FLEET_TARGET_S:g} s",
                f"{fmt_time(fleet)} steady",
                fleet < FLEET_TARGET_S,
                "" if fleet < FLEET_TARGET_S else "the passes over 7.5 million candidate rows",
            )
        )
    section.extra_columns = ("CPU time", "iterations", "agreement", "log-likelihood")
    section.notes.append(
        "Fleet rows: the Newton map-reduce of `batch inverse --likelihood` on blocks already in "
        "memory (the first map, evaluating scene files to score matrices, is not timed here); "
        "the cluster row includes sending the blocks to the workers once (one call, the "
        "cluster's start and the workers' import of the package not included)."
    )
    section.notes.append(
        "*CPU time*: the least process CPU time (all threads) of one whole call over the "
        "repeats: on a shared machine the wall time includes waiting for a core, CPU time "
        "does not."
    )
    reps = 200 if not config.quick else 10
    cases = [(200, 20, np.array([0.5, 0.3, 0.2])), (300, 20, np.array([0.3, 0.25, 0.2, 0.15, 0.1]))]
    if config.quick:
        cases = cases[:1]
    lines = [
        "| data (S x K, planted w, beta 8) | repetitions | covered | rate | time |",
        "| --- | --- | --- | --- | --- |",
    ]
    for s, k, w in cases:
        hits, spent = _coverage(reps, s, k, w, 8.0)
        lines.append(
            f"| {s} x {k}, w = ({', '.join(f'{v:g}' for v in w)}) | {reps} | {hits} | "
            f"{hits / reps:.1%} | {fmt_time(spent)} |"
        )
        if not config.quick:
            ok = 0.93 <= hits / reps <= 0.97
            section.targets.append(
                Target(
                    f"95 % Wald region covers the planted weight in 93-97 % of {reps} "
                    f"repetitions (n = {len(w)})",
                    f"{hits} of {reps} ({hits / reps:.1%})",
                    ok,
                    "" if ok else "the Laplace approximation at this sample size",
                )
            )
    section.tables.append("\n".join(lines))
    section.notes.append(
        "Coverage: for each repetition a fresh planted data set, the fit and its 95 % region "
        "(chi-square with n - 1 degrees of freedom on the delta-method covariance of w); "
        "counted is whether the region contains the planted w. A binomial rate over 200 "
        "repetitions has a standard error of about 1.5 points at 95 %."
    )
    return section
