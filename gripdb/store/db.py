"""Opening a database: engine, pragmas, migrations, and the Store handle."""

from __future__ import annotations

import os
from contextlib import contextmanager
from dataclasses import dataclass
from importlib.resources import files

import sqlalchemy as sa
from sqlalchemy import event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from ..errors import StoreError

DEFAULT_URL = "sqlite:///gripdb.sqlite"


def resolve_url(url: str | None) -> str:
    """``--db`` value, else ``GRIPDB_DATABASE``, else ``./gripdb.sqlite``; a bare path is
    taken as a SQLite file."""
    url = url or os.environ.get("GRIPDB_DATABASE") or DEFAULT_URL
    if "://" not in url:
        url = "sqlite:///" + url
    return url


def alembic_config():
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(files("gripdb.migrations")))
    return cfg


def head_revision() -> str:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(alembic_config()).get_current_head()


def busy_timeout_ms() -> int:
    """How long a SQLite writer waits for another one (``GRIPDB_BUSY_TIMEOUT`` ms)."""
    try:
        return max(0, int(os.environ.get("GRIPDB_BUSY_TIMEOUT", "30000")))
    except ValueError:
        raise StoreError("GRIPDB_BUSY_TIMEOUT must be a whole number of milliseconds") from None


def _sqlite_engine(url: str, immediate: bool) -> sa.Engine:
    timeout = busy_timeout_ms()
    engine = sa.create_engine(url, connect_args={"timeout": timeout / 1000})

    @event.listens_for(engine, "connect")
    def _connect(dbapi_conn, _record):
        # let SQLAlchemy's "begin" event issue BEGIN itself (pysqlite's own handling is off)
        dbapi_conn.isolation_level = None
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute(f"PRAGMA busy_timeout={timeout}")
        if cur.execute("PRAGMA journal_mode").fetchone()[0] != "wal":
            cur.execute("PRAGMA journal_mode=WAL")
        cur.close()

    @event.listens_for(engine, "begin")
    def _begin(conn):
        conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

    return engine


@dataclass
class Store:
    url: str
    engine: sa.Engine
    write_engine: sa.Engine

    @contextmanager
    def read(self):
        try:
            with Session(self.engine) as s:
                yield s
        except sa.exc.OperationalError as exc:
            raise operational_error(exc, _describe(self.url)) from exc

    @contextmanager
    def write(self):
        """One transaction: committed whole at the end, or rolled back whole."""
        maker = sessionmaker(self.write_engine)
        try:
            with maker.begin() as s:
                yield s
        except sa.exc.OperationalError as exc:
            raise operational_error(exc, _describe(self.url)) from exc

    def dispose(self) -> None:
        self.engine.dispose()
        self.write_engine.dispose()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        """``with gripdb.open_store(url) as store:`` closes its connections at the end."""
        self.dispose()


def operational_error(exc: sa.exc.OperationalError, where: str) -> StoreError:
    """A database's operational failure as one clear line."""
    msg = " ".join(str(exc.orig if exc.orig is not None else exc).split())
    if "locked" in msg or "busy" in msg:
        return StoreError("database is locked by another process", path=where,
                          hint="try again when it finishes, or raise GRIPDB_BUSY_TIMEOUT (ms)")
    if "readonly" in msg or "read-only" in msg:
        return StoreError("database is read-only", path=where)
    if "disk" in msg and "full" in msg:
        return StoreError("the disk is full", path=where)
    return StoreError(f"database error: {msg}", path=where)


#: the databases gripdb is tested on (CI runs the suite on both)
SUPPORTED_BACKENDS = ("sqlite", "postgresql")


def _describe(url: str) -> str:
    u = make_url(url)
    return u.database if u.get_backend_name() == "sqlite" else u.render_as_string(hide_password=True)


#: the newest migration's revision: a database at it opens with one select, without loading
#: alembic (tests/test_answers.py checks it is the migrations' head)
SCHEMA_HEAD = "0006"


def _at_head(engine: sa.Engine) -> bool:
    """Whether the database's schema is :data:`SCHEMA_HEAD` (one select; any failure: no,
    and the migration path below says what is wrong)."""
    try:
        with engine.connect() as conn:
            return conn.exec_driver_sql("SELECT version_num FROM alembic_version").scalar() == SCHEMA_HEAD
    except sa.exc.DBAPIError:
        return False


def open_store(url: str | None = None, migrate: bool = True) -> Store:
    """Open (and create, and bring to the newest schema) the database at ``url``."""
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
    if is_sqlite:
        path = make_url(url).database
        if path and path != ":memory:":
            folder = os.path.dirname(os.path.abspath(path))
            if not os.path.isdir(folder):
                raise StoreError(f"database folder does not exist: {folder}")
            if os.path.exists(path) and os.path.getsize(path) > 0:
                with open(path, "rb") as fh:
                    if fh.read(16) != b"SQLite format 3\x00":
                        raise StoreError(
                            "not a SQLite database", path=path,
                            hint="use another database file, or move this one away",
                        )
        engine = _sqlite_engine(url, immediate=False)
        write_engine = _sqlite_engine(url, immediate=True)
    else:
        try:
            engine = write_engine = sa.create_engine(url, pool_pre_ping=True)
        except ModuleNotFoundError as exc:
            raise StoreError(f"no driver for {backend}: {exc.name} is not installed", path=where,
                             hint="pip install 'gripdb[postgresql]'" if exc.name.startswith("psycopg")
                             else f"pip install {exc.name}") from None
    if _at_head(engine):
        return Store(url=url, engine=engine, write_engine=write_engine)
    from alembic import command
    from alembic.runtime.migration import MigrationContext
    from alembic.script import ScriptDirectory

    try:
        with engine.connect() as conn:
            current = MigrationContext.configure(conn).get_current_revision()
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
    except sa.exc.OperationalError as exc:
        engine.dispose()
        write_engine.dispose()
        raise operational_error(exc, where) from exc
    except sa.exc.DatabaseError as exc:
        engine.dispose()
        write_engine.dispose()
        raise StoreError(f"cannot open database: {exc.orig or exc}", path=where) from exc
    return Store(url=url, engine=engine, write_engine=write_engine)
