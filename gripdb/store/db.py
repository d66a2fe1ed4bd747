"""Opening a database: engine, pragmas, migrations, and the Store handle (the checks of a
SQLite file before it is opened live in :mod:`.probe`)."""

from __future__ import annotations

import os
from contextlib import contextmanager
from dataclasses import dataclass

import sqlalchemy as sa
from sqlalchemy import event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.orm import Session, sessionmaker

from ..errors import StoreError
from .probe import (
    SCHEMA_REVISION,
    SCHEME,
    _check_sqlite_file,
    _foreign,
    _probe_sqlite,
    _schema_state,
    _sqlite_connect,
    alembic_config,
    busy_timeout_ms,
    operational_error,
)

DEFAULT_URL = "sqlite:///gripdb.sqlite"


def resolve_url(url: str | None) -> str | URL:
    """``--db`` value, else ``GRIPDB_DATABASE``, else ``./gripdb.sqlite``.  A value with a
    scheme (``sqlite:///…``, ``postgresql://…``) is a URL; any other value is the literal
    path of a SQLite file (``weird?x=1.sqlite`` is a file of that name)."""
    url = url or os.environ.get("GRIPDB_DATABASE") or DEFAULT_URL
    if isinstance(url, str) and not SCHEME.match(url):
        return URL.create("sqlite", database=url)
    return url


def head_revision() -> str:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(alembic_config()).get_current_head()


def _sqlite_engine(path: str, immediate: bool, readonly: bool = False) -> sa.Engine:
    timeout = busy_timeout_ms()
    engine = sa.create_engine("sqlite://", poolclass=sa.pool.QueuePool,
                              creator=lambda: _sqlite_connect(path, readonly, timeout / 1000))

    @event.listens_for(engine, "connect")
    def _connect(dbapi_conn, _record):
        # let SQLAlchemy's "begin" event issue BEGIN itself (pysqlite's own handling is off)
        dbapi_conn.isolation_level = None
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute(f"PRAGMA busy_timeout={timeout}")
        if readonly:
            cur.execute("PRAGMA query_only=ON")
        elif cur.execute("PRAGMA journal_mode").fetchone()[0] != "wal":
            cur.execute("PRAGMA journal_mode=WAL")
        cur.close()

    @event.listens_for(engine, "begin")
    def _begin(conn):
        conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

    return engine


def _empty_engine() -> sa.Engine:
    """An empty database with the current schema, in memory: what a read of a SQLite file
    that does not exist yet sees (nothing is created on disk)."""
    from .models import Base

    engine = sa.create_engine("sqlite://", poolclass=sa.pool.StaticPool)
    Base.metadata.create_all(engine)
    return engine


#: alembic's own table, as ``alembic stamp`` creates it
_ALEMBIC_VERSION = ("CREATE TABLE alembic_version (version_num VARCHAR(32) NOT NULL, "
                    "CONSTRAINT alembic_version_pkc PRIMARY KEY (version_num))")


def _created(write_engine: sa.Engine, where: str) -> bool:
    """Give a SQLite file with nothing in it the newest schema: the models' tables
    (``create_all``) and alembic's revision row, in one ``BEGIN IMMEDIATE`` transaction.
    This is alembic's own recipe for a new database ("create_all, then stamp head"),
    written out so that a first ingest loads no alembic (0.5 s of imports) and runs no
    chain of migrations (0.7 s): the migrations' data steps have no rows to change in an
    empty file, and tests/test_store.py checks that the two schemas are the same.
    False when the file holds anything (another writer got there first, or it is not
    empty): alembic takes over."""
    from .models import Base

    try:
        with write_engine.begin() as conn:
            if conn.exec_driver_sql("SELECT count(*) FROM sqlite_master").scalar():
                return False
            Base.metadata.create_all(conn)
            conn.exec_driver_sql(_ALEMBIC_VERSION)
            conn.exec_driver_sql("INSERT INTO alembic_version (version_num) VALUES (?)", (SCHEMA_REVISION,))
    except sa.exc.DatabaseError as exc:
        write_engine.dispose()
        raise operational_error(exc, where) from exc
    return True


@dataclass
class Store:
    url: str | URL
    engine: sa.Engine
    write_engine: sa.Engine
    #: opened by a command that only reads (``mode=ro``, no migration): :meth:`write` refuses
    readonly: bool = False

    @contextmanager
    def read(self):
        try:
            with Session(self.engine) as s:
                yield s
        except sa.exc.IntegrityError:
            raise  # a constraint, not the file: callers handle it (api._write retries)
        except sa.exc.DatabaseError as exc:  # operational failures, and a corrupt file
            raise operational_error(exc, _describe(self.url)) from exc

    @contextmanager
    def write(self):
        """One transaction: committed whole at the end, or rolled back whole."""
        if self.readonly:
            raise StoreError("database was opened read-only", path=_describe(self.url))
        maker = sessionmaker(self.write_engine)
        try:
            with maker.begin() as s:
                yield s
        except sa.exc.IntegrityError:
            raise  # a constraint, not the file: callers handle it (api._write retries)
        except sa.exc.DatabaseError as exc:  # operational failures, and a corrupt file
            raise operational_error(exc, _describe(self.url)) from exc

    def dispose(self) -> None:
        self.engine.dispose()
        self.write_engine.dispose()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        """``with gripdb.open_store(url) as store:`` closes its connections at the end."""
        self.dispose()


