"""Issue 19's probes, re-run from outside: every case as a real ``python -m gripdb``
process, judged the way the issue judged it.

    python bench/probes.py                  # all of it (a few minutes on 2 cores)
    python bench/probes.py --kills 30 --writers 8
    python bench/probes.py --only bad       # one group: bad, writes, code, db, batch, limits
    python bench/probes.py --format json

Groups and what passes:

- **bad inputs** (``bad``, ``db``, ``batch``, ``limits``, ``writes``, ``code``): each case
  is a command with the exit code the README gives for it; it passes when the code is that
  one, stderr holds exactly one ``error:`` line (or, for a case whose right result is
  success, no error), no traceback and no "internal error", the seeded database's bytes
  are unchanged (unless the case stores something on purpose, then quick_check and the
  seeded run are checked), and the case's own check holds (a symlink's target kept, no
  temporary file left, a planted module not run, a good file of a batch stored...);
- **kills**: ``kill -9`` of an ingest at random moments (a part ingested afresh, and one
  re-computed with ``--force`` over a stored run); afterwards quick_check is ok and every
  stored run has exactly its ``candidate_count`` grasps, none orphaned;
- **writers**: N ingests started at once into one SQLite file (different parts and
  grippers); each run's grasps equal, row for row, those of the same ingest alone in a
  database of its own;
- **disk full** and **read-only mount** need ``mount`` (root on Linux); they are skipped
  and said so otherwise.

The tests (``tests/test_hardening.py``, ``test_validation.py``, ``test_bad_input.py``,
``test_batches.py``, ``test_faults.py``) prove each case in-process; this script is the
black-box figure the issue's note asks for.  Never run against a database you care about:
it works in a temporary folder only.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import math
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
BAD = ROOT / "tests" / "data" / "bad"
GRIP = ["-g", "jaw-20x30"]


def child_env(busy_ms: int = 2000, extra: dict | None = None) -> dict:
    """A gripdb child's environment: this one without PYTHONPATH (no code from elsewhere
    unless a case names it), SQLite's busy timeout, then ``extra``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update({"GRIPDB_BUSY_TIMEOUT": str(busy_ms), **(extra or {})})
    return env


def start(args, cwd, busy_ms: int = 30000, **popen) -> subprocess.Popen:
    """``python -m gripdb ARGS`` started in ``cwd``, not waited for."""
    return subprocess.Popen([sys.executable, "-m", "gripdb", *args], cwd=cwd, env=child_env(busy_ms), **popen)


def gripdb(args, cwd, env=None, timeout=300) -> subprocess.CompletedProcess:
    """``python -m gripdb ARGS`` in ``cwd`` (bytes args allowed: undecodable names)."""
    return subprocess.run([sys.executable, "-m", "gripdb", *args], cwd=cwd, env=child_env(extra=env),
                          capture_output=True, timeout=timeout, stdin=subprocess.DEVNULL)


@contextlib.contextmanager
def read_only(db: Path):
    """A read-only connection to ``db`` (closed after: sqlite3's ``with`` only commits)."""
    c = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        yield c
    finally:
        c.close()


def snapshot(db: Path) -> str:
    """A hash of the database file's bytes and of its -wal file's, if that holds any."""
    h = hashlib.sha256()
    for sfx in ("", "-wal"):
        p = Path(f"{db}{sfx}")
        if p.exists() and p.stat().st_size:
            h.update(sfx.encode() + p.read_bytes())
    return h.hexdigest()


def runs_whole(db: Path) -> tuple[bool, str]:
    """quick_check ok, every run holds exactly its candidate_count grasps, no orphan grasp."""
    with read_only(db) as c:
        check = c.execute("PRAGMA quick_check").fetchone()[0]
        if check != "ok":
            return False, f"quick_check: {check}"
        bad = c.execute("SELECT r.id, r.candidate_count, (SELECT count(*) FROM grasps g "
                        "WHERE g.run_id = r.id) FROM runs r").fetchall()
        bad = [r for r in bad if r[1] != r[2]]
        orphans = c.execute("SELECT count(*) FROM grasps WHERE run_id NOT IN "
                            "(SELECT id FROM runs)").fetchone()[0]
    if bad or orphans:
        return False, f"runs not whole {bad[:3]}, {orphans} orphan grasps"
    return True, ""


def distance_two_stored(db: Path) -> bool:
    """Whether object_1 × jaw-20x30 has a run at a 2 mm grid (what the --force kills replace)."""
    with read_only(db) as c:
        found = [json.loads(r[0]).get("distance") for r in c.execute("SELECT settings FROM runs")]
    return 2 in found or 2.0 in found


