"""STEP against its STL export: surfaces, pairs, plane error and overlaps, per test part.

    python bench/step_vs_stl.py [--chord-tol 0.01]

Builds the parts of tests/test_step.py with OpenCascade (the ``step`` extra), writes each
as STEP and as OpenCascade's STL at the same chord tolerance, and prints one line per part:
surfaces and pairs of each, how far the STL's clustered plane normals are from the exact
ones, and the largest overlap difference (percentage points) at the STEP run's placements.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import test_step as t  # noqa: E402  (the parts and helpers of the tests)

from gripdb.geometry import Region  # noqa: E402
from gripdb.mesh import load_part  # noqa: E402
from gripdb.pipeline import analyse_part, compute_grasps  # noqa: E402
from gripdb.plugins import get_registry  # noqa: E402
from gripdb.settings import RunSettings  # noqa: E402
from gripdb.step import StepLoader  # noqa: E402


def compare(name: str, shape, chord_tol: float, tmp: Path, registry) -> dict:
    step = t.write_step(shape, tmp / f"{name}.step")
    stl = t.write_stl(shape, tmp / f"{name}.stl", chord_tol)
    g_step = analyse_part(load_part(step, loader=StepLoader(), chord_tol=chord_tol), registry)
    g_stl = analyse_part(load_part(stl), registry)
    keys = t.surface_keys(g_step)
    stl_of = {t.surface_key(g_stl, s.index): s.index for s in g_stl.surfaces}
    normal_err = max(float(np.linalg.norm(g_stl.surfaces[stl_of[k]].normal - g_step.surfaces[i].normal))
                     for i, k in enumerate(t.surface_key(g_step, s.index) for s in g_step.surfaces))
    backend = registry.get("backend", "fast")
    res = compute_grasps(g_step, t.JAW, backend, RunSettings(distance=4.0, rotations=4, store_min_overlap=10.0))
    worst = 0.0
    for p in g_step.pairs:
        rows = np.flatnonzero(res.candidates["pair"] == p.index)
        if not len(rows):
            continue
        pl = np.column_stack([res.candidates[k][rows] for k in ("x", "y", "angle")])
        fa = g_step.frames[p.a]
        j = stl_of[t.surface_key(g_step, p.a)]
        moved = [fa.to_2d(g_stl.frames[j].to_3d(r)) for r in g_stl.regions[j].rings]
        a = backend.overlap_areas(g_step.regions[p.a], t.JAW.jaw_a, pl)
        b = backend.overlap_areas(Region(rings=moved, triangles=np.zeros((0, 3, 2))), t.JAW.jaw_a, pl)
        worst = max(worst, float(np.abs(a - b).max()) / 80.0 * 100.0)
    return {"part": name, "surfaces": (len(g_step.surfaces), len(g_stl.surfaces)),
            "pairs": (len(g_step.pairs), len(g_stl.pairs), len(t.pair_keys(g_stl, keys))),
            "stl_normal_error": normal_err, "max_overlap_diff_pp": worst,
            "candidates": len(res.candidates["x"])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chord-tol", type=float, default=0.01)
    args = ap.parse_args()
    registry = get_registry()
    with tempfile.TemporaryDirectory() as d:
        for name, make in t.SHAPES.items():
            r = compare(name, make(), args.chord_tol, Path(d), registry)
            print(f"{r['part']:10s} surfaces STEP/STL {r['surfaces'][0]}/{r['surfaces'][1]}  "
                  f"pairs STEP/STL/STL-on-STEP-planes {r['pairs'][0]}/{r['pairs'][1]}/{r['pairs'][2]}  "
                  f"STL normal error {r['stl_normal_error']:.1e}  "
                  f"max overlap diff {r['max_overlap_diff_pp']:.1e} pp over {r['candidates']} candidates")


if __name__ == "__main__":
    main()
