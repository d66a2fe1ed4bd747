"""Grasp security on the samples: the best and the median security of each sample's
collision-free grasps with a catalogue gripper, and whether ``--order security``'s first
grasp passes closer to the centre of mass than the median one.

    python bench/security.py [--gripper robotiq-2f-85] [--material aluminium] [--min-overlap 100]
                             [--plot docs/img/object_1_security.png]

Needs the catalogue plugin (plugins/gripdb-grippers-catalog) for its grippers; any other
gripper name works too.  Prints a Markdown table (the README's).
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gripper", action="append", default=None,
                    help="repeat for several [default: robotiq-2f-85 and jaw-20x30]")
    ap.add_argument("--material", default="aluminium")
    ap.add_argument("--min-overlap", type=float, default=100.0)
    ap.add_argument("--accel", type=float, default=2.0)
    ap.add_argument("--plot", default=None, help="also draw object_1's security to this file")
    args = ap.parse_args(argv)
    os.environ.setdefault("GRIPDB_LOAD_PLUGINS", "gripdb-grippers-catalog")
    from gripdb import api
    from gripdb.store import open_store

    with tempfile.TemporaryDirectory() as tmp:
        store = open_store(f"sqlite:///{tmp}/security.sqlite")
        grippers = args.gripper or ["robotiq-2f-85", "jaw-20x30"]
        print(f"{args.material}, {args.accel:g} g, ≥ {args.min_overlap:g} % overlap, "
              "collision-free grasps", file=sys.stderr)
        print("| sample | gripper (grip force) | mass | grasps | best security | median | slip limit | "
              "first grasp's axis to the centre of mass | median grasp's |")
        print("|---|---|---|---|---|---|---|---|---|")
        for gripper, name in itertools.product(grippers, ("object_1", "object_2", "object_3")):
            api.ingest(store, str(ROOT / "samples" / f"{name}.stl"), gripper,
                       material=args.material)
            ans = api.query(store, part=name, gripper=gripper, min_overlap=args.min_overlap,
                            order="security", accel=args.accel)
            info = ans.runs[0].security
            sec = np.array([g["security"] for g in ans], dtype=float)
            dist = np.array([g["com_distance"] for g in ans], dtype=float)
            slip = ans[0]["security_slip"] if len(ans) else float("nan")
            who = f"{gripper} ({info.get('grip_force', float('nan')):g} N)"
            if not len(ans):
                print(f"| {name} | {who} | {info.get('mass_kg', float('nan')):.3g} kg | 0 | – | – | – | – | – |")
                continue
            print(f"| {name} | {who} | {info['mass_kg']:.3g} kg | {len(ans):,} | {sec[0]:.3g} | "
                  f"{np.median(sec):.3g} | {slip:.3g} | {dist[0]:.1f} mm | {np.median(dist):.1f} mm |")
        if args.plot:
            api.plot(store, "object_1", grippers[0], args.plot, all_pairs=True,
                     min_overlap=args.min_overlap, security=True, accel=args.accel)
            print(f"wrote {args.plot}", file=sys.stderr)
        store.dispose()
    return 0


if __name__ == "__main__":
    sys.exit(main())