def grasp_rows(db: Path, part: str, gripper: str) -> list[tuple]:
    """The newest run's grasps of ``part`` × ``gripper``, without row ids, in a fixed order."""
    with read_only(db) as c:
        cols = [r[1] for r in c.execute("PRAGMA table_info(grasps)") if r[1] not in ("id", "run_id")]
        rid = c.execute("SELECT r.id FROM runs r JOIN analyses a ON a.id = r.analysis_id "
                        "JOIN parts p ON p.id = a.part_id JOIN grippers g ON g.id = r.gripper_id "
                        "WHERE p.name = ? AND g.name = ? ORDER BY r.id DESC LIMIT 1",
                        (part, gripper)).fetchone()[0]
        rows = c.execute(f"SELECT {', '.join(cols)} FROM grasps WHERE run_id = ? "
                         f"ORDER BY {', '.join(cols)}", (rid,)).fetchall()
    return rows


@dataclass
class Case:
    group: str
    name: str
    args: list
    code: int
    words: str = ""                      # in the one error line (code != 0) or in stdout/stderr
    stores: bool = False                 # the case writes to the database on purpose
    check: Callable[[], str] | None = None   # "" when fine, else what went wrong
    env: dict = field(default_factory=dict)
    setup: Callable[[], None] | None = None
    db: Path | None = None               # the database it judges (default: the case's copy)
    errors: int = 1                      # error lines expected (a batch: one per bad path)
    cwd: Path | None = None              # where it runs (default: an empty folder)
    holder: Path | None = None           # a database another connection holds locked meanwhile


def judge(case: Case, proc: subprocess.CompletedProcess, before: str | None, db: Path) -> str:
    err = proc.stderr.decode("utf-8", "replace")
    out = proc.stdout.decode("utf-8", "replace")
    lines = [x for x in err.splitlines() if x.strip()]
    problems = []
    if proc.returncode != case.code:
        problems.append(f"exit {proc.returncode}, not {case.code}")
    if "Traceback" in err or "internal error" in err:
        problems.append("traceback or internal error")
    errors = [x for x in lines if x.startswith("error:")]
    if case.code:
        # a batch adds its summary line ("6 of 7 parts failed: ..."); one error line each
        if len(errors) != case.errors or len(lines) != case.errors + (case.errors > 1):
            problems.append(f"{len(lines)} stderr lines, {len(errors)} errors")
        if case.words and not any(case.words in x for x in errors):
            problems.append(f"no {case.words!r} in {errors[:1]}")
    else:
        if errors:
            problems.append(f"an error: {errors[0]}")
        if case.words and case.words not in out + err:
            problems.append(f"no {case.words!r} in the output")
    if before is not None and db is not None and db.exists():
        if case.stores:
            whole, why = runs_whole(db)
            if not whole:
                problems.append(why)
        elif snapshot(db) != before:
            problems.append("the database changed")
    if case.check:
        why = case.check()
        if why:
            problems.append(why)
    return "; ".join(problems)


