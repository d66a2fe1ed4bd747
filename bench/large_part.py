"""The ingest of a large part: its wall time and peak memory (issue 19, "large parts").

    python bench/large_part.py                   # 2M triangles, written under /tmp
    python bench/large_part.py --triangles 500000 --keep /tmp/plate.stl
    python bench/large_part.py --profile          # also the top of cProfile's table
    python bench/large_part.py --stages           # also each stage's wall, CPU and peak RSS
    python bench/large_part.py --keep /tmp/plate2m.stl --against ../old-checkout --rounds 3

Makes a plate with holes (manifold3d), subdivides it (trimesh) until it has at least
``--triangles`` triangles, writes it as a binary STL in a temporary folder, then ingests
it with ``jaw-20x30`` into a fresh SQLite database in a *child* process and prints that
child's wall time, CPU time (user + system: the steadier figure on a shared machine) and
peak resident memory (``VmHWM``), and the CPU time the machine's hypervisor gave to
others meanwhile ("steal", from /proc/stat: on a shared virtual machine, wall seconds
with steal in them are not this code's).  The mesh is never written
into the repository.  Machine-dependent: run on an idle machine.

``--against DIR`` runs the same ingest with the gripdb of another checkout (``DIR`` on
``PYTHONPATH``; its compiled kernels built or copied in) in alternation with this one,
``--rounds`` times each, and prints the ratio of the medians: the figure that travels
between machines.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time


def make_plate(triangles: int, path: str) -> int:
    """A 200 × 120 × 10 mm plate with 24 round holes, subdivided to >= ``triangles``
    triangles, written as binary STL at ``path``; returns its triangle count."""
    import manifold3d as m3d
    import numpy as np
    import trimesh

    plate = m3d.Manifold.cube([200.0, 120.0, 10.0])
    for i in range(6):
        for j in range(4):
            hole = m3d.Manifold.cylinder(30.0, 6.0, 6.0, 82).translate([25.0 + 30.0 * i, 20.0 + 27.0 * j, -10.0])
            plate = plate - hole
    mesh = plate.to_mesh()
    tm = trimesh.Trimesh(vertices=np.asarray(mesh.vert_properties)[:, :3],
                         faces=np.asarray(mesh.tri_verts), process=True)
    while len(tm.faces) < triangles:
        tm = tm.subdivide()
    tm.export(path, file_type="stl")
    return len(tm.faces)


#: (module[:class], attribute, label, whether its peak RSS is measured from its start) of the
#: stages --stages times; indented labels are parts of the stage above them
_STAGES = (
    ("gripdb.api", "_hash_file", "hash the file", True),
    ("gripdb.api", "load_part", "load and clean", True),
    ("gripdb.mesh", "read_stl", "  read the STL", False),
    ("gripdb.mesh", "merge_vertices", "  merge vertices", False),
    ("gripdb.mesh:_Edges", "__init__", "  count edges", False),
    ("gripdb.mesh", "_wind_bodies_outwards", "  wind bodies outwards", False),
    ("gripdb._meshkernel", "triangle_normals", "  (normals and areas)", False),
    ("gripdb.faces:PlaneClusterer", "cluster", "cluster faces", True),
    ("gripdb.pipeline", "group_surfaces", "group surfaces", True),
    ("gripdb.pipeline", "regions_for", "contours", False),
    # (on a thread beside the analysis for a large part: no peak of their own)
    ("gripdb.api", "mass_properties", "mass properties", False),
    ("gripdb.api", "stable_poses", "resting poses", False),
    ("gripdb.store.repo", "mesh_blob", "compress the mesh", False),
    ("gripdb.api", "compute_grasps", "grasps", True),
    ("gripdb.api", "_write", "write", True),
)


def _vm(key: str) -> float:
    """This process's ``VmHWM`` or ``VmRSS`` (MB), from /proc (Linux); NaN elsewhere.
    (Written here, not taken from gripdb.bench: the child may import another checkout's
    gripdb, with ``--against``.)"""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def _peak_mb() -> float:
    """This process image's peak RSS (MB): VmHWM, not ru_maxrss, where /proc has it (Linux
    keeps in ru_maxrss the parent's peak at fork across exec: a parent that had just made
    the plate held 800 MB of it)."""
    hwm = _vm("VmHWM")
    return hwm if hwm == hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _time_stages() -> dict:
    """Wrap each stage of :data:`_STAGES` to add up its wall and CPU seconds; a top-level
    stage also resets the peak RSS (``/proc/self/clear_refs``) and records it."""
    import functools
    import importlib

    got: dict = {}
    for mod_name, attr, label, peak in _STAGES:
        mod_path, _, cls = mod_name.partition(":")
        owner = importlib.import_module(mod_path)
        if cls:
            owner = getattr(owner, cls)
        f = getattr(owner, attr)

        def timed(*a, _f=f, _label=label, _peak=peak, **k):
            if _peak:
                with open("/proc/self/clear_refs", "w") as fh:
                    fh.write("5")
            t, c = time.perf_counter(), time.process_time()
            try:
                return _f(*a, **k)
            finally:
                row = got.setdefault(_label, {"calls": 0, "wall": 0.0, "cpu": 0.0})
                row["calls"] += 1
                row["wall"] += time.perf_counter() - t
                row["cpu"] += time.process_time() - c
                if _peak:
                    row["peak_mb"] = max(row.get("peak_mb", 0.0), _vm("VmHWM"))

        setattr(owner, attr, functools.wraps(f)(timed))
    return got


def _child(path: str, db: str, profile: bool, stages: bool = False) -> None:
    """In the child: one ingest; prints a JSON line with its seconds and report."""
    import gripdb

    timed = _time_stages() if stages else None
    store = gripdb.open_store(f"sqlite:///{db}")
    t0 = time.perf_counter()
    if profile:
        import cProfile
        import pstats

        prof = cProfile.Profile()
        rep = prof.runcall(gripdb.ingest, store, path, "jaw-20x30", jobs=1)
        pstats.Stats(prof, stream=sys.stderr).sort_stats("cumulative").print_stats(30)
    else:
        rep = gripdb.ingest(store, path, "jaw-20x30", jobs=1)
    seconds = time.perf_counter() - t0
    use = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"seconds": seconds, "cpu_seconds": use.ru_utime + use.ru_stime, "faces": rep.faces, "pairs": rep.pairs,
                      "potential": rep.potential, "stored": rep.stored,
                      # (--stages resets the peak at each stage: the largest of theirs)
                      "peak_mb": max([_peak_mb()]
                                     + [r.get("peak_mb", 0.0) for r in (timed or {}).values()]),
                      "stages": timed}))


def _steal() -> float:
    """CPU seconds stolen from this machine so far (all CPUs; /proc/stat), NaN elsewhere."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def _ingest(path: str, db: str, flags: list[str], checkout: str | None = None) -> tuple[dict, float, float]:
    """One child ingest into a new database ``db``: (its JSON line, wall s, steal s);
    ``checkout``: another gripdb checkout to import instead of this one."""
    env = dict(os.environ)
    if checkout:
        env["PYTHONPATH"] = os.path.abspath(checkout) + os.pathsep + env.get("PYTHONPATH", "")
    for suffix in ("", "-wal", "-shm"):
        if os.path.exists(db + suffix):
            os.unlink(db + suffix)
    s0, t0 = _steal(), time.perf_counter()
    out = subprocess.run([sys.executable, __file__, "--child", path, db, *flags],
                         check=True, capture_output=True, text=True, env=env)
    wall, steal = time.perf_counter() - t0, _steal() - s0
    if "--profile" in flags:
        sys.stderr.write(out.stderr)
    return json.loads(out.stdout.strip().splitlines()[-1]), wall, steal


