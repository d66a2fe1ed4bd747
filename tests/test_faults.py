"""Fault injection: an ingest killed (SIGKILL) at random points inside its write
transaction leaves the database whole: the run and all its grasps, or nothing of it; the
file passes ``quick_check``; a re-ingest completes.

Each ingest runs in a forked child (gripdb already imported: a child costs the ingest, not
Python's start): it counts the SQL statements SQLite runs (a trace callback on every
connection, no hook in gripdb) from the first ``BEGIN IMMEDIATE`` on and kills itself at
the N-th.  ``GRIPDB_TEST_KILLS`` sets how many random points (default 4).
"""

from __future__ import annotations

import os
import random
import signal
import sqlite3
from pathlib import Path

from conftest import SAMPLES

PART = str(SAMPLES / "object_2.stl")


def child(kill_at: int, db: Path, counted: Path) -> int:
    """Ingest PART into ``db`` in a forked process killed at statement ``kill_at`` (0:
    never, -1: as the COMMIT starts); its wait status.  A finished child writes its statement count to ``counted``."""
    pid = os.fork()
    if pid:
        return os.waitpid(pid, 0)[1]
    try:  # the child: never back into pytest
        import sqlalchemy as sa
        from sqlalchemy import event

        from gripdb import api, open_store

        state = {"inside": False, "n": 0}

        def trace(sql):
            if sql.startswith("BEGIN IMMEDIATE"):
                state["inside"] = True
            if state["inside"]:
                state["n"] += 1
                if state["n"] == kill_at or (kill_at == -1 and sql.startswith("COMMIT")):
                    os.kill(os.getpid(), signal.SIGKILL)

        event.listen(sa.pool.Pool, "connect", lambda dbapi_conn, _rec: dbapi_conn.set_trace_callback(trace))
        store = open_store(f"sqlite:///{db}")
        api.ingest(store, PART, "jaw-20x30", jobs=1)
        store.dispose()
        counted.write_text(str(state["n"]))
        os._exit(0)
    except BaseException:
        os._exit(3)


def state(db: Path) -> tuple[str, dict[str, list[tuple]]]:
    """``quick_check``'s answer and, per part name, for each of its analyses: its faces,
    surfaces, pairs and poses rows and the grasp count of each of its runs."""
    count = "(SELECT count(*) FROM {t} x WHERE x.analysis_id = a.id)"
    with sqlite3.connect(db) as c:
        check = c.execute("PRAGMA quick_check").fetchone()[0]
        rows = c.execute(
            "SELECT p.name, " + ", ".join(count.format(t=t) for t in ("faces", "surfaces", "pairs", "poses"))
            + ", (SELECT group_concat(n) FROM (SELECT (SELECT count(*) FROM grasps g WHERE g.run_id = r.id) n"
            "  FROM runs r WHERE r.analysis_id = a.id ORDER BY r.id))"
            " FROM parts p LEFT JOIN analyses a ON a.part_id = p.id ORDER BY p.id, a.id").fetchall()
    c.close()
    parts: dict[str, list[tuple]] = {}
    for name, *counts in rows:
        parts.setdefault(name, []).append(tuple(counts))
    return check, parts


def test_a_killed_ingest_is_whole_or_nothing(tmp_path):
    from gripdb import api, open_store

    db = tmp_path / "faults.sqlite"
    store = open_store(f"sqlite:///{db}")
    api.ingest(store, str(SAMPLES / "object_1.stl"), "jaw-20x30", jobs=1)  # earlier data
    store.dispose()
    _, before = state(db)

    ref = tmp_path / "ref.sqlite"
    ref.write_bytes(db.read_bytes())
    counted = tmp_path / "count"
    assert child(0, ref, counted) == 0  # a whole ingest: how many statements, what it stores
    total = int(counted.read_text())
    whole = state(ref)[1]["object_2"]
    assert total > 3 and len(whole) == 1 and all(whole[0]), whole

    rng = random.Random(19)
    points = sorted(rng.sample(range(1, total + 1), min(total, int(os.environ.get("GRIPDB_TEST_KILLS", "4")))))
    points[-1] = -1  # and at the COMMIT itself
    for n in points:
        status = child(n, db, counted)
        assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL, (n, status)
        check, runs = state(db)
        assert check == "ok", (n, check)
        assert runs["object_1"] == before["object_1"], n  # earlier data untouched
        assert runs.get("object_2", []) in ([], whole), (n, runs)  # all of the run, or none
    assert child(0, db, counted) == 0  # a re-ingest completes (or finds the run a kill let commit)
    check, runs = state(db)
    assert check == "ok" and runs["object_2"] == whole and runs["object_1"] == before["object_1"]
