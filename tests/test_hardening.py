"""Issue 19, part A: safe writes, no code from the working folder, read-only and strict
databases, escaped names, plugins that fail alone.  Each probe of the issue is a test."""

from __future__ import annotations

import errno
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import SAMPLES, box_mesh, migrated_to, write_mesh
from hypothesis import given, settings
from hypothesis import strategies as st

from gripdb import hookimpl
from gripdb.cli import cli
from gripdb.errors import GripdbError, InputError, StoreError
from gripdb.files import write_atomic
from gripdb.plugins import build_registry, make_plugin_manager
from gripdb.tables import printable, render_table

GRIP = ["-g", "jaw-20x30"]
PART = str(SAMPLES / "object_1.stl")
ROOT = Path(__file__).resolve().parent.parent


def invoke(args, env=None):
    return CliRunner().invoke(cli, args, catch_exceptions=False, env=env)


def one_error(res, code: int, *words: str) -> str:
    """The result failed with ``code`` and exactly one stderr line, an ``error:`` one
    holding ``words``, no traceback and no "internal error"."""
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert res.exit_code == code, (res.exit_code, res.output, res.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "internal error" not in lines[0] and "Traceback" not in res.output
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def _seed(tmp_path_factory):
    db = tmp_path_factory.mktemp("seed") / "seed.sqlite"
    res = invoke(["--db", str(db), "ingest", PART, *GRIP])
    assert res.exit_code == 0, res.output
    return db


@pytest.fixture
def seeded(_seed, tmp_path):
    """A private copy of a database holding object_1's grasps for jaw-20x30."""
    db = tmp_path / "db" / "grasps.sqlite"
    db.parent.mkdir()
    shutil.copy(_seed, db)
    return db


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp") or ".part" in p.name)


# ------------------------------------------------------------------ 1. one atomic writer

WRITERS = [
    ("export", lambda db, out: ["--db", str(db), "export", "-p", "object_1", *GRIP, "-o", str(out)], ".json"),
    ("export-scene", lambda db, out: ["--db", str(db), "export-scene", "object_1", *GRIP, "--top", "2",
                                      "-o", str(out)], ".glb"),
    ("plot", lambda db, out: ["--db", str(db), "plot", "object_1", *GRIP, "-o", str(out)], ".svg"),
]


@pytest.mark.parametrize("cmd, args, ext", WRITERS, ids=[w[0] for w in WRITERS])
def test_a_planted_symlink_is_refused_and_its_target_kept(seeded, tmp_path, cmd, args, ext):
    target = tmp_path / "precious.txt"
    target.write_bytes(b"14 bytes here\n")
    link = tmp_path / f"out{ext}"
    link.symlink_to(target)
    one_error(invoke(args(seeded, link)), 3, "symbolic link")
    assert target.read_bytes() == b"14 bytes here\n" and link.is_symlink()
    assert leftovers(tmp_path) == []


def test_a_dangling_symlink_creates_nothing_where_it_points(seeded, tmp_path):
    link = tmp_path / "out.json"
    link.symlink_to(tmp_path / "elsewhere.json")
    one_error(invoke(["--db", str(seeded), "export", "-p", "object_1", *GRIP, "-o", str(link)]), 3,
              "symbolic link")
    assert not (tmp_path / "elsewhere.json").exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize("cmd, args, ext", WRITERS)
def test_a_planted_link_is_refused_before_the_work(seeded, tmp_path, monkeypatch, cmd, args, ext):
    """The output is checked before the query or the drawing: nothing is computed for a
    file that will not be written (a part that is not stored is not even looked up)."""
    from gripdb import api

    def no_work(*a, **k):
        raise AssertionError("the work was done before the output was checked")

    for name in ("export_grasps", "plot", "export_scene"):
        monkeypatch.setattr(api, name, no_work)
    link = tmp_path / f"out{ext}"
    link.symlink_to(tmp_path / "elsewhere")
    argv = [a if a != "object_1" else "not-stored" for a in args(seeded, link)]
    one_error(invoke(argv), 3, "symbolic link")
    assert not (tmp_path / "elsewhere").exists()


@pytest.mark.parametrize("kind", ["fifo", "folder", "device"])
def test_a_non_regular_output_is_refused_without_hanging(seeded, tmp_path, kind):
    if kind == "fifo":
        out = tmp_path / "pipe.json"
        os.mkfifo(out)
        words = "FIFO"
    elif kind == "folder":
        out = tmp_path / "dir.json"
        out.mkdir()
        words = "folder"
    else:
        with pytest.raises(InputError, match="is a character device"):
            write_atomic("/dev/null", "{}")
        return
    # no open() happens before the refusal: a FIFO without a reader cannot block
    one_error(invoke(["--db", str(seeded), "export", "-p", "object_1", *GRIP, "-o", str(out)]), 3, words)
    assert leftovers(tmp_path) == []


def test_dash_writes_the_export_to_stdout(seeded):
    res = invoke(["--db", str(seeded), "export", "-p", "object_1", *GRIP, "-o", "-"])
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["count"] > 0


@pytest.mark.parametrize("call", ["write", "fsync"])
def test_a_full_disk_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, call):
    out = tmp_path / "out.json"
    out.write_text("old\n")
    real = getattr(os, call)

    def full(fd, *a):
        if call == "write" or os.path.basename(os.readlink(f"/proc/self/fd/{fd}")).endswith(".tmp"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, *a)

    monkeypatch.setattr(os, call, full)
    with pytest.raises(InputError, match="the disk is full"):
        write_atomic(out, "new " * 1000)
    monkeypatch.undo()
    assert out.read_text() == "old\n" and leftovers(tmp_path) == []


