"""Timing, machine ceilings and machine description for the benchmarks.

Every steady-state time is the minimum over ``repeat`` timed calls after a warm-up call, with
``jax.block_until_ready`` on the result (diffrax's convention: on a shared machine the minimum
is the figure least polluted by other work). Compile time is measured separately, as the
wall time of ``jax.jit(f).lower(*args).compile()``.
"""

from __future__ import annotations

import dataclasses
import gc
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any


@dataclasses.dataclass(frozen=True)
class Timing:
    """One timed function.

    - ``steady``: minimum wall time of one call after warm-up, s.
    - ``median``: median of the timed calls, s (shows how noisy the machine was).
    - ``compile``: compile time, s (``None`` for functions that are not compiled).
    - ``repeat``: number of timed calls.
    - ``extrapolated_from``: for baselines timed on a subset, the fraction of the full work
      that was timed (``steady`` is then already scaled up to the full size); ``None`` otherwise.
    """

    steady: float
    median: float
    compile: float | None
    repeat: int
    extrapolated_from: float | None = None


def _median(values: Sequence[float]) -> float:
    ordered = sorted(values)
    mid = len(ordered) // 2
    if len(ordered) % 2:
        return ordered[mid]
    return 0.5 * (ordered[mid - 1] + ordered[mid])


def repeat_timer(
    call: Callable[[], Any], *, repeat: int, warmup: int = 1, budget_s: float | None = None
) -> tuple[float, float, int]:
    """Time ``call()`` ``repeat`` times after ``warmup`` untimed calls.

    ``call`` must block until its work is done (wrap JAX calls in ``block_until_ready``).
    ``budget_s`` stops repeating early once the timed calls have used that much wall time
    (at least one timed call always runs). Returns ``(min, median, number of timed calls)``.
    """
    for _ in range(warmup):
        call()
    times: list[float] = []
    spent = 0.0
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(max(1, repeat)):
            start = time.perf_counter()
            call()
            elapsed = time.perf_counter() - start
            times.append(elapsed)
            spent += elapsed
            if budget_s is not None and spent > budget_s:
                break
    finally:
        if gc_was_enabled:
            gc.enable()
    return min(times), _median(times), len(times)


def time_jax(
    fn: Callable[..., Any],
    *args: Any,
    repeat: int = 10,
    budget_s: float | None = None,
    check: Callable[[Any], Any] | None = None,
) -> Timing:
    """Compile ``fn`` for ``args`` (timed), run it once, then time the compiled call.

    The compile time is the wall time of ``jax.jit(fn).lower(*args).compile()`` (tracing,
    lowering and XLA compilation). ``fn`` may already be jitted; ``jax.jit`` of a jitted
    function traces through it. ``check(output)``, if given, sees the warm-up call's output
    before anything is timed (the harness asserts agreement with the baselines there).
    """
    import jax

    start = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - start
    output = jax.block_until_ready(compiled(*args))
    if check is not None:
        check(output)
    del output

    def call() -> None:
        jax.block_until_ready(compiled(*args))

    steady, median, count = repeat_timer(call, repeat=repeat, warmup=0, budget_s=budget_s)
    return Timing(steady=steady, median=median, compile=compile_s, repeat=count)


def time_python(
    call: Callable[[], Any],
    *,
    repeat: int = 3,
    warmup: int = 1,
    budget_s: float | None = None,
    scale: float = 1.0,
) -> Timing:
    """Time a plain Python/NumPy ``call()``.

    ``scale`` > 1 means ``call`` does ``1/scale`` of the full work (a subset timed because
    the full work would take too long); the reported times are multiplied by ``scale``,
    i.e. linearly extrapolated, and ``extrapolated_from`` records ``1/scale``.
    """
    steady, median, count = repeat_timer(call, repeat=repeat, warmup=warmup, budget_s=budget_s)
    return Timing(
        steady=steady * scale,
        median=median * scale,
        compile=None,
        repeat=count,
        extrapolated_from=None if scale == 1.0 else 1.0 / scale,
    )


# ---------------------------------------------------------------------------------------------
# Machine ceilings
# ---------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Ceilings:
    """What the machine can do at best, measured in the same run.

    - ``copy_bandwidth``: bytes per second moved (read + write) by a large ``numpy.copyto``.
    - ``write_bandwidth``: bytes per second written by ``ndarray.fill`` on a large array.
    - ``exp_rate``: ``exp`` evaluations per second of a bare jitted elementwise kernel
      (float32, 2**24 values read and written, all cores XLA uses).
    - ``bytes``: size of the arrays used, bytes.
    """

    copy_bandwidth: float
    write_bandwidth: float
    exp_rate: float
    bytes: int

    def move_time(self, nbytes: float) -> float:
        """Time to read-and-write ``nbytes`` of data at the measured copy bandwidth, s."""
        return nbytes / self.copy_bandwidth

    def write_time(self, nbytes: float) -> float:
        """Time to merely write ``nbytes`` at the measured fill bandwidth, s."""
        return nbytes / self.write_bandwidth


