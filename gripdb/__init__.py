"""gripdb: area-contact grasps for parallel-jaw grippers, by polygon clipping.

The API a notebook or a robot program uses is here, at the package root::

    import gripdb

    store = gripdb.open_store("sqlite:///grasps.sqlite")
    report = gripdb.ingest(store, "samples/object_1.stl", "jaw-20x30")
    grasps = gripdb.query(store, part="object_1", gripper="jaw-20x30", min_overlap=90)
    grasps[0].pose, grasps[0].grasp_id, grasps.runs  # typed records (gripdb.Grasp)

The names are imported on first use, so ``from gripdb import hookimpl`` (what a plugin
needs) stays cheap.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

import pluggy

hookimpl = pluggy.HookimplMarker("gripdb")

try:
    __version__ = version("gripdb")
except PackageNotFoundError:  # running from a checkout that was not installed
    __version__ = "0.0.0+unknown"

#: the package-root API: name -> the module that defines it
_API = {
    "open_store": "gripdb.store.db",
    "Store": "gripdb.store.db",
    "ingest": "gripdb.api",
    "ingest_many": "gripdb.api",
    "query": "gripdb.answers",
    "iter_query": "gripdb.answers",
    "GraspStream": "gripdb.answers",
    "IngestReport": "gripdb.api",
    "resolve_gripper": "gripdb.api",
    "list_parts": "gripdb.api",
    "stats": "gripdb.api",
    "list_runs": "gripdb.api",
    "remove_part": "gripdb.api",
    "export_grasps": "gripdb.api",
    "MoveItOptions": "gripdb.api",
    "Grasp": "gripdb.records",
    "Answer": "gripdb.records",
    "RunInfo": "gripdb.records",
    "Gripper": "gripdb.grippers",
    "rectangle": "gripdb.grippers",
    "IngestPlan": "gripdb.settings",
    "RunSettings": "gripdb.settings",
    "AnalysisSettings": "gripdb.settings",
    "GripdbError": "gripdb.errors",
}

if TYPE_CHECKING:  # for type checkers and editors; at run time __getattr__ imports lazily
    from .answers import GraspStream, iter_query, query
    from .api import (
        IngestReport,
        MoveItOptions,
        export_grasps,
        ingest,
        ingest_many,
        list_parts,
        list_runs,
        remove_part,
        resolve_gripper,
        stats,
    )
    from .errors import GripdbError
    from .grippers import Gripper, rectangle
    from .records import Answer, Grasp, RunInfo
    from .settings import AnalysisSettings, IngestPlan, RunSettings
    from .store.db import Store, open_store


def __getattr__(name: str):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'gripdb' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])


__all__ = [
    "hookimpl", "__version__", "open_store", "Store", "ingest", "ingest_many", "query", "iter_query", "GraspStream",
    "IngestReport", "resolve_gripper", "list_parts", "list_runs", "remove_part", "export_grasps",
    "MoveItOptions", "Grasp", "Answer", "RunInfo", "stats", "Gripper", "rectangle",
    "IngestPlan", "RunSettings", "AnalysisSettings", "GripdbError",
]
