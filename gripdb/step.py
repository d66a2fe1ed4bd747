"""STEP parts (AP203/AP214/AP242) through OpenCascade (the ``step`` extra: cadquery-ocp).

The planar faces come straight from the B-rep: each planar face's exact plane (normal and
offset from its ``gp_Pln``) and its wires, the outer one and the holes.  OpenCascade's
mesher (``BRepMesh_IncrementalMesh``, linear deflection = the chord tolerance) gives the
triangulation that everything needing a mesh uses (collision, mass, poses, plots, the
stored mesh); the wires are read from the same discretization
(``BRep_Tool.PolygonOnTriangulation``), so a planar face's rings are exactly the outline of
its triangles and curved edges are polygons within the chord tolerance.

Written against cadquery-ocp's OCP bindings rather than build123d: gripdb needs only the
reader, the mesher and face/wire traversal, and build123d adds a dozen dependencies (and
its own release cadence) on top of the same OCP wheel.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .limits import Limits
from .limits import current as current_limits
from .settings import UNITS

#: the chord tolerance (mm) when none is given: OpenCascade's linear deflection
DEFAULT_CHORD_TOL = 0.01
#: OpenCascade's angular deflection (radians) of the mesher, fixed
ANGULAR_DEFLECTION = 0.5

#: the hint of the error when OpenCascade is not installed
EXTRA_HINT = "install the step extra: pip install 'gripdb[step]', Python >= 3.11"

#: OpenCascade's names of STEP length units → gripdb's unit names
_UNIT_NAMES = {"MM": "mm", "MILLIMETRE": "mm", "MILLIMETER": "mm", "CM": "cm", "CENTIMETRE": "cm",
               "M": "m", "METRE": "m", "METER": "m", "INCH": "in", "IN": "in", "FT": "ft",
               "FOOT": "ft", "UM": "um", "MICRON": "um", "MICROMETRE": "um"}


@dataclass
class BrepFace:
    """One planar face of the B-rep.

    Attributes
    ----------
    index : int
        The face's number in the solid (1-based, OpenCascade's ``TopExp::MapShapes``
        order: FreeCAD's ``FaceN``).
    normal : (3,) float64
        Unit outward normal of the face's plane; the plane is ``normal · p = offset``.
    rings : list of (k, 3) float64
        The outer wire first, then the inner wires, as closed polygons (first vertex not
        repeated), in the loader's units.
    triangles : (t,) int64
        The face's triangles (indices into the faces the loader returned; after
        :func:`gripdb.mesh.load_part`, into ``Part.faces``).
    """

    index: int
    normal: np.ndarray
    offset: float
    rings: list[np.ndarray]
    triangles: np.ndarray


@dataclass
class StepSolid:
    """One solid of a STEP file, meshed: vertices in mm, triangles wound outwards."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    planes: list[BrepFace] = field(default_factory=list)


@dataclass
class StepFile:
    """What :func:`read_step` read: the file's declared length unit and its solids."""

    units: str
    mm_per_unit: float
    solids: list[StepSolid]


def unavailable_reason() -> str | None:
    """``None`` when OpenCascade (OCP) can be imported, else one line saying so."""
    try:
        import OCP.STEPControl  # noqa: F401
    except ImportError:
        return f"reading STEP needs OpenCascade ({EXTRA_HINT})"
    return None


def _sniff(path: str) -> None:
    with open(path, "rb") as fh:
        head = fh.read(64)
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"ISO-10303-21"):
        raise InputError("not a STEP file: it does not begin with 'ISO-10303-21;'", path=path,
                         hint="a STEP file (AP203/AP214/AP242) starts with that line")


def _cast(kind: str, shape):
    """``TopoDS::Solid(shape)`` and the like: a static method ``Solid_s`` in OCP 7, a
    function ``Solid`` in OCP 8 (OCCT 8 made TopoDS a namespace)."""
    from OCP.TopoDS import TopoDS

    return (getattr(TopoDS, kind + "_s", None) or getattr(TopoDS, kind))(shape)


