"""A synthetic parts catalogue: N parts from parametric families built with manifold3d CSG,
written as binary STL (millimetres) with a manifest CSV, the same files for the same seed.

    python bench/catalogue.py OUT_DIR -n 1000 --seed 0 --gripper jaw-20x30 --gripper onrobot-rg2

Families (picked in turn, dimensions drawn from the seed):

* ``bracket``  - an L of two plates (3-12 mm thick) with through holes in both legs;
* ``plate``    - a plate with a rectangular or circular pattern of holes, maybe a slot;
* ``profile``  - an extruded T, U, C, I or L section (20-120 mm long);
* ``housing``  - a box with an open cavity, side pockets and mounting holes.

The manifest (``OUT_DIR/manifest.csv``) has the columns ``gripdb ingest --manifest``
reads: ``path`` (relative to the manifest), ``name``, ``units``, ``grippers``
(``;``-separated).  Every part is watertight, wound outward, and at most ~150 mm across,
so the usual grippers find face pairs on it.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

import numpy as np
from manifold3d import CrossSection, Manifold

#: segments per full circle of every hole
SEGMENTS = 24
FAMILIES = ("bracket", "plate", "profile", "housing")


def _holes(m: Manifold, centres, r: float, depth: float, axis: str = "z") -> Manifold:
    """``m`` minus cylinders of radius ``r`` at ``centres`` (2-D, in the plane across
    ``axis``), long enough to go through."""
    for cx, cy in centres:
        c = Manifold.cylinder(depth * 4, r, r, SEGMENTS).translate([0, 0, -depth * 2])
        if axis == "x":
            c = c.rotate([0, 90, 0]).translate([0, cx, cy])
        elif axis == "y":
            c = c.rotate([90, 0, 0]).translate([cx, 0, cy])
        else:
            c = c.translate([cx, cy, 0])
        m = m - c
    return m


def bracket(rng: np.random.Generator) -> Manifold:
    w = rng.uniform(20, 60)
    a, b = rng.uniform(30, 100), rng.uniform(30, 90)
    t = rng.uniform(3, 12)
    base = Manifold.cube([a, w, t])
    leg = Manifold.cube([t, w, b])
    m = base + leg
    r = rng.uniform(2, min(5, w / 6))
    n = int(rng.integers(1, 4))
    xs = np.linspace(t + (a - t) * 0.3, a * 0.85, n)
    m = _holes(m, [(x, w / 2) for x in xs], r, t)
    zs = np.linspace(t + (b - t) * 0.35, b * 0.85, max(1, n - 1))
    return _holes(m, [(w / 2, z) for z in zs], r, t, axis="x")


def plate(rng: np.random.Generator) -> Manifold:
    a, b, t = rng.uniform(40, 150), rng.uniform(30, 120), rng.uniform(5, 20)
    m = Manifold.cube([a, b, t])
    r = rng.uniform(2, 5)
    if rng.random() < 0.5:  # a rectangular pattern
        nx, ny = int(rng.integers(2, 6)), int(rng.integers(1, 4))
        gx, gy = np.linspace(a * 0.15, a * 0.85, nx), np.linspace(b * 0.2, b * 0.8, ny)
        centres = [(x, y) for x in gx for y in gy]
    else:  # a bolt circle
        n = int(rng.integers(3, 9))
        rad = min(a, b) * rng.uniform(0.25, 0.38)
        ang = 2 * np.pi * np.arange(n) / n
        centres = [(a / 2 + rad * np.cos(q), b / 2 + rad * np.sin(q)) for q in ang]
        centres.append((a / 2, b / 2))
    m = _holes(m, centres, r, t)
    if rng.random() < 0.4:  # a slot along one edge
        sw = rng.uniform(4, 8)
        slot = Manifold.cube([a * 0.4, sw, t * 3]).translate([a * 0.3, b - sw - 3, -t])
        m = m - slot
    return m


def profile(rng: np.random.Generator) -> Manifold:
    w, h = rng.uniform(20, 80), rng.uniform(20, 80)
    s = rng.uniform(3, min(w, h) / 4)
    kind = rng.choice(["T", "U", "C", "I", "L"])

    def box(x0, y0, x1, y1):
        return CrossSection.square([x1 - x0, y1 - y0]).translate([x0, y0])

    if kind == "T":
        sec = box(0, h - s, w, h) + box(w / 2 - s / 2, 0, w / 2 + s / 2, h)
    elif kind == "U":
        sec = box(0, 0, w, s) + box(0, 0, s, h) + box(w - s, 0, w, h)
    elif kind == "C":
        sec = box(0, 0, w, s) + box(0, 0, s, h) + box(0, h - s, w, h)
    elif kind == "I":
        sec = box(0, 0, w, s) + box(0, h - s, w, h) + box(w / 2 - s / 2, 0, w / 2 + s / 2, h)
    else:
        sec = box(0, 0, w, s) + box(0, 0, s, h)
    length = rng.uniform(20, 120)
    m = Manifold.extrude(sec, length)
    if kind != "T" and rng.random() < 0.6:  # holes through the bottom flange
        r = min(s, 8) * 0.35
        m = _holes(m, [(w * 0.7, z) for z in np.linspace(length * 0.2, length * 0.8, 3)], r, h, axis="y")
    return m


def housing(rng: np.random.Generator) -> Manifold:
    a, b, c = rng.uniform(40, 140), rng.uniform(40, 120), rng.uniform(25, 80)
    wall = rng.uniform(3, 8)
    m = Manifold.cube([a, b, c]) - Manifold.cube([a - 2 * wall, b - 2 * wall, c]).translate([wall, wall, wall])
    for _ in range(int(rng.integers(0, 3))):  # pockets in the outer walls
        pw, ph = rng.uniform(8, a / 3), rng.uniform(5, c / 3)
        x = rng.uniform(wall, a - wall - pw)
        m = m - Manifold.cube([pw, wall / 2, ph]).translate([x, -0.001, rng.uniform(wall, c - ph - 1)])
    r = rng.uniform(1.5, 3)
    return _holes(m, [(wall * 2, wall * 2), (a - wall * 2, wall * 2), (wall * 2, b - wall * 2),
                      (a - wall * 2, b - wall * 2)], r, wall)


BUILDERS = {"bracket": bracket, "plate": plate, "profile": profile, "housing": housing}


def stl_bytes(m: Manifold) -> bytes:
    """A binary STL of the manifold (trimesh's writer: the same bytes every run)."""
    import trimesh

    mesh = m.to_mesh()
    tm = trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts), process=False)
    buf = io.BytesIO()
    tm.export(buf, file_type="stl")
    return buf.getvalue()


def make_catalogue(out: str | Path, n: int, seed: int = 0,
                   grippers: tuple[str, ...] = ("jaw-20x30",)) -> Path:
    """Write ``n`` parts and ``manifest.csv`` into ``out``; returns the manifest's path.
    Part k is drawn from its own generator (seed, k), so a larger catalogue starts with
    the same parts."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k in range(n):
        family = FAMILIES[k % len(FAMILIES)]
        rng = np.random.default_rng([seed, k])
        m = BUILDERS[family](rng)
        if m.is_empty():
            raise RuntimeError(f"part {k} ({family}) came out empty")
        name = f"{family}-{k:05d}"
        path = out / f"{name}.stl"
        path.write_bytes(stl_bytes(m))
        rows.append({"path": path.name, "name": name, "units": "mm", "grippers": ";".join(grippers)})
    manifest = out / "manifest.csv"
    with open(manifest, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["path", "name", "units", "grippers"], lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return manifest


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("-n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gripper", action="append", default=None)
    a = ap.parse_args()
    manifest = make_catalogue(a.out, a.n, a.seed, tuple(a.gripper or ["jaw-20x30"]))
    print(f"{a.n} parts and {manifest}")


if __name__ == "__main__":
    main()
