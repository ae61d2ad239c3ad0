"""Optional extras of the adapters, imported only when a function needs them."""

from __future__ import annotations

import importlib
from types import ModuleType

from jaxreasons._errors import InputError

_EXTRAS = {"commonroad": ("commonroad", "commonroad-io"), "frenetix": ("frenetix", "frenetix")}


def require(extra: str) -> ModuleType:
    """Import the module of ``extra``; a missing one is an :class:`InputError` whose one line
    says what to install."""
    module, package = _EXTRAS[extra]
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name != module:
            raise
        raise InputError(
            package, f'the "{extra}" extra: pip install "jaxreasons[{extra}]"', "not installed"
        ) from None