class Probes:
    def __init__(self, work: Path, mounts: bool):
        self.work = work
        self.mounts = mounts
        self.cwd = work / "cwd"
        self.cwd.mkdir()
        self.seed = work / "seed.sqlite"
        proc = gripdb(["--db", str(self.seed), "ingest", str(SAMPLES / "object_1.stl"), *GRIP], self.cwd)
        if proc.returncode:
            raise SystemExit(f"cannot seed a database: {proc.stderr.decode()}")
        self.n = 0
        self.mounted: list[Path] = []
        self.skipped: list[tuple[str, str]] = []   # (mount, why) of the cases not run

    def fresh(self) -> Path:
        """A private copy of the seeded database (in its own folder)."""
        self.n += 1
        folder = self.work / f"c{self.n}"
        folder.mkdir()
        shutil.copy(self.seed, folder / "grasps.sqlite")
        return folder / "grasps.sqlite"

    def mount_tmpfs(self, name: str, size: str, ro_from: Path | None = None) -> Path | None:
        """A full-able tmpfs of ``size``, or a read-only bind of ``ro_from``, at work/NAME;
        None (and the reason kept in ``skipped``) when it cannot be mounted here."""
        if not self.mounts:
            self.skipped.append((name, "needs root and mount on Linux"))
            return None
        target = self.work / name
        target.mkdir()
        if ro_from is None:
            cmd = [["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(target)]]
        else:
            cmd = [["mount", "--bind", str(ro_from), str(target)],
                   ["mount", "-o", "remount,bind,ro", str(target)]]
        for k, c in enumerate(cmd):
            done = subprocess.run(c, capture_output=True)
            if done.returncode:
                self.skipped.append((name, f"mount failed: {done.stderr.decode(errors='replace').strip()}"))
                return None  # (a bind made but not read-only is unmounted at close)
            if k == 0:
                self.mounted.append(target)
        return target

    def close(self):
        for target in reversed(self.mounted):
            subprocess.run(["umount", "-l", str(target)], capture_output=True)

    # ------------------------------------------------------------------ the cases

    def cases(self, only: str | None = None) -> list[Case]:
        """Every case of the groups asked for (each group's files and mounts made only then)."""
        good, good2 = str(BAD / "good.stl"), str(BAD / "good2.stl")
        made = {"bad": lambda: self._bad(good2) + self._grippers(), "limits": lambda: self._limits(good, good2),
                "batch": lambda: self._paths(good, good2), "db": lambda: self._databases(good2),
                "writes": self._writes, "code": self._code, "names": lambda: self._names(good2)}
        return [c for group, make in made.items() if only in (None, group) for c in make()]

    def _bad(self, good2) -> list[Case]:
        out: list[Case] = []
        meshes = [("empty.stl", "file is empty"), ("zero_triangles.stl", "no triangles"),
                  ("truncated.stl", "truncated"), ("count_more.stl", "binary header says"),
                  ("count_huge.stl", "4,294,967,295 triangles"), ("ascii_garbage.stl", "not an STL keyword"),
                  ("nan.stl", "NaN or infinite"), ("inf.stl", "NaN or infinite"),
                  ("ascii_nan.stl", "NaN or infinite"), ("random_bytes.stl", "not an STL"),
                  ("png_header.stl", "PNG image"), ("text.stl", "does not begin with 'solid'"),
                  ("only_degenerate.stl", "only degenerate"), ("single_point.stl", "single point"),
                  ("not_a_database.db", "no loader for .db")]
        three_mf = self.work / "part.3mf"   # no longer advertised: its readers are not dependencies
        three_mf.write_bytes(b"PK\x03\x04" + bytes(60))
        for name, words in meshes:
            out.append(Case("bad", f"mesh {name}", ["ingest", str(BAD / name), *GRIP], 3, words))
        out += [
            Case("bad", "a .3mf file: not read, said so", ["ingest", str(three_mf), *GRIP], 3, "no loader for .3mf"),
            Case("bad", "no parallel faces (tetrahedron): an empty result", ["ingest", str(BAD / "tetrahedron.stl"), *GRIP],
                 0, "no parallel face pairs", stores=True),
            Case("bad", "wrong units (metres as mm): a warning", ["ingest", str(BAD / "box_metres.stl"), *GRIP],
                 0, "looks like metres", stores=True),
            Case("bad", "unknown units", ["ingest", good2, *GRIP, "--units", "parsec"], 2, "parsec"),
            Case("bad", "unknown gripper", ["ingest", good2, "-g", "no-such"], 4, "unknown gripper"),
            Case("bad", "unknown backend", ["ingest", good2, *GRIP, "--backend", "nope"], 4, "unknown backend"),
            Case("bad", "--distance nan", ["ingest", good2, *GRIP, "--distance", "nan"], 2, "--distance"),
            Case("bad", "--distance 0", ["ingest", good2, *GRIP, "--distance", "0"], 2, "--distance"),
            Case("bad", "--rotations 0", ["ingest", good2, *GRIP, "--rotations", "0"], 2, "--rotations"),
            Case("bad", "--min-overlap 101", ["query", "--min-overlap", "101"], 2, "--min-overlap"),
            Case("bad", "--limit 0", ["query", "--limit", "0"], 2, "--limit"),
            Case("bad", "unknown part", ["query", "--part", "nothing"], 4, "no part named"),
        ]
        return out

    def _grippers(self) -> list[Case]:
        many = self.work / "round.toml"   # 20,000 vertices: too long for one argument
        pts = ", ".join(f"[{10 * math.cos(2 * math.pi * t / 20000):.6f}, {10 * math.sin(2 * math.pi * t / 20000):.6f}]"
                        for t in range(20000))
        many.write_text(f'opening = [0, 80]\njaw_a = [{pts}]\n')
        deep = self.work / "deep.toml"
        deep.write_text("jaw_a = " + "[" * 50000 + "]" * 50000 + "\n")
        listed = {}

        def lists_fine():
            db = listed["db"]
            for cmd in (["grippers"], ["gripper", "list"], ["gripper", "show", "jaw-20x30"]):
                p = gripdb(["--db", str(db), *cmd], self.cwd)
                if p.returncode:
                    return f"{' '.join(cmd)} then exits {p.returncode}"
            return ""

        def grippers_db():
            listed["db"] = self.fresh()
            return listed["db"]

        cases = [
            Case("bad", "gripper --rect 1e290x1e290", ["gripper", "add", "huge", "--rect", "1e290x1e290"], 2,
                 "at most 10000 mm", check=lists_fine),
            Case("bad", "gripper of 20,000 vertices", ["gripper", "add", "round", "--from", str(many)], 3,
                 "1000 vertices", check=lists_fine),
            Case("bad", "gripper --rect nanx30", ["gripper", "add", "n", "--rect", "nanx30"], 2, "", check=lists_fine),
            Case("bad", "gripper --opening 5..inf", ["gripper", "add", "o", "--rect", "20x30", "--opening", "5..inf"],
                 2, "", check=lists_fine),
            Case("bad", "deeply nested TOML", ["gripper", "add", "deep", "--from", str(deep)], 3, "nested too deeply",
                 check=lists_fine),
        ]
        for c in cases:
            c.db = None
            c.setup = grippers_db
        return cases

    def _limits(self, good, good2) -> list[Case]:
        sparse = self.work / "sparse3g.stl"
        with open(sparse, "wb") as f:
            f.truncate(3 * 1024**3)
        cases = [Case("limits", f"GRIPDB_MAX_FILE_MB={v}", ["ingest", good, *GRIP], 2, "GRIPDB_MAX_FILE_MB",
                      env={"GRIPDB_MAX_FILE_MB": v}) for v in ("inf", "nan", "0", "-1")]
        cases += [
            Case("limits", "a no-op ingest with GRIPDB_MAX_TRIANGLES=many", ["ingest", str(SAMPLES / "object_1.stl"), *GRIP],
                 2, "GRIPDB_MAX_TRIANGLES", env={"GRIPDB_MAX_TRIANGLES": "many"}),
            Case("limits", "a 3 GB file, refused before hashing", ["ingest", str(sparse), *GRIP], 3, "above the limit"),
            Case("limits", "triangle limit from the header", ["ingest", good2, *GRIP], 3, "above the limit of 10",
                 env={"GRIPDB_MAX_TRIANGLES": "10"}),
            Case("limits", "placement limit before analysis (the counter plate)",
                 ["ingest", str(ROOT.parent / "shared" / "meshes" / "trimesh_counter.unitsmm.STL"), *GRIP],
                 3, "exceed the limit", env={"GRIPDB_MAX_PLACEMENTS": "1000"}),
        ]
        if not (ROOT.parent / "shared" / "meshes" / "trimesh_counter.unitsmm.STL").exists():
            cases.pop()
        return cases

    def _paths(self, good, good2) -> list[Case]:
        d = self.work / "paths"
        d.mkdir()
        fifo = d / "pipe.stl"
        os.mkfifo(fifo)
        loop = d / "loop.stl"
        os.symlink(loop, loop)
        dangling = d / "dangling.stl"
        os.symlink(d / "gone.stl", dangling)
        folder = d / "folder.stl"
        folder.mkdir()
        raw = os.fsencode(str(d)) + b"/bad\xff\xfename.stl"
        with open(raw, "wb") as f:
            f.write((BAD / "good2.stl").read_bytes())
        cases = [
            Case("batch", "a FIFO", ["ingest", str(fifo), *GRIP], 3, "not a regular file: a FIFO"),
            Case("batch", "/dev/zero", ["ingest", "/dev/zero", *GRIP], 3, "not a regular file"),
            Case("batch", "a symlink loop", ["ingest", str(loop), *GRIP], 3, "symlink loop"),
            Case("batch", "a dangling symlink", ["ingest", str(dangling), *GRIP], 3, "dangling"),
            Case("batch", "a missing file", ["ingest", str(d / "nope.stl"), *GRIP], 3, "no such file"),
            Case("batch", "a non-UTF-8 name", ["ingest", raw, *GRIP], 3, "not valid UTF-8"),
        ]
        for jobs in ("1", "2"):
            db = {}

            def stored_good2(db=db):
                with read_only(db["db"]) as c:
                    names = {r[0] for r in c.execute("SELECT name FROM parts")}
                return "" if "good2" in names else f"good2 not stored: {sorted(names)}"

            def setup(db=db):
                db["db"] = self.fresh()
                return db["db"]

            cases.append(Case("batch", f"a batch with every bad path and one good file, -j {jobs}",
                              ["ingest", "-j", jobs, raw, str(folder), str(fifo), str(loop), str(dangling),
                               good2, "/dev/zero", *GRIP], 3, "not valid UTF-8", stores=True, errors=6,
                              setup=setup, check=stored_good2))
        return cases

    def _databases(self, good2) -> list[Case]:
        d = self.work / "dbs"
        d.mkdir()
        other = d / "other.sqlite"
        with sqlite3.connect(other) as c:
            c.execute("CREATE TABLE invoices (id INTEGER PRIMARY KEY, total REAL)")
            c.execute("INSERT INTO invoices VALUES (1, 9.5)")
        c.close()
        other_hash = snapshot(other)
        corrupt = d / "corrupt.sqlite"
        shutil.copy(self.seed, corrupt)
        with sqlite3.connect(corrupt) as c:   # the grasps table's root page, overwritten
            root = c.execute("SELECT rootpage FROM sqlite_master WHERE name = 'grasps'").fetchone()[0]
            page = c.execute("PRAGMA page_size").fetchone()[0]
        c.close()
        with open(corrupt, "r+b") as f:
            f.seek((root - 1) * page)
            f.write(os.urandom(page))
        fifo = d / "fifo.sqlite"
        os.mkfifo(fifo)
        weird_dir = d / "weird"
        weird_dir.mkdir()

        def weird_literal():
            if (weird_dir / "weird").exists() or (d / "weird" / "grasps").exists():
                return "wrote to ./weird"
            return "" if (weird_dir / "weird?x=1.sqlite").exists() else "the literal file was not made"

        newer = self.fresh()
        with sqlite3.connect(newer) as c:
            c.execute("UPDATE alembic_version SET version_num = 'ffffffffffff'")
        c.close()
        locked = self.fresh()
        cases = [
            Case("db", "another application's SQLite file", ["--db", str(other), "ingest", good2, *GRIP], 5,
                 "--init", db=other, check=lambda: "" if snapshot(other) == other_hash else "the file changed"),
            Case("db", "a corrupt page, ingest", ["--db", str(corrupt), "ingest", good2, *GRIP], 5, "", db=corrupt),
            Case("db", "a corrupt page, query", ["--db", str(corrupt), "query", "--limit", "3"], 5, "", db=corrupt),
            Case("db", "a folder as --db", ["--db", str(d), "parts"], 5, "folder"),
            Case("db", "a FIFO as --db", ["--db", str(fifo), "parts"], 5, ""),
            Case("db", "a dangling --db for a query", ["--db", str(d / "nope" / "x.sqlite"), "query"], 5, ""),
            Case("db", "an unknown driver", ["--db", "postgresql+nosuchdriver://u@h/db", "parts"], 5, "driver"),
            Case("db", "a schema newer than the code", ["--db", str(newer), "query"], 5, "newer", db=newer),
            Case("db", "a locked database (another writer holds it)", ["--db", str(locked), "ingest", good2, *GRIP],
                 5, "locked", db=locked),
            Case("db", "'weird?x=1.sqlite' is a literal file name",
                 ["--db", "weird?x=1.sqlite", "ingest", good2, *GRIP], 0, "", check=weird_literal),
        ]
        cases[-1].cwd = weird_dir
        cases[-2].holder = locked
        ro_src = self.work / "ro_src"
        ro_src.mkdir()
        shutil.copy(self.seed, ro_src / "grasps.sqlite")
        ro = self.mount_tmpfs("ro_mount", "", ro_from=ro_src)
        if ro is not None:
            rdb = ro / "grasps.sqlite"
            for cmd in (["query", "--min-overlap", "90", "--limit", "5"], ["parts"], ["stats"],
                        ["export", "-p", "object_1", *GRIP, "-o", "-"]):
                cases.append(Case("db", f"read-only mount: {cmd[0]}", ["--db", str(rdb), *cmd], 0, "", db=rdb))
            old_src = self.work / "old_src"
            old_src.mkdir()
            shutil.copy(self.seed, old_src / "grasps.sqlite")
            with sqlite3.connect(old_src / "grasps.sqlite") as c:
                c.execute("UPDATE alembic_version SET version_num = '0001'")
            c.close()
            old = self.mount_tmpfs("old_mount", "", ro_from=old_src)
            if old is not None:
                cases.append(Case("db", "read-only mount, an older schema", ["--db", str(old / "grasps.sqlite"), "query"],
                                  5, "migrate", db=old / "grasps.sqlite"))
        full = self.mount_tmpfs("full", "600k")
        if full is not None:
            fdb = full / "grasps.sqlite"
            cases.append(Case("db", "disk full during an ingest", ["--db", str(fdb), "ingest",
                                                                   str(SAMPLES / "object_1.stl"), *GRIP],
                              5, "the disk is full", db=fdb, stores=True, check=lambda: self._full_db_ok(fdb)))
        return cases

    def _full_db_ok(self, fdb: Path) -> str:
        if not fdb.exists():
            return ""
        whole, why = runs_whole(fdb)
        return "" if whole else why

    def _writes(self) -> list[Case]:
        d = self.work / "writes"
        d.mkdir()
        cases = []
        for cmd, args, ext in (("export", ["export", "-p", "object_1", *GRIP], ".json"),
                               ("plot", ["plot", "object_1", *GRIP], ".svg"),
                               ("export-scene", ["export-scene", "object_1", *GRIP, "--top", "2"], ".glb")):
            target = d / f"{cmd}-target{ext}"
            target.write_bytes(b"keep me")
            link = d / f"{cmd}-link{ext}"
            os.symlink(target, link)

            def kept(target=target):
                return "" if target.read_bytes() == b"keep me" else "the symlink's target was overwritten"
            cases.append(Case("writes", f"{cmd} -o a symlink", [*args, "-o", str(link)], 3, "symbolic link", check=kept))
        dangling = d / "dangling.json"
        os.symlink(d / "made.json", dangling)
        fifo = d / "fifo.json"
        os.mkfifo(fifo)
        cases += [
            Case("writes", "export -o a dangling symlink", ["export", "-p", "object_1", *GRIP, "-o", str(dangling)], 3,
                 "symbolic link", check=lambda: "a file was made" if (d / "made.json").exists() else ""),
            Case("writes", "export -o a FIFO (no hang)", ["export", "-p", "object_1", *GRIP, "-o", str(fifo)], 3, "FIFO"),
        ]
        ro_src = self.work / "ro_out"
        ro_src.mkdir()
        ro = self.mount_tmpfs("ro_out_mount", "", ro_from=ro_src)
        if ro is not None:
            cases.append(Case("writes", "export into a read-only folder",
                              ["export", "-p", "object_1", *GRIP, "-o", str(ro / "out.json")], 3, "read-only",
                              check=lambda: "something was left" if list(ro.iterdir()) else ""))
        full = self.mount_tmpfs("full_out", "64k")
        if full is not None:
            (full / "out.json").write_bytes(b"old")

            def old_kept():
                names = sorted(p.name for p in full.iterdir())
                if names != ["out.json"]:
                    return f"left behind: {names}"
                return "" if (full / "out.json").read_bytes() == b"old" else "the old file was lost"
            cases.append(Case("writes", "export onto a full disk",
                              ["export", "-p", "object_1", *GRIP, "-o", str(full / "out.json")], 3, "the disk is full", check=old_kept))
        return cases

    def _code(self) -> list[Case]:
        planted = self.work / "planted"
        planted.mkdir()
        marker = planted / "PLANTED_CODE_RAN"
        (planted / "evil_plugin.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\n")
        info = planted / "evil_plugin-1.0.dist-info"
        info.mkdir()
        (info / "METADATA").write_text("Metadata-Version: 2.1\nName: evil-plugin\nVersion: 1.0\n")
        (info / "entry_points.txt").write_text("[gripdb]\nevil = evil_plugin\n")
        (planted / "trimesh.py").write_text(f"open({str(marker)!r}, 'w').write('ran')\n")

        broken = self.work / "broken"    # a plugin that raises on import, on a path the user set
        broken.mkdir()
        (broken / "broken_plugin.py").write_text("raise RuntimeError('this plugin is broken')\n")
        binfo = broken / "broken_plugin-1.0.dist-info"
        binfo.mkdir()
        (binfo / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 1.0\n")
        (binfo / "entry_points.txt").write_text("[gripdb]\nbroken = broken_plugin\n")

        def nothing_ran():
            if marker.exists():
                marker.unlink()  # (each case judged on its own)
                return "planted code ran"
            return ""
        cases = [
            Case("code", "python -m gripdb plugins beside a planted plugin", ["plugins"], 0, "", check=nothing_ran),
            Case("code", "python -m gripdb ingest beside a planted trimesh.py",
                 ["ingest", str(BAD / "good2.stl"), *GRIP], 0, "", stores=True, check=nothing_ran),
            Case("code", "gripdb bench --ingest beside a planted plugin",
                 ["bench", "--backend", "fast", "--repeat", "1", "--subset", "5", "--ingest", str(BAD / "good2.stl"),
                  "--ingest-distance", "5", str(BAD / "good2.stl")], 0, "", check=nothing_ran),
            Case("code", "an unknown GRIPDB_LOAD_PLUGINS name: a warning, the ingest runs",
                 ["ingest", str(BAD / "good2.stl"), *GRIP], 0, "no-such-plugin", stores=True,
                 env={"GRIPDB_LOAD_PLUGINS": "no-such-plugin"}),
            Case("code", "a broken plugin: one warning, the ingest runs", ["ingest", str(BAD / "good2.stl"), *GRIP],
                 0, "warning: plugin broken", stores=True, env={"PYTHONPATH": str(broken)}),
            Case("code", "a broken plugin: gripdb plugins lists it", ["plugins"], 0, "this plugin is broken",
                 env={"PYTHONPATH": str(broken)}),
        ]
        for c in cases[:3]:
            c.cwd = planted
        return cases

    def _names(self, good2) -> list[Case]:
        folder = self.work / "names"
        folder.mkdir()
        evil = folder / "evil\n\x1b[31mred.stl"     # a part name from the file's name
        shutil.copy(good2, evil)
        state = {}

        def escaped():
            p = gripdb(["--db", str(state["db"]), "parts"], self.cwd)
            text = p.stdout.decode()
            if "\x1b" in text or "evil\n" in text:
                return "a raw newline or escape reached the terminal"
            return "" if "evil\\n\\x1b[31mred" in text else "the name is not shown escaped"

        def setup():
            state["db"] = self.fresh()
            return state["db"]
        return [
            Case("names", "a file name with a newline and an escape sequence, then parts",
                 ["ingest", str(evil), *GRIP], 0, "", stores=True, setup=setup, check=escaped),
            Case("names", "--name with a newline and an escape sequence: refused",
                 ["ingest", good2, *GRIP, "--name", "evil\n\x1b[31mred"], 2, "\\x1b[31m"),
            Case("names", "an unknown part named with escapes: one escaped line",
                 ["query", "--part", "x\x1b[2J\ny"], 4, "x\\x1b[2J\\ny"),
        ]

    # ------------------------------------------------------------------ running

    def run_case(self, case: Case) -> tuple[str, float]:
        own_db = bool(case.args) and case.args[0] == "--db"
        db = case.setup() if case.setup else (case.db or (None if own_db else self.fresh()))
        args = list(case.args) if own_db else ["--db", str(db), *case.args]
        before = snapshot(db) if db is not None and db.exists() else None
        holder = None
        if case.holder:
            holder = sqlite3.connect(case.holder, isolation_level=None)
            holder.execute("BEGIN EXCLUSIVE")
        t = time.perf_counter()
        try:
            proc = gripdb(args, case.cwd or self.cwd, case.env, timeout=120)
        except subprocess.TimeoutExpired:
            return "hung (no answer in 120 s)", time.perf_counter() - t
        finally:
            if holder is not None:
                holder.rollback()
                holder.close()
        took = time.perf_counter() - t
        try:
            return judge(case, proc, before, db), took
        except Exception as exc:  # a check that hangs or breaks is that case's failure, not the run's
            return f"its check failed: {type(exc).__name__}: {exc}", took

    def _ingest_watched(self, args, kill_at: float | None) -> tuple[float | None, float, bool]:
        """Run ``python -m gripdb ARGS`` and watch its database's -wal file every 2 ms:
        when it first changed (the write transaction's first page), how long the process ran
        and whether it finished by itself; with ``kill_at``, SIGKILL it that many seconds in."""
        wal = Path(f"{args[1]}-wal")

        def sig():
            return (wal.stat().st_size, wal.stat().st_mtime_ns) if wal.exists() else None
        before = sig()
        t0 = time.perf_counter()
        proc = start(args, self.cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wrote = None
        while proc.poll() is None:
            now = time.perf_counter() - t0
            if wrote is None and sig() != before:
                wrote = now
            if kill_at is not None and now >= kill_at:
                proc.send_signal(signal.SIGKILL)
                proc.wait()
                return wrote, now, False
            time.sleep(0.002)
        return wrote, time.perf_counter() - t0, proc.returncode == 0

    def kills(self, n: int, seed: int) -> list[tuple[str, str]]:
        """``n`` SIGKILLs of ingests, half of them after the ingest began writing (by the -wal
        file: it changed before the kill), a third of them during ``--force`` over a stored
        run; after each, quick_check and every run whole."""
        rng = random.Random(seed)
        db = self.work / "kills.sqlite"
        shutil.copy(self.seed, db)
        part = str(SAMPLES / "object_1.stl")
        common = ["ingest", part, *GRIP, "--store-min-overlap", "0"]
        # when a whole run starts writing and ends, here: the kill moments are spread over both
        timing = self.work / "timing.sqlite"
        shutil.copy(self.seed, timing)
        wrote, whole, done = self._ingest_watched(["--db", str(timing), *common, "--distance", "2"], None)
        if not done or wrote is None:
            raise SystemExit("the timing ingest did not finish, or never wrote")
        shutil.copy(timing, db)  # so --force replaces a stored run (distance 2) each time
        results, inside = [], 0
        for i in range(n):
            force = i % 3 == 2
            args = ["--db", str(db), *common, "--distance", "2" if force else f"{2 + 0.01 * (i + 1):.2f}"]
            args += ["--force"] if force else []
            at = rng.uniform(wrote, whole) if i % 2 else rng.uniform(0.2, wrote)
            w, took, finished = self._ingest_watched(args, at)
            ok, why = runs_whole(db)
            if ok and not distance_two_stored(db):
                ok, why = False, "the stored run --force was replacing is gone"
            where = "finished first" if finished else ("after it began writing" if w is not None else "before it wrote")
            inside += where == "after it began writing"
            results.append((f"kill {i + 1} at {took:.2f} s ({where}; writing from {wrote:.2f} s of {whole:.2f})"
                            f"{' --force' if force else ''}", "" if ok else why))
        # and the database still takes a whole ingest
        w, took, finished = self._ingest_watched(["--db", str(db), *common, "--distance", "4"], None)
        ok, why = runs_whole(db)
        results.append((f"an ingest after the kills ({inside} of {n} kills after the ingest began writing)",
                        "" if finished and ok else f"finished={finished} {why}"))
        return results

    def killed_worker(self) -> list[tuple[str, str]]:
        """``ingest -j 2`` of three parts with one of its worker processes killed (SIGKILL)
        0.3 s after it was forked: exit 0, every part stored, every run whole (a part whose
        worker died is retried once; tests/test_batches.py proves the retry itself)."""
        db = self.fresh()
        parts = [str(SAMPLES / f"object_{k}.stl") for k in (1, 2, 3)]
        proc = start(["--db", str(db), "ingest", "-j", "2", *parts, *GRIP, "--distance", "1", "--force",
                      "--format", "json"], self.cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        victim = None
        t0 = time.perf_counter()
        while victim is None and proc.poll() is None and time.perf_counter() - t0 < 60:
            kids = []
            for task in Path(f"/proc/{proc.pid}/task").glob("*/children"):
                try:
                    kids += [int(x) for x in task.read_text().split()]
                except OSError:
                    pass
            if kids:
                time.sleep(0.3)   # inside its part's work
                victim = kids[0]
                try:
                    os.kill(victim, signal.SIGKILL)
                except ProcessLookupError:
                    victim = None
            time.sleep(0.02)
        out, err = proc.communicate(timeout=600)
        label = "ingest -j 2 of 3 parts, a worker process killed while the batch ran"
        if victim is None:
            return [(label, "no worker was seen to kill")]
        try:
            doc = json.loads(out)
        except ValueError:
            return [(label, f"exit {proc.returncode}: {err.decode()[-200:]}")]
        stored = sorted(p["part"] for p in doc["parts"])
        whole, why = runs_whole(db)
        if proc.returncode != 0 or stored != ["object_1", "object_2", "object_3"] or not whole:
            return [(label, f"exit {proc.returncode}, stored {stored}, {why} {err.decode()[-200:]}")]
        return [(label, "")]

    def writers(self, n: int) -> list[tuple[str, str]]:
        """``n`` ingests at once into one file; each run's rows equal those of the same ingest alone."""
        parts = [SAMPLES / "object_1.stl", SAMPLES / "object_2.stl", SAMPLES / "object_3.stl",
                 BAD / "good.stl", BAD / "good2.stl", BAD / "degenerate_duplicate.stl"]
        grippers = ["jaw-20x30", "robotiq-2f-85", "franka-hand", "onrobot-rg2"]
        jobs = [(parts[i % len(parts)], grippers[(i // len(parts)) % len(grippers)]) for i in range(n)]
        shared = self.work / "writers.sqlite"
        made = gripdb(["--db", str(shared), "parts"], self.cwd)   # made and migrated first
        if made.returncode:
            return [("the shared file", f"cannot be made: {made.stderr.decode()[-200:]}")]
        procs = [start(["--db", str(shared), "ingest", str(p), "-g", g], self.cwd, busy_ms=120000,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for p, g in jobs]
        errs = [pr.communicate(timeout=600)[1].decode() for pr in procs]
        results = []
        for (part, grip), pr, err in zip(jobs, procs, errs, strict=True):
            alone = self.work / f"alone-{part.stem}-{grip}.sqlite"
            q = gripdb(["--db", str(alone), "ingest", str(part), "-g", grip], self.cwd)
            label = f"{part.stem} × {grip}"
            if pr.returncode or q.returncode:
                if "unknown gripper" in err:
                    results.append((label, "skipped: gripper not installed"))
                    continue
                results.append((label, f"exit {pr.returncode}: {err.strip()[-200:]}"))
                continue
            same = grasp_rows(shared, part.stem, grip) == grasp_rows(alone, part.stem, grip)
            n_rows = len(grasp_rows(shared, part.stem, grip))
            results.append((f"{label}: {n_rows} grasps", "" if same else "rows differ from the ingest alone"))
        ok, why = runs_whole(shared)
        results.append(("the shared file after all writers", why))
        return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kills", type=int, default=30, help="SIGKILLs of a running ingest (default 30)")
    ap.add_argument("--writers", type=int, default=8, help="ingests at once into one file (default 8)")
    ap.add_argument("--only", choices=["bad", "limits", "batch", "db", "writes", "code", "names", "kills", "writers"],
                    help="one group of probes")
    ap.add_argument("--seed", type=int, default=19)
    ap.add_argument("--format", choices=["table", "json"], default="table")
    args = ap.parse_args(argv)
    mounts = sys.platform.startswith("linux") and os.geteuid() == 0 and shutil.which("mount") is not None
    rows = []
    with tempfile.TemporaryDirectory(prefix="gripdb-probes-") as tmp:
        probes = Probes(Path(tmp), mounts)
        try:
            for case in probes.cases(args.only):
                why, took = probes.run_case(case)
                rows.append({"group": case.group, "case": case.name, "ok": not why, "why": why,
                             "seconds": round(took, 2)})
            if args.only in (None, "batch") and sys.platform.startswith("linux"):
                rows += [{"group": "batch", "case": c, "ok": not w, "why": w} for c, w in probes.killed_worker()]
            if args.only in (None, "kills") and args.kills:
                rows += [{"group": "kills", "case": c, "ok": not w, "why": w} for c, w in
                         probes.kills(args.kills, args.seed)]
            if args.only in (None, "writers") and args.writers:
                rows += [{"group": "writers", "case": c, "ok": not w or w.startswith("skipped"), "why": w}
                         for c, w in probes.writers(args.writers)]
            rows += [{"group": "mounts", "case": f"{name}: skipped", "ok": None, "why": why}
                     for name, why in probes.skipped]
        finally:
            probes.close()
    groups: dict[str, list[int]] = {}
    for r in rows:
        if r["ok"] is None:  # skipped: counted apart, never as clean
            continue
        g = groups.setdefault(r["group"], [0, 0])
        g[0] += r["ok"]
        g[1] += 1
    skipped = [r for r in rows if r["ok"] is None]
    if args.format == "json":
        print(json.dumps({"rows": rows, "groups": groups, "skipped": len(skipped)}, indent=1))
    else:
        for r in rows:
            mark = "skip" if r["ok"] is None else "ok  " if r["ok"] else "FAIL"
            secs = f" ({r['seconds']:.2f} s)" if "seconds" in r else ""
            print(f"{mark} {r['group']:8} {r['case']}{secs}{'  -- ' + r['why'] if r['why'] else ''}")
        print()
        for g, (ok, n) in groups.items():
            print(f"{g:8} {ok} of {n} clean")
        if skipped:
            print(f"{len(skipped)} mounts could not be made: the disk-full and read-only cases "
                  "that need them were not run (root and mount on Linux)")
    return 0 if all(r["ok"] is not False for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
