"""Contact-patch moments vs areas in the ``fast`` kernel, on the stored candidates of a run.

    python bench/moments.py                          # samples + the 84k-triangle plate
    python bench/moments.py --baseline /work/main/gripdb/clipping/_fastkernel.cpython-311-x86_64-linux-gnu.so

For each part (``samples/object_*.stl`` and, when present,
``../shared/meshes/trimesh_counter.unitsmm.STL``) a default run (``jaw-20x30``, 5 mm grid,
6 rotations, ``fast``) gives the stored candidates; on exactly those placements, pair by
pair and both faces (A with the jaw, B with the other finger), it times
``overlap_areas`` and ``patch_moments`` (best CPU time of rounds run in turn for 1 s, at
least 5) and prints µs per placement and their ratio.  ``--baseline`` also times
``overlap_areas`` with another build of the compiled kernel (say main's) on the same calls:
the ratio this build / that one shows whether sharing the traversal slowed the areas.
Machine-dependent: run on an idle machine, and compare ratios, not times.
"""

from __future__ import annotations

import argparse
import importlib.machinery
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from gripdb.tables import markdown

ROOT = Path(__file__).resolve().parent.parent
PLATE = ROOT.parent / "shared" / "meshes" / "trimesh_counter.unitsmm.STL"


def parts() -> list[Path]:
    out = sorted((ROOT / "samples").glob("object_*.stl"))
    return out + ([PLATE] if PLATE.exists() else [])


def calls(path: Path, gripper: str = "jaw-20x30") -> tuple[object, list[tuple]]:
    """The fast backend and the ``(region, jaw, placements)`` calls that give the areas
    (and moments) of a default run's stored candidates on both faces of every pair."""
    from gripdb.api import part_contact_tol
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part, compute_grasps
    from gripdb.placement import pair_job
    from gripdb.plugins import get_registry
    from gripdb.settings import RunSettings

    reg = get_registry()
    grip = reg.get("gripper", gripper)
    fast = reg.get("backend", "fast")
    part = load_part(str(path))
    geom = analyse_part(part, reg)
    settings = RunSettings()
    res = compute_grasps(geom, grip, fast, settings, contact_tol=part_contact_tol(part))
    c = res.candidates
    pairs = {p.index: p for p in geom.pairs}
    out = []
    keys = np.column_stack([c["pair"].astype(np.int64), c["reversed"].astype(np.int64)])
    for key in np.unique(keys, axis=0) if len(keys) else []:
        rows = np.flatnonzero((keys == key).all(axis=1))
        job = pair_job(geom, pairs[int(key[0])], bool(key[1]), settings)
        pl = np.column_stack([c["x"][rows], c["y"][rows], c["angle"][rows]])
        out += [(job.region_a, grip.jaw_a, pl), (job.region_b, grip.finger_b, pl)]
    return fast, out


def best_seconds(fns: list, budget: float = 1.0, rounds: int = 5) -> list[float]:
    """Best CPU time of this thread (steadier than wall time on a shared machine) of each
    of ``fns``, run round-robin -- so a busy moment of the machine hits them alike -- for
    at least ``rounds`` rounds and ``budget`` seconds."""
    best, spent, n = [np.inf] * len(fns), 0.0, 0
    while n < rounds or spent < budget:
        for k, fn in enumerate(fns):
            t = time.thread_time()
            fn()
            dt = time.thread_time() - t
            best[k], spent = min(best[k], dt), spent + dt
        n += 1
    return best


def load_kernel(path: str):
    """Another build of ``gripdb.clipping._fastkernel`` (a separate .so file)."""
    loader = importlib.machinery.ExtensionFileLoader("_fastkernel", path)
    spec = importlib.util.spec_from_file_location("_fastkernel", path, loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def areas_with(kernel, fast, region, jaw, pl) -> np.ndarray:
    """``fast.overlap_areas`` computed by ``kernel`` (the backend's own arguments)."""
    from gripdb.clipping.fast import ring_arrays

    pts, sizes = ring_arrays(region)
    out = np.zeros(len(pl))
    if len(pl) and len(sizes):
        traps, box, area, (cw, ch, rw, rh) = fast._jaw(np.asarray(jaw, dtype=np.float64))
        kernel.overlap_areas(pts, sizes, np.ascontiguousarray(pl, dtype=np.float64), traps, box,
                             area, cw, ch, rw, rh, out)
    return out


def rows(baseline: str | None = None) -> list[dict]:
    from gripdb.clipping.fast import _kernel

    mine = _kernel()  # imported first, under its own name
    base = load_kernel(baseline) if baseline else None
    if base is mine or (base is not None and hasattr(base, "patch_moments") is False
                        and not hasattr(mine, "patch_moments")):
        raise SystemExit("--baseline: that build is this one")
    out = []
    for path in parts():
        fast, work = calls(path)
        n = sum(len(pl) for _, _, pl in work) // 2
        if not n:
            continue
        for region, jaw, pl in work:  # same numbers, and column 0 is the area bit for bit
            m = fast.patch_moments(region, jaw, pl)
            if not np.array_equal(m[:, 0], fast.overlap_areas(region, jaw, pl)):
                raise SystemExit(f"{path.name}: patch_moments' area column differs from overlap_areas")
        fns = [lambda fast=fast, work=work: [fast.overlap_areas(r, j, p) for r, j, p in work],
               lambda fast=fast, work=work: [fast.patch_moments(r, j, p) for r, j, p in work]]
        if base is not None:
            fns.append(lambda fast=fast, work=work: [areas_with(base, fast, r, j, p) for r, j, p in work])
        t_a, t_m, *t_b = best_seconds(fns)
        row = {"part": path.stem, "candidates": n, "calls": len(work),
               "areas µs/cand": round(1e6 * t_a / n, 3), "moments µs/cand": round(1e6 * t_m / n, 3),
               "moments / areas": round(t_m / t_a, 2)}
        if t_b:
            row["areas: this / baseline"] = round(t_a / t_b[0], 3)
        out.append(row)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="another build's _fastkernel .so: also time its overlap_areas")
    args = ap.parse_args(argv)
    print(markdown(rows(args.baseline)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
