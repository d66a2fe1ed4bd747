"""Small 2-D geometry shared by every stage: regions, jaw placement, ring helpers.

Conventions (used by every clipping backend):

* A *ring* is an ``(k, 2)`` float64 array of vertices, not closed (the first vertex is
  not repeated at the end).
* A :class:`Region` is a set of rings read with the **non-zero** fill rule; outer rings run
  counter-clockwise (positive signed area), hole rings clockwise.  Rings of one region do
  not cross each other (they may touch at vertices).
* A *placement* is a row ``(x, y, angle)`` with the angle in radians: a jaw vertex
  ``(u, v)`` lands at ``(x, y) + R(angle) @ (u, v)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def signed_area(ring: np.ndarray) -> float:
    """Shoelace signed area of one ring; positive when counter-clockwise."""
    ring = np.asarray(ring, dtype=np.float64)
    x, y = ring[:, 0], ring[:, 1]
    # (np.roll(v, -1) as a concatenation: the same arrays, without roll's overhead, most of
    # this call's time on the thousands of small rings of a large part)
    return 0.5 * float(np.dot(x, np.concatenate((y[1:], y[:1])))
                       - np.dot(np.concatenate((x[1:], x[:1])), y))


def signed_areas(polys: np.ndarray) -> np.ndarray:
    """:func:`signed_area` of many polygons of ``m`` vertices each: ``(n, m, 2)`` → ``(n,)``."""
    x, y = polys[..., 0], polys[..., 1]
    return 0.5 * (np.einsum("ij,ij->i", x, np.roll(y, -1, axis=1))
                  - np.einsum("ij,ij->i", np.roll(x, -1, axis=1), y))


def orient(ring: np.ndarray, ccw: bool = True) -> np.ndarray:
    """Return ``ring`` running counter-clockwise (``ccw=True``) or clockwise."""
    ring = np.asarray(ring, dtype=np.float64)
    if (signed_area(ring) > 0) != ccw:
        return ring[::-1].copy()
    return ring


def place(jaw: np.ndarray, placement) -> np.ndarray:
    """Jaw polygon ``(m, 2)`` moved to one placement ``(x, y, angle)``."""
    x, y, a = placement
    c, s = np.cos(a), np.sin(a)
    rot = np.array([[c, -s], [s, c]])
    return np.asarray(jaw, dtype=np.float64) @ rot.T + (x, y)


def place_many(jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
    """Jaw polygon placed at every placement: ``(k, m, 2)``."""
    jaw = np.asarray(jaw, dtype=np.float64)
    p = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    u, v = jaw[None, :, 0], jaw[None, :, 1]
    return np.stack([p[:, :1] + c * u - s * v, p[:, 1:2] + s * u + c * v], axis=-1)


class Later:
    """A value made on first use: ``Later(f, *args)`` stands for ``f(*args)`` where a
    :class:`Region`'s ``triangles`` are given, and is replaced by it when they are first
    read (a large part's 2-D triangles are a second of projecting, and only the reference
    backends read them)."""

    __slots__ = ("args", "f")

    def __init__(self, f, *args):
        self.f, self.args = f, args

    def __call__(self):
        return self.f(*self.args)


class _MadeOnUse:
    """A dataclass field whose value may be given as a :class:`Later`."""

    def __set_name__(self, owner, name):
        self.key = "_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            return None  # (the field's default)
        value = obj.__dict__.get(self.key)
        if isinstance(value, Later):
            value = obj.__dict__[self.key] = value()
        return value

    def __set__(self, obj, value):
        obj.__dict__[self.key] = value


@dataclass
class Region:
    """A planar gripping surface in 2-D: rings under the non-zero rule, plus its triangles.

    Parameters
    ----------
    rings : list of (k, 2) float
        Outer rings counter-clockwise, hole rings clockwise.
    triangles : (t, 3, 2) float, optional
        The surface's own mesh triangles in the same frame, counter-clockwise; used by the
        ``triangles`` reference backend.  May be given as a :class:`Later`: they are then
        made when first read.
    """

    rings: list[np.ndarray]
    triangles: np.ndarray | None = _MadeOnUse()
    cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def has_triangles(self) -> bool:
        """Whether triangles are given (without making a :class:`Later` one)."""
        return self.__dict__.get("_triangles") is not None

    def __getstate__(self):
        self.triangles  # noqa: B018 (a Later made now: what is pickled is the array)
        return self.__dict__

    def __setstate__(self, state):
        if "triangles" in state:  # (pickled before triangles could be made on use)
            state = dict(state)
            state["_triangles"] = state.pop("triangles")
        self.__dict__.update(state)

    @property
    def area(self) -> float:
        return float(sum(signed_area(r) for r in self.rings))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        pts = np.concatenate(self.rings)
        return (*pts.min(axis=0), *pts.max(axis=0))

    def contains(self, points: np.ndarray, eps: float = 1e-9) -> np.ndarray:
        """Which points ``(k, 2)`` lie in the closed region: winding number != 0, or
        within ``eps`` (relative to the region's size) of a ring's edge."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        n_edges = sum(len(r) for r in self.rings)
        step = max(1, 4_000_000 // max(n_edges, 1))  # bound the (points × edges) temporaries
        if len(pts) > step:
            return np.concatenate([self.contains(pts[k : k + step], eps) for k in range(0, len(pts), step)])
        wn = np.zeros(len(pts), dtype=np.int64)
        on_edge = np.zeros(len(pts), dtype=bool)
        x0, y0, x1, y1 = self.bounds
        tol = eps * max(x1 - x0, y1 - y0, 1.0)
        px, py = pts[:, 0][:, None], pts[:, 1][:, None]
        for ring in self.rings:
            a = ring
            b = np.roll(ring, -1, axis=0)
            ax, ay, bx, by = a[:, 0][None], a[:, 1][None], b[:, 0][None], b[:, 1][None]
            cross = (bx - ax) * (py - ay) - (px - ax) * (by - ay)
            up = (ay <= py) & (by > py) & (cross > 0)
            down = (ay > py) & (by <= py) & (cross < 0)
            wn += up.sum(axis=1) - down.sum(axis=1)
            seg2 = (bx - ax) ** 2 + (by - ay) ** 2
            t = ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / np.where(seg2 > 0, seg2, 1.0)
            near = (np.abs(cross) <= tol * np.sqrt(seg2)) & (t >= 0) & (t <= 1)
            on_edge |= near.any(axis=1)
        return (wn != 0) | on_edge


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` of ``(..., 3)`` arrays, the same numbers (each component is
    the same two products and one difference), without the copies of both inputs that
    ``np.cross`` makes first (``astype``): on a large part's millions of triangles those
    copies and their fresh pages were most of its time."""
    a, b = np.asarray(a), np.asarray(b)
    cp = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a.dtype, b.dtype))
    tmp = np.empty(cp.shape[:-1], dtype=cp.dtype)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    for k, (p, q, r, s) in enumerate(((a1, b2, a2, b1), (a2, b0, a0, b2), (a0, b1, a1, b0))):
        np.multiply(p, q, out=cp[..., k])
        np.multiply(r, s, out=tmp)
        cp[..., k] -= tmp
    return cp


def box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(points.min(axis=0), points.max(axis=0))`` of ``(n, k)`` points, column by column:
    the same values, ~6x faster on a large part's million vertices (numpy's reduction over
    the long axis of a few columns is slow)."""
    pts = np.asarray(points)
    lo = np.array([pts[:, c].min() for c in range(pts.shape[1])], dtype=pts.dtype)
    hi = np.array([pts[:, c].max() for c in range(pts.shape[1])], dtype=pts.dtype)
    return lo, hi


def rows_change(srt: np.ndarray) -> np.ndarray:
    """``(srt[1:] != srt[:-1]).any(axis=1)`` of an ``(m, k)`` array: whether each row
    differs from the one before it, one column at a time (numpy's ``any(axis=1)`` over a
    few columns is many times slower than the columns' own comparisons)."""
    out = np.zeros(max(len(srt) - 1, 0), dtype=bool)
    for c in range(srt.shape[1]):
        col = srt[:, c]
        out |= col[1:] != col[:-1]
    return out


def corner_sum(tris: np.ndarray) -> np.ndarray:
    """``tris.sum(axis=1)`` of ``(n, 3, ...)`` corners, ``(t0 + t1) + t2`` as numpy adds
    them, without its slow reduction over a length-3 axis."""
    out = tris[:, 0] + tris[:, 1]
    out += tris[:, 2]
    return out


def id_runs(groups) -> tuple[np.ndarray, np.ndarray]:
    """The id arrays of each group (a sequence of sequences of integer arrays) concatenated
    in order, and where each group's ids start: ``(ids, starts)``, both int64, group ``k``'s
    ids ``ids[starts[k]:starts[k + 1]]`` (the layout the compiled kernels take)."""
    arrays: list[np.ndarray] = []
    per: list[int] = []
    for g in groups:
        per.append(len(g))
        arrays.extend(g)
    lengths = np.fromiter(map(len, arrays), dtype=np.int64, count=len(arrays))
    ends = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    starts = ends[np.concatenate([[0], np.cumsum(per, dtype=np.int64)]).astype(np.int64)]
    ids = np.concatenate(arrays).astype(np.int64, copy=False) if arrays else np.zeros(0, np.int64)
    return ids, starts


def unique_ids(ids) -> np.ndarray:
    """The sorted distinct values of an integer array (vertex or triangle ids), as
    ``np.unique(ids)`` gives them, by one sort: numpy 2.3+ finds plain ``np.unique``'s
    values with a hash table that is 20-50 times slower than sorting on millions of ids
    (7 s against 0.3 s for 6 M ids), and a 2 M-triangle part calls it on every face; ids
    that are dense (below twice their count) by ``np.bincount`` instead, one pass."""
    a = np.asarray(ids).ravel()
    if (len(a) > 4096 and (a.dtype.kind == "i" or (a.dtype.kind == "u" and a.dtype.itemsize < 8))
            and a.min() >= 0 and a.max() < 2 * len(a)):
        # dense ids (a large part's every vertex, 6 corners each): counted, not sorted
        return np.flatnonzero(np.bincount(a)).astype(a.dtype, copy=False)
    a = np.sort(a)
    if len(a) < 2:
        return a
    keep = np.empty(len(a), dtype=bool)
    keep[0] = True
    np.not_equal(a[1:], a[:-1], out=keep[1:])
    return a[keep]
