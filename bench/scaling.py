"""Positions per second of the batched ``fast`` backend against ``vatti`` (and ``manifold``).

    python bench/scaling.py              # all three tables (a minute or two)
    python bench/scaling.py --quick      # smaller vatti subsets, one repeat

1. against the face's vertex count (a plate with a growing number of 32-gon holes, and a
   disc with a growing number of outline vertices), 5 mm grid, 6 rotations;
2. against the grid step (10, 5, 2, 1 mm) on the plate with about 1000 vertices;
3. per sample: ``compute_grasps`` with each backend, µs per clipped position (the
   pipeline's own ``clip_seconds / clipped``) and the ratios.

Both backends run in this process on the same placements.  ``fast`` always runs on all of
them; ``vatti`` runs on a random subset (seed 0) of at most ``--subset`` placements when
there are more, and its rate is that subset's.  Each time is the best of ``--repeat``
runs.  The largest difference of the two backends' areas on the subset is printed too.
Machine-dependent: run on an idle machine.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from gripdb.bench import best_time
from gripdb.clipping.fast import FastBackend
from gripdb.geometry import Region
from gripdb.tables import markdown

ROOT = Path(__file__).resolve().parent.parent


def plate(n_holes: int, sides: int = 32) -> Region:
    """A plate with ``n_holes`` 32-gon holes (radius 3) on a square lattice, 12 mm apart."""
    side = int(np.ceil(np.sqrt(max(n_holes, 1))))
    w = 12.0 * side + 12.0
    rings = [np.array([[0, 0], [w, 0], [w, w], [0, w]], float)]
    t = -2 * np.pi * np.arange(sides) / sides  # clockwise
    circle = 3.0 * np.column_stack([np.cos(t), np.sin(t)])
    for i in range(n_holes):
        rings.append(circle + (12.0 + 12.0 * (i % side), 12.0 + 12.0 * (i // side)))
    return Region(rings=rings)


def disc(n: int, r: float = 60.0) -> Region:
    t = 2 * np.pi * np.arange(n) / n
    return Region(rings=[r * np.column_stack([np.cos(t), np.sin(t)])])


def placements_for(region, step: float, rotations: int = 6) -> np.ndarray:
    from gripdb.placement import grid

    pl = grid(region.bounds, step, rotations)
    return pl[region.contains(pl[:, :2])]


def compare(region, jaw, pl, subset: int, repeat: int) -> dict:
    from gripdb.clipping.vatti import VattiBackend

    fast, vatti = FastBackend(), VattiBackend()
    t_fast, a_fast = best_time(lambda: fast.overlap_areas(region, jaw, pl), repeat)
    rng = np.random.default_rng(0)
    idx = np.sort(rng.choice(len(pl), subset, replace=False)) if len(pl) > subset else np.arange(len(pl))
    t_vatti, a_vatti = best_time(lambda: vatti.overlap_areas(region, jaw, pl[idx]), max(1, repeat // 2))
    fast_rate, vatti_rate = len(pl) / t_fast, len(idx) / t_vatti
    return {
        "vertices": sum(len(r) for r in region.rings),
        "placements": len(pl),
        "vatti on": len(idx),
        "fast pos/s": f"{fast_rate:,.0f}",
        "vatti pos/s": f"{vatti_rate:,.0f}",
        "fast/vatti speed-up": f"{fast_rate / vatti_rate:.1f}",
        "max |Δarea| mm²": f"{np.abs(a_fast[idx] - a_vatti).max():.1e}",
    }


def samples(repeat: int) -> list[dict]:
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part, compute_grasps
    from gripdb.plugins import get_registry

    reg = get_registry()
    grip = reg.get("gripper", "jaw-20x30")
    backends = {"vatti": reg.get("backend", "vatti"), "manifold": reg.get("backend", "manifold"),
                "fast": FastBackend()}
    rows = []
    for i in (1, 2, 3):
        geom = analyse_part(load_part(str(ROOT / "samples" / f"object_{i}.stl")), reg)
        us, res = {}, {}
        for name, be in backends.items():
            best = np.inf
            for _ in range(repeat if name == "fast" else max(1, repeat // 2)):
                r = compute_grasps(geom, grip, be)
                best = min(best, r.clip_seconds)
            res[name] = r
            us[name] = 1e6 * best / max(r.clipped, 1)
        same = all(np.array_equal(res["fast"].candidates[k], res["vatti"].candidates[k])
                   for k in ("pair", "x", "y", "angle"))
        rows.append({
            "object": f"object_{i}",
            "clipped": res["fast"].clipped,
            "vatti µs/pos": f"{us['vatti']:.2f}",
            "manifold µs/pos": f"{us['manifold']:.2f}",
            "fast µs/pos": f"{us['fast']:.3f}",
            "vatti/fast": f"{us['vatti'] / us['fast']:.1f}",
            "manifold/fast": f"{us['manifold'] / us['fast']:.1f}",
            "same grasps": "yes" if same else "NO",
        })
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="vatti subsets of 300, one repeat")
    ap.add_argument("--subset", type=int, default=2000, help="most placements timed with vatti")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    args = ap.parse_args(argv)
    if args.quick:
        args.subset, args.repeat = 300, 1
    from gripdb.grippers import rectangle

    jaw = rectangle(20.0, 30.0)
    print("## Against the face's vertex count (5 mm grid, 6 rotations, 20 x 30 jaw)\n")
    rows = []
    for n_holes in (2, 30, 310):  # ~ 10², 10³, 10⁴ vertices
        r = plate(n_holes)
        rows.append({"face": f"plate, {n_holes} holes", **compare(r, jaw, placements_for(r, 5.0), args.subset, args.repeat)})
    for n in (100, 1000, 10000):
        r = disc(n)
        rows.append({"face": f"disc, {n} vertices", **compare(r, jaw, placements_for(r, 5.0), args.subset, args.repeat)})
    print(markdown(rows))
    print("\n## Against the grid step (plate with 30 holes, 6 rotations)\n")
    rows = []
    r = plate(30)
    for step in (10.0, 5.0, 2.0, 1.0):
        rows.append({"step mm": step, **compare(r, jaw, placements_for(r, step), args.subset, args.repeat)})
    print(markdown(rows))
    print("\n## Samples: compute_grasps, µs per clipped position (clip_seconds / clipped)\n")
    print(markdown(samples(args.repeat)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
