"""Gripper-body collision checks: gripdb.collision against python-fcl called directly.

    python bench/collision.py              # the three samples, best of 5 (fcl: best of 2)

On two grasp sets of each sample (jaw-20x30, 5 mm grid, 6 rotations) with the body finger
10 x 40 mm (thickness x length), palm depth 30 mm, clearance 0:

* "candidates": the grasps an ingest checks, the stored candidates (both overlaps >= the
  storage floor, 50 %, with the ``fast`` backend);
* "all": every potential placement of every face pair.

On each set:

* ours: :func:`gripdb.collision.collision_mask` per pair, timed from a fresh
  :class:`PartSolid` (so its set-up, the per-pair slabs, clipping, cross-sections and the
  kernel are all included);
* fcl: the part's BVH built once (not timed), then per grasp three ``fcl.Box`` objects (the
  volumes pulled in by the grazing tolerance, as ours) and ``fcl.collide`` for each; the
  box poses are computed beforehand, vectorized (not timed).  A box buried in the material
  is not found by fcl (no triangle touched): "agree" counts grasps where both give the same
  3-bit mask, and "fcl misses buried" those where ours has a bit that only a buried box
  explains (fcl free, the box centre inside the part);
* pipeline: ``compute_grasps`` with the ``fast`` backend (the clipping an ingest does
  today) on the same part, for the "body / clip" ratio.

A second table times a whole in-process ingest-equivalent (load, analyse, clip with
``fast``) without and with the body check of its candidates (a fresh ``PartSolid`` each).

Needs python-fcl (``pip install python-fcl``).  Machine-dependent: run on an idle machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from gripdb.bench import best_time
from gripdb.body import GripperBody, effective_clearance
from gripdb.collision import PartSolid, collision_mask, finger_b_depth
from gripdb.frames import grasp_frames
from gripdb.tables import markdown

ROOT = Path(__file__).resolve().parent.parent
TOL = 1e-3


def jobs_for(path: Path):
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part
    from gripdb.placement import potential_jobs
    from gripdb.plugins import get_registry
    from gripdb.settings import RunSettings

    reg = get_registry()
    part = load_part(str(path))
    geom = analyse_part(part, reg)
    grip = reg.get("gripper", "jaw-20x30")
    return reg, part, geom, grip, potential_jobs(geom, grip, RunSettings())


def box_poses(job, grip, body):
    """Per grasp and volume: (bit, size (3,), rotation (3, 3), centre (3,)), shrunk by TOL."""
    frame_a, nb, ob, pl = job
    fr = grasp_frames(frame_a, nb, ob, pl)
    w = fr["width"]
    zb = finger_b_depth(frame_a, nb, ob, pl, grip.finger_b)
    c = effective_clearance(body, zb, grip.opening_max)
    out = []
    vols = body.volumes(grip.jaw_a, grip.finger_b)
    for k in range(len(pl)):
        rot = fr["pose"][k, :3, :3]
        row = []
        for vol in vols:
            pts = vol.corners(0.5 * w[k], zb[k] - 0.5 * w[k], c[k])
            lo, hi = pts.min(axis=0) + TOL, pts.max(axis=0) - TOL
            row.append((vol.bit, hi - lo, rot, fr["origin"][k] + rot @ (0.5 * (lo + hi))))
        out.append(row)
    return out


def run_fcl(fcl, obj, poses) -> np.ndarray:
    mask = np.zeros(len(poses), dtype=np.uint8)
    req = fcl.CollisionRequest()
    for k, row in enumerate(poses):
        for bit, size, rot, centre in row:
            box = fcl.CollisionObject(fcl.Box(*size), fcl.Transform(rot, centre))
            if fcl.collide(obj, box, req, fcl.CollisionResult()):
                mask[k] |= bit
    return mask


def candidate_jobs(reg, geom, grip):
    """The stored candidates of ``compute_grasps`` (fast backend), as jobs per pair side."""
    from gripdb.pipeline import RunSettings, candidate_jobs, compute_grasps

    c = compute_grasps(geom, grip, reg.get("backend", "fast"), RunSettings()).candidates
    return [job[1:] for job in candidate_jobs(geom, c)]


def check_all(part, grip, body, jobs):
    solid = PartSolid.from_part(part)
    if not jobs:
        return np.zeros(0, dtype=np.uint8)
    return np.concatenate([collision_mask(solid, *j, grip.jaw_a, grip.finger_b, body,
                                          grip.opening_max, TOL) for j in jobs])


def ingest(path: Path, body: GripperBody | None):
    """load -> analyse -> clip (fast) [-> body check of the candidates]: seconds."""
    from dataclasses import replace

    from gripdb.mesh import load_part
    from gripdb.pipeline import RunSettings, analyse_part, body_collisions, compute_grasps
    from gripdb.plugins import get_registry

    reg = get_registry()
    t = time.perf_counter()
    part = load_part(str(path))
    geom = analyse_part(part, reg)
    grip = reg.get("gripper", "jaw-20x30")
    res = compute_grasps(geom, grip, reg.get("backend", "fast"), RunSettings())
    if body is not None:
        body_collisions(PartSolid.from_part(part), geom, replace(grip, body=body), res.candidates, TOL)
    return time.perf_counter() - t


def main(argv=None):
    import fcl

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    body = GripperBody(finger_thickness=10, finger_length=40, palm_depth=30, clearance=0.0)
    rows, ingest_rows = [], []
    for name in ("object_1", "object_2", "object_3"):
        path = ROOT / "samples" / f"{name}.stl"
        reg, part, geom, grip, jobs = jobs_for(path)
        sets = (("candidates", candidate_jobs(reg, geom, grip)), ("all", jobs))
        bvh = fcl.BVHModel()
        bvh.beginModel(len(part.vertices), len(part.faces))
        bvh.addSubModel(part.vertices, part.faces.astype(np.int32))
        bvh.endModel()
        obj = fcl.CollisionObject(bvh, fcl.Transform())
        from gripdb.pipeline import RunSettings, compute_grasps

        t_clip, _ = best_time(lambda geom=geom, grip=grip, reg=reg: compute_grasps(
            geom, grip, reg.get("backend", "fast"), RunSettings()), args.repeat)
        for label, js in sets:
            n = sum(len(j[3]) for j in js)
            t_ours, m_ours = best_time(lambda part=part, grip=grip, js=js: check_all(part, grip, body, js),
                                       args.repeat)
            poses = [p for j in js for p in box_poses(j, grip, body)]
            t_fcl, m_fcl = best_time(lambda obj=obj, poses=poses: run_fcl(fcl, obj, poses),
                                     max(1, args.repeat // 2))
            agree = int((m_ours == m_fcl).sum())
            buried = int(((m_ours & ~m_fcl) != 0).sum())
            rows.append({
                "object": name, "grasps": label, "pairs": len(js), "n": n,
                "ours us/grasp": round(1e6 * t_ours / n, 3), "fcl us/grasp": round(1e6 * t_fcl / n, 2),
                "x faster": round(t_fcl / t_ours, 1), "agree": f"{agree}/{n}",
                "ours only (buried)": buried, "free": int((m_ours == 0).sum()),
                "body / clip": round(t_ours / t_clip, 2),
            })
        t_plain = min(ingest(path, None) for _ in range(args.repeat))
        t_body = min(ingest(path, body) for _ in range(args.repeat))
        ingest_rows.append({"object": name, "ingest ms": round(1e3 * t_plain, 2),
                            "with body ms": round(1e3 * t_body, 2),
                            "with / without": round(t_body / t_plain, 2)})
    print(markdown(rows))
    print(f"\ngrazing tolerance {TOL} mm; body finger 10 x 40, palm 30, clearance 0; 'body / clip' = "
          "our collision time / compute_grasps (fast backend) time on the part\n")
    print(markdown(ingest_rows))
    print("\nin-process ingest-equivalent: load, analyse, clip (fast); 'with body' adds the body "
          "check of the stored candidates")


if __name__ == "__main__":
    main()
