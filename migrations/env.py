"""Alembic environment for gripdb.

Installed as the package ``gripdb.migrations`` (see pyproject.toml), so ``gripdb`` can
migrate a database from a wheel as well as from a checkout.  gripdb calls it with an open
connection in ``config.attributes["connection"]``; the ``alembic`` command line works too
(``alembic -c migrations/alembic.ini ...``) with ``GRIPDB_DATABASE`` or ``-x url=...``.
"""

from alembic import context
from sqlalchemy import create_engine

from gripdb.store.models import Base

config = context.config
target_metadata = Base.metadata


def _url() -> str:
    import os

    return (
        context.get_x_argument(as_dictionary=True).get("url")
        or os.environ.get("GRIPDB_DATABASE")
        or config.get_main_option("sqlalchemy.url")
        or "sqlite:///gripdb.sqlite"
    )


def run_migrations_offline() -> None:
    context.configure(url=_url(), target_metadata=target_metadata, render_as_batch=True,
                      literal_binds=True)
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        context.configure(connection=connection, target_metadata=target_metadata,
                          render_as_batch=True)
        with context.begin_transaction():
            context.run_migrations()
        return
    engine = create_engine(_url())
    with engine.connect() as conn:
        context.configure(connection=conn, target_metadata=target_metadata, render_as_batch=True)
        with context.begin_transaction():
            context.run_migrations()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
