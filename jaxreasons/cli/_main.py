"""The ``jaxreasons`` command-line tool.

Each subcommand lives in its own module ``jaxreasons._cli_<name>`` exposing
``register(subparsers)``; the module adds its parser and sets ``func`` (``args -> int``).
Modules import JAX and matplotlib inside ``func``, so ``jaxreasons --help`` stays fast.

Bad input (``InputError``, a missing file, malformed JSON or TOML) prints one line,
``jaxreasons <command>: error: <field>: expected ...``, on stderr and exits 2.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import tomllib
from collections.abc import Sequence

from jaxreasons._errors import InputError

_SUBCOMMAND_MODULES = (
    "evaluate",
    "sweep",
    "reproduce",
    "inverse",
    "bench",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxreasons",
        description="Score candidate trajectories against human agents' reasons; "
        "map which weights make which trajectory win.",
    )
    from jaxreasons import __version__

    parser.add_argument("--version", action="version", version=f"jaxreasons {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in _SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(f"jaxreasons.cli._{name}")
        except ModuleNotFoundError as err:
            if err.name == f"jaxreasons.cli._{name}":
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    prefix = f"jaxreasons {args.command}: error"
    try:
        return int(args.func(args) or 0)
    except InputError as err:
        print(f"{prefix}: {err}", file=sys.stderr)
    except FileNotFoundError as err:
        print(f"{prefix}: {err.filename}: file not found", file=sys.stderr)
    except IsADirectoryError as err:
        print(f"{prefix}: {err.filename}: expected a file, got a directory", file=sys.stderr)
    except json.JSONDecodeError as err:
        print(f"{prefix}: malformed JSON at line {err.lineno} column {err.colno}: {err.msg}",
              file=sys.stderr)
    except tomllib.TOMLDecodeError as err:
        print(f"{prefix}: malformed TOML: {err}", file=sys.stderr)
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
