"""Writing output files atomically: a temporary file in the target folder, then a rename.

A reader never sees a half-written file, and a failure leaves the previous file (or none):

- The temporary file is ``.<name>.<pid>.<random><suffix>`` beside the target. It is registered
  for cleanup before it is created and leaves the registry only once removed or renamed, so at
  every moment it exists SIGTERM is handled like Ctrl-C (SIGINT): the temporary file is removed
  and the process exits with status 143 (:class:`Terminated`). A later write to the same target
  removes temporary files of this naming whose process is no longer alive (left by a
  ``kill -9`` or a power cut).
- The final file gets the permissions of an ordinary new file, ``0o666 & ~umask``
  (it is created ``0o600``).
- :func:`check_output_file` and :func:`check_output_dir` check a target before any computation,
  so a path through or onto an existing regular file fails in one line, naming the user's path,
  never the temporary file.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from jaxreasons._errors import InputError


class Terminated(SystemExit):
    """Raised by the SIGTERM handler while a temporary file exists (exit status 143)."""

    def __init__(self) -> None:
        super().__init__(128 + signal.SIGTERM)


_LIVE: set[Path] = set()


def _on_sigterm(signum: int, frame: Any) -> None:
    for tmp in list(_LIVE):
        with contextlib.suppress(OSError):
            tmp.unlink()
    raise Terminated()


@contextlib.contextmanager
def _sigterm_cleans_up() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGTERM)
    if previous not in (signal.SIG_DFL, None):
        yield  # the program handles SIGTERM itself (or we are nested)
        return
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _umask() -> int:
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(path: str | os.PathLike) -> list[Path]:
    """Remove temporary files of ``path`` left by processes that no longer run."""
    path = Path(path)
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(\d+)\.[A-Za-z0-9_]+{re.escape(path.suffix)}")
    removed: list[Path] = []
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if match and not _alive(int(match.group(1))) and entry.is_file():
            with contextlib.suppress(OSError):
                entry.unlink()
                removed.append(entry)
    return removed


def _blocking_ancestor(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` if it is not a folder."""
    for parent in path.parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def _not_empty(path: str | os.PathLike, field: str) -> None:
    if not str(os.fspath(path)).strip():
        raise InputError(field, "a path", "an empty string")


def check_output_file(path: str | os.PathLike, field: str = "--out") -> Path:
    """Refuse an output file path onto a folder or through a regular file, before any work."""
    _not_empty(path, field)
    path = Path(path)
    if path.is_dir():
        raise InputError(field, "a file path", f"{path} is an existing folder")
    blocker = _blocking_ancestor(path)
    if blocker is not None:
        raise InputError(field, "a path through folders only", f"{blocker} is a file")
    return path


def check_output_dir(
    path: str | os.PathLike, field: str = "--out", *, allow_nonempty: bool = True
) -> Path:
    """Refuse an output folder that is a regular file, lies below one, or (unless allowed) holds
    files already."""
    _not_empty(path, field)
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(field, "a folder", f"{path} is a file")
    blocker = _blocking_ancestor(path)
    if blocker is not None:
        raise InputError(field, "a path through folders only", f"{blocker} is a file")
    if not allow_nonempty and path.is_dir() and any(path.iterdir()):
        raise InputError(
            field, "an empty or new folder (or --force to write into it)", f"{path} is not empty"
        )
    return path


def check_not_input(outputs: list[Path], inputs: list[Path], field: str = "--out") -> None:
    """Refuse an output that would overwrite one of the run's input files."""
    for out in outputs:
        for source in inputs:
            with contextlib.suppress(OSError):
                if out.exists() and source.exists() and os.path.samefile(out, source):
                    raise InputError(
                        field,
                        "outputs that do not overwrite an input",
                        f"{out} is the input {source}",
                    )


def _create(tmp: Path) -> None:
    """Create ``tmp`` exclusively (mode 0o600), empty: the step after which the file exists."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    os.close(os.open(tmp, flags, 0o600))


def _registered_temporary(path: Path, suffix: str) -> Path:
    """A new empty temporary file beside ``path``, registered for the SIGTERM cleanup *before*
    it is created: a signal at any moment after the creation finds it in ``_LIVE``."""
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(6)}{suffix}"
        _LIVE.add(tmp)
        try:
            _create(tmp)
        except FileExistsError:
            _LIVE.discard(tmp)
            continue
        except OSError as err:
            _LIVE.discard(tmp)
            raise InputError(
                str(path), "a folder this process can write to", err.strerror or type(err).__name__
            ) from None
        return tmp
    raise InputError(str(path), "a folder with a free temporary name", "100 names taken")


@contextlib.contextmanager
def _temporary_beside(path: Path, suffix: str) -> Iterator[Path]:
    check_output_file(path, "output file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(
            str(path), "a folder that can be created", err.strerror or type(err).__name__
        ) from None
    remove_stale(path)
    with _sigterm_cleans_up():
        tmp_path = _registered_temporary(path, suffix)
        try:
            yield tmp_path
            os.chmod(tmp_path, 0o666 & ~_umask())
            os.replace(tmp_path, path)
        finally:
            # removed before it leaves the registry, so no signal finds it unregistered
            with contextlib.suppress(FileNotFoundError):
                tmp_path.unlink()
            _LIVE.discard(tmp_path)


def write_with(path: str | os.PathLike, writer: Callable[[Path], Any]) -> Path:
    """Call ``writer(tmp_path)`` to produce the file, then move it to ``path``.

    The temporary name keeps the final suffix, so libraries that pick a format from it
    (``savefig``, ``np.savez``) behave as for the real name.
    """
    path = Path(path)
    with _temporary_beside(path, suffix=path.suffix) as tmp:
        writer(tmp)
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_with(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return write_with(path, lambda tmp: tmp.write_bytes(data))


def write_json(path: str | os.PathLike, data: Any, *, indent: int | None = 2) -> Path:
    """Write ``data`` as standard JSON (NaN and infinities become ``null``), atomically."""
    from jaxreasons.io._json import dumps_json

    return write_text(path, dumps_json(data, indent=indent) + "\n")


def save_figure(fig: Any, path: str | os.PathLike, **kwargs: Any) -> Path:
    """``fig.savefig`` through a temporary file."""
    return write_with(path, lambda tmp: fig.savefig(tmp, **kwargs))


def save_npz(path: str | os.PathLike, **arrays: Any) -> Path:
    """``numpy.savez_compressed`` through a temporary file."""
    import numpy as np

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, **arrays)

    return write_with(path, _write)
