"""The grasp database (SQLAlchemy 2 models, alembic migrations).

``Store`` and ``open_store`` load :mod:`.db` (and SQLAlchemy) when first asked for:
:mod:`.lookup` and :mod:`.probe` are used without it by a query's quick path."""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .db import Store, open_store

__all__ = ["Store", "open_store"]


def __getattr__(name: str):
    if name in __all__:
        return getattr(import_module(".db", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
