"""A parallel-jaw gripper's body: fingers behind the pads, a palm behind the fingers.

Everything is in millimetres in the grasp frame of DESIGN.md (``y`` the closing direction of
finger A, ``z`` the approach direction, ``x = y × z``).  Finger A's pad lies on the plane
``y = -w/2``, finger B's on ``y = +w/2`` (``w`` the width of the grasp).

The collision check (:mod:`gripdb.collision`) sees the body as three *volumes*, each a
prism ``footprint × [y_lo, y_hi]`` with a convex footprint in the jaw's ``(u, v)`` plane
(``u`` along ``x``, ``v`` along ``z``):

* bit 1, finger A: its closing sweep, from the pre-grasp opening ``w + 2c`` to contact
  (it contains the finger at pre-grasp and at contact);
* bit 2, finger B: the same, mirrored;
* bit 4, the palm.

A box body gives boxes.  A mesh body (an STL per finger and/or palm, in the grasp frame at
the opening ``mesh_opening``) is replaced by a prism that contains the mesh: the convex
hull of its projection onto the ``x``–``z`` plane times its ``y`` range (shifted in ``y``
with the opening).  That is conservative: a grasp the prism passes, the mesh passes too.

The ``y`` range of a volume is given by two :class:`YBound` rows, each an *anchor* plus an
offset.  Anchors (with ``half_a = half_b = w/2`` for parallel faces, ``c`` the effective
clearance)::

    "a_contact" = -half_a         "a_pre" = -half_a - c
    "b_contact" = +half_b         "b_pre" = +half_b + c
    "centre"    = 0
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from .errors import SettingsError
from .geometry import signed_area

#: the largest body dimension accepted, in mm (10 m)
MAX_BODY_MM = 1e4

#: volume bits of the collision mask
FINGER_A, FINGER_B, PALM = 1, 2, 4

ANCHORS = ("a_contact", "a_pre", "b_contact", "b_pre", "centre")


@dataclass(frozen=True)
class YBound:
    """One end of a volume's ``y`` range: ``anchor`` value (see the module docstring) plus
    ``offset`` (mm)."""

    anchor: str
    offset: float

    def __post_init__(self):
        if self.anchor not in ANCHORS:
            raise SettingsError(f"unknown y anchor {self.anchor!r}; one of {', '.join(ANCHORS)}")

    def value(self, half_a, half_b, clearance) -> np.ndarray:
        """The bound for arrays (or scalars) of ``half_a``, ``half_b`` and clearance."""
        a = self.anchor
        if a == "a_contact":
            base = -np.asarray(half_a, dtype=np.float64)
        elif a == "a_pre":
            base = -np.asarray(half_a, dtype=np.float64) - clearance
        elif a == "b_contact":
            base = np.asarray(half_b, dtype=np.float64)
        elif a == "b_pre":
            base = np.asarray(half_b, dtype=np.float64) + clearance
        else:
            base = np.zeros(np.broadcast(half_a, half_b, clearance).shape)
        return base + self.offset


@dataclass(frozen=True)
class Volume:
    """One volume of the body: a prism ``footprint × [lo, hi]``.

    Attributes
    ----------
    name : str
        ``"finger_a"``, ``"finger_b"`` or ``"palm"``.
    bit : int
        Its bit in the collision mask (1, 2, 4).
    footprint : (m, 2) float
        Convex polygon in ``(u, v)``, counter-clockwise.
    lo, hi : YBound
        The ends of its ``y`` range.
    """

    name: str
    bit: int
    footprint: np.ndarray = field(compare=False)
    lo: YBound
    hi: YBound

    def y_range(self, half_a, half_b, clearance) -> tuple[np.ndarray, np.ndarray]:
        """``(y_lo, y_hi)`` arrays (broadcast of the inputs) in the grasp frame."""
        return self.lo.value(half_a, half_b, clearance), self.hi.value(half_a, half_b, clearance)

    def corners(self, half_a: float, half_b: float, clearance: float) -> np.ndarray:
        """The prism's vertices ``(2m, 3)`` in the grasp frame (8 for a box): the footprint at
        ``y_lo``, then at ``y_hi``."""
        lo, hi = (float(v) for v in self.y_range(half_a, half_b, clearance))
        m = len(self.footprint)
        u, v = self.footprint[:, 0], self.footprint[:, 1]
        bottom = np.column_stack([u, np.full(m, lo), v])
        top = np.column_stack([u, np.full(m, hi), v])
        return np.concatenate([bottom, top])


@dataclass(frozen=True)
class BodyMesh:
    """A triangle mesh of one body part, in the grasp frame (mm).

    Only its conservative prism is used by the collision check: :attr:`hull` (the convex
    hull of the vertices' ``(x, z)``, counter-clockwise, as ``(u, v)``) and :attr:`y_extent`.
    """

    vertices: np.ndarray | None = field(default=None, compare=False, repr=False)
    faces: np.ndarray | None = field(default=None, compare=False, repr=False)
    path: str | None = None
    hull: np.ndarray = field(default=None, compare=False)
    y_extent: tuple[float, float] = (0.0, 0.0)
    sha256: str = ""

    @classmethod
    def from_arrays(cls, vertices, faces=None, path: str | None = None, what: str = "mesh") -> BodyMesh:
        """From vertices ``(n, 3)`` (and optionally faces ``(f, 3)``) in mm."""
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
            raise SettingsError(f"the {what} needs at least 4 vertices as an (n, 3) array")
        if not np.isfinite(v).all():
            raise SettingsError(f"the {what} has non-finite vertex coordinates")
        if np.abs(v).max() > MAX_BODY_MM:
            raise SettingsError(f"the {what} reaches beyond {MAX_BODY_MM:g} mm")
        f = None
        if faces is not None:
            f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
            if len(f) and (f.min() < 0 or f.max() >= len(v)):
                raise SettingsError(f"the {what}'s faces index missing vertices")
        hull = _convex_hull(v[:, [0, 2]], what)
        digest = hashlib.sha256(np.round(v, 9).tobytes())
        if f is not None:
            digest.update(f.tobytes())
        return cls(vertices=v, faces=f, path=path, hull=hull,
                   y_extent=(float(v[:, 1].min()), float(v[:, 1].max())),
                   sha256=digest.hexdigest()[:16])

    @classmethod
    def load(cls, path: str, units: str = "mm", what: str = "mesh") -> BodyMesh:
        """Read a mesh file with gripdb's own loader (converted to mm)."""
        from .mesh import load_part

        part = load_part(str(path), units=units)
        return cls.from_arrays(part.vertices, part.faces, path=str(path), what=what)

    def mirrored(self) -> BodyMesh:
        """The mesh mirrored through the plane ``y = 0`` (finger A's mesh as finger B's)."""
        v = None if self.vertices is None else self.vertices * (1.0, -1.0, 1.0)
        f = None if self.faces is None else self.faces[:, ::-1].copy()
        return BodyMesh(vertices=v, faces=f, path=self.path, hull=self.hull,
                        y_extent=(-self.y_extent[1], -self.y_extent[0]),
                        sha256=self.sha256 + "-mirrored")

    def definition(self) -> dict:
        return {"path": self.path, "sha256": self.sha256,
                "hull": np.round(self.hull, 9).tolist(),
                "y_extent": [round(self.y_extent[0], 9), round(self.y_extent[1], 9)]}

    @classmethod
    def from_definition(cls, d: dict, what: str = "mesh") -> BodyMesh:
        try:
            hull = _convex_hull(np.asarray(d["hull"], dtype=np.float64).reshape(-1, 2), what)
            lo, hi = (float(x) for x in d["y_extent"])
        except (KeyError, TypeError, ValueError) as exc:
            raise SettingsError(f"the {what} definition is incomplete: {exc}") from None
        _check_number(lo, f"the {what}'s y extent", allow_negative=True)
        _check_number(hi, f"the {what}'s y extent", allow_negative=True)
        if hi < lo:
            raise SettingsError(f"the {what}'s y extent is empty")
        return cls(path=d.get("path"), hull=hull, y_extent=(lo, hi), sha256=str(d.get("sha256", "")))


def _convex_hull(points: np.ndarray, what: str) -> np.ndarray:
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        raise SettingsError(f"the {what} is flat in x-z (its projection has no area)") from None
    ring = points[hull.vertices]  # counter-clockwise for 2-D input
    if signed_area(ring) < 0:
        ring = ring[::-1]
    return np.ascontiguousarray(ring, dtype=np.float64)


def _check_number(value, what: str, *, positive: bool = False, allow_negative: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SettingsError(f"{what} must be a number, got {value!r}") from None
    if not np.isfinite(x):
        raise SettingsError(f"{what} must be finite, got {x}")
    if positive and not x > 0:
        raise SettingsError(f"{what} must be > 0 mm, got {x}")
    if not allow_negative and x < 0:
        raise SettingsError(f"{what} must be >= 0 mm, got {x}")
    if abs(x) > MAX_BODY_MM:
        raise SettingsError(f"{what} must be at most {MAX_BODY_MM:g} mm, got {x}")
    return x


def rectangle_uv(u0: float, u1: float, v0: float, v1: float) -> np.ndarray:
    """Counter-clockwise rectangle ``[u0, u1] × [v0, v1]``: ``(4, 2)``."""
    return np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]], dtype=np.float64)