@contextlib.contextmanager
def _quiet():
    """OpenCascade's reader prints its parse errors and statistics on the process's own
    stdout and stderr (C++ streams, not Python's): silenced here, because gripdb says what
    went wrong in one line of its own."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])


_CACHE: dict[tuple, StepFile] = {}


def read_step(path: str, chord_tol: float = DEFAULT_CHORD_TOL, merge: bool = False,
              limits: Limits | None = None) -> StepFile:
    """Read and mesh a STEP file: one :class:`StepSolid` per solid, or one for all of them
    with ``merge``.  Coordinates in mm (OpenCascade converts); ``units`` is what the file
    declares.  The last few reads are cached by (path, size, mtime, chord tolerance)."""
    limits = limits or current_limits()
    st = os.stat(path)
    key = (os.path.abspath(path), st.st_size, st.st_mtime_ns, float(chord_tol), bool(merge))
    if key in _CACHE:
        return _CACHE[key]
    reason = unavailable_reason()
    if reason:
        raise InputError(reason, path=path)
    _sniff(path)
    with _quiet():
        got = _read(path, chord_tol, merge, limits)
    if len(_CACHE) >= 4:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = got
    return got


def _read(path: str, chord_tol: float, merge: bool, limits: Limits) -> StepFile:
    from OCP.BRep import BRep_Builder
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopoDS import TopoDS_Compound

    # through XCAF (not STEPControl_Reader alone): the assembly tree with product names
    caf = STEPCAFControl_Reader()
    caf.SetNameMode(True)
    status = caf.ReadFile(path)
    if status != IFSelect_RetDone:
        raise InputError(f"cannot read STEP ({str(status).rsplit('_', 1)[-1]}): truncated or damaged",
                         path=path, hint="export the part again")
    declared = _file_units(caf.Reader())
    units = _UNIT_NAMES.get(declared[0].upper()) if declared else "mm"
    if units is None:
        raise InputError(f"STEP length unit {declared[0]!r} is not one gripdb knows",
                         path=path, hint="pass --units")
    mm_per_unit = UNITS[units]
    doc = TDocStd_Document(TCollection_ExtendedString("gripdb"))
    if not caf.Transfer(doc):
        raise InputError("STEP file holds no shape (truncated or empty)", path=path,
                         hint="export the part again")
    named = _named_solids(doc)
    if not named:
        if caf.Reader().NbShapes() == 0:
            raise InputError("STEP file holds no shape (truncated or empty)", path=path,
                             hint="export the part again")
        raise InputError("STEP file holds no solid (a surface or wireframe model?)", path=path,
                         hint="gripdb needs closed solids: export them as solids")
    names = _unique([n for n, _ in named])
    if merge and len(named) > 1:
        comp = TopoDS_Compound()
        builder = BRep_Builder()
        builder.MakeCompound(comp)
        for _, solid in named:
            builder.Add(comp, solid)
        groups = [(os.path.splitext(os.path.basename(path))[0], comp)]
    else:
        groups = [(n, solid) for n, (_, solid) in zip(names, named, strict=True)]
    out = [_mesh_solid(name, s, chord_tol, limits, path) for name, s in groups]
    return StepFile(units, mm_per_unit, out)


def _named_solids(doc) -> list[tuple[str, object]]:
    """Every solid of the document, placed, with the name of the product (the part in the
    assembly tree) it belongs to, in the file's order; ``solid-K`` (1-based over the file)
    where the file names none or the product holds several solids."""
    from OCP.TDataStd import TDataStd_Name
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.XCAFDoc import XCAFDoc_DocumentTool, XCAFDoc_ShapeTool

    try:
        from OCP.collections import Sequence_TDF_Label as Labels  # OCP 8
    except ImportError:
        from OCP.TDF import TDF_LabelSequence as Labels  # OCP 7

    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())

    def name_of(label) -> str:
        attr = TDataStd_Name()
        if label.FindAttribute(TDataStd_Name.GetID_s(), attr):
            text = attr.Get().ToExtString() if hasattr(attr.Get(), "ToExtString") else str(attr.Get())
            return " ".join(str(text).split()).replace("/", "_")
        return ""

    leaves: list[tuple[str, object]] = []

    def walk(label, located) -> None:
        ref = label
        if XCAFDoc_ShapeTool.IsReference_s(label):
            from OCP.TDF import TDF_Label

            ref = TDF_Label()
            XCAFDoc_ShapeTool.GetReferredShape_s(label, ref)
        if XCAFDoc_ShapeTool.IsAssembly_s(ref):
            comps = Labels()
            XCAFDoc_ShapeTool.GetComponents_s(ref, comps, False)
            for i in range(1, comps.Length() + 1):
                walk(comps.Value(i), XCAFDoc_ShapeTool.GetShape_s(comps.Value(i)))
            return
        leaves.append((name_of(ref), located))

    free = Labels()
    tool.GetFreeShapes(free)
    for i in range(1, free.Length() + 1):
        walk(free.Value(i), XCAFDoc_ShapeTool.GetShape_s(free.Value(i)))
    out = []
    for name, shape in leaves:
        solids = []
        exp = TopExp_Explorer(shape, TopAbs_SOLID)
        while exp.More():
            solids.append(_cast("Solid", exp.Current()))
            exp.Next()
        for s in solids:
            out.append((name if len(solids) == 1 else "", s))
    return [(n if n and not _generic(n) else f"solid-{k}", s) for k, (n, s) in enumerate(out, 1)]


def _generic(name: str) -> bool:
    """A name OpenCascade or an exporter makes up, not a designer's: ``=>[0:1:1:2]``,
    ``SOLID``, ``Open CASCADE STEP translator 7.5 1``."""
    low = name.lower()
    return (name.startswith("=>") or low in ("solid", "none", "body", "part")
            or low.startswith("open cascade step translator"))


def _unique(names: list[str]) -> list[str]:
    """Names made unique with ``-2``, ``-3`` ... in order."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}-{seen[n]}")
    return out