#: the databases gripdb is tested on (CI runs the suite on both)
SUPPORTED_BACKENDS = ("sqlite", "postgresql")


def _describe(url: str | URL) -> str:
    u = make_url(url)
    return u.database if u.get_backend_name() == "sqlite" else u.render_as_string(hide_password=True)


def open_store(url: str | URL | None = None, migrate: bool = True, *, readonly: bool = False,
               init: bool = False) -> Store:
    """Open the database at ``url``: create it and bring it to the newest schema, or with
    ``readonly`` open it for reading only (SQLite ``mode=ro``: no journal switch, no
    migration, nothing created; a file that does not exist reads as empty).

    A SQLite file that holds other tables and no gripdb schema is refused unless ``init``;
    a file that was not closed cleanly is checked (``PRAGMA quick_check``) first.  A SQLite
    database already at the newest schema is opened without loading alembic."""
    url = resolve_url(url)
    try:
        backend = make_url(url).get_backend_name()
    except sa.exc.ArgumentError:
        raise StoreError(f"not a database URL: {url!r}",
                         hint="use sqlite:///FILE or postgresql://USER@HOST/DB") from None
    if backend not in SUPPORTED_BACKENDS:
        raise StoreError(f"unsupported database {backend!r} in {_describe(url)}",
                         hint="gripdb stores in sqlite:///FILE or postgresql://USER@HOST/DB")
    where = _describe(url)
    is_sqlite = backend == "sqlite"
    known = False  # the schema is known to be the newest (no alembic needed)
    if is_sqlite:
        u = make_url(url)
        if u.drivername not in ("sqlite", "sqlite+pysqlite"):
            raise StoreError(f"unsupported SQLite driver {u.drivername!r}", path=where,
                             hint="use sqlite:///FILE")
        path = u.database or ""
        if path in ("", ":memory:"):
            raise StoreError("an in-memory database keeps nothing", hint="use sqlite:///FILE")
        if not _check_sqlite_file(path):
            if readonly:
                engine = _empty_engine()
                return Store(url=url, engine=engine, write_engine=engine, readonly=True)
        else:
            tables, version = _probe_sqlite(path, readonly, where)
            _foreign(tables, version, where, init, readonly)
            _schema_state(version, where, readonly)
            known = version == SCHEMA_REVISION
        engine = _sqlite_engine(path, immediate=False, readonly=readonly)
        write_engine = engine if readonly else _sqlite_engine(path, immediate=True)
        if readonly or known:
            return Store(url=url, engine=engine, write_engine=write_engine, readonly=readonly)
        if migrate and _created(write_engine, where):
            return Store(url=url, engine=engine, write_engine=write_engine)
    else:
        args = {"options": "-c default_transaction_read_only=on"} if readonly else {}
        try:
            engine = write_engine = sa.create_engine(url, pool_pre_ping=True, connect_args=args)
        except ModuleNotFoundError as exc:
            raise StoreError(f"no driver for {backend}: {exc.name} is not installed", path=where,
                             hint="pip install 'gripdb[postgresql]'" if exc.name.startswith("psycopg")
                             else f"pip install {exc.name}") from None
        except sa.exc.ArgumentError as exc:  # NoSuchModuleError: an unknown driver name
            raise StoreError(f"unknown database driver in {make_url(url).drivername!r}", path=where,
                             hint=f"use postgresql://USER@HOST/DB ({' '.join(str(exc).split())[:80]})") from None
    from alembic import command
    from alembic.runtime.migration import MigrationContext
    from alembic.script import ScriptDirectory

    try:
        with engine.connect() as conn:
            current = MigrationContext.configure(conn).get_current_revision()
            tables = set(sa.inspect(conn).get_table_names()) if current is None and not is_sqlite else set()
        if not is_sqlite:
            _foreign(tables, current, where, init, readonly)
            _schema_state(current, where, readonly)
            if readonly:
                return Store(url=url, engine=engine, write_engine=write_engine, readonly=True)
        script = ScriptDirectory.from_config(alembic_config())
        if current is not None and current not in {r.revision for r in script.walk_revisions()}:
            raise StoreError(
                f"database schema {current} is newer than this gripdb ({script.get_current_head()})",
                path=where, hint="upgrade gripdb",
            )
        if migrate and current != script.get_current_head():
            cfg = alembic_config()
            with write_engine.begin() as conn:
                cfg.attributes["connection"] = conn
                command.upgrade(cfg, "head")
    except StoreError:
        engine.dispose()
        write_engine.dispose()
        raise
    except sa.exc.DatabaseError as exc:
        engine.dispose()
        write_engine.dispose()
        raise operational_error(exc, where) from exc
    return Store(url=url, engine=engine, write_engine=write_engine)