def test_a_read_only_folder_is_one_line_and_leaves_nothing(seeded, tmp_path, monkeypatch):
    folder = tmp_path / "ro"
    folder.mkdir()
    real = os.open

    def readonly(path, flags, *a, **k):  # what a read-only mount answers (root ignores modes)
        if str(path).startswith(str(folder)) and flags & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system")
        return real(path, flags, *a, **k)

    monkeypatch.setattr(os, "open", readonly)
    line = one_error(invoke(["--db", str(seeded), "export", "-p", "object_1", *GRIP,
                             "-o", str(folder / "out.json")]), 3, "read-only file system")
    assert str(folder) in line and list(folder.iterdir()) == []


def test_no_permission_is_one_line(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root ignores folder modes (the EROFS case above covers the path)")
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(InputError, match="no permission"):
            write_atomic(folder / "x.json", "{}")
    finally:
        folder.chmod(0o755)


def test_the_written_file_has_the_umask_mode_and_replaces_the_old(tmp_path):
    out = tmp_path / "a.json"
    out.write_text("old")
    old = os.umask(0o027)
    try:
        write_atomic(out, b"new")
    finally:
        os.umask(old)
    assert out.read_bytes() == b"new" and (out.stat().st_mode & 0o777) == 0o640
    assert leftovers(tmp_path) == []


# ----------------------------------------------------------- 2. no code from the working folder

def plant(folder: Path) -> Path:
    """A module and a ``*.dist-info`` declaring it a gripdb plugin, in ``folder``; importing
    the module writes a marker file."""
    marker = folder / "PLANTED_CODE_RAN"
    (folder / "evil_plugin.py").write_text(
        f"open({str(marker)!r}, 'w').write('ran')\n")
    info = folder / "evil_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: evil-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[gripdb]\nevil = evil_plugin\n")
    return marker


def child_env() -> dict:
    return {k: v for k, v in os.environ.items() if k not in ("GRIPDB_LOAD_PLUGINS", "PYTHONPATH")}


def test_the_plant_would_be_found_from_the_working_folder(tmp_path):
    """The probe itself works: plain ``python -c`` in that folder sees the plugin."""
    plant(tmp_path)
    code = "import importlib.metadata as m; print([e.name for e in m.entry_points(group='gripdb')])"
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=child_env(),
                         capture_output=True, text=True, check=True).stdout
    assert "'evil'" in out


def test_python_m_gripdb_runs_no_code_from_the_working_folder(tmp_path):
    marker = plant(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "gripdb", "plugins"], cwd=tmp_path,
                          env=child_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert not marker.exists() and "evil" not in proc.stdout


def test_bench_ingest_children_run_no_code_from_the_working_folder(tmp_path):
    marker = plant(tmp_path)
    code = ("import sys; sys.path.insert(0, ''); from gripdb.bench import ingest_memory; "
            f"print(ingest_memory([{PART!r}], (10.0,)))")  # the parent itself keeps '' on purpose
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=child_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "object_1" in proc.stdout and not marker.exists()


