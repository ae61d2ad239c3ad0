"""The benchmark workloads, one module each, run in the order of :data:`WORKLOADS`.

A workload module defines ``run(config: Config, ceilings: Ceilings) -> Section``. To add one,
write ``benchmarks/workloads/NAME.py`` and add ``"NAME"`` to :data:`WORKLOADS`; the name is
also what ``python -m benchmarks --only NAME`` takes. Shared records, agreement checks and
machine limits are in :mod:`benchmarks.workloads._common`, the scenarios in
:mod:`benchmarks.workloads._scenarios`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from .._harness import Ceilings
from ._common import Config, Row, Section, Target
from ._scenarios import paper_scenario, synthetic_scenario

#: Workload module names, in run order.
WORKLOADS: tuple[str, ...] = (
    "paper",
    "dense",
    "planner",
    "real_scenes",
    "agents",
    "inverse",
    "inverse_planner",
    "stream",
    "cold",
    "batch",
    "regions_planner",
    "online",
    "view",
    "likelihood",
    "collection",
)


def load(name: str) -> Callable[[Config, Ceilings], Section]:
    """The ``run`` function of the workload module ``name`` (one of :data:`WORKLOADS`)."""
    if name not in WORKLOADS:
        raise KeyError(f"unknown workload {name!r}; expected one of {', '.join(WORKLOADS)}")
    return importlib.import_module(f"{__name__}.{name}").run


__all__ = [
    "WORKLOADS",
    "Config",
    "Row",
    "Section",
    "Target",
    "load",
    "paper_scenario",
    "synthetic_scenario",
]