def _file_units(reader) -> list[str]:
    """The length units the file's representations declare (``['MM']``, ``['INCH']``)."""
    try:
        from OCP.collections import Sequence_TCollection_AsciiString as Seq  # OCP 8
    except ImportError:
        from OCP.TColStd import TColStd_SequenceOfAsciiString as Seq  # OCP 7
    lengths, angles, solid_angles = Seq(), Seq(), Seq()
    reader.FileUnits(lengths, angles, solid_angles)
    return [lengths.Value(i).ToCString() for i in range(1, lengths.Length() + 1)]


def _mesh_solid(name: str, shape, chord_tol: float, limits: Limits, path: str) -> StepSolid:
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.BRepTools import BRepTools
    from OCP.GeomAbs import GeomAbs_Plane
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location

    BRepMesh_IncrementalMesh(shape, chord_tol, False, ANGULAR_DEFLECTION, True)
    # the faces in TopExp::MapShapes order (explorer order, each once), numbered from 1;
    # the explorer rather than TopTools_IndexedMapOfShape, whose binding moved in OCP 8
    faces, seen = [], set()
    exp = TopExp_Explorer(shape, TopAbs_FACE)
    while exp.More():
        if exp.Current() not in seen:
            seen.add(exp.Current())
            faces.append(_cast("Face", exp.Current()))
        exp.Next()
    verts, tris, planes = [], [], []
    n_v = n_t = 0
    for k, face in enumerate(faces, 1):
        loc = TopLoc_Location()
        poly = BRep_Tool.Triangulation_s(face, loc)
        if poly is None or poly.NbTriangles() == 0:
            continue
        trsf = loc.Transformation()
        pts = np.array([poly.Node(i).Transformed(trsf).Coord() for i in range(1, poly.NbNodes() + 1)])
        tri = np.array([poly.Triangle(i).Get() for i in range(1, poly.NbTriangles() + 1)],
                       dtype=np.int64) - 1
        reversed_ = face.Orientation() == TopAbs_REVERSED
        if reversed_:
            tri = tri[:, ::-1]
        if n_t + len(tri) > limits.max_triangles:
            raise InputError(f"the mesh of the STEP part exceeds {limits.max_triangles:,} triangles",
                             path=path, hint="raise --chord-tol, or GRIPDB_MAX_TRIANGLES")
        ids = np.arange(n_t, n_t + len(tri), dtype=np.int64)
        surf = BRepAdaptor_Surface(face)
        if surf.GetType() == GeomAbs_Plane:
            pln = surf.Plane()
            d = pln.Axis().Direction()
            normal = np.array([d.X(), d.Y(), d.Z()])
            if reversed_:
                normal = -normal
            origin = np.array(pln.Location().Coord())
            outer = BRepTools.OuterWire_s(face)
            rings = [_wire_ring(outer, face, poly, loc, pts)]
            rings += [_wire_ring(w, face, poly, loc, pts) for w in _wires(face) if not w.IsSame(outer)]
            planes.append(BrepFace(k, normal, float(normal @ origin),
                                   [r for r in rings if len(r) >= 3], ids))
        verts.append(pts)
        tris.append(tri + n_v)
        n_v += len(pts)
        n_t += len(tri)
    if not tris:
        raise InputError("OpenCascade could not mesh the STEP part", path=path,
                         hint="check the solid in CAD, or change --chord-tol")
    return StepSolid(name, np.concatenate(verts), np.concatenate(tris), planes)


