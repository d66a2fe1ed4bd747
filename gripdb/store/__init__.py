"""The grasp database (SQLAlchemy 2 models, alembic migrations)."""

from .db import Store, open_store

__all__ = ["Store", "open_store"]
