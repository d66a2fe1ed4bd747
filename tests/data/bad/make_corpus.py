"""Write the bad-input corpus beside this script: small, deterministic files (issue 7).

    python tests/data/bad/make_corpus.py

Every file is built from fixed numbers (the random bytes from a seeded generator), so a
re-run writes the same bytes; ``tests/test_bad_input.py`` checks that.  The binary STL
writer is our own (not trimesh's export, whose header names a version).
"""

from __future__ import annotations

import random
import struct
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: (x, y, z) corners of a 0..1 cube and its 12 outward triangles
_CUBE_V = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
_CUBE_F = [
    (0, 1, 3), (0, 3, 2),  # x = 0
    (4, 6, 7), (4, 7, 5),  # x = 1
    (0, 4, 5), (0, 5, 1),  # y = 0
    (2, 3, 7), (2, 7, 6),  # y = 1
    (0, 2, 6), (0, 6, 4),  # z = 0
    (1, 5, 7), (1, 7, 3),  # z = 1
]


def box(ex: float, ey: float, ez: float) -> list[tuple]:
    """Triangles ``[(p0, p1, p2), ...]`` of an axis-aligned box from the origin."""
    v = [(x * ex, y * ey, z * ez) for x, y, z in _CUBE_V]
    return [(v[a], v[b], v[c]) for a, b, c in _CUBE_F]


def tetrahedron(s: float = 40.0) -> list[tuple]:
    """A regular-ish tetrahedron: four faces, no two parallel."""
    p = [(0.0, 0.0, 0.0), (s, 0.0, 0.0), (s / 2, s * 0.866, 0.0), (s / 2, s * 0.289, s * 0.816)]
    return [(p[0], p[2], p[1]), (p[0], p[1], p[3]), (p[1], p[2], p[3]), (p[2], p[0], p[3])]


def _normal(t) -> tuple[float, float, float]:
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = t
    ux, uy, uz, vx, vy, vz = bx - ax, by - ay, bz - az, cx - ax, cy - ay, cz - az
    n = (uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx)
    length = sum(c * c for c in n) ** 0.5
    return tuple(c / length for c in n) if length > 0 and length == length else (0.0, 0.0, 0.0)


def binary_stl(tris, header: bytes = b"gripdb bad-input corpus", count: int | None = None) -> bytes:
    """A binary STL; ``count`` overrides the triangle count written in the header."""
    out = bytearray(header[:80].ljust(80, b"\0"))
    out += struct.pack("<I", len(tris) if count is None else count)
    for t in tris:
        out += struct.pack("<3f", *_normal(t))
        for p in t:
            out += struct.pack("<3f", *p)
        out += b"\0\0"
    return bytes(out)


def ascii_stl(tris, name: str = "part", garbage: dict[int, str] | None = None) -> bytes:
    """An ASCII STL; ``garbage`` maps a triangle index to a line written before it."""
    lines = [f"solid {name}"]
    for i, t in enumerate(tris):
        if garbage and i in garbage:
            lines.append(garbage[i])
        lines.append("  facet normal {:g} {:g} {:g}".format(*_normal(t)))
        lines.append("    outer loop")
        for p in t:
            lines.append("      vertex {!r} {!r} {!r}".format(*map(float, p)))
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append(f"endsolid {name}")
    return ("\n".join(lines) + "\n").encode()


def corpus() -> dict[str, bytes]:
    good = box(40.0, 60.0, 80.0)
    files: dict[str, bytes] = {}
    # good parts, for batches and for the "database unchanged" checks
    files["good.stl"] = binary_stl(good)
    files["good2.stl"] = binary_stl(box(30.0, 50.0, 70.0))
    # files that hold no usable mesh
    files["empty.stl"] = b""
    files["zero_triangles.stl"] = binary_stl([])
    full = binary_stl(good)
    files["truncated.stl"] = full[: 84 + 50 * 5 + 23]  # cut in the sixth triangle
    files["count_more.stl"] = binary_stl(good, count=20)  # header: 20, data: 12
    files["count_fewer.stl"] = binary_stl(good, count=6)  # header: 6, data: 12
    files["count_huge.stl"] = binary_stl(good, count=0xFFFFFFFF)  # header: 4 G, data: 12
    files["ascii_garbage.stl"] = ascii_stl(
        good, garbage={3: "this line is not STL at all", 7: "vertex 1 2"})
    nan = [list(t) for t in good]
    nan[4][1] = (float("nan"), 0.0, 0.0)
    files["nan.stl"] = binary_stl([tuple(t) for t in nan])
    inf = [list(t) for t in good]
    inf[2][0] = (float("inf"), 0.0, 0.0)
    files["inf.stl"] = binary_stl([tuple(t) for t in inf])
    files["ascii_nan.stl"] = ascii_stl(good).replace(b"vertex 40.0 60.0 80.0", b"vertex nan 60.0 80.0", 1)
    files["random_bytes.stl"] = random.Random(7).randbytes(1000)
    files["png_header.stl"] = b"\x89PNG\r\n\x1a\n" + b"\0\0\0\rIHDR" + random.Random(8).randbytes(200)
    files["text.stl"] = b"This is a shopping list, not a mesh.\nmilk\neggs\n"
    files["only_degenerate.stl"] = binary_stl(
        [((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (2.0, 2.0, 2.0)), ((5.0, 5.0, 5.0),) * 3])
    files["single_point.stl"] = binary_stl([((1.0, 2.0, 3.0),) * 3] * 4)
    # usable, with a warning
    files["solid_header.stl"] = binary_stl(good, header=b"solid box exported by a CAD tool")
    deg = good + [((0.0, 0.0, 0.0), (20.0, 0.0, 0.0), (40.0, 0.0, 0.0)),  # collinear
                  ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 60.0, 0.0)),  # repeated corner
                  good[0], good[5]]  # duplicates
    files["degenerate_duplicate.stl"] = binary_stl(deg)
    files["open_box.stl"] = binary_stl(good[:-2])  # the top face missing
    files["tetrahedron.stl"] = binary_stl(tetrahedron())
    files["box_metres.stl"] = binary_stl(box(0.04, 0.06, 0.08))
    files["huge_box.stl"] = binary_stl(box(4000.0, 6000.0, 8000.0))
    # not a database
    files["not_a_database.db"] = b"id,name\n1,box\n"
    return files


def main() -> None:
    for name, data in corpus().items():
        (HERE / name).write_bytes(data)


if __name__ == "__main__":
    main()
