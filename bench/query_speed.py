"""How fast stored grasps come back: a database holding every sample × 3 grippers, then
filtered queries timed in one process (best of N, after one warm-up).

    python bench/query_speed.py [--db PATH] [--repeat 20]

Prints a markdown table (query, grasps returned, best and median ms) and the query plan
SQLite uses for the grasp lookup.

With ``--latency DB --part NAME`` it times ``gripdb query`` as a user runs it instead: a
fresh process each time (start and imports included), ``--limit 5`` and the whole answer
as JSONL, best and median wall time of ``--repeat`` runs with the CPU seconds of the best,
the JSONL's peak RSS, and the floors beside them (an empty Python, the imports of each
read path, the select from Python's sqlite3), and the same five records through the full
read path (gripdb.answers) for the ratio.  ``--big N`` first copies DB's candidates (synthetic rows,
real runs) until it holds N and times that copy::

    python bench/query_speed.py --latency plate.sqlite --part trimesh_counter.unitsmm
    python bench/query_speed.py --latency plate.sqlite --part trimesh_counter.unitsmm \
        --big 10000000 --keep big.sqlite
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

QUERIES = [
    ("object_1, jaw-20x30, >= 100 %", dict(part="object_1", gripper="jaw-20x30", min_overlap=100)),
    ("object_1, jaw-20x30, >= 90 %, limit 100", dict(part="object_1", gripper="jaw-20x30", min_overlap=90, limit=100)),
    ("object_1, pad-16x22, >= 90 %, spacing 10, 1 per point",
     dict(part="object_1", gripper="pad-16x22", min_overlap=90,
          filters={"spacing": 10.0, "rotations-per-point": 1})),
    ("object_3, all grippers, >= 95 %, max 5 per pair",
     dict(part="object_3", min_overlap=95, filters={"max-points": 5})),
    ("all parts, jaw-40x20, >= 100 %, limit 50", dict(gripper="jaw-40x20", min_overlap=100, limit=50)),
]


def _timed(cmd: list[str], repeat: int, out=subprocess.DEVNULL) -> tuple[float, float, float]:
    """Best and median wall seconds of ``cmd`` (a fresh process each run) and the CPU
    seconds (user + system) of the best run."""
    runs = []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=out, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        runs.append((wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime))
    best = min(runs)
    return best[0], statistics.median(w for w, _ in runs), best[1]


def _peak_mb(cmd: list[str]) -> float:
    """Peak RSS (MB) of ``cmd`` and its own children together (a large JSONL answer is
    made by two processes), sampled every 20 ms from /proc; elsewhere the peak of the
    largest process, measured by a helper process of its own."""
    if not Path("/proc/self/task").exists():
        code = ("import resource, subprocess, sys, json\n"
                "subprocess.run(json.loads(sys.argv[1]), check=True, stdout=subprocess.DEVNULL,"
                " stderr=subprocess.DEVNULL)\n"
                "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n")
        return int(subprocess.run([sys.executable, "-c", code, json.dumps(cmd)], check=True,
                                  capture_output=True, text=True).stdout) / 1024

    def rss_kb(pid: int) -> int:
        try:
            with open(f"/proc/{pid}/status") as fh:
                return next((int(line.split()[1]) for line in fh if line.startswith("VmRSS")), 0)
        except OSError:
            return 0

    def children(pid: int) -> list[int]:
        try:
            with open(f"/proc/{pid}/task/{pid}/children") as fh:
                return [int(k) for k in fh.read().split()]
        except OSError:
            return []

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    peak = 0
    while proc.poll() is None:
        peak = max(peak, rss_kb(proc.pid) + sum(rss_kb(k) for k in children(proc.pid)))
        time.sleep(0.02)
    if proc.returncode:
        raise subprocess.CalledProcessError(proc.returncode, cmd)
    return peak / 1024


def latency(db: str, part: str, repeat: int, whole: bool = True, threshold: float = 90.0) -> None:
    """``gripdb query`` in fresh processes on ``db``, beside its floors (a markdown table)."""
    import sqlite3

    scale = importlib.util.spec_from_file_location("gripdb_bench_scale", ROOT / "bench" / "scale.py")
    mod = importlib.util.module_from_spec(scale)
    scale.loader.exec_module(mod)
    con = sqlite3.connect(db)
    stored = con.execute("SELECT count(*) FROM grasps").fetchone()[0]
    run_id = con.execute("SELECT max(r.id) FROM runs r JOIN analyses a ON r.analysis_id = a.id "
                         "JOIN part_names n ON n.part_id = a.part_id WHERE n.name = ?", (part,)).fetchone()[0]
    con.close()
    query = [sys.executable, "-m", "gripdb", "-q", "--db", db, "query", "--part", part,
             "--min-overlap", str(threshold)]
    rows = [
        ("`python -c pass`", [sys.executable, "-c", "pass"]),
        ("imports of the quick path (click, sqlite3, orjson)",
         [sys.executable, "-c", "import click, sqlite3, orjson"]),
        ("imports of the full path (numpy, sqlalchemy.orm, click, orjson)",
         [sys.executable, "-c", "import numpy, sqlalchemy.orm, click, orjson"]),
        ("the select from sqlite3, LIMIT 5 (process)",
         [sys.executable, "-c", f"import sqlite3; sqlite3.connect({db!r}).execute("
                                f"{mod.select_sql(run_id, threshold, 5)!r}).fetchall()"]),
        ("`query --limit 5`", [*query, "--limit", "5"]),
        ("`query --limit 5 --format jsonl`", [*query, "--limit", "5", "--format", "jsonl"]),
        ("the same 5 records through the full path (gripdb.answers, SQLAlchemy and numpy)",
         [sys.executable, "-c", "import orjson; from gripdb.answers import query; from gripdb.store import "
                                f"open_store; print(orjson.dumps([g.to_dict() for g in query(open_store("
                                f"{db!r}, readonly=True), part={part!r}, min_overlap={threshold!r}, limit=5)]))"]),
    ]
    rows.append(("`query --limit 5 --order security --format json` (one run: on its lever index)",
                 [*query, "--limit", "5", "--order", "security", "--format", "json"]))
    print(f"database: {db} ({stored:,} stored candidates; part {part}, run {run_id})\n")
    print("| what | best s | median s | CPU s (best run) | peak MB |\n|---|---|---|---|---|")
    for label, cmd in rows:
        best, med, cpu = _timed(cmd, repeat)
        print(f"| {label} | {best:.3f} | {med:.3f} | {cpu:.3f} |  |")
    if whole:  # (not on a grown copy: it reads every row of the part)
        # one process and two, alternated run by run (this machine's speed drifts)
        pair = {"`query --format jsonl -j 1` (the whole answer, one process)": [*query, "--format", "jsonl", "-j", "1"],
                "`query --format jsonl` (the whole answer; two processes)": [*query, "--format", "jsonl"]}
        runs: dict[str, list] = {k: [] for k in pair}
        for _ in range(max(1, repeat // 4)):
            for label, cmd in pair.items():
                runs[label].append(_timed(cmd, 1))
        for label, cmd in pair.items():
            best = min(runs[label])
            med = statistics.median(r[0] for r in runs[label])
            print(f"| {label} | {best[0]:.3f} | {med:.3f} | {best[2]:.3f} | {_peak_mb(cmd):.0f} |")
        one, two = (statistics.median(r[0] for r in v) for v in runs.values())
        print(f"\nthe whole answer in two processes: {two / one:.2f}× the time of one "
              f"(medians of {len(runs[next(iter(pair))])} alternated runs)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", default=None, help="database file (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--latency", default=None, metavar="DB",
                    help="time fresh 'gripdb query' processes on this SQLite file instead")
    ap.add_argument("--part", default=None, help="with --latency: the part to query")
    ap.add_argument("--big", type=int, default=None, metavar="N",
                    help="with --latency: time a copy of DB grown to N candidates (without the whole answer)")
    ap.add_argument("--keep", default=None, metavar="PATH", help="with --big: write the copy here and keep it")
    args = ap.parse_args(argv)
    if args.latency:
        if not args.part:
            ap.error("--latency needs --part")
        db = args.latency
        if args.big:
            scale = importlib.util.spec_from_file_location("gripdb_bench_scale", ROOT / "bench" / "scale.py")
            mod = importlib.util.module_from_spec(scale)
            scale.loader.exec_module(mod)
            db = args.keep or str(Path(tempfile.mkdtemp()) / "big.sqlite")
            if not (args.keep and Path(db).exists()):
                mod.grow(args.latency, db, args.big)
        latency(db, args.part, args.repeat, whole=not args.big)
        return 0
    return speed(args)


def speed(args) -> int:
    from gripdb import api
    from gripdb.grippers import Gripper, rectangle
    from gripdb.plugins import Entry, get_registry
    from gripdb.store import open_store

    db = args.db or str(Path(tempfile.mkdtemp()) / "bench.sqlite")
    reg = get_registry()
    for g in (Gripper("pad-16x22", rectangle(16, 22), opening_max=120), Gripper("jaw-40x20", rectangle(40, 20))):
        reg.entries["gripper"][g.name] = Entry("gripper", g.name, g, "bench")
    store = open_store(db)
    t0 = time.perf_counter()
    for part in sorted((ROOT / "samples").glob("object_*.stl")):
        for grip in ("jaw-20x30", "pad-16x22", "jaw-40x20"):
            api.ingest(store, str(part), grip, registry=reg)
    print(f"database: {db} (filled in {time.perf_counter() - t0:.1f} s)\n")
    print("| query | grasps | best ms | median ms |\n|---|---|---|---|")
    for label, kw in QUERIES:
        api.query(store, registry=reg, **kw)  # warm-up
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            n = len(api.query(store, registry=reg, **kw))
            times.append(1e3 * (time.perf_counter() - t))
        print(f"| {label} | {n} | {min(times):.1f} | {statistics.median(times):.1f} |")
    with store.engine.connect() as c:
        plan = c.exec_driver_sql(
            "EXPLAIN QUERY PLAN SELECT * FROM grasps WHERE run_id IN (1, 2) AND min_overlap >= 90"
        ).fetchall()
    print("\nplan: " + "; ".join(str(r[-1]) for r in plan))
    store.dispose()
    return 0


if __name__ == "__main__":
    sys.exit(main())
