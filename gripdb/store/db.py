"""Opening a database: engine, pragmas, migrations, and the Store handle."""

from __future__ import annotations

import errno
import os
import re
import sqlite3
import stat
import urllib.parse
from contextlib import contextmanager
from dataclasses import dataclass
from importlib.resources import files

import sqlalchemy as sa
from sqlalchemy import event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.orm import Session, sessionmaker

from ..errors import StoreError

DEFAULT_URL = "sqlite:///gripdb.sqlite"

#: ``scheme://`` at the start of a ``--db`` value: a database URL; anything else is a path
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+._\-]*://")


def resolve_url(url: str | None) -> str | URL:
    """``--db`` value, else ``GRIPDB_DATABASE``, else ``./gripdb.sqlite``.  A value with a
    scheme (``sqlite:///…``, ``postgresql://…``) is a URL; any other value is the literal
    path of a SQLite file (``weird?x=1.sqlite`` is a file of that name)."""
    url = url or os.environ.get("GRIPDB_DATABASE") or DEFAULT_URL
    if isinstance(url, str) and not _SCHEME.match(url):
        return URL.create("sqlite", database=url)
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


def _sqlite_connect(path: str, readonly: bool, timeout: float) -> sqlite3.Connection:
    """A connection to the SQLite file at the literal ``path``; read-only ones through a
    ``mode=ro`` URI, so SQLite itself refuses every write."""
    if not readonly:
        return sqlite3.connect(path, timeout=timeout, check_same_thread=False)
    uri = "file:" + urllib.parse.quote(os.path.abspath(path)) + "?mode=ro"
    con = sqlite3.connect(uri, uri=True, timeout=timeout, check_same_thread=False)
    try:
        con.execute("PRAGMA schema_version").fetchone()  # opens the file (and its -shm)
        return con
    except sqlite3.OperationalError as exc:
        con.close()
        # a WAL database in a folder nobody may write (a read-only mount): SQLite cannot
        # make the -shm it reads through; with no WAL content left there is no writer to
        # coordinate with, and the file is read as immutable
        if "unable to open" not in str(exc) or _wal_bytes(path):
            raise
    return sqlite3.connect(uri + "&immutable=1", uri=True, timeout=timeout, check_same_thread=False)


def _wal_bytes(path: str) -> int:
    try:
        return os.path.getsize(path + "-wal")
    except OSError:
        return 0


def _unwritable(path: str) -> bool:
    """Can the database file not be opened for writing (a read-only file or mount)?"""
    try:
        os.close(os.open(path, os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0)))
        return False
    except OSError as exc:
        return exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS)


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


def operational_error(exc: sa.exc.DBAPIError | sqlite3.Error, where: str) -> StoreError:
    """A database's operational failure (or a corrupt file) as one clear line."""
    orig = getattr(exc, "orig", None)
    msg = " ".join(str(orig if orig is not None else exc).split())
    if "locked" in msg or "busy" in msg:
        return StoreError("database is locked by another process", path=where,
                          hint="try again when it finishes, or raise GRIPDB_BUSY_TIMEOUT (ms)")
    if "readonly" in msg or "read-only" in msg:
        return StoreError("database is read-only", path=where)
    if "disk" in msg and "full" in msg:
        return StoreError("the disk is full", path=where)
    if "malformed" in msg or "not a database" in msg or "corrupt" in msg:
        return _corrupt(where, msg)
    if "unable to open" in msg:
        return StoreError("cannot open the database file", path=where,
                          hint="check that it and its folder are readable")
    return StoreError(f"database error: {msg}", path=where)


def _corrupt(where: str, detail: str) -> StoreError:
    return StoreError(f"database is corrupt ({' '.join(detail.split())[:120]})", path=where,
                      hint="restore it from a backup; gripdb did not change it")


#: the databases gripdb is tested on (CI runs the suite on both)
SUPPORTED_BACKENDS = ("sqlite", "postgresql")


def _describe(url: str | URL) -> str:
    u = make_url(url)
    return u.database if u.get_backend_name() == "sqlite" else u.render_as_string(hide_password=True)


