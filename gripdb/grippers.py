"""Gripper models: a jaw polygon per finger and an opening range.

Grippers come from three places: gripdb's own (:func:`builtin_grippers`), plugins (the
``register_grippers`` hook) and the database (``gripdb gripper add``: rows of the
``grippers`` table whose ``source`` is ``user``).  This module is the model and the parsing
of what a user types; keeping user grippers in the database, and looking a name up in all
three places, is :mod:`gripdb.store.grippers`.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field

import numpy as np

from .body import GripperBody
from .errors import InputError, SettingsError
from .geometry import orient, signed_area
from .security import (
    DEFAULT_FRICTION,
    DEFAULT_GRIP_FORCE,
    MAX_FRICTION,
    MAX_GRIP_FORCE,
    check_positive,
)

#: ``source`` of the grippers a user added to the database (``gripdb gripper add``)
USER_SOURCE = "user"

#: jaw coordinates (|u|, |v|) and the opening are at most this, in mm (10 m): beyond it a
#: size is a typing error, and areas and grids would overflow
MAX_GRIPPER_MM = 10_000.0
#: most vertices of one jaw polygon: clipping time grows with it, and a jaw is a pad, not
#: a scanned outline (a 20,000-vertex jaw took 31 s to list and 71 s to ingest)
MAX_JAW_VERTICES = 1000


@dataclass
class Gripper:
    """A parallel-jaw gripper.

    ``jaw_a`` and ``jaw_b`` are the fingers' contact polygons in the (u, v) frame of
    DESIGN.md (u across the finger, v from the palm toward the fingertip), both seen looking
    along the closing direction of finger A.  ``jaw_b=None`` means both fingers alike.
    A jaw polygon is one simple ring; it need not be convex (an L-shaped pad is fine).

    ``finger_mesh`` optionally names a mesh of the finger body (kept from gripdb 0.1; a
    body for collision checks is ``body``); it is part of the definition only when given.

    ``body`` (a :class:`~gripdb.body.GripperBody`: fingers, palm, pre-grasp clearance, TCP)
    makes the stored grasps checked for collision with the part.  It is part of the
    definition (and its hash) only when given; :attr:`pads_hash` leaves it out, so that
    grippers with the same pads and openings share their overlaps.
    """

    name: str
    jaw_a: np.ndarray
    jaw_b: np.ndarray | None = None
    opening_min: float = 0.0
    opening_max: float = 200.0
    source: str = "builtin"
    description: str = ""
    extra: dict = field(default_factory=dict)
    finger_mesh: str | None = None
    body: GripperBody | None = None
    #: the grip force each finger presses with (N) and the pads' friction coefficient on
    #: the part, for grasp security (None: :data:`gripdb.security.DEFAULT_GRIP_FORCE`,
    #: ``DEFAULT_FRICTION``).  Not part of the definition or its hash: they change no
    #: stored value, only the security a query computes
    grip_force: float | None = None
    friction: float | None = None

    def __post_init__(self):
        self.jaw_a = _check_jaw(self.name, self.jaw_a)
        if self.jaw_b is not None:
            self.jaw_b = _check_jaw(self.name, self.jaw_b)
            if self.jaw_b.shape == self.jaw_a.shape and np.allclose(self.jaw_b, self.jaw_a):
                self.jaw_b = None
        try:
            self.opening_min, self.opening_max = float(self.opening_min), float(self.opening_max)
        except (TypeError, ValueError):
            raise SettingsError(f"gripper {self.name!r}: the opening must be two numbers") from None
        if not (np.isfinite(self.opening_max) and 0 <= self.opening_min <= self.opening_max):
            raise SettingsError(
                f"gripper {self.name!r}: opening must satisfy 0 <= min <= max, "
                f"got {self.opening_min}..{self.opening_max}"
            )
        if self.opening_max > MAX_GRIPPER_MM:
            raise SettingsError(f"gripper {self.name!r}: the opening is at most {MAX_GRIPPER_MM:g} mm, "
                                f"got {self.opening_max:g}")
        if self.finger_mesh is not None:
            self.finger_mesh = str(self.finger_mesh)
        if self.body is not None and not isinstance(self.body, GripperBody):
            raise SettingsError(f"gripper {self.name!r}: body must be a GripperBody")
        if self.grip_force is not None:
            self.grip_force = check_positive(self.grip_force, f"gripper {self.name!r}: the grip force",
                                             MAX_GRIP_FORCE, " N", "grip_force")
        if self.friction is not None:
            self.friction = check_positive(self.friction, f"gripper {self.name!r}: the friction coefficient",
                                           MAX_FRICTION, "", "friction")

    @property
    def force_and_friction(self) -> tuple[float, float]:
        """The grip force (N) and friction in use: the stated ones or the defaults."""
        return (DEFAULT_GRIP_FORCE if self.grip_force is None else self.grip_force,
                DEFAULT_FRICTION if self.friction is None else self.friction)

    @property
    def finger_b(self) -> np.ndarray:
        return self.jaw_a if self.jaw_b is None else self.jaw_b

    @property
    def symmetric(self) -> bool:
        return self.jaw_b is None

    def pads_definition(self) -> dict:
        """The pads and the opening range: what the overlaps depend on."""
        d = {
            "jaw_a": np.round(self.jaw_a, 9).tolist(),
            "jaw_b": None if self.jaw_b is None else np.round(self.jaw_b, 9).tolist(),
            "opening_min": float(self.opening_min),
            "opening_max": float(self.opening_max),
        }
        if self.finger_mesh is not None:  # only then: older hashes stay what they were
            d["finger_mesh"] = self.finger_mesh
        return d

    def definition(self) -> dict:
        """The whole definition: the pads and, when there is one, the body."""
        d = self.pads_definition()
        if self.body is not None:  # only then: hashes of grippers without a body stay
            d["body"] = self.body.definition()
        return d

    @property
    def definition_hash(self) -> str:
        return _hash(self.definition())

    @property
    def pads_hash(self) -> str:
        """The hash of :meth:`pads_definition`: equal for grippers whose overlaps are."""
        return _hash(self.pads_definition())

    @property
    def is_user(self) -> bool:
        return is_user_source(self.source)


def _hash(d: dict) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _check_jaw(name: str, jaw) -> np.ndarray:
    try:
        arr = np.asarray(jaw, dtype=np.float64)
    except (TypeError, ValueError):
        raise SettingsError(f"gripper {name!r}: a jaw polygon needs at least 3 finite (u, v) points") from None
    if arr.ndim == 2 and len(arr) > 3 and arr.shape[1] == 2 and np.array_equal(arr[0], arr[-1]):
        arr = arr[:-1]  # a closed ring written out with its first vertex repeated
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3 or not np.isfinite(arr).all():
        raise SettingsError(f"gripper {name!r}: a jaw polygon needs at least 3 finite (u, v) points")
    if len(arr) > MAX_JAW_VERTICES:  # before the quadratic self-crossing test
        raise SettingsError(f"gripper {name!r}: a jaw polygon has at most {MAX_JAW_VERTICES} vertices, "
                            f"got {len(arr):,}", hint="simplify the pad's outline")
    if float(np.abs(arr).max()) > MAX_GRIPPER_MM:
        raise SettingsError(f"gripper {name!r}: jaw coordinates are at most {MAX_GRIPPER_MM:g} mm "
                            f"from the origin, got {float(np.abs(arr).max()):.4g}")
    if abs(signed_area(arr)) <= 1e-12:
        raise SettingsError(f"gripper {name!r}: jaw polygon has no area")
    if _self_crossing(arr):
        raise SettingsError(f"gripper {name!r}: jaw polygon crosses itself",
                            hint="list the vertices in order around the outline")
    return orient(arr, ccw=True)


def _self_crossing(ring: np.ndarray) -> bool:
    """Whether two non-adjacent edges of ``ring`` meet (a bow tie, a loop)."""
    n = len(ring)
    a, b = ring, np.roll(ring, -1, axis=0)
    scale = max(float(np.abs(ring).max()), 1.0)
    eps = 1e-12 * scale * scale

    def cross(o, p, q):
        return (p[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (p[..., 1] - o[..., 1]) * (q[..., 0] - o[..., 0])

    for i in range(n):
        js = np.array([j for j in range(i + 1, n) if j != i + 1 and not (i == 0 and j == n - 1)], dtype=int)
        if not len(js):
            continue
        p1, p2, q1, q2 = a[i], b[i], a[js], b[js]
        d1, d2 = cross(q1, q2, p1), cross(q1, q2, p2)
        d3, d4 = cross(p1, p2, q1), cross(p1, p2, q2)
        proper = (((d1 > eps) & (d2 < -eps)) | ((d1 < -eps) & (d2 > eps))) & (
            ((d3 > eps) & (d4 < -eps)) | ((d3 < -eps) & (d4 > eps)))
        if proper.any():
            return True
        # a vertex of one edge on the other edge (touching) also breaks simplicity
        for d, p, s0, s1 in ((d1, p1, q1, q2), (d2, p2, q1, q2)):
            on = np.abs(d) <= eps
            if on.any():
                lo, hi = np.minimum(s0, s1) - 1e-12 * scale, np.maximum(s0, s1) + 1e-12 * scale
                inside = ((p >= lo) & (p <= hi)).all(axis=1)
                if (on & inside).any():
                    return True
    return False


def rectangle(width: float, height: float) -> np.ndarray:
    """A ``width × height`` jaw centred on the origin (u across, v along the finger)."""
    w, h = width / 2, height / 2
    return np.array([[-w, -h], [w, -h], [w, h], [-w, h]], dtype=np.float64)


def builtin_grippers() -> list[Gripper]:
    return [
        Gripper(
            name="jaw-20x30",
            jaw_a=rectangle(20.0, 30.0),
            opening_min=0.0,
            opening_max=200.0,
            source="builtin: the paper's 20 mm x 30 mm jaw (samples/jaw_20x30.stl)",
            description="the paper's rectangular 20 x 30 mm jaw, both fingers alike, opening 0-200 mm",
        )
    ]


# --- parsing what a user types --------------------------------------------------------


def _number(text: str, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise SettingsError(f"{what}: {text!r} is not a number") from None
    if not np.isfinite(x):
        raise SettingsError(f"{what}: {text!r} is not a finite number")
    return x


def parse_rect(text: str, what: str = "--rect") -> np.ndarray:
    """``"WxH"`` (``x``, ``X`` or ``×``) → a ``W × H`` rectangle centred on the origin."""
    parts = text.strip().lower().replace("×", "x").split("x")
    if len(parts) != 2:
        raise SettingsError(f"{what} {text!r}: expected WIDTHxHEIGHT, e.g. 20x30")
    w, h = (_number(p.strip(), what) for p in parts)
    if w <= 0 or h <= 0:
        raise SettingsError(f"{what} {text!r}: width and height must be > 0")
    return rectangle(w, h)


def parse_polygon(text: str, what: str = "--polygon") -> np.ndarray:
    """``"u,v u,v ..."`` (pairs separated by spaces or ``;``) → ``(k, 2)`` points."""
    pairs = [p for p in text.replace(";", " ").split() if p]
    if len(pairs) < 3:
        raise SettingsError(f"{what}: a polygon needs at least 3 points 'u,v', got {len(pairs)}")
    pts = []
    for p in pairs:
        uv = p.split(",")
        if len(uv) != 2:
            raise SettingsError(f"{what}: {p!r} is not a point 'u,v'")
        pts.append([_number(uv[0], what), _number(uv[1], what)])
    return np.array(pts, dtype=np.float64)


def parse_opening(text: str, what: str = "--opening") -> tuple[float, float]:
    """``"MIN..MAX"`` → ``(min, max)`` in mm."""
    if ".." not in text:
        raise SettingsError(f"{what} {text!r}: expected MIN..MAX, e.g. 0..85")
    lo, hi = text.split("..", 1)
    lo_v, hi_v = _number(lo.strip(), what), _number(hi.strip(), what)
    if not (0 <= lo_v <= hi_v):
        raise SettingsError(f"{what} {text!r}: needs 0 <= MIN <= MAX")
    return lo_v, hi_v


def parse_vector(text: str, what: str = "--normal") -> np.ndarray:
    parts = text.split(",")
    if len(parts) != 3:
        raise SettingsError(f"{what} {text!r}: expected x,y,z")
    v = np.array([_number(p.strip(), what) for p in parts])
    n = float(np.linalg.norm(v))
    if n == 0:
        raise SettingsError(f"{what} {text!r}: the vector has no length")
    return v / n


# --- a gripper file (TOML) ------------------------------------------------------------

TOML_KEYS = {"description", "opening", "opening_min", "opening_max", "jaw_a", "jaw_b", "finger_mesh",
             "body", "grip_force", "friction"}
#: keys of a gripper file's ``[body]`` table
BODY_KEYS = {"finger", "palm", "clearance", "finger_width", "palm_width", "palm_thickness", "tcp",
             "finger_a_mesh", "finger_b_mesh", "palm_mesh", "mesh_opening", "mesh_units"}


def _toml_module():
    try:
        import tomllib  # Python 3.11+
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise SettingsError("reading a gripper file needs Python 3.11+ or the 'tomli' package",
                                hint="pip install tomli") from None
    return tomllib


def _toml_jaw(value, key: str, path: str) -> np.ndarray:
    if isinstance(value, dict):
        unknown = set(value) - {"polygon", "rect"}
        if unknown or len(value) != 1:
            raise InputError(f"[{key}] needs exactly one of 'polygon' or 'rect'", path=path)
        if "rect" in value:
            r = value["rect"]
            if isinstance(r, str):
                return parse_rect(r, what=f"{key}.rect")
            if not (isinstance(r, list) and len(r) == 2):
                raise InputError(f"{key}.rect must be [width, height]", path=path)
            return parse_rect(f"{r[0]}x{r[1]}", what=f"{key}.rect")
        value = value["polygon"]
    if isinstance(value, str):
        return parse_polygon(value, what=key)
    if not isinstance(value, list) or not all(isinstance(p, list) and len(p) == 2 for p in value):
        raise InputError(f"{key} must be a list of [u, v] points", path=path)
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{key} must hold numbers", path=path) from None


def gripper_from_toml(name: str, path: str) -> Gripper:
    """A user gripper from a TOML file::

        description = "soft pads, 85 mm stroke"
        opening = [0, 85]                  # or opening_min = 0, opening_max = 85
        jaw_a = [[-10, -15], [10, -15], [10, 15], [-10, 15]]   # or: jaw_a = {rect = [20, 30]}
        jaw_b = {polygon = [[0, 0], [20, 0], [20, 8], [8, 8], [8, 30], [0, 30]]}  # optional
        finger_mesh = "finger.stl"         # optional, relative to this file
        grip_force = 120                   # optional: N per finger (grasp security)
        friction = 0.4                     # optional: pad friction coefficient

        [body]                             # optional: fingers and palm, for collisions
        finger = [10, 40]                  # thickness outward of the pad x length back, mm
        palm = 30                          # palm depth behind the fingers, mm
        clearance = 5                      # pre-grasp: each finger this much wider, mm
        # finger_width, palm_width, palm_thickness (mm), tcp = 4 x 4 rows,
        # finger_a_mesh / finger_b_mesh / palm_mesh = "file.stl" with mesh_opening (mm)

    Jaw polygons are in the (u, v) frame of DESIGN.md, finger B's seen like finger A's:
    looking along finger A's closing direction."""
    tomllib = _toml_module()
    if not os.path.isfile(path):
        raise InputError("no such file", path=path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not a valid TOML file: {exc}", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the gripper file: {exc}", path=path) from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise InputError("not a usable TOML file: nested too deeply", path=path) from None
    unknown = sorted(set(doc) - TOML_KEYS)
    if unknown:
        raise InputError(f"unknown key{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}",
                         path=path, hint="known: " + ", ".join(sorted(TOML_KEYS)))
    if "jaw_a" not in doc:
        raise InputError("the gripper file needs jaw_a", path=path)
    lo, hi = 0.0, 200.0
    if "opening" in doc:
        op = doc["opening"]
        if isinstance(op, str):
            lo, hi = parse_opening(op, what="opening")
        elif isinstance(op, list) and len(op) == 2:
            lo, hi = op
        else:
            raise InputError("opening must be [min, max] or 'MIN..MAX'", path=path)
    lo, hi = doc.get("opening_min", lo), doc.get("opening_max", hi)
    finger = doc.get("finger_mesh")
    if finger is not None:
        finger = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), str(finger)))
    desc = doc.get("description", "")
    try:
        body = None if doc.get("body") is None else _toml_body(doc["body"], path)
        return user_gripper(
            name, _toml_jaw(doc["jaw_a"], "jaw_a", path),
            None if doc.get("jaw_b") is None else _toml_jaw(doc["jaw_b"], "jaw_b", path),
            lo, hi, description=str(desc), finger_mesh=finger, body=body,
            grip_force=doc.get("grip_force"), friction=doc.get("friction"),
        )
    except SettingsError as exc:
        raise InputError(exc.message, path=path, hint=exc.hint) from None


