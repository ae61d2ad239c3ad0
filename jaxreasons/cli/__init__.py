"""The command line: ``jaxreasons COMMAND``; one module per command."""

from jaxreasons.cli._main import main as main

__all__ = ["main"]
