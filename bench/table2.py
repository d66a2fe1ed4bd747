"""The paper's Table 2 on our samples: potential and suitable positions with the paper's
defaults (5 mm grid, 6 rotations, 100 % overlap, within the contact tolerance an ingest
uses: 1 µm here), the reachable ones (suitable, and the
generic body of the README -- fingers 10 x 40 mm, palm 30 mm, no clearance -- meets nothing),
and the Vatti time per position.

    python bench/table2.py            # the counts table (deterministic; it is in the README)
    python bench/table2.py --timing   # adds µs per clipped position (machine-dependent)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gripdb.tables import markdown

ROOT = Path(__file__).resolve().parent.parent


def rows(timing: bool = False) -> list[dict]:
    from dataclasses import replace

    from gripdb.api import part_contact_tol
    from gripdb.body import GripperBody
    from gripdb.collision import PartSolid
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part, body_collisions, compute_grasps
    from gripdb.plugins import get_registry
    from gripdb.tolerances import jaw_allowance

    reg = get_registry()
    grip = reg.get("gripper", "jaw-20x30")
    bodied = replace(grip, name="jaw-20x30-body", body=GripperBody(10.0, 40.0, 30.0, 0.0))
    vatti = reg.get("backend", "vatti")
    out = []
    for i, label in ((1, "I"), (2, "II"), (3, "III")):
        part = load_part(str(ROOT / "samples" / f"object_{i}.stl"))
        geom = analyse_part(part, reg)
        res = compute_grasps(geom, grip, vatti, contact_tol=part_contact_tol(part))
        c = res.candidates
        # suitable as the run counts them: each finger within its allowance of 100 %
        full = ((c["overlap_a"] >= 100.0 - jaw_allowance(res.contact_tol, grip.jaw_a))
                & (c["overlap_b"] >= 100.0 - jaw_allowance(res.contact_tol, grip.finger_b)))
        suitable = {k: v[full] for k, v in c.items()}
        free = body_collisions(PartSolid.from_part(part), geom, bodied, suitable) == 0
        row = {
            "object": f"object_{i} ({label})",
            "triangles": len(part.faces),
            "faces": len(geom.faces),
            "pairs": len(res.pairs_used),
            "potential": res.potential,
            "suitable": res.suitable,
            "reachable": int(free.sum()),
        }
        if timing:
            row["vatti_us"] = round(1e6 * res.clip_seconds / max(res.clipped, 1), 1)
        out.append(row)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timing", action="store_true", help="add the Vatti µs per clipped position")
    args = ap.parse_args(argv)
    print(markdown(rows(args.timing)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