def measure_ceilings(nbytes: int = 256 * 2**20, repeat: int = 5) -> Ceilings:
    """Measure memory bandwidth (NumPy copy and fill) and a bare jitted ``exp`` throughput."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    count = nbytes // 8
    src = np.ones(count, dtype=np.float64)
    dst = np.empty_like(src)
    copy_s, _, _ = repeat_timer(lambda: np.copyto(dst, src), repeat=repeat)
    fill_s, _, _ = repeat_timer(lambda: dst.fill(2.0), repeat=repeat)
    src = dst = None  # free both buffers before the exp timing

    n_exp = 2**24
    x = jnp.linspace(-3.0, 0.0, n_exp, dtype=jnp.float32)
    kernel = jax.jit(lambda v: jnp.exp(v)).lower(x).compile()
    exp_s, _, _ = repeat_timer(lambda: jax.block_until_ready(kernel(x)), repeat=repeat)
    return Ceilings(
        copy_bandwidth=2 * count * 8 / copy_s,
        write_bandwidth=count * 8 / fill_s,
        exp_rate=n_exp / exp_s,
        bytes=count * 8,
    )


# ---------------------------------------------------------------------------------------------
# Machine and versions
# ---------------------------------------------------------------------------------------------


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _ram_bytes() -> int | None:
    try:
        with open("/proc/meminfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _load_average() -> str:
    try:
        one, five, fifteen = os.getloadavg()
        return f"{one:.2f} / {five:.2f} / {fifteen:.2f}"
    except OSError:
        return "unknown"


def machine_info() -> dict[str, str]:
    """CPU model, cores, RAM, OS, load and the versions of python, jax, jaxlib, numpy."""
    import jax
    import jaxlib
    import numpy as np

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count() or 0
    ram = _ram_bytes()
    devices = ", ".join(sorted({f"{d.platform}:{d.device_kind}" for d in jax.devices()}))
    return {
        "CPU": _cpu_model(),
        "cores (usable / total)": f"{usable} / {os.cpu_count()}",
        "RAM": f"{ram / 2**30:.1f} GiB" if ram else "unknown",
        "OS": f"{platform.system()} {platform.release()}",
        "load average (1/5/15 min) at start": _load_average(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "numpy": np.__version__,
        "JAX devices": devices,
    }


# ---------------------------------------------------------------------------------------------
# Peak memory and cold start in a fresh process
# ---------------------------------------------------------------------------------------------


_PEAK_REPORTER = """
import resource as _r, sys as _s
_s.stdout.write('\\nPEAK_RSS_KIB=%d\\n' % _peak_kib())
"""

#: Child-side helper: the process's own resident-set high-water mark in KiB.
PEAK_FUNCTION = """
def _peak_kib():
    try:
        with open('/proc/self/status') as _f:
            for _line in _f:
                if _line.startswith('VmHWM:'):
                    return int(_line.split()[1])
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
"""


def peak_rss_of(
    code: str, *, cwd: str | None = None, timeout: float = 600.0, env: dict[str, str] | None = None
) -> tuple[float, float, str]:
    """Run ``python -c code`` in a fresh process; return (peak RSS in bytes, wall s, stdout).

    The peak is read by the child itself at its end and printed as the last line, so other
    children of this process cannot be mixed in. On Linux it is ``VmHWM`` from
    ``/proc/self/status``, the high-water mark of the child's own address space:
    ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` is not used there because Linux carries it
    over from the parent across fork and exec, so a child of a large harness process would
    report the harness's size. Elsewhere ``ru_maxrss`` is the fallback. ``code`` may call
    ``_peak_kib()`` itself to report intermediate high-water marks.
    """
    code = PEAK_FUNCTION + "\n" + code
    wrapped = code + "\n" + _PEAK_REPORTER
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", wrapped],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        check=False,
    )
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"subprocess failed ({done.returncode}):\n{done.stderr[-2000:]}")
    peak_kib = None
    for line in done.stdout.splitlines()[::-1]:
        if line.startswith("PEAK_RSS_KIB="):
            peak_kib = int(line.split("=", 1)[1])
            break
    if peak_kib is None:
        raise RuntimeError("subprocess did not report its peak RSS")
    return peak_kib * 1024.0, wall, done.stdout


def run_command(
    argv: Sequence[str],
    *,
    cwd: str | None = None,
    timeout: float = 600.0,
    env: dict[str, str] | None = None,
) -> tuple[float, float]:
    """Run a command in a fresh process; return (wall s, peak RSS of the children in bytes).

    Raises ``RuntimeError`` with the tail of stderr when the command fails.
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    done = subprocess.run(
        list(argv), cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env, check=False
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    # RUSAGE_CHILDREN's ru_maxrss is the largest child so far: exact when this child is the
    # largest, a lower bound otherwise (then reported as max(before, after)).
    return wall, max(before, after) * 1024.0


# ---------------------------------------------------------------------------------------------
# Formatting
# ---------------------------------------------------------------------------------------------


def fmt_time(seconds: float | None) -> str:
    """Human-readable duration with three significant figures."""
    if seconds is None:
        return "-"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if seconds >= scale * 0.9995 or unit == "µs":
            value = seconds / scale
            text = f"{value:.3g}"
            if "e" in text:
                text = f"{value:.0f}"
            return f"{text} {unit}"
    return f"{seconds:.3g} s"


def fmt_ratio(ratio: float | None) -> str:
    """A speed ratio such as ``1.2e+04x`` or ``3.4x``."""
    if ratio is None:
        return "-"
    if ratio >= 1e4:
        return f"{ratio:.2g}x".replace("e+0", "e").replace("e+", "e")
    if ratio >= 10:
        return f"{ratio:.0f}x"
    return f"{ratio:.2g}x"


def fmt_bytes(nbytes: float | None) -> str:
    if nbytes is None:
        return "-"
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{nbytes:.0f} B"


def fmt_count(value: float) -> str:
    """``1326`` -> ``1,326``; powers of ten above 1e4 -> ``1e6``."""
    value = int(value)
    exponent = len(str(value)) - 1
    if value >= 10**4 and value == 10**exponent:
        return f"1e{exponent}"
    return f"{value:,}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)