# ------------------------------------------------------------------ 3. read-only access

READS = [
    ["query", "-p", "object_1", *GRIP, "--limit", "3"],
    ["query", "-p", "object_1", *GRIP, "--format", "csv", "--limit", "3"],
    ["parts"], ["stats"], ["grippers"], ["poses", "object_1"], ["gripper", "list"],
    ["export", "-p", "object_1", *GRIP, "-o", "{out}/x.json"],
    ["export-scene", "object_1", *GRIP, "--top", "2", "-o", "{out}/x.glb"],
]


def freeze(path: Path):
    """Make ``path`` unwritable even for root (chattr +i), else by its mode; returns the undo."""
    if os.geteuid() == 0:
        if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
            pytest.skip("running as root without chattr: cannot make a read-only folder")
        return lambda: subprocess.run(["chattr", "-i", str(path)], check=True)
    mode = path.stat().st_mode
    path.chmod(0o555 if path.is_dir() else 0o444)
    return lambda: path.chmod(mode)


def test_reading_commands_work_on_a_read_only_folder(seeded, tmp_path):
    """A WAL database closed cleanly in a folder nobody may write (a read-only mount)."""
    before = seeded.read_bytes()
    undo = [freeze(seeded), freeze(seeded.parent)]
    try:
        for args in READS:
            res = invoke(["--db", str(seeded), *[a.format(out=tmp_path) for a in args]])
            assert res.exit_code == 0, (args, res.stderr)
        res = invoke(["--db", str(seeded), "ingest", str(SAMPLES / "object_2.stl"), *GRIP])
        one_error(res, 5, "read-only")
    finally:
        for u in reversed(undo):
            u()
    assert seeded.read_bytes() == before
    assert sorted(p.name for p in seeded.parent.iterdir()) == ["grasps.sqlite"]


def test_reading_commands_never_write(seeded, tmp_path, monkeypatch):
    """SQLite refuses writes on a ``mode=ro`` connection; and the file's bytes stay."""
    from gripdb.store import open_store

    store = open_store(f"sqlite:///{seeded}", readonly=True)
    try:
        with store.engine.connect() as conn, pytest.raises(Exception, match="readonly|read-only"):
            conn.exec_driver_sql("DELETE FROM grasps")
        with pytest.raises(StoreError, match="read-only"), store.write():
            pass
    finally:
        store.dispose()
    before = seeded.read_bytes()
    for args in READS[:7]:
        assert invoke(["--db", str(seeded), *args]).exit_code == 0, args
    assert seeded.read_bytes() == before


def test_a_read_of_a_missing_database_creates_nothing(tmp_path):
    db = tmp_path / "none.sqlite"
    res = invoke(["--db", str(db), "parts"])
    assert res.exit_code == 0 and "(none)" in res.stdout
    assert invoke(["--db", str(db), "grippers"]).exit_code == 0
    assert list(tmp_path.iterdir()) == []


def test_an_older_schema_on_a_read_says_how_to_upgrade(tmp_path):
    db = tmp_path / "old.sqlite"
    migrated_to(db, "0003")
    before = db.read_bytes()
    one_error(invoke(["--db", str(db), "parts"]), 5, "older than this gripdb", "gripdb migrate")
    assert db.read_bytes() == before
    assert invoke(["--db", str(db), "migrate"]).exit_code == 0
    assert invoke(["--db", str(db), "parts"]).exit_code == 0


def test_the_schema_revision_constant_is_the_newest_migration():
    from gripdb.store.db import head_revision
    from gripdb.store.models import SCHEMA_REVISION

    assert SCHEMA_REVISION == head_revision(), "bump SCHEMA_REVISION in store/probe.py"


# ------------------------------------------------------------------ 4. strict --db

