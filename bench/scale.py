"""Catalogue scale, as ratios in one run: ingest throughput (Dask LocalCluster vs ``-j 2``
vs ``-j 1``, into SQLite and PostgreSQL), database bytes per stored candidate, and query
latency on the result and on a large database, each beside the bare select as the floor.

    python bench/scale.py                          # 200 catalogue parts x 2 grippers, 10M rows
    python bench/scale.py --parts 1000 --plate ../shared/meshes/trimesh_counter.unitsmm.STL
    python bench/scale.py --quick                  # 24 parts, 1M rows: a smoke run
    python bench/scale.py --postgres postgresql+psycopg://USER@HOST/DB   # also into PostgreSQL
    python bench/scale.py --parts 1000 --ingest-only --rounds 2     # the ingest table alone

The ingests are interleaved (``--rounds`` times -j 2 then Dask, -j 1 once), so load from
elsewhere on the machine falls on both; each ratio is to the -j 2 of the same round, as the
median and the spread over the rounds.  Every query figure is a wall time of a fresh
``gripdb`` process (start included), the best of ``--repeat``; "floor" is the same SELECT run by Python's sqlite3 module in a fresh
process (start included) and alone in-process.  The large database copies the catalogue's
stored rows until it holds ``--big`` candidates (synthetic rows, real runs).  With
``--plate`` the 84k-triangle plate is ingested at ``--distance 1`` and its >= 90 % answer
is written as JSONL (wall and peak memory of the process).  Machine-dependent: run on an
idle machine; the ratios travel better than the seconds.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

HERE = Path(__file__).resolve().parent
GRIPDB = [sys.executable, "-m", "gripdb"]


def _catalogue():
    spec = importlib.util.spec_from_file_location("gripdb_bench_catalogue", HERE / "catalogue.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(GRIPDB + args, check=True, capture_output=True, **kw)


def wall(cmd: list[str], repeat: int) -> float:
    """Best wall time of ``cmd`` (a fresh process each time), output discarded."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        best = min(best, time.perf_counter() - t)
    return best


def peak(cmd: list[str]) -> tuple[float, float, int]:
    """Wall seconds, peak RSS (MB) and output lines of ``cmd``, measured by a helper process."""
    code = (
        "import resource, subprocess, sys, time, json\n"
        "t = time.perf_counter()\n"
        "p = subprocess.Popen(json.loads(sys.argv[1]), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)\n"
        "n = 0\n"
        "while chunk := p.stdout.read(1 << 20):\n"
        "    n += chunk.count(10)\n"
        "assert p.wait() == 0\n"
        "print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, n)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, json.dumps(cmd)], check=True, capture_output=True,
                         text=True).stdout.split()
    return float(out[0]), int(out[1]) / 1024, int(out[2])


def select_sql(run_id: int, threshold: float, limit: int | None) -> str:
    return ("SELECT id, run_id, pair_idx, reversed, x, y, angle_deg, overlap_a, overlap_b, min_overlap, "
            f"width, coalesce(collision, -1) FROM grasps WHERE run_id IN ({run_id}) AND "
            f"(collision IS NULL OR collision = 0) AND min_overlap >= {threshold} - 1e-09 "
            "ORDER BY min_overlap DESC, run_id, pair_idx, id" + (f" LIMIT {limit}" if limit else ""))


def floor(db: str, sql: str, repeat: int) -> tuple[float, float]:
    """The select in a fresh Python process with sqlite3 (start included), and alone."""
    cmd = [sys.executable, "-c", f"import sqlite3; sqlite3.connect({db!r}).execute({sql!r}).fetchall()"]
    proc = wall(cmd, repeat)
    con = sqlite3.connect(db)
    best = float("inf")
    for _ in range(max(3, repeat)):
        t = time.perf_counter()
        con.execute(sql).fetchall()
        best = min(best, time.perf_counter() - t)
    con.close()
    return proc, best


def answering(db: str) -> list[tuple[str, int, int]]:
    """(part, run, grasps) of each stored run, most grasps first."""
    con = sqlite3.connect(db)
    rows = con.execute(
        "SELECT p.name, r.id, count(g.id) FROM runs r JOIN analyses a ON r.analysis_id = a.id "
        "JOIN parts p ON a.part_id = p.id JOIN grippers gr ON r.gripper_id = gr.id "
        "LEFT JOIN grasps g ON g.run_id = r.id GROUP BY r.id ORDER BY count(g.id) DESC").fetchall()
    con.close()
    return rows


