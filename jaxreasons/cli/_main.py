"""The ``jaxreasons`` command-line tool.

Each subcommand lives in its own module ``jaxreasons.cli._<name>`` exposing
``register(subparsers)``; the module adds its parser and sets ``func`` (``args -> int``).
Modules import JAX and matplotlib inside ``func``, so ``jaxreasons --help`` stays fast.

Bad input (``InputError``, a missing file, an unreadable path, a bad or missing option)
prints one line, ``jaxreasons <command>: error: <field>: expected ...``, on stderr and exits 2;
the usage stays under ``--help``. A number that starts with a minus sign is a value, not an
option (``--weights -0.2,0.6,0.6`` reaches the weights check). SIGTERM while an output file is
being written removes the temporary file and exits 143; Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import sys
import tomllib
from collections.abc import Sequence

from jaxreasons import _compile_cache
from jaxreasons._errors import InputError
from jaxreasons.io._atomic import Terminated

_SUBCOMMAND_MODULES = (
    "evaluate",
    "sweep",
    "reproduce",
    "inverse",
    "bench",
    "convert",
    "batch",
    "view",
)


class ArgumentError(Exception):
    """An argument error, reported in one line by :func:`main` (exit 2)."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog = prog


class Parser(argparse.ArgumentParser):
    """``ArgumentParser`` whose errors are one line and whose negative numbers are values."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # Any token starting "-<digit>" or "-.<digit>" is a value (argparse only knows plain
        # negative numbers, not "-0.2,0.6,0.6").
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str):
        raise ArgumentError(self.prog, " ".join(message.split()))


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="jaxreasons",
        description="Score candidate trajectories against human agents' reasons; "
        "map which weights make which trajectory win.",
    )
    from jaxreasons import __version__

    parser.add_argument("--version", action="version", version=f"jaxreasons {__version__}")
    parser.add_argument(
        "--no-cache",
        action="store_true",
        help="compile without the persistent compilation cache (also: JAXREASONS_CACHE=0; "
        "the cache folder is JAXREASONS_CACHE_DIR or ~/.cache/jaxreasons/jax, "
        "docs/performance.md)",
    )
    subparsers = parser.add_subparsers(
        dest="command", metavar="COMMAND", required=True, parser_class=Parser
    )
    for name in _SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(f"jaxreasons.cli._{name}")
        except ModuleNotFoundError as err:
            if err.name == f"jaxreasons.cli._{name}":
                continue
            raise
        module.register(subparsers)
    return parser


def _os_error(err: OSError) -> str:
    name = err.filename if err.filename is not None else "path"
    if isinstance(err, FileNotFoundError):
        return f"{name}: file not found"
    if isinstance(err, IsADirectoryError):
        return f"{name}: expected a file, got a folder"
    if isinstance(err, NotADirectoryError):
        return f"{name}: expected a path through folders, got a file on the way"
    if isinstance(err, PermissionError):
        return f"{name}: permission denied"
    return f"{name}: {err.strerror or type(err).__name__}"


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except ArgumentError as err:
        print(f"{err.prog}: error: {err} (see {err.prog} --help)", file=sys.stderr)
        return 2
    prefix = f"jaxreasons {args.command}: error"
    if args.no_cache:
        _compile_cache.disable()
    else:
        _compile_cache.enable()
    try:
        return int(args.func(args) or 0)
    except InputError as err:
        print(f"{prefix}: {err}", file=sys.stderr)
    except OSError as err:
        print(f"{prefix}: {_os_error(err)}", file=sys.stderr)
    except json.JSONDecodeError as err:
        print(
            f"{prefix}: malformed JSON at line {err.lineno} column {err.colno}: {err.msg}",
            file=sys.stderr,
        )
    except tomllib.TOMLDecodeError as err:
        print(f"{prefix}: malformed TOML: {err}", file=sys.stderr)
    except UnicodeDecodeError as err:
        print(
            f"{prefix}: expected UTF-8 text, got byte 0x{err.object[err.start]:02x} at "
            f"offset {err.start}",
            file=sys.stderr,
        )
    except MemoryError:
        print(f"{prefix}: out of memory (choose smaller sizes)", file=sys.stderr)
    except RecursionError:
        print(f"{prefix}: input nested too deeply", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{prefix}: terminated", file=sys.stderr)
        return 143
    except Exception as err:
        if type(err).__name__ in ("XlaRuntimeError", "JaxRuntimeError") and (
            "RESOURCE_EXHAUSTED" in str(err)
        ):
            print(f"{prefix}: out of memory on the device (choose smaller sizes)", file=sys.stderr)
            return 2
        raise
    return 2


if __name__ == "__main__":
    sys.exit(main())
