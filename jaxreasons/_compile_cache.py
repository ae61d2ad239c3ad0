"""JAX's persistent compilation cache for the CLI, the batch workers and the test suite.

A compiled program is kept on disk, keyed by JAX on the program, the JAX and XLA versions,
the flags and the device, so a later process that needs the same program loads it instead
of compiling it again (see docs/performance.md). The folder is, in order:

- ``JAXREASONS_CACHE_DIR`` when set;
- ``$XDG_CACHE_HOME/jaxreasons/jax`` (``~/.cache/jaxreasons/jax`` without ``XDG_CACHE_HOME``).

``JAXREASONS_CACHE=0`` (or ``false``, ``no``, ``off``) and the CLI's ``--no-cache`` turn it
off. ``JAXREASONS_CACHE_MAX_MB`` bounds the folder (default 1024 MB): past it, the entries
used longest ago are removed. Every compiled program is cached, however quick its compile.

Each entry is written to a temporary file and renamed into place, and carries the SHA-256
of its content: an entry that is truncated, altered, or half written by another process is
never handed to JAX; it counts as a miss, is removed and is written anew. The library itself
never turns the cache on: :func:`enable` is called by the CLI, by the Dask workers it starts,
and by the test suite.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import threading
from pathlib import Path
from typing import Any

#: The environment variables read here.
ENV_SWITCH = "JAXREASONS_CACHE"
ENV_DIR = "JAXREASONS_CACHE_DIR"
ENV_MAX_MB = "JAXREASONS_CACHE_MAX_MB"
DEFAULT_MAX_MB = 1024

_OFF = {"0", "false", "no", "off"}
_MAGIC = b"JXRC\x00\x01"
_DIGEST = 32
_SUFFIX = "-cache"
_lock = threading.Lock()
_state: dict[str, Any] = {"dir": None, "programs": None}


def wanted() -> bool:
    """Whether the environment leaves the cache on (``JAXREASONS_CACHE`` not ``0``)."""
    return os.environ.get(ENV_SWITCH, "1").strip().lower() not in _OFF


def default_dir() -> Path:
    """The cache folder the environment names (see the module's docstring)."""
    given = os.environ.get(ENV_DIR)
    if given:
        return Path(given).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "jaxreasons" / "jax"


def max_bytes() -> int:
    """The size bound of the folder in bytes (``JAXREASONS_CACHE_MAX_MB``, default 1024)."""
    text = os.environ.get(ENV_MAX_MB, "").strip()
    try:
        mb = float(text) if text else DEFAULT_MAX_MB
    except ValueError:
        mb = DEFAULT_MAX_MB
    return int(max(mb, 0.0) * 2**20)


def _entries(folder: Path) -> list[tuple[float, int, Path]]:
    out = []
    for path in folder.glob(f"*{_SUFFIX}"):
        with contextlib.suppress(OSError):
            stat = path.stat()
            out.append((stat.st_mtime, stat.st_size, path))
    return out


def prune(folder: str | os.PathLike, limit: int) -> int:
    """Remove the entries used longest ago until the folder's entries total at most
    ``limit`` bytes; returns the number removed."""
    entries = sorted(_entries(Path(folder)))
    total = sum(size for _, size, _ in entries)
    removed = 0
    for _, size, path in entries:
        if total <= limit:
            break
        with contextlib.suppress(OSError):
            path.unlink()
            removed += 1
        total -= size
    return removed


def _cache_class():
    from jax._src.compilation_cache_interface import CacheInterface

    class CheckedCache(CacheInterface):
        """A folder of entries, each ``magic + sha256(value) + value``, written atomically."""

        def __init__(self, path: Path, limit: int):
            self.path = self._path = path
            self.limit = limit
            path.mkdir(parents=True, exist_ok=True)

        def _file(self, key: str) -> Path:
            if not key or "/" in key or "\\" in key or key.startswith("."):
                raise ValueError(f"bad cache key {key!r}")
            return self.path / f"{key}{_SUFFIX}"

        def get(self, key: str) -> bytes | None:
            path = self._file(key)
            try:
                data = path.read_bytes()
            except OSError:
                return None
            head = len(_MAGIC) + _DIGEST
            value = data[head:]
            if (
                len(data) < head
                or data[: len(_MAGIC)] != _MAGIC
                or hashlib.sha256(value).digest() != data[len(_MAGIC) : head]
            ):
                with contextlib.suppress(OSError):
                    path.unlink()  # never used; the fresh compile writes it anew
                return None
            with contextlib.suppress(OSError):
                os.utime(path)  # the time of last use, for pruning
            return value

        def put(self, key: str, value: bytes) -> None:
            path = self._file(key)
            data = _MAGIC + hashlib.sha256(value).digest() + bytes(value)
            if self.limit and len(data) > self.limit:
                return
            try:
                fd, tmp = tempfile.mkstemp(dir=self.path, prefix=".tmp-", suffix=_SUFFIX + "~")
            except OSError:
                return
            try:
                with os.fdopen(fd, "wb") as handle:
                    handle.write(data)
                os.replace(tmp, path)
            except OSError:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
                return
            prune(self.path, self.limit)

    return CheckedCache


def enable(directory: str | os.PathLike | None = None) -> Path | None:
    """Turn the persistent compilation cache on in this process, in ``directory`` (default
    :func:`default_dir`), unless the environment turns it off; returns the folder, or
    ``None`` when off. Calling it again is a no-op (the first folder stays)."""
    if not wanted():
        return None
    with _lock:
        if _state["dir"] is not None:
            return _state["dir"]
        import jax
        from jax._src import compilation_cache as cc

        folder = Path(directory if directory is not None else default_dir()).expanduser()
        limit = max_bytes()
        if limit == 0:
            return None
        try:
            folder.mkdir(parents=True, exist_ok=True)
            prune(folder, limit)
        except OSError:
            return None  # an unwritable folder: compile as without a cache
        jax.config.update("jax_compilation_cache_dir", str(folder))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
        jax.config.update("jax_enable_compilation_cache", True)
        try:
            cache = _cache_class()(folder, limit)
            with cc._cache_initialized_mutex:
                cc._cache = cache
                cc._cache_initialized = True
        except (AttributeError, ImportError, TypeError):
            cache = None  # another JAX layout: its own file cache in the same folder, pruned here
        _state["dir"] = folder
        _state["programs"] = cache
        return folder


def enabled_dir() -> Path | None:
    """The folder :func:`enable` turned on in this process, or ``None``."""
    return _state["dir"]


def program_store():
    """The checked folder that keeps the traced programs of :mod:`jaxreasons._stored_programs`
    beside the compiled ones (``get(key)``, ``put(key, bytes)``), or ``None`` when the cache is
    off."""
    return _state["programs"]


def disable() -> None:
    """Turn the cache off in this process (what ``--no-cache`` does) and in the processes it
    starts (``JAXREASONS_CACHE=0`` in the environment)."""
    os.environ[ENV_SWITCH] = "0"
    with _lock:
        if _state["dir"] is None:
            return
        import jax
        from jax._src import compilation_cache as cc

        jax.config.update("jax_compilation_cache_dir", None)
        with contextlib.suppress(AttributeError):
            cc.reset_cache()
        _state["dir"] = None
        _state["programs"] = None


def worker_setup(directory: str | None) -> str | None:
    """Run on each Dask worker: the same folder as the client (``None``: the worker's own
    default, unless its environment turns the cache off)."""
    folder = enable(directory)
    return None if folder is None else str(folder)