def _wires(face) -> list:
    from OCP.TopAbs import TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer

    out = []
    exp = TopExp_Explorer(face, TopAbs_WIRE)
    while exp.More():
        out.append(_cast("Wire", exp.Current()))
        exp.Next()
    return out


def _wire_ring(wire, face, poly, loc, pts: np.ndarray) -> np.ndarray:
    """A wire's closed polygon ``(k, 3)``: its edges in order, each as the nodes the mesher
    put on it (so the ring is the outline of the face's triangles)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepTools import BRepTools_WireExplorer
    from OCP.TopAbs import TopAbs_REVERSED

    ring: list[int] = []
    wexp = BRepTools_WireExplorer(wire, face)
    while wexp.More():
        edge = wexp.Current()
        if not BRep_Tool.Degenerated_s(edge):
            pe = BRep_Tool.PolygonOnTriangulation_s(edge, poly, loc)
            if pe is not None:
                nodes = [pe.Node(i) - 1 for i in range(1, pe.NbNodes() + 1)]
                if edge.Orientation() == TopAbs_REVERSED:
                    nodes.reverse()
                if ring and ring[-1] == nodes[0]:
                    nodes = nodes[1:]
                ring.extend(nodes)
        wexp.Next()
    if len(ring) > 1 and ring[0] == ring[-1]:
        ring.pop()
    return pts[np.asarray(ring, dtype=np.int64)] if ring else np.zeros((0, 3))


class StepLoader:
    """The built-in STEP loader (``step``), a :class:`gripdb.stages.Loader` that also gives
    the B-rep's planar faces (``brep``), the file's declared ``units`` and the part's
    ``part_name``.  Needs the ``step`` extra (OpenCascade)."""

    name = "step"
    description = "STEP (AP203/AP214/AP242) through OpenCascade: exact B-rep planes (extra 'step')"
    extensions = (".step", ".stp")

    def __init__(self):
        self.warnings: list[str] = []
        self.brep: list[BrepFace] | None = None
        self.units: str | None = None
        self.part_name: str | None = None
        self.key: str | None = None
        self.chord_tol: float | None = None

    def unavailable_reason(self) -> str | None:
        return unavailable_reason()

    def bodies(self, path: str, chord_tol: float = DEFAULT_CHORD_TOL) -> list[str]:
        """The names of the parts the file gives (one per solid)."""
        return [s.name for s in read_step(path, chord_tol).solids]

    def load(self, path: str, limits: Limits | None = None, body: int | None = None,
             chord_tol: float = DEFAULT_CHORD_TOL) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (in the file's units) and triangles of solid ``body`` (0-based), or of
        the whole file merged into one part when ``body`` is None; the B-rep's planar faces
        in ``brep`` (same units)."""
        self.warnings = []
        self.chord_tol = chord_tol
        got = read_step(path, chord_tol, limits=limits)
        if body is None and len(got.solids) > 1:
            got = read_step(path, chord_tol, merge=True, limits=limits)
        stem = os.path.splitext(os.path.basename(path))[0]
        if body is None:
            solid = got.solids[0]
            self.part_name = stem
        else:
            solid = got.solids[body]
            self.part_name = f"{stem}/{solid.name}"
        scale = 1.0 / got.mm_per_unit
        self.units = got.units
        self.brep = [BrepFace(f.index, f.normal, f.offset * scale, [r * scale for r in f.rings],
                              f.triangles) for f in solid.planes]
        # the stored part is this solid meshed at this chord tolerance: its identity says so
        self.key = hashlib.sha256(
            f"step:{chord_tol!r}:{'merged' if body is None else body}".encode()).hexdigest()
        return solid.vertices * scale, solid.faces
