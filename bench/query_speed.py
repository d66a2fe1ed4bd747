"""How fast stored grasps come back: a database holding every sample × 3 grippers, then
filtered queries timed in one process (best of N, after one warm-up).

    python bench/query_speed.py [--db PATH] [--repeat 20]

Prints a markdown table (query, grasps returned, best and median ms) and the query plan
SQLite uses for the grasp lookup.
"""

from __future__ import annotations

import argparse
import statistics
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


def main(argv=None) -> int:
    from gripdb import api
    from gripdb.grippers import Gripper, rectangle
    from gripdb.plugins import Entry, get_registry
    from gripdb.store import open_store

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", default=None, help="database file (default: a temporary one)")
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args(argv)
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
