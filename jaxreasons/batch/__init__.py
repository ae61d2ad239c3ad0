"""Batch evaluation and the pooled inverse over collections of scenes (see docs/batch.md).

A collection (a folder of scene files, a JSON-lines file, or a packed Parquet collection of
:func:`pack_collection`) is streamed in blocks; scenes are
padded into a few shape buckets so that a collection compiles a handful of kernels; blocks run
in this process or on a Dask cluster (the ``jaxreasons[cluster]`` extra); results are Parquet.
"""

from jaxreasons.batch._collection import Collection as Collection
from jaxreasons.batch._collection import SceneRecord as SceneRecord
from jaxreasons.batch._columnar import pack_collection as pack_collection
from jaxreasons.batch._driver import BatchSummary as BatchSummary
from jaxreasons.batch._driver import evaluate_collection as evaluate_collection
from jaxreasons.batch._evaluate import SceneResult as SceneResult
from jaxreasons.batch._evaluate import Settings as Settings
from jaxreasons.batch._evaluate import evaluate_scenarios as evaluate_scenarios
from jaxreasons.batch._inverse import PooledInverse as PooledInverse
from jaxreasons.batch._inverse import inverse_collection as inverse_collection
from jaxreasons.batch._inverse import pool as pool
from jaxreasons.batch._likelihood import PooledLikelihood as PooledLikelihood
from jaxreasons.batch._likelihood import likelihood_collection as likelihood_collection

__all__ = [
    "BatchSummary",
    "Collection",
    "PooledInverse",
    "PooledLikelihood",
    "SceneRecord",
    "SceneResult",
    "Settings",
    "evaluate_collection",
    "evaluate_scenarios",
    "inverse_collection",
    "likelihood_collection",
    "pack_collection",
    "pool",
]