@dataclass(frozen=True)
class GripperBody:
    """Fingers and palm of a parallel-jaw gripper (mm).

    Parameters
    ----------
    finger_thickness : float
        ``t``: each finger's thickness outward of its pad (along ∓y), > 0.
    finger_length : float
        ``L``: how far each finger reaches back along −z from the pads' palm-side edge
        (the lowest ``v`` of both pads) to the palm, > 0.
    palm_depth : float
        ``D``: the palm's extent along −z behind the fingers, > 0.
    clearance : float
        ``c``: the fingers open to ``w + 2c`` before closing (capped by the gripper's
        maximum opening), >= 0.
    finger_width : float, optional
        Finger extent along x, centred on the pad's u-centre (default: the pad's u-extent).
    palm_width : float, optional
        Palm extent along x, centred on the pads' u-centre (default: both pads' u-extent).
    palm_thickness : float, optional
        Palm extent along y, centred on the grasp's origin (default: from finger A's outer
        face to finger B's at the pre-grasp opening).
    tcp : (4, 4) array-like, optional
        The grasp frame in the flange frame (a rigid transform).  ``None``: the flange sits
        on the palm's back face, see :meth:`tcp_matrix`.
    finger_a_mesh, finger_b_mesh, palm_mesh : BodyMesh, optional
        Meshes replacing the boxes (finger B defaults to finger A's mesh mirrored through
        ``y = 0`` when only finger A's is given).
    mesh_opening : float, optional
        The opening (distance between the pads) at which the finger meshes are given;
        required with a finger mesh.
    """

    finger_thickness: float = 10.0
    finger_length: float = 40.0
    palm_depth: float = 30.0
    clearance: float = 0.0
    finger_width: float | None = None
    palm_width: float | None = None
    palm_thickness: float | None = None
    tcp: tuple | None = None
    finger_a_mesh: BodyMesh | None = None
    finger_b_mesh: BodyMesh | None = None
    palm_mesh: BodyMesh | None = None
    mesh_opening: float | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "finger_thickness", _check_number(self.finger_thickness, "finger thickness", positive=True))
        set_(self, "finger_length", _check_number(self.finger_length, "finger length", positive=True))
        set_(self, "palm_depth", _check_number(self.palm_depth, "palm depth", positive=True))
        set_(self, "clearance", _check_number(self.clearance, "pre-grasp clearance"))
        for name in ("finger_width", "palm_width", "palm_thickness"):
            v = getattr(self, name)
            if v is not None:
                set_(self, name, _check_number(v, name.replace("_", " "), positive=True))
        if self.tcp is not None:
            set_(self, "tcp", _check_tcp(self.tcp))
        for name in ("finger_a_mesh", "finger_b_mesh", "palm_mesh"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, BodyMesh):
                raise SettingsError(f"{name.replace('_', ' ')} must be a BodyMesh")
        if self.finger_b_mesh is not None and self.finger_a_mesh is None:
            raise SettingsError("a finger B mesh needs a finger A mesh too")
        if self.finger_a_mesh is not None:
            if self.mesh_opening is None:
                raise SettingsError("finger meshes need the opening they are given at (mesh opening)")
            set_(self, "mesh_opening", _check_number(self.mesh_opening, "mesh opening"))
        elif self.mesh_opening is not None:
            set_(self, "mesh_opening", _check_number(self.mesh_opening, "mesh opening"))

    # -- definition (JSON, hashed) -------------------------------------------------------

    def definition(self) -> dict:
        """A JSON-able dict with a stable key order (hash it with ``sort_keys``)."""
        return {
            "finger_thickness": self.finger_thickness,
            "finger_length": self.finger_length,
            "palm_depth": self.palm_depth,
            "clearance": self.clearance,
            "finger_width": self.finger_width,
            "palm_width": self.palm_width,
            "palm_thickness": self.palm_thickness,
            "tcp": None if self.tcp is None else np.round(np.asarray(self.tcp), 12).tolist(),
            "finger_a_mesh": None if self.finger_a_mesh is None else self.finger_a_mesh.definition(),
            "finger_b_mesh": None if self.finger_b_mesh is None else self.finger_b_mesh.definition(),
            "palm_mesh": None if self.palm_mesh is None else self.palm_mesh.definition(),
            "mesh_opening": self.mesh_opening,
        }

    @classmethod
    def from_definition(cls, d: dict) -> GripperBody:
        """Inverse of :meth:`definition` (meshes come back as their prisms, without the
        triangles)."""
        if not isinstance(d, dict):
            raise SettingsError("a gripper body definition must be a mapping")
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise SettingsError(f"unknown gripper body settings: {', '.join(sorted(unknown))}")
        kw = dict(d)
        for name in ("finger_a_mesh", "finger_b_mesh", "palm_mesh"):
            if kw.get(name) is not None:
                kw[name] = BodyMesh.from_definition(kw[name], what=name.replace("_", " "))
        return cls(**kw)

    # -- derived geometry ----------------------------------------------------------------

    def _finger_a(self) -> BodyMesh | None:
        return self.finger_a_mesh

    def _finger_b(self) -> BodyMesh | None:
        if self.finger_b_mesh is not None:
            return self.finger_b_mesh
        return None if self.finger_a_mesh is None else self.finger_a_mesh.mirrored()

    def palm_back(self, jaw_a: np.ndarray, jaw_b: np.ndarray | None = None) -> float:
        """``z`` of the palm's back face (the flange side) in the grasp frame."""
        jaw_b = jaw_a if jaw_b is None else jaw_b
        v0 = min(float(np.min(jaw_a[:, 1])), float(np.min(jaw_b[:, 1])))
        return v0 - self.finger_length - self.palm_depth

    def tcp_matrix(self, jaw_a: np.ndarray, jaw_b: np.ndarray | None = None) -> np.ndarray:
        """The grasp frame in the flange frame ``(4, 4)``: :attr:`tcp`, or by default a pure
        translation along z by the distance from the palm's back face to the origin."""
        if self.tcp is not None:
            return np.array(self.tcp, dtype=np.float64)
        m = np.eye(4)
        m[2, 3] = -self.palm_back(jaw_a, jaw_b)
        return m

    def volumes(self, jaw_a: np.ndarray, jaw_b: np.ndarray | None = None) -> list[Volume]:
        """The three volumes (finger A's sweep, finger B's sweep, the palm) for jaws
        ``(m, 2)`` in ``(u, v)``.

        Box fingers: footprint ``[u range of the pad (or finger_width about its centre)] ×
        [v0 − L, v_max of the pad]`` with ``v0`` the lowest v of both pads; finger A's sweep
        ``y ∈ [−w/2 − c − t, −w/2]``, finger B's ``[w/2, w/2 + c + t]``.  Box palm:
        ``[both pads' u range (or palm_width)] × [v0 − L − D, v0 − L]``, ``y`` from finger
        A's outer face to finger B's at pre-grasp, or ``±palm_thickness/2``.
        """
        jaw_a = np.asarray(jaw_a, dtype=np.float64)
        jaw_b = jaw_a if jaw_b is None else np.asarray(jaw_b, dtype=np.float64)
        t, length = self.finger_thickness, self.finger_length
        v0 = min(jaw_a[:, 1].min(), jaw_b[:, 1].min())
        out = []
        for name, bit, jaw, mesh in (("finger_a", FINGER_A, jaw_a, self._finger_a()),
                                     ("finger_b", FINGER_B, jaw_b, self._finger_b())):
            side = -1.0 if bit == FINGER_A else 1.0
            if mesh is None:
                u0, u1 = jaw[:, 0].min(), jaw[:, 0].max()
                if self.finger_width is not None:
                    uc = 0.5 * (u0 + u1)
                    u0, u1 = uc - 0.5 * self.finger_width, uc + 0.5 * self.finger_width
                foot = rectangle_uv(u0, u1, v0 - length, jaw[:, 1].max())
                near, far = 0.0, t  # outward of the pad
            else:
                # mesh at opening m: finger A's pad plane at y = -m/2, B's at +m/2; offsets
                # outward of the pad plane (may be negative where the mesh pokes inward)
                foot = mesh.hull
                m = self.mesh_opening
                ext = np.array(mesh.y_extent) - side * m / 2
                near, far = (-ext[1], -ext[0]) if bit == FINGER_A else (ext[0], ext[1])
            if bit == FINGER_A:
                lo, hi = YBound("a_pre", -far), YBound("a_contact", -near)
            else:
                lo, hi = YBound("b_contact", near), YBound("b_pre", far)
            out.append(Volume(name, bit, foot, lo, hi))
        if self.palm_mesh is None:
            u0 = min(jaw_a[:, 0].min(), jaw_b[:, 0].min())
            u1 = max(jaw_a[:, 0].max(), jaw_b[:, 0].max())
            if self.palm_width is not None:
                uc = 0.5 * (u0 + u1)
                u0, u1 = uc - 0.5 * self.palm_width, uc + 0.5 * self.palm_width
            foot = rectangle_uv(u0, u1, v0 - length - self.palm_depth, v0 - length)
            if self.palm_thickness is None:
                lo, hi = self._finger_outer(out)
            else:
                h = 0.5 * self.palm_thickness
                lo, hi = YBound("centre", -h), YBound("centre", h)
        else:
            foot = self.palm_mesh.hull
            lo, hi = YBound("centre", self.palm_mesh.y_extent[0]), YBound("centre", self.palm_mesh.y_extent[1])
        out.append(Volume("palm", PALM, foot, lo, hi))
        return out

    def _finger_outer(self, fingers: list[Volume]) -> tuple[YBound, YBound]:
        """The fingers' outer faces at pre-grasp (the box palm spans them)."""
        return fingers[0].lo, fingers[1].hi

    def corners(self, jaw_a: np.ndarray, jaw_b: np.ndarray | None, width: float,
                clearance: float, lift_b: float = 0.0) -> list[np.ndarray]:
        """Vertices of the three volumes in the grasp frame for a grasp of ``width`` and
        effective clearance: ``[(8, 3), (8, 3), (8, 3)]`` for a box body (a mesh volume's
        prism has ``2m`` vertices).  ``lift_b`` moves finger B's pad plane outward from
        ``w/2`` (see :func:`gripdb.collision.finger_b_depth`)."""
        half_a, half_b = 0.5 * width, 0.5 * width + lift_b
        return [v.corners(half_a, half_b, clearance) for v in self.volumes(jaw_a, jaw_b)]

    def placed_corners(self, jaw_a: np.ndarray, jaw_b: np.ndarray | None, poses: np.ndarray,
                        widths: np.ndarray, opening_max: float) -> list[np.ndarray]:
        """The corners of each volume (fingers' sweeps from pre-grasp to contact, the palm) at
        grasps of ``poses`` ``(k, 4, 4)`` and ``widths`` ``(k,)``, in the part's frame: one
        ``(k, p, 3)`` array per volume.  Grasps of one width share their local corners."""
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
        w_all = np.round(np.asarray(widths, dtype=np.float64).reshape(-1), 9)
        out = [np.zeros((len(poses), 2 * len(v.footprint), 3)) for v in self.volumes(jaw_a, jaw_b)]
        for w in np.unique(w_all):
            rows = np.flatnonzero(w_all == w)
            c = float(effective_clearance(self, w, opening_max))
            for placed, local in zip(out, self.corners(jaw_a, jaw_b, float(w), c), strict=True):
                placed[rows] = (np.einsum("kij,pj->kpi", poses[rows, :3, :3], local)
                                + poses[rows, None, :3, 3])
        return out