def _toml_body(doc, path: str) -> GripperBody:
    if not isinstance(doc, dict):
        raise InputError("[body] must be a table", path=path)
    unknown = sorted(set(doc) - BODY_KEYS)
    if unknown:
        raise InputError(f"unknown [body] key{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}",
                         path=path, hint="known: " + ", ".join(sorted(BODY_KEYS)))
    finger = doc.get("finger")
    if isinstance(finger, str):
        finger = parse_finger(finger, what="body.finger")
    if not (isinstance(finger, list | tuple) and len(finger) == 2):
        raise InputError("[body] needs finger = [thickness, length] (mm)", path=path)
    if "palm" not in doc:
        raise InputError("[body] needs palm = depth (mm)", path=path)
    here = os.path.dirname(os.path.abspath(path))
    meshes = {k: os.path.normpath(os.path.join(here, str(doc[k])))
              for k in ("finger_a_mesh", "finger_b_mesh", "palm_mesh") if doc.get(k) is not None}
    return make_body(finger[0], finger[1], doc["palm"], doc.get("clearance", 0.0),
                     finger_width=doc.get("finger_width"), palm_width=doc.get("palm_width"),
                     palm_thickness=doc.get("palm_thickness"), tcp=doc.get("tcp"),
                     mesh_opening=doc.get("mesh_opening"), mesh_units=doc.get("mesh_units", "mm"),
                     **meshes)