def _against(path: str, tmp: str, other: str, rounds: int) -> None:
    """This checkout and ``other`` in alternation, ``rounds`` each; one line per run and
    the ratios of the medians."""
    import statistics

    runs: dict[str, list[tuple[float, float, float]]] = {"this": [], "other": []}
    for _ in range(rounds):
        for which, checkout in (("other", other), ("this", None)):
            got, wall, steal = _ingest(path, os.path.join(tmp, f"{which}.sqlite"), [], checkout)
            runs[which].append((wall, got["cpu_seconds"], got["peak_mb"]))
            print(f"{which:5s} process {wall:6.1f} s wall, {got['cpu_seconds']:6.1f} s CPU, "
                  f"peak {got['peak_mb']:5.0f} MB, steal {steal:5.1f} s; stored {got['stored']:,}", flush=True)
    med = {k: [statistics.median(r[i] for r in v) for i in range(3)] for k, v in runs.items()}
    print(f"median: this {med['this'][0]:.1f} s wall / {med['this'][1]:.1f} s CPU / {med['this'][2]:.0f} MB, "
          f"other {med['other'][0]:.1f} / {med['other'][1]:.1f} / {med['other'][2]:.0f}; this/other: "
          f"wall {med['this'][0] / med['other'][0]:.2f}x, CPU {med['this'][1] / med['other'][1]:.2f}x")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--triangles", type=int, default=2_000_000)
    ap.add_argument("--keep", default=None, help="write the mesh here (and reuse it if present)")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--stages", action="store_true",
                    help="also each stage's wall, CPU and peak RSS (the peak since the stage began)")
    ap.add_argument("--against", default=None, metavar="DIR",
                    help="also ingest with the gripdb of the checkout DIR, alternated, and print the ratio")
    ap.add_argument("--rounds", type=int, default=3, help="with --against: runs of each")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(*args.child, profile=args.profile, stages=args.stages)
        return
    with tempfile.TemporaryDirectory(prefix="gripdb-large-") as tmp:
        path = args.keep or os.path.join(tmp, "large_plate.stl")
        if not os.path.exists(path):
            n = make_plate(args.triangles, path)
        else:
            n = (os.path.getsize(path) - 84) // 50
        if args.against:
            _against(path, tmp, args.against, max(1, args.rounds))
            return
        got, wall, steal = _ingest(path, os.path.join(tmp, "db.sqlite"),
                                   [*(["--profile"] if args.profile else []),
                                    *(["--stages"] if args.stages else [])])
        print(f"triangles {n:,}: ingest {got['seconds']:.1f} s (process {wall:.1f} s incl. start, "
              f"{got['cpu_seconds']:.1f} s of CPU, {steal:.1f} s stolen), "
              f"peak RSS {got['peak_mb']:.0f} MB; faces {got['faces']}, pairs {got['pairs']}, "
              f"potential {got['potential']:,}, stored {got['stored']:,}")
        if got["stages"]:
            print(f"{'stage':28s} {'calls':>6s} {'wall s':>7s} {'CPU s':>7s} {'peak MB':>8s}")
            for label, row in got["stages"].items():
                peak = f"{row['peak_mb']:8.0f}" if "peak_mb" in row else ""
                print(f"{label:28s} {row['calls']:6d} {row['wall']:7.2f} {row['cpu']:7.2f} {peak}")


if __name__ == "__main__":
    main()