def effective_clearance(body: GripperBody, opening, opening_max: float) -> np.ndarray:
    """``min(c, (opening_max − opening)/2)``, at least 0, for openings ``(k,)``."""
    o = np.asarray(opening, dtype=np.float64)
    return np.maximum(np.minimum(body.clearance, 0.5 * (float(opening_max) - o)), 0.0)


def _check_tcp(tcp) -> tuple:
    try:
        m = np.asarray(tcp, dtype=np.float64)
    except (TypeError, ValueError):
        raise SettingsError("the TCP must be a 4 x 4 matrix of numbers") from None
    if m.shape != (4, 4):
        raise SettingsError(f"the TCP must be a 4 x 4 matrix, got shape {m.shape}")
    if not np.isfinite(m).all():
        raise SettingsError("the TCP has non-finite entries")
    r = m[:3, :3]
    if not (np.allclose(r @ r.T, np.eye(3), atol=1e-6) and np.linalg.det(r) > 0):
        raise SettingsError("the TCP's rotation part must be a rotation (orthonormal, det +1)")
    if not np.allclose(m[3], (0, 0, 0, 1), atol=1e-12):
        raise SettingsError("the TCP's last row must be (0, 0, 0, 1)")
    if np.abs(m[:3, 3]).max() > MAX_BODY_MM:
        raise SettingsError(f"the TCP's offset must be at most {MAX_BODY_MM:g} mm")
    return tuple(tuple(float(x) for x in row) for row in m)
