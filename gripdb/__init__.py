"""gripdb: area-contact grasps for parallel-jaw grippers, by polygon clipping.

The API a notebook or a robot program uses is here, at the package root::

    import gripdb

    store = gripdb.open_store("sqlite:///grasps.sqlite")
    report = gripdb.ingest(store, "samples/object_1.stl", "jaw-20x30")
    grasps = gripdb.query(store, part="object_1", gripper="jaw-20x30", min_overlap=90)
    grasps[0].pose, grasps[0].grasp_id, grasps.runs  # typed records (gripdb.Grasp)

The names are imported on first use, so ``from gripdb import hookimpl`` (what a plugin
needs) stays cheap, and ``import gripdb`` loads neither pluggy nor importlib.metadata
(``gripdb.__version__`` and ``gripdb.hookimpl`` load them when first asked for).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING


def _hookimpl():
    import pluggy

    return pluggy.HookimplMarker("gripdb")


def _version() -> str:
    # importlib.metadata costs more to import than a query takes: only when asked
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("gripdb")
    except PackageNotFoundError:  # running from a checkout that was not installed
        return "0.0.0+unknown"


#: names made on first use (pluggy and importlib.metadata load only then)
_MADE = {"hookimpl": _hookimpl, "__version__": _version}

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
    import pluggy

    hookimpl: pluggy.HookimplMarker
    __version__: str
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
    make = _MADE.get(name)
    if make is not None:
        value = make()
        globals()[name] = value
        return value
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'gripdb' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_API, *_MADE})


__all__ = [
    "hookimpl", "__version__", "open_store", "Store", "ingest", "ingest_many", "query", "iter_query", "GraspStream",
    "IngestReport", "resolve_gripper", "list_parts", "list_runs", "remove_part", "export_grasps",
    "MoveItOptions", "Grasp", "Answer", "RunInfo", "stats", "Gripper", "rectangle",
    "IngestPlan", "RunSettings", "AnalysisSettings", "GripdbError",
]