def parse_finger(text: str, what: str = "--finger") -> tuple[float, float]:
    """``"TxL"`` → (thickness, length) of a finger in mm."""
    parts = text.strip().lower().replace("×", "x").split("x")
    if len(parts) != 2:
        raise SettingsError(f"{what} {text!r}: expected THICKNESSxLENGTH, e.g. 10x40")
    t, length = (_number(p.strip(), what) for p in parts)
    return t, length


def make_body(finger_thickness, finger_length, palm_depth, clearance=0.0, *, finger_width=None,
              palm_width=None, palm_thickness=None, tcp=None, finger_a_mesh: str | None = None,
              finger_b_mesh: str | None = None, palm_mesh: str | None = None,
              mesh_opening=None, mesh_units: str = "mm") -> GripperBody:
    """A :class:`~gripdb.body.GripperBody` from sizes (mm) and optional mesh files (read
    with gripdb's loader, in ``mesh_units``)."""
    from .body import BodyMesh

    def mesh(p, what):
        return None if p is None else BodyMesh.load(p, units=mesh_units, what=what)

    return GripperBody(finger_thickness=finger_thickness, finger_length=finger_length,
                       palm_depth=palm_depth, clearance=clearance, finger_width=finger_width,
                       palm_width=palm_width, palm_thickness=palm_thickness,
                       tcp=tcp,
                       finger_a_mesh=mesh(finger_a_mesh, "finger A mesh"),
                       finger_b_mesh=mesh(finger_b_mesh, "finger B mesh"),
                       palm_mesh=mesh(palm_mesh, "palm mesh"), mesh_opening=mesh_opening)


