"""The ingest of a large part: its wall time and peak memory (issue 19, "large parts").

    python bench/large_part.py                   # 2M triangles, written under /tmp
    python bench/large_part.py --triangles 500000 --keep /tmp/plate.stl
    python bench/large_part.py --profile          # also the top of cProfile's table

Makes a plate with holes (manifold3d), subdivides it (trimesh) until it has at least
``--triangles`` triangles, writes it as a binary STL in a temporary folder, then ingests
it with ``jaw-20x30`` into a fresh SQLite database in a *child* process and prints that
child's wall time, CPU time (user + system: the steadier figure on a shared machine) and
peak resident memory (``ru_maxrss``).  The mesh is never written
into the repository.  Machine-dependent: run on an idle machine.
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


def _child(path: str, db: str, profile: bool) -> None:
    """In the child: one ingest; prints a JSON line with its seconds and report."""
    import gripdb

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
                      "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--triangles", type=int, default=2_000_000)
    ap.add_argument("--keep", default=None, help="write the mesh here (and reuse it if present)")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(*args.child, profile=args.profile)
        return
    with tempfile.TemporaryDirectory(prefix="gripdb-large-") as tmp:
        path = args.keep or os.path.join(tmp, "large_plate.stl")
        if not os.path.exists(path):
            n = make_plate(args.triangles, path)
        else:
            n = (os.path.getsize(path) - 84) // 50
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, __file__, "--child", path, os.path.join(tmp, "db.sqlite"),
                              *(["--profile"] if args.profile else [])],
                             check=True, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if args.profile:
            sys.stderr.write(out.stderr)
        got = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"triangles {n:,}: ingest {got['seconds']:.1f} s (process {wall:.1f} s incl. start, "
              f"{got['cpu_seconds']:.1f} s of CPU), "
              f"peak RSS {got['peak_mb']:.0f} MB; faces {got['faces']}, pairs {got['pairs']}, "
              f"potential {got['potential']:,}, stored {got['stored']:,}")


if __name__ == "__main__":
    main()