def test_a_db_path_without_a_scheme_is_literal(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = invoke(["--db", "weird?x=1.sqlite", "ingest", PART, *GRIP])
    assert res.exit_code == 0, res.stderr
    assert (tmp_path / "weird?x=1.sqlite").is_file() and not (tmp_path / "weird").exists()
    assert "object_1" in invoke(["--db", "weird?x=1.sqlite", "parts"]).stdout


def test_another_applications_sqlite_file_is_refused_unless_init(tmp_path):
    db = tmp_path / "app.sqlite"
    with sqlite3.connect(db) as c:
        c.execute("CREATE TABLE contacts (name TEXT)")
        c.execute("INSERT INTO contacts VALUES ('ada')")
    c.close()
    before = db.read_bytes()
    for args in (["ingest", PART, *GRIP], ["parts"], ["query"]):
        one_error(invoke(["--db", str(db), *args]), 5, "other tables", "contacts")
        assert db.read_bytes() == before
    res = invoke(["--db", str(db), "--init", "ingest", PART, *GRIP])
    assert res.exit_code == 0, res.stderr
    with sqlite3.connect(db) as c:
        assert c.execute("SELECT name FROM contacts").fetchall() == [("ada",)]
    c.close()


def corrupt(db: Path) -> None:
    """Overwrite pages in the middle of the file (grasp rows) with garbage."""
    data = bytearray(db.read_bytes())
    page = 4096
    for k in range(len(data) // page // 2, len(data) // page - 1):
        data[k * page + 8:k * page + 200] = b"\xa5" * 192
    db.write_bytes(bytes(data))


def test_a_corrupt_database_is_one_line_for_reads_and_writes(seeded):
    corrupt(seeded)
    one_error(invoke(["--db", str(seeded), "query", "-p", "object_1", *GRIP]), 5, "corrupt")
    res = invoke(["--db", str(seeded), "ingest", str(SAMPLES / "object_2.stl"), *GRIP])
    one_error(res, 5, "corrupt")


def test_a_database_left_with_a_wal_is_checked_first(seeded, monkeypatch):
    corrupt(seeded)
    Path(f"{seeded}-wal").write_bytes(b"\0" * 32)  # what a killed writer leaves behind
    from gripdb.store import probe as dbmod

    calls = []
    real = dbmod._needs_check
    monkeypatch.setattr(dbmod, "_needs_check", lambda p, ro=True: calls.append(real(p, ro)) or calls[-1])
    one_error(invoke(["--db", str(seeded), "parts"]), 5, "corrupt")
    assert calls == [True]



@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the -shm lock is read on Linux only")
def test_a_wal_another_process_has_open_is_not_a_crash(seeded):
    """While another process has the database open (a writer mid-ingest), its WAL has
    frames: a read does not take that for an unclean close (no quick_check of the whole
    file on every query); the same WAL left by a process that died is checked."""
    import subprocess

    from gripdb.store import probe

    holder = ("import sqlite3, sys, time; c = sqlite3.connect(sys.argv[1]); "
              "c.execute('PRAGMA journal_mode=WAL'); c.execute('PRAGMA wal_autocheckpoint=0'); "
              "c.execute('UPDATE runs SET seconds = seconds + 1'); c.commit(); "
              "print('open', flush=True); sys.stdin.read()")
    p = subprocess.Popen([sys.executable, "-c", holder, str(seeded)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "open"
        assert Path(f"{seeded}-wal").stat().st_size > 0
        assert probe.wal_in_use(str(seeded))
        assert not probe._needs_check(str(seeded), True)
        assert probe._needs_check(str(seeded), False)  # (a write checks anyway)
    finally:
        p.stdin.close()
        p.wait()
        p.stdout.close()
    killer = holder.replace("print('open', flush=True); sys.stdin.read()", "import os; os._exit(0)")
    subprocess.run([sys.executable, "-c", killer, str(seeded)], check=True)
    assert Path(f"{seeded}-wal").stat().st_size > 0
    assert not probe.wal_in_use(str(seeded))
    assert probe._needs_check(str(seeded), True)


def test_asking_whether_a_wal_is_in_use_keeps_this_processs_locks(seeded):
    """The checks of an open read the kernel's lock table, ask ``access`` and let SQLite
    read the header, opening no file of the database themselves: closing a descriptor of
    it would drop this process's own connections' locks, and another process could then
    write through a transaction held open here."""
    from gripdb.store import probe

    con = sqlite3.connect(seeded, isolation_level=None, timeout=0)
    try:
        con.execute("PRAGMA journal_mode=WAL")
        con.execute("BEGIN IMMEDIATE")
        con.execute("UPDATE runs SET seconds = seconds + 1")
        assert not probe.wal_in_use(str(seeded))  # (this process's own locks do not count)
        probe._needs_check(str(seeded), True)
        # nor do the other checks of an open: the header read, the writable test
        assert probe._check_sqlite_file(str(seeded)) and not probe._unwritable(str(seeded))
        other = subprocess.run(
            [sys.executable, "-c", "import sqlite3, sys; c = sqlite3.connect(sys.argv[1], timeout=0, "
             "isolation_level=None); c.execute('BEGIN IMMEDIATE')", str(seeded)],
            capture_output=True, text=True)
        assert other.returncode != 0 and "locked" in other.stderr, other.stderr
        con.execute("COMMIT")
    finally:
        con.close()


def test_the_checks_of_an_open_keep_this_processs_lock_on_the_file(tmp_path):
    """Another process that opens and closes the file after the checks must still see
    this process's connection (its shared lock on the file): it neither checkpoints nor
    deletes the WAL under it, and a later write here is not lost."""
    from gripdb.store import probe

    db = str(tmp_path / "w.sqlite")
    con = sqlite3.connect(db, isolation_level=None)
    try:
        con.execute("PRAGMA journal_mode=WAL")
        con.execute("PRAGMA wal_autocheckpoint=0")
        con.execute("CREATE TABLE t (a)")
        con.execute("INSERT INTO t VALUES (1)")
        assert probe._check_sqlite_file(db) and not probe._unwritable(db)
        count = ("import sqlite3, sys; c = sqlite3.connect(sys.argv[1]); "
                 "print(c.execute('SELECT count(*) FROM t').fetchone()[0]); c.close()")
        assert subprocess.run([sys.executable, "-c", count, db], check=True, capture_output=True,
                              text=True).stdout.strip() == "1"
        con.execute("INSERT INTO t VALUES (2)")
        assert subprocess.run([sys.executable, "-c", count, db], check=True, capture_output=True,
                              text=True).stdout.strip() == "2"
    finally:
        con.close()

@pytest.mark.parametrize("kind", ["folder", "fifo", "unreadable", "dangling"])
def test_a_db_that_is_not_a_file_is_one_line(tmp_path, kind):
    db = tmp_path / "x.sqlite"
    if kind == "folder":
        db.mkdir()
    elif kind == "fifo":
        os.mkfifo(db)
    elif kind == "dangling":
        db.symlink_to(tmp_path / "nowhere.sqlite")
    else:
        if os.geteuid() == 0:
            pytest.skip("root reads every file")
        db.write_bytes(b"SQLite format 3\0" + b"\0" * 100)
        db.chmod(0)
    for args in (["parts"], ["ingest", PART, *GRIP]):
        one_error(invoke(["--db", str(db), *args]), 5)
    assert not (tmp_path / "nowhere.sqlite").exists()


@pytest.mark.parametrize("url, words", [("mysql://u@h/db", "unsupported database"),
                                        ("postgresql+nosuchdriver://u@h/db", "unknown database driver"),
                                        ("sqlite+nosuchdriver:///x.sqlite", "unsupported SQLite driver")])
def test_an_unknown_driver_is_one_line(url, words):
    one_error(invoke(["--db", url, "parts"]), 5, words)


def test_deeply_nested_toml_is_one_line(tmp_path):
    f = tmp_path / "deep.toml"
    f.write_text("jaw_a = " + "[" * 50000 + "]" * 50000 + "\n")
    one_error(invoke(["--db", str(tmp_path / "g.sqlite"), "gripper", "add", "deep", "--from", str(f)]),
              3, "nested too deeply")


# ------------------------------------------------------------------ 5. names printed raw

@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(st.text())
def test_printable_leaves_one_visible_line(s):
    out = printable(s)
    assert out.isprintable()
    if s.isprintable():
        assert out == s


def test_tables_and_errors_escape_newlines_and_terminal_codes(seeded, tmp_path):
    table = render_table([{"name": "two\nlines\x1b[2J\u202e"}], ["name"])
    assert len(table.splitlines()) == 3 and "\x1b" not in table and "\u202e" not in table
    assert "two\\nlines\\x1b[2J\\u202e" in table
    evil = write_mesh(box_mesh(), tmp_path / "a\x1b[31mred\nname.stl")
    res = invoke(["--db", str(seeded), "ingest", str(evil), *GRIP])
    assert res.exit_code == 0, res.stderr
    out = invoke(["--db", str(seeded), "parts"]).stdout
    assert "\x1b" not in out and "a\\x1b[31mred\\nname" in out
    assert len(out.splitlines()) == 4  # header, rule, two parts
    js = json.loads(invoke(["--db", str(seeded), "parts", "--format", "json"]).stdout)
    assert "a\x1b[31mred\nname" in {p["name"] for p in js["parts"]}  # JSON keeps the name
    line = one_error(invoke(["--db", str(seeded), "query", "--part", "x\x1b[2J\ny"]), 4)
    assert "\x1b" not in line and "x\\x1b[2J\\ny" in line


def test_a_gripdb_error_line_is_one_line():
    e = GripdbError("bad\nthing", path="a\rb\x07", hint="h\x1bint")
    assert e.one_line() == "a\\rb\\x07: bad\\nthing (h\\x1bint)"


# ------------------------------------------------------------------ 6. plugins

def plugin_module(name: str, **hooks) -> types.ModuleType:
    mod = types.ModuleType(name)
    for k, fn in hooks.items():
        setattr(mod, k, hookimpl(fn))
    return mod


def manager_with(*mods):
    pm = make_plugin_manager(load_entrypoints=False)
    for m in mods:
        pm.register(m, name=m.__name__)
    return pm


def test_replacing_a_built_in_needs_replaces_true():
    from gripdb.clipping.vatti import VattiBackend

    class Mine(VattiBackend):
        description = "my vatti"

    class MineOnPurpose(Mine):
        replaces = True

    quiet = plugin_module("quiet", register_backends=lambda register: register(Mine()))
    with pytest.raises(GripdbError) as info:
        build_registry(manager_with(quiet))
    assert "already registered by gripdb.builtin (set replaces = True" in info.value.one_line()
    reg = build_registry(manager_with(quiet), strict=False)
    assert reg.entries["backend"]["vatti"].plugin == "gripdb.builtin"
    assert reg.problems and reg.problems[0][0] == "quiet" and "replaces = True" in reg.problems[0][1]
    loud = plugin_module("loud", register_backends=lambda register: register(MineOnPurpose()))
    reg = build_registry(manager_with(loud))
    e = reg.entries["backend"]["vatti"]
    assert (e.plugin, e.replaced) == ("loud", "gripdb.builtin") and not reg.problems


def test_a_plugin_that_fails_to_register_is_left_out_whole():
    from gripdb.clipping.vatti import VattiBackend

    class Other(VattiBackend):
        name = "other-vatti"

    def half(register):
        register(Other())
        raise RuntimeError("boom")

    reg = build_registry(manager_with(plugin_module("half", register_backends=half)), strict=False)
    assert "other-vatti" not in reg.names("backend") and "vatti" in reg.names("backend")
    assert reg.problems == [("half", "failed to register: RuntimeError: boom")]


def installed_plugin(folder: Path, module: str, body: str) -> dict:
    """A plugin distribution in ``folder`` (a site folder on PYTHONPATH): an environment."""
    (folder / f"{module}.py").write_text(textwrap.dedent(body))
    info = folder / f"{module}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[gripdb]\n{module} = {module}\n")
    return {**child_env(), "PYTHONPATH": str(folder)}


def test_a_broken_plugin_is_one_line_and_the_rest_runs(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    env = installed_plugin(site, "broken_plugin", "raise ImportError('needs libfoo')\n")
    run = [sys.executable, "-m", "gripdb", "--db", str(tmp_path / "g.sqlite")]
    proc = subprocess.run([*run, "plugins"], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == ("warning: plugin broken_plugin: failed to load: "
                                   "ImportError: needs libfoo")
    row = [x for x in proc.stdout.splitlines() if x.startswith("plugin ")]
    assert len(row) == 1 and "broken_plugin" in row[0] and "needs libfoo" in row[0]
    proc = subprocess.run([*run, "ingest", PART, *GRIP], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and "computed" in proc.stdout, proc.stderr


def test_unknown_names_in_gripdb_load_plugins_are_reported():
    res = invoke(["plugins"], env={"GRIPDB_LOAD_PLUGINS": "no-such-plugin"})
    assert res.exit_code == 0
    assert res.stderr.strip() == ("warning: plugin no-such-plugin: named in GRIPDB_LOAD_PLUGINS "
                                  "but no installed plugin has that name")