# --- a jaw from a mesh ----------------------------------------------------------------

#: a planar face on a jaw mesh holds at least this fraction of the mesh's surface area
#: (the facets of a tessellated curved surface hold less)
JAW_FACE_MIN_FRACTION = 0.02
#: with ``--normal``, the chosen face's outward normal is at most this far off (degrees)
JAW_NORMAL_MAX_DEG = 10.0


@dataclass
class JawFromMesh:
    polygon: np.ndarray
    normal: np.ndarray
    centroid: np.ndarray
    area: float
    notes: list[str] = field(default_factory=list)


def jaw_from_mesh(path: str, normal=None, units: str = "mm", registry=None) -> JawFromMesh:
    """The contact polygon of a jaw pad's mesh.

    The mesh goes through a part's stages (:func:`gripdb.mesh.load_part`, the registry's
    ``plane`` clusterer, :func:`gripdb.faces.group_surfaces`,
    :func:`gripdb.contours.region_for`).  The contact face is the largest planar surface,
    or, with ``normal``, the one whose outward normal is closest to it.  Its outer ring
    becomes the jaw polygon:

    * centred on the face's area centroid (holes counted);
    * u, v are the axes of ``Frame.from_plane(-n)``, where n is the face's outward
      normal: the frame gripdb gives the *part* face the pad presses on, so u × v = -n and
      the polygon is seen looking along the closing direction (which is n), as DESIGN.md
      asks.  For a pad whose contact face has outward normal (0, 0, -1), u = x and v = y
      of the mesh (``samples/jaw_20x30.stl``); for (0, 0, +1), u = x and v = -y; other
      normals get the minimal rotation of that frame.
    """
    from .contours import Frame, region_for
    from .faces import group_surfaces
    from .mesh import load_part
    from .plugins import get_registry
    from .tolerances import DEFAULT

    reg = registry or get_registry()
    tol = DEFAULT
    part = load_part(path, units=units, tol=tol)
    faces = reg.get("clusterer", "plane").cluster(part, tol)
    surfaces = group_surfaces(part, faces, tol)
    total = float(sum(f.area for f in faces))
    planar = [s for s in surfaces if s.area >= JAW_FACE_MIN_FRACTION * total and s.area > 0]
    if not planar:
        raise InputError("no planar face on the jaw mesh", path=path,
                         hint=f"the jaw face must hold at least {JAW_FACE_MIN_FRACTION:.0%} of the mesh's area")
    notes = list(part.warnings)
    if normal is not None:
        want = np.asarray(normal, dtype=np.float64)
        want = want / np.linalg.norm(want)
        best = max(planar, key=lambda s: (round(float(s.normal @ want), 9), s.area))
        off = float(np.degrees(np.arccos(np.clip(best.normal @ want, -1, 1))))
        if off > JAW_NORMAL_MAX_DEG:
            raise InputError(
                f"no planar face on the jaw mesh has an outward normal within "
                f"{JAW_NORMAL_MAX_DEG:g} degrees of {_vec(want)}", path=path,
                hint="normals of the largest faces: " + ", ".join(_vec(s.normal) for s in planar[:6]))
    else:
        best = max(planar, key=lambda s: s.area)
        ties = [s for s in planar if s is not best and s.area >= best.area * (1 - 1e-6)]
        if ties:
            notes.append(f"{len(ties) + 1} planar faces are equally large; took the one with outward "
                         f"normal {_vec(best.normal)} (pass --normal to choose)")
    tri_ids = np.concatenate([faces[f].triangles for f in best.faces])
    own = Frame.from_plane(best.normal, best.offset)
    eps = tol.plane_tol(part.diagonal)
    region = region_for(part.vertices, part.faces[tri_ids], own, eps, reg.get("contours", "boundary"))
    outers = [r for r in region.rings if signed_area(r) > 0]
    holes = [r for r in region.rings if signed_area(r) < 0]
    if not outers:
        raise InputError("no planar face on the jaw mesh", path=path, hint="the face has no outline")
    outer = max(outers, key=signed_area)
    if len(outers) > 1:
        notes.append(f"the jaw face has {len(outers)} separate pieces; took the largest")
    if holes:
        notes.append(f"the jaw face has {len(holes)} hole{'s' if len(holes) > 1 else ''}; "
                     "a jaw polygon is one ring, so they are filled")
    # the face's area centroid (holes counted), in its own frame
    areas = np.array([signed_area(r) for r in region.rings])
    cents = np.array([_ring_centroid(r) for r in region.rings])
    c2 = (areas[:, None] * cents).sum(axis=0) / areas.sum()
    jaw_frame = Frame.from_plane(-best.normal, -best.offset)
    centre3 = own.to_3d(c2)
    uv = jaw_frame.to_2d(own.to_3d(outer)) - jaw_frame.to_2d(centre3)
    poly = orient(np.round(uv, 9) + 0.0, ccw=True)
    return JawFromMesh(polygon=poly, normal=np.asarray(best.normal, dtype=np.float64),
                       centroid=centre3, area=float(signed_area(poly)), notes=notes)