def _check_sqlite_file(path: str) -> bool:
    """Refuse a ``--db`` path that is not a SQLite file; True when the file has content."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            raise StoreError("is a dangling symbolic link", path=path,
                             hint="gripdb does not create a database through a link") from None
        if not os.path.isdir(folder):
            raise StoreError(f"database folder does not exist: {folder}") from None
        return False
    except OSError as exc:
        raise StoreError(f"cannot open the database file: {exc.strerror or exc}", path=path) from None
    if stat.S_ISDIR(st.st_mode):
        raise StoreError("is a folder, not a database file", path=path)
    if not stat.S_ISREG(st.st_mode):
        raise StoreError("is not a regular file (a FIFO or device), not a database file", path=path)
    if st.st_size == 0:
        return False
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError as exc:
        raise StoreError(f"cannot read the database file: {exc.strerror or exc}", path=path) from None
    if head != b"SQLite format 3\x00":
        raise StoreError("not a SQLite database", path=path,
                         hint="use another database file, or move this one away")
    return True


def _needs_check(path: str, readonly: bool = True) -> bool:
    """Run ``PRAGMA quick_check`` on this open?  Always when the file was not closed
    cleanly (a WAL with frames or a rollback journal is left behind by a process that
    ended inside a write, or by one still writing); and on every open for writing unless
    ``GRIPDB_QUICK_CHECK=unclean`` (about 6 ms per MB: 0.33 s on a 54 MB database, whose
    ingests take seconds), so a write never goes on into a corrupt file."""
    for ext in ("-wal", "-journal"):
        try:
            if os.path.getsize(path + ext) > 0:
                return True
        except OSError:
            pass
    return not readonly and os.environ.get("GRIPDB_QUICK_CHECK", "write") != "unclean"


def _probe_sqlite(path: str, readonly: bool, where: str) -> tuple[set[str], str | None]:
    """One plain connection before any engine (so nothing is switched or created): the
    file's tables, its ``alembic_version`` and, when it was not closed cleanly, ``PRAGMA
    quick_check``."""
    try:
        con = _sqlite_connect(path, readonly, busy_timeout_ms() / 1000)
    except sqlite3.Error as exc:
        raise operational_error(exc, where) from None
    try:
        if not readonly and _unwritable(path):
            raise StoreError("database is read-only", path=where,
                             hint="reading commands (query, export, plot, ...) still work")
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        version = None
        if "alembic_version" in tables:
            row = con.execute("SELECT version_num FROM alembic_version").fetchone()
            version = row[0] if row else None
        if _needs_check(path, readonly):
            rows = [r[0] for r in con.execute("PRAGMA quick_check")]
            if rows != ["ok"]:
                raise _corrupt(where, "quick_check: " + "; ".join(rows[:3]))
        return tables, version
    except sqlite3.Error as exc:
        raise operational_error(exc, where) from None
    finally:
        con.close()


def _schema_state(current: str | None, where: str, readonly: bool) -> None:
    """Refuse a schema newer than the code; on a read, also an older one (a read never
    migrates)."""
    from .models import SCHEMA_REVISION

    if current == SCHEMA_REVISION:
        return
    if current is None and readonly:
        raise StoreError("holds no gripdb schema yet", path=where,
                         hint="run 'gripdb migrate' or an ingest first")
    from alembic.script import ScriptDirectory

    script = ScriptDirectory.from_config(alembic_config())
    if current is not None and current not in {r.revision for r in script.walk_revisions()}:
        raise StoreError(
            f"database schema {current} is newer than this gripdb ({script.get_current_head()})",
            path=where, hint="upgrade gripdb",
        )
    if readonly:
        raise StoreError(
            f"database schema {current} is older than this gripdb ({SCHEMA_REVISION})",
            path=where, hint="run 'gripdb migrate' (or any command that writes) to upgrade it; "
            "reading commands do not change the database")


def _foreign(tables: set[str], version: str | None, where: str, init: bool, readonly: bool) -> None:
    """A database with tables but no gripdb schema (another application's) is refused;
    ``init`` adds gripdb's tables to it (not on a read)."""
    if version is None and tables and (readonly or not init):
        raise StoreError(
            f"holds other tables ({', '.join(sorted(tables)[:3])}{', ...' if len(tables) > 3 else ''})"
            " and no gripdb schema", path=where,
            hint="use another --db" if readonly else
            "use another --db, or pass --init to add gripdb's tables to this database")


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
            from .models import SCHEMA_REVISION

            known = version == SCHEMA_REVISION
        engine = _sqlite_engine(path, immediate=False, readonly=readonly)
        write_engine = engine if readonly else _sqlite_engine(path, immediate=True)
        if readonly or known:
            return Store(url=url, engine=engine, write_engine=write_engine, readonly=readonly)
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