def fresh_pg(url: str) -> tuple[str, callable]:
    import sqlalchemy as sa

    admin = sa.create_engine(url, isolation_level="AUTOCOMMIT")
    name = "bench_" + uuid.uuid4().hex[:10]
    with admin.connect() as c:
        c.exec_driver_sql(f'CREATE DATABASE "{name}"')

    def drop():
        with admin.connect() as c:
            c.exec_driver_sql(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        admin.dispose()

    return sa.engine.make_url(url).set(database=name).render_as_string(hide_password=False), drop


#: the executors compared, in the order each round runs them
MODES = [("-j 2", ["-j", "2"]), ("dask LocalCluster, 2 workers", ["-j", "2", "--executor", "dask"]),
         ("-j 1", ["-j", "1"])]


def ingest_table(manifest: Path, work: Path, items: int, postgres: str | None, rounds: int = 1,
                 databases: tuple[str, ...] = ("sqlite", "postgresql")) -> tuple[list, str]:
    """Parts/s of each executor into each database, the executors interleaved (``rounds``
    times -j 2, dask, -j 1 in turn, -j 1 in the first round only: other load on the machine
    then falls on the compared pair alike); each executor's ratios are to the -j 2 of its
    own round, given as the median and the spread over the rounds.  Returns the rows and
    a SQLite result."""
    import statistics

    rows, result = [], None
    for db in [d for d in databases if d == "sqlite" or postgres]:
        runs: dict[str, list[dict]] = {label: [] for label, _ in MODES}
        for rnd in range(rounds):
            for label, extra in MODES:
                if label == "-j 1" and rnd > 0:
                    continue
                drop = None
                if db == "sqlite":
                    path = work / f"ingest-{db}-{rnd}-{extra[-1]}.sqlite"
                    path.unlink(missing_ok=True)
                    url = f"sqlite:///{path}"
                else:
                    url, drop = fresh_pg(postgres)
                try:
                    t = time.perf_counter()
                    run(["-q", "--db", url, "ingest", "--manifest", str(manifest), *extra])
                    secs = time.perf_counter() - t
                    stats = json.loads(run(["--db", url, "stats", "--format", "json"]).stdout)
                finally:
                    if drop is not None:
                        drop()
                grasps = stats["totals"]["grasps"]
                runs[label].append({"seconds": secs, "rate": items / secs, "candidates": grasps,
                                    "bytes": stats.get("storage_bytes")})
                print(f"  {db} round {rnd + 1}: {label}: {secs:.1f} s, {items / secs:.2f} parts/s",
                      file=sys.stderr, flush=True)
                if db == "sqlite" and result is None:
                    result = str(path)
        j2 = [r["rate"] for r in runs["-j 2"]]
        j1 = runs["-j 1"][0]["rate"]
        for label, _ in MODES:
            got = runs[label]
            vs2 = [r["rate"] / j2[i] for i, r in enumerate(got)]
            last = got[-1]
            rows.append({
                "database": db, "executor": label,
                "seconds": " / ".join(f"{r['seconds']:.1f}" for r in got),
                "parts/s": " / ".join(f"{r['rate']:.2f}" for r in got),
                "vs -j 1": round(statistics.median(r["rate"] for r in got) / j1, 2),
                "vs -j 2 (median)": round(statistics.median(vs2), 2),
                "vs -j 2 (spread)": f"{min(vs2):.2f}-{max(vs2):.2f}" if len(vs2) > 1 else "",
                "candidates": last["candidates"],
                "bytes/candidate": round(last["bytes"] / max(last["candidates"], 1), 1)
                if last["bytes"] else None})
    return rows, result


def grow(src: str, dst: str, big: int) -> int:
    """Copy ``src`` and double its grasp rows (in their own runs) until ``big`` rows: every
    column but the id copied (the contact patches and twist levers too: a run's rows all
    have them, or none, as a stored run's do)."""
    shutil.copyfile(src, dst)
    con = sqlite3.connect(dst)
    cols = ", ".join(r[1] for r in con.execute("PRAGMA table_info(grasps)") if r[1] != "id")
    n = con.execute("SELECT count(*) FROM grasps").fetchone()[0]
    while n < big:
        take = min(n, big - n)
        con.execute(f"INSERT INTO grasps ({cols}) SELECT {cols} FROM grasps ORDER BY id LIMIT {take}")
        con.commit()
        n += take
    con.execute("UPDATE runs SET candidate_count = (SELECT count(*) FROM grasps WHERE run_id = runs.id)")
    con.commit()
    con.close()
    return n


def query_rows(db: str, label: str, repeat: int, whole: bool, threshold: float = 90.0) -> list[dict]:
    runs = answering(db)
    part, run_id, n = runs[0]
    url = f"sqlite:///{db}"
    out = []
    cmd = GRIPDB + ["-q", "--db", url, "query", "--part", part, "--min-overlap", str(threshold),
                    "--run", str(run_id), "--limit", "5", "--format", "json"]
    proc_floor, sel = floor(db, select_sql(run_id, threshold, 5), repeat)
    t = wall(cmd, repeat)
    # what the libraries a query needs cost to import alone, in a fresh process
    libs = wall([sys.executable, "-c", "import numpy, sqlalchemy.orm, click, orjson"], repeat)
    out.append({"database": label, "query": f"--limit 5 ({part}, {n} stored; imports alone {libs:.3f} s)",
                "seconds": round(t, 3), "floor (process)": round(proc_floor, 3), "floor (select)": round(sel, 5),
                "vs floor": round(t / proc_floor, 1), "peak MB": None})
    # top-10 per part for every part: the library in one process, against the selects
    code = ("import sys, time\nfrom gripdb import open_store, query\n"
            f"s = open_store({url!r})\nparts = {[p for p, _, _ in runs]!r}\n"
            "t = time.perf_counter()\n"
            f"n = sum(len(query(s, part=p, min_overlap={threshold}, limit=10)) for p in parts)\n"
            "print(time.perf_counter() - t, n)\n")
    lib = min(float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                   text=True).stdout.split()[0]) for _ in range(repeat))
    con = sqlite3.connect(db)
    t0 = time.perf_counter()
    for _, rid, _ in runs:
        con.execute(select_sql(rid, threshold, 10)).fetchall()
    sel_all = time.perf_counter() - t0
    con.close()
    out.append({"database": label, "query": f"top 10 of each of {len(runs)} runs (in one process)",
                "seconds": round(lib, 3), "floor (process)": None, "floor (select)": round(sel_all, 4),
                "vs floor": round(lib / max(sel_all, 1e-9), 1), "peak MB": None})
    if whole:
        cmd = GRIPDB + ["-q", "--db", url, "query", "--part", part, "--run", str(run_id), "--min-overlap",
                        str(threshold), "--format", "jsonl"]
        secs, mb, lines = peak(cmd)
        proc_floor, sel = floor(db, select_sql(run_id, threshold, None), 1)
        out.append({"database": label, "query": f"whole answer as JSONL ({lines} grasps)",
                    "seconds": round(secs, 2), "floor (process)": round(proc_floor, 3),
                    "floor (select)": round(sel, 4), "vs floor": round(secs / proc_floor, 1),
                    "peak MB": round(mb)})
    return out