def _ring_centroid(r: np.ndarray) -> np.ndarray:
    x, y = r[:, 0], r[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = c.sum() / 2
    return np.array([((x + xn) * c).sum(), ((y + yn) * c).sum()]) / (6 * a)


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(x):.4g}" for x in np.asarray(v) + 0.0) + ")"


# --- user grippers: the model ------------------------------------------------------------


def is_user_source(source: str | None) -> bool:
    return bool(source) and (source == USER_SOURCE or source.startswith(USER_SOURCE + " {"))


def user_gripper(name, jaw_a, jaw_b=None, opening_min=0.0, opening_max=200.0,
                 description: str = "", finger_mesh: str | None = None,
                 body: GripperBody | None = None, grip_force: float | None = None,
                 friction: float | None = None) -> Gripper:
    """A gripper a user adds, its jaws rounded as the database keeps them (so its
    definition hash is the same before and after a round trip)."""
    check_name(name)
    g = Gripper(name=name, jaw_a=jaw_a, jaw_b=jaw_b, opening_min=opening_min,
                opening_max=opening_max, source=USER_SOURCE, description=description,
                finger_mesh=finger_mesh, body=body, grip_force=grip_force, friction=friction)
    g.jaw_a = _canonical(g.jaw_a)
    if g.jaw_b is not None:
        g.jaw_b = _canonical(g.jaw_b)
    return g


