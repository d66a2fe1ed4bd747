"""Opening a SQLite file with the standard library alone: the checks before a connection
(is it a SQLite file, was it closed cleanly, does it hold gripdb's schema and which
revision), read-only connections, and database failures as one line.

SQLAlchemy and alembic are not imported here (alembic only to name a schema that is not
this gripdb's): :mod:`.db` builds its engines on these, and :mod:`gripdb.quick` reads
through them directly, so a small query starts without either library.
"""

from __future__ import annotations

import os
import re
import sqlite3
import stat
import urllib.parse

from ..errors import StoreError

#: the alembic revision of gripdb's models (``tests/test_store.py`` holds it to the newest
#: migration): a read compares the database's ``alembic_version`` with it in one select,
#: without loading alembic
SCHEMA_REVISION = "0010"

DEFAULT_PATH = "gripdb.sqlite"

#: ``scheme://`` at the start of a ``--db`` value: a database URL; anything else is a path
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+._\-]*://")


def sqlite_path(url: str | None) -> str | None:
    """The SQLite file a ``--db`` value (else ``GRIPDB_DATABASE``, else
    ``./gripdb.sqlite``) names, when it names one plainly: a value without a scheme is the
    literal path; ``sqlite:///PATH`` (``sqlite:////ABS``) is PATH.  ``None`` for any other
    URL (another database, a driver name, a query string): :func:`.db.open_store` reads those."""
    url = url or os.environ.get("GRIPDB_DATABASE") or DEFAULT_PATH
    if not isinstance(url, str):
        return None
    if not SCHEME.match(url):
        return url
    for prefix in ("sqlite:///", "sqlite+pysqlite:///"):
        if url.startswith(prefix):
            path = url[len(prefix):]
            # (a %-escape is decoded by SQLAlchemy 2.1's URLs, not by 2.0's: such a URL is
            # left to the full path, whichever version reads it)
            return path if path and path != ":memory:" and "?" not in url and "%" not in url else None
    return None


def alembic_config():
    from importlib.resources import files

    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(files("gripdb.migrations")))
    return cfg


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
    """Can the database file not be opened for writing (a read-only file or mount: ``access``
    says EROFS for the latter)?  Asked with ``access``, never by opening it: closing any
    descriptor of the file drops every POSIX lock this process holds on it, its own SQLite
    connections' included (SQLite's "How To Corrupt", 2.2)."""
    return not os.access(path, os.W_OK)


def operational_error(exc: Exception, where: str) -> StoreError:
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


def _check_sqlite_file(path: str) -> bool:
    """Refuse a ``--db`` path that is not a file gripdb may open as a database; True when
    the file has content (whether that is SQLite, :func:`_probe_sqlite`'s connection
    finds)."""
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
    return st.st_size > 0


def _needs_check(path: str, readonly: bool = True) -> bool:
    """Run ``PRAGMA quick_check`` on this open?  Always when the file was not closed
    cleanly (a WAL with frames or a rollback journal left behind by a process that ended
    inside a write; a WAL that another process has open is a live one, not that, so a
    dead writer's WAL is not checked while another process still has the file open: the
    first to open it after the crash was checked, if it was gripdb); and on
    every open for writing unless ``GRIPDB_QUICK_CHECK=unclean`` (about 6 ms per MB: 0.33 s
    on a 54 MB database, whose ingests take seconds), so a write never goes on into a
    corrupt file."""
    for ext in ("-wal", "-journal"):
        try:
            if os.path.getsize(path + ext) > 0 and not (ext == "-wal" and wal_in_use(path)):
                return True
        except OSError:
            pass
    return not readonly and os.environ.get("GRIPDB_QUICK_CHECK", "write") != "unclean"


def wal_in_use(path: str) -> bool:
    """Whether another process has the WAL database ``path`` open: each connection holds a
    shared lock on the DMS byte (offset 128) of the ``-shm`` file for as long as it is open
    (https://www.sqlite.org/walformat.html, "the DMS lock").  A reader would otherwise take
    a writer's live WAL for a crash's and check the whole file on every query (seconds on
    a catalogue's gigabyte).

    Read from the kernel's table of locks (``/proc/locks``), never by opening the ``-shm``
    file: closing any descriptor of a file drops every POSIX lock this process holds on it,
    its own SQLite connections' included (SQLite's "How To Corrupt", 2.2).  Locks of this
    process are not counted.  Linux only; elsewhere, and when the table cannot be read:
    False, and the file is checked."""
    try:
        st = os.stat(path + "-shm")
        with open("/proc/locks", encoding="ascii", errors="replace") as fh:
            table = fh.read()
    except OSError:
        return False
    try:  # (this process's pid as /proc, and so /proc/locks, numbers it)
        me = os.readlink("/proc/self")
    except OSError:
        me = str(os.getpid())
    dev = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in table.splitlines():
        # "N: POSIX ADVISORY READ PID MAJ:MIN:INODE START END" ("->" marks a blocked
        # request, not a held lock)
        f = line.split()
        if len(f) < 8 or f[1] != "POSIX" or f[5] != dev or f[4] == me:
            continue
        try:
            start, end = int(f[6]), (float("inf") if f[7] == "EOF" else int(f[7]))
        except ValueError:
            continue
        if start <= 128 <= end:
            return True
    return False


def _probe_error(exc: sqlite3.Error, where: str) -> StoreError:
    """A probe's failure: a file whose header is not SQLite's is "not a SQLite database"
    (SQLite reads the header: gripdb opens no descriptor of the file, whose closing would
    drop this process's own connections' locks on it), the rest :func:`operational_error`."""
    if "not a database" in str(exc):
        return StoreError("not a SQLite database", path=where,
                          hint="use another database file, or move this one away")
    return operational_error(exc, where)


def _probe_sqlite(path: str, readonly: bool, where: str) -> tuple[set[str], str | None]:
    """One plain connection before any engine (so nothing is switched or created): that
    the file is SQLite, its tables, its ``alembic_version`` and, when it was not closed
    cleanly, ``PRAGMA quick_check``."""
    try:
        con = _sqlite_connect(path, readonly, busy_timeout_ms() / 1000)
    except sqlite3.Error as exc:
        raise _probe_error(exc, where) from None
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
        raise _probe_error(exc, where) from None
    finally:
        con.close()


def _schema_state(current: str | None, where: str, readonly: bool) -> None:
    """Refuse a schema newer than the code; on a read, also an older one (a read never
    migrates)."""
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