def markdown(rows: list[dict]) -> str:
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join("" if r[c] is None else str(r[c]) for c in cols) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", type=int, default=200, help="catalogue parts (each with every gripper)")
    ap.add_argument("--gripper", action="append", default=None, help="default: jaw-20x30 and onrobot-rg2")
    ap.add_argument("--big", type=int, default=10_000_000, help="candidates in the large database")
    ap.add_argument("--plate", default=None, help="the 84k-triangle plate's STL")
    ap.add_argument("--postgres", default=None, help="a PostgreSQL URL to ingest into as well")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--work", default=None, help="keep the files here (default: a temporary folder)")
    ap.add_argument("--rounds", type=int, default=2,
                    help="rounds of the interleaved ingests (-j 1 runs in the first only)")
    ap.add_argument("--databases", default="sqlite,postgresql",
                    help="which to ingest into (postgresql needs --postgres)")
    ap.add_argument("--ingest-only", action="store_true", help="no query figures")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    if a.quick:
        a.parts, a.big, a.repeat, a.rounds = 24, 1_000_000, 1, 1
    grippers = tuple(a.gripper or ["jaw-20x30", "robotiq-2f-85"])
    work = Path(a.work or tempfile.mkdtemp(prefix="gripdb-scale-"))
    work.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("GRIPDB_LOAD_PLUGINS", "gripdb-grippers-catalog")
    manifest = _catalogue().make_catalogue(work / "catalogue", a.parts, seed=0, grippers=grippers)
    items = a.parts * len(grippers)
    print(f"## Ingest: {a.parts} catalogue parts x {len(grippers)} grippers ({', '.join(grippers)}) "
          f"= {items} part-gripper runs, {os.cpu_count()} cores\n")
    rows, result = ingest_table(manifest, work, items, a.postgres, a.rounds,
                                tuple(a.databases.split(",")))
    print(markdown(rows) + "\n", flush=True)
    if a.ingest_only or result is None:
        if a.work is None:
            shutil.rmtree(work, ignore_errors=True)
        return
    print("## Queries (>= 90 % overlap)\n")
    q = query_rows(result, "catalogue", a.repeat, whole=True)
    big = str(work / "big.sqlite")
    n = grow(result, big, a.big)
    q += query_rows(big, f"{n / 1e6:.0f}M candidates", a.repeat, whole=False)
    if a.plate:
        plate = str(work / "plate.sqlite")
        run(["-q", "--db", plate, "ingest", a.plate, "--gripper", "jaw-20x30", "--distance", "1", "-j", "2"])
        q += query_rows(plate, "plate, 1 mm", a.repeat, whole=True)
    print(markdown(q))
    if a.work is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