def _canonical(ring: np.ndarray) -> np.ndarray:
    """Rounded as stored, starting at the lowest (u, then v) vertex: one outline, one
    definition, whichever vertex it was written from."""
    r = np.round(ring, 9) + 0.0
    k = int(np.lexsort((r[:, 1], r[:, 0]))[0])
    return np.roll(r, -k, axis=0)


def check_name(name: str) -> None:
    if not name or not name.strip() or name != name.strip() or len(name) > 255:
        raise SettingsError(f"gripper name {name!r}: use 1-255 characters with no leading or trailing space")


def user_source(g: Gripper) -> str:
    """What a user gripper's ``source`` column holds: ``user``, or ``user {json}`` with
    the description and finger mesh (the table has no columns of their own for them)."""
    extra = {k: v for k, v in (("description", g.description), ("finger_mesh", g.finger_mesh)) if v}
    text = USER_SOURCE + (" " + json.dumps(extra, sort_keys=True) if extra else "")
    if len(text) > 1024:
        raise SettingsError(f"gripper {g.name!r}: description and finger mesh path are too long to store")
    return text


def describe(g: Gripper, origin: str) -> dict:
    """What ``gripdb gripper show`` and ``list`` print about a gripper."""
    return {
        "name": g.name, "opening_min": g.opening_min, "opening_max": g.opening_max,
        "jaw_a": g.jaw_a.tolist(), "jaw_b": None if g.jaw_b is None else g.jaw_b.tolist(),
        "jaw_a_area": round(signed_area(g.jaw_a), 6),
        "jaw_b_area": round(signed_area(g.finger_b), 6),
        "symmetric": g.symmetric, "plugin": origin, "source": g.source,
        "description": g.description, "finger_mesh": g.finger_mesh,
        "body": None if g.body is None else g.body.definition(),
        "grip_force": g.force_and_friction[0], "friction": g.force_and_friction[1],
        "defaults": [k for k in ("grip_force", "friction") if getattr(g, k) is None],
        "definition_hash": g.definition_hash, "pads_hash": g.pads_hash,
    }
