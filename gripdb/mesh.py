"""Loading a part's mesh: file → merged, cleaned, outward-wound triangles in millimetres."""

from __future__ import annotations

import hashlib
import os
import stat
import warnings
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from . import _meshkernel as _mk
from . import settings
from .errors import GripdbError, InputError
from .geometry import box, unique_ids
from .limits import Limits
from .limits import current as current_limits
from .tolerances import DEFAULT, Tolerances

if TYPE_CHECKING:
    from . import stages

#: coordinates beyond this (in mm, after unit conversion: 1000 km) are not a part
MAX_COORDINATE_MM = 1e9
#: a part in mm whose bounding-box diagonal is below this was most likely exported in metres
METRES_SUSPECT_DIAGONAL_MM = 1.0

#: factors from a unit name to millimetres
UNITS = settings.UNITS  # kept here too: plugins written against 0.1 import it from gripdb.mesh


@dataclass
class Part:
    """A loaded part.

    Attributes
    ----------
    vertices : (v, 3) float64
        Merged vertices, in millimetres.
    faces : (n, 3) int64
        Vertex indices of every triangle, wound so that normals point out of the part.
    """

    name: str
    path: str
    content_hash: str
    units: str
    vertices: np.ndarray
    faces: np.ndarray
    warnings: list[str] = field(default_factory=list)
    dropped_triangles: int = 0
    #: the B-rep's planar faces (a STEP part: :class:`gripdb.step.BrepFace`, in mm, their
    #: ``triangles`` indices into ``faces``), or None for a mesh file
    brep: list | None = None
    #: the chord tolerance (mm) a STEP part was meshed with, or None for a mesh file
    chord_tol: float | None = None
    #: the loader's index of each triangle of ``faces`` (cleaning drops some, in order)
    kept: np.ndarray | None = None
    #: every edge has two triangles, one each way round (None: not known)
    closed: bool | None = None
    #: when every edge has exactly two triangles: the ``(p, 2)`` pairs of triangles across
    #: the edges, as :func:`gripdb.faces.edge_adjacency` gives them (the cleaning counts
    #: the edges anyway; the clustering then need not count them again), else None
    edge_pairs: np.ndarray | None = field(default=None, repr=False)

    @property
    def triangles(self) -> np.ndarray:
        """``(n, 3, 3)`` float64 corner coordinates."""
        return self.vertices[self.faces]

    @property
    def triangles9(self) -> np.ndarray:
        """The paper's ``(n × 9)`` triangle matrix."""
        return self.triangles.reshape(-1, 9)

    @property
    def bounds(self) -> np.ndarray:
        return np.array(box(self.vertices))

    @property
    def diagonal(self) -> float:
        b = self.bounds
        return float(np.linalg.norm(b[1] - b[0]))


class TrimeshLoader:
    """The built-in loader (``trimesh``), a :class:`gripdb.stages.Loader`: reads some file
    types into vertices and triangles (file units).

    STL is read by gripdb itself (binary and ASCII), so that a damaged file gets a precise
    message instead of an empty mesh; the other formats go through trimesh.  ``warnings``
    of the last :meth:`load` (e.g. a binary STL header that undercounts) are kept for
    :func:`load_part`.
    """

    name = "trimesh"
    description = "STL, OBJ, PLY, OFF, GLB/glTF through trimesh"
    # not .3mf: trimesh reads it only with networkx and lxml, which gripdb does not depend
    # on (export 3MF parts as STL)
    extensions = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf")

    def __init__(self):
        self.warnings: list[str] = []

    def load(self, path: str, limits: Limits | None = None) -> tuple[np.ndarray, np.ndarray]:
        limits = limits or current_limits()
        self.warnings = []
        with open(path, "rb") as fh:
            head = fh.read(_SNIFF)
        kind = _sniff_not_a_mesh(head)
        if kind:
            raise InputError(f"not a mesh: this is {kind}", path=path,
                             hint="gripdb reads STL, OBJ, PLY, OFF and GLB/glTF")
        if path.lower().endswith(".stl"):
            return read_stl(path, limits, self.warnings)
        return self._load_trimesh(path, limits)

    def _load_trimesh(self, path: str, limits: Limits) -> tuple[np.ndarray, np.ndarray]:
        import trimesh

        try:
            # several bodies in one file are concatenated into one mesh: grasps across
            # bodies are real (an assembly held as one piece)
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise InputError(f"cannot read mesh: {_exc_text(exc)}", path=path) from exc
        if not isinstance(mesh, trimesh.Trimesh):
            raise InputError("file holds no triangle mesh", path=path)
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
        _check_triangle_count(len(faces), limits, path)
        return np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3), faces


#: alias kept for plugins written against 0.1
MeshLoader = TrimeshLoader


#: bytes read to recognise a file
_SNIFF = 4096

#: magic numbers of common files that are not meshes
_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF8", "a GIF image"),
    (b"%PDF", "a PDF document"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"SQLite format 3\x00", "a SQLite database"),
    (b"ISO-10303-21", "a STEP file (name it .step to read it as one)"),
    (b"\x7fELF", "an executable"),
)


def _sniff_not_a_mesh(head: bytes) -> str | None:
    for magic, what in _MAGIC:
        if head.startswith(magic):
            return what
    return None


def _exc_text(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:200] or type(exc).__name__


def _check_triangle_count(n: int, limits: Limits, path: str) -> None:
    if n > limits.max_triangles:
        raise InputError(
            f"mesh has {n:,} triangles, above the limit of {limits.max_triangles:,}",
            path=path, hint="simplify the mesh, or raise GRIPDB_MAX_TRIANGLES",
        )


_STL_DTYPE = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attr", "<u2")])


def read_stl(path: str, limits: Limits, warns: list[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(3n, 3)`` and faces ``(n, 3)`` of a binary or ASCII STL (file units),
    one vertex per corner as trimesh gives them; coincident vertices are merged later.
    A binary STL's vertices are its float32 numbers as stored, an ASCII one's float64.

    A binary STL is recognised by its size (84 + 50 × the header's triangle count), so a
    binary file whose 80-byte header begins with ``solid`` is read as binary."""
    warns = [] if warns is None else warns
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        head = fh.read(_SNIFF)
    count = int(np.frombuffer(head[80:84], "<u4")[0]) if size >= 84 else None
    if count is not None and 84 + 50 * count == size:
        return _read_binary_stl(path, count, limits)
    if head.lstrip().startswith(b"solid") and b"\0" not in head:
        return _read_ascii_stl(path, limits)
    if _looks_like_text(head):
        raise InputError("not an STL: a text file that does not begin with 'solid'", path=path,
                         hint="an ASCII STL starts with 'solid NAME'")
    if size < 84:
        raise InputError(f"not an STL: {size} bytes, too short for a binary STL (84 at least)",
                         path=path)
    whole = (size - 84) // 50
    spare = (size - 84) % 50
    if count > whole:
        raise InputError(
            f"truncated or not an STL: the binary header says {count:,} triangles "
            f"({84 + 50 * count:,} bytes) but the file has {size:,} bytes",
            path=path, hint="export the mesh again",
        )
    if count < whole and spare == 0:
        # streaming writers leave the count at 0 or stale: the data is whole triangles
        warns.append(f"binary STL header says {count:,} triangles but the file holds "
                     f"{whole:,}; read all {whole:,}")
        return _read_binary_stl(path, whole, limits)
    # count fits; bytes are left over
    warns.append(f"ignored {size - 84 - 50 * count:,} bytes after the {count:,} triangles "
                 "the binary STL header announces")
    return _read_binary_stl(path, count, limits)


def stores_float32(path: str) -> bool:
    """Whether the file keeps its coordinates as float32: a binary STL, told apart from
    an ASCII one as :func:`read_stl` does.  (Other formats are taken as float64: their
    contact tolerance is the floor unless one is given.)"""
    if not path.lower().endswith(".stl"):
        return False
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fh:
            head = fh.read(_SNIFF)
    except OSError:
        return False
    if size >= 84 and 84 + 50 * int(np.frombuffer(head[80:84], "<u4")[0]) == size:
        return True
    return not (head.lstrip().startswith(b"solid") and b"\0" not in head)


def _looks_like_text(head: bytes) -> bool:
    if not head or b"\0" in head:
        return False
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return all(c.isprintable() or c in "\r\n\t" for c in text)


def _read_binary_stl(path: str, count: int, limits: Limits) -> tuple[np.ndarray, np.ndarray]:
    """float32 corners as the file stores them (:func:`_clean` merges the exact duplicates
    before it widens them to float64: a 2 M-triangle part's 6 M corners are ~1 M vertices)."""
    _check_triangle_count(count, limits, path)
    # the 50-byte records as bytes, then the 36 corner bytes of each copied out contiguous:
    # reading the unaligned float32 field of the structured dtype is 5x slower
    raw = np.fromfile(path, dtype=np.uint8, count=_STL_DTYPE.itemsize * count, offset=84)
    corners = _STL_DTYPE.fields["corners"][1]
    vertices = np.ascontiguousarray(raw.reshape(count, _STL_DTYPE.itemsize)[:, corners:corners + 36])
    del raw
    return vertices.view("<f4").reshape(-1, 3), np.arange(3 * count, dtype=np.int64).reshape(-1, 3)


_ASCII_WORDS = {b"solid", b"endsolid", b"facet", b"outer", b"endloop", b"endfacet"}


def _read_ascii_stl(path: str, limits: Limits) -> tuple[np.ndarray, np.ndarray]:
    with open(path, "rb") as fh:
        data = fh.read()
    _check_triangle_count(data.count(b"endloop"), limits, path)
    corners: list[list[float]] = []
    in_loop = -1  # vertices seen in the open loop, or -1 outside a loop
    for lineno, raw in enumerate(data.splitlines(), 1):
        words = raw.split()
        if not words:
            continue
        key = words[0].lower()
        if key == b"vertex":
            if in_loop < 0 or len(words) != 4:
                raise _ascii_error(path, lineno, raw, "expected 'vertex X Y Z' inside a loop")
            try:
                corners.append([float(w) for w in words[1:]])
            except ValueError:
                raise _ascii_error(path, lineno, raw, "a vertex coordinate is not a number") from None
            in_loop += 1
        elif key == b"outer":
            in_loop = 0
        elif key == b"endloop":
            if in_loop != 3:
                raise _ascii_error(path, lineno, raw, f"a facet has {max(in_loop, 0)} vertices, not 3")
            in_loop = -1
        elif key not in _ASCII_WORDS:
            raise _ascii_error(path, lineno, raw, "not an STL keyword")
    if in_loop >= 0:
        raise InputError("ASCII STL ends inside a facet (truncated)", path=path,
                         hint="export the mesh again")
    vertices = np.array(corners, dtype=np.float64).reshape(-1, 3)
    return vertices, np.arange(len(vertices), dtype=np.int64).reshape(-1, 3)


def _ascii_error(path: str, lineno: int, raw: bytes, what: str) -> InputError:
    shown = raw.decode("utf-8", "replace").strip()
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return InputError(f"ASCII STL line {lineno}: {what}: {shown!r}", path=path,
                      hint="the file is damaged; export the mesh again")


def shown_path(path) -> str:
    """``path`` safe to print on one line: bytes that are not UTF-8 as ``\\xNN``, control
    characters (newlines, terminal escapes) as escapes."""
    raw = os.fsencode(path) if isinstance(path, str) else bytes(path)
    text = raw.decode("utf-8", "backslashreplace")
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def check_path(path, limits: Limits | None = None) -> int:
    """Everything about ``path`` that is known without reading it: a name that is text
    (UTF-8), a regular file (not a folder, FIFO or device; a symlink to one is followed),
    not empty, within the size limit, and for a binary STL a triangle count (from its
    header) within the limit.  Returns the file's size; :class:`InputError` naming the
    file (escaped, :func:`shown_path`) and the right reason otherwise.  Runs before the
    file is hashed or parsed, so a bad file costs nothing."""
    import errno

    limits = limits or current_limits()
    shown = shown_path(path)
    if isinstance(path, bytes) or not _is_utf8(path):
        raise InputError("the file name is not valid UTF-8", path=shown,
                         hint="rename the file: part names are text")
    try:
        st = os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError("too many levels of symbolic links (a symlink loop)", path=shown) from None
        if exc.errno == errno.ENOENT:
            what = "a dangling symlink (its target does not exist)" if os.path.islink(path) else "no such file"
            raise InputError(what, path=shown) from None
        raise InputError(f"cannot read file: {exc.strerror or exc}", path=shown) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError("is a folder, not a mesh file", path=shown,
                         hint="name the mesh files (e.g. FOLDER/*.stl)")
    if not stat.S_ISREG(st.st_mode):
        kind = next((what for test, what in _KINDS if test(st.st_mode)), "not a regular file")
        raise InputError(f"not a regular file: {kind}", path=shown, hint="gripdb reads mesh files")
    size = st.st_size
    if size == 0:
        raise InputError("file is empty", path=shown)
    if size > limits.max_file_bytes:
        raise InputError(
            f"file is {size / 2**20:,.4g} MB, above the limit of {limits.max_file_mb:,.4g} MB",
            path=shown, hint="raise GRIPDB_MAX_FILE_MB if the machine has the memory",
        )
    if path.lower().endswith(".stl") and size >= 84:
        try:
            with open(path, "rb") as fh:
                fh.seek(80)
                head = fh.read(4)
        except OSError as exc:
            raise InputError(f"cannot read file: {exc.strerror or exc}", path=shown) from None
        count = int.from_bytes(head, "little") if len(head) == 4 else -1
        if 84 + 50 * count == size:  # a binary STL: its header says how many triangles
            _check_triangle_count(count, limits, shown)
    return size


def _is_utf8(path: str) -> bool:
    try:
        path.encode("utf-8")
    except UnicodeEncodeError:  # surrogate escapes of undecodable bytes
        return False
    return True


def file_hash(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def part_name(path: str) -> str:
    """A part's name is its file name without the extension."""
    return os.path.splitext(os.path.basename(path))[0]


def load_part(
    path: str,
    loader: stages.Loader | None = None,
    units: str = "mm",
    tol: Tolerances = DEFAULT,
    limits: Limits | None = None,
    content_hash: str | None = None,
    body: int | None = None,
    chord_tol: float | None = None,
) -> Part:
    """Load ``path`` as a :class:`Part` in millimetres.

    Drops degenerate and duplicate triangles (counted in ``dropped_triangles``), merges
    coincident vertices, and winds every body so its normals point outwards.  Anything
    wrong with the file raises :class:`~gripdb.errors.InputError` naming it; what can be
    worked around (dropped triangles, an open mesh, a part that looks like metres) is a
    line in ``Part.warnings``.  File size and triangle count are checked against
    :mod:`gripdb.limits` before the heavy work.

    ``units`` None: the units the file declares (a STEP file; a loader with ``units``),
    else mm; given and unlike the file's, ``units`` wins with a warning.  ``body`` (0-based)
    picks one solid of a file that holds several, ``chord_tol`` (mm) is the chord
    tolerance of curved edges (both for a loader whose ``load`` takes them: STEP).
    """
    limits = limits or current_limits()
    if units is not None:
        settings.unit_scale(units)
    check_path(path, limits)
    loader = loader or TrimeshLoader()
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            extra = {k: v for k, v in (("body", body), ("chord_tol", chord_tol))
                     if v is not None and _takes(loader, k)}
            if _takes(loader, "limits"):
                vertices, faces = loader.load(path, limits=limits, **extra)
            else:  # a plugin's loader: load(path), the limits are checked on its output
                vertices, faces = loader.load(path, **extra)
    except GripdbError as exc:
        if exc.path is None:
            exc.path = path
        raise
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror or exc}", path=path) from exc
    except MemoryError as exc:
        raise InputError("not enough memory to read the mesh", path=path,
                         hint="lower GRIPDB_MAX_TRIANGLES / GRIPDB_MAX_FILE_MB") from exc
    except Exception as exc:  # a loader plugin's own failure is about this file
        raise InputError(f"cannot read mesh: {_exc_text(exc)}", path=path) from exc
    warns = list(getattr(loader, "warnings", None) or [])
    declared = getattr(loader, "units", None)
    if units is None:
        units = declared or "mm"
    elif declared and settings.UNITS[declared] != settings.UNITS[units]:
        warns.append(f"the file declares {declared}, read as {units} (--units)")
    brep = getattr(loader, "brep", None)
    key = getattr(loader, "key", None)
    if key:  # one file, several parts (solids, chord tolerances)
        content_hash = hashlib.sha256(f"{content_hash or file_hash(path)}:{key}".encode()).hexdigest()
    vertices, faces = _check_arrays(vertices, faces, path, limits)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            part = _clean(path, vertices, faces, units, tol, warns, content_hash)
            if brep is not None:
                part.brep = _brep_in_part(brep, part, settings.UNITS[units])
                part.chord_tol = chord_tol if chord_tol is not None else getattr(loader, "chord_tol", None)
            name = getattr(loader, "part_name", None)
            if name:
                part.name = name
            return part
    except GripdbError:
        raise
    except MemoryError as exc:
        raise InputError("not enough memory to process the mesh", path=path,
                         hint="lower GRIPDB_MAX_TRIANGLES") from exc
    except Exception as exc:  # keep a batch going; --debug shows where
        raise InputError(f"cannot process mesh ({type(exc).__name__}: {_exc_text(exc)})",
                         path=path, hint="please report it with --debug output") from exc


def _takes(loader, keyword: str) -> bool:
    import inspect

    try:
        return keyword in inspect.signature(loader.load).parameters
    except (TypeError, ValueError):
        return False


def _brep_in_part(brep: list, part: Part, scale: float) -> list:
    """The loader's B-rep faces in mm, their triangles renumbered as ``part.faces`` (the
    cleaning dropped degenerate and duplicate triangles, in order: ``part.kept``)."""
    new_id = np.full(int(part.kept.max()) + 1 if len(part.kept) else 0, -1, dtype=np.int64)
    new_id[part.kept] = np.arange(len(part.kept))
    out = []
    for f in brep:
        t = np.asarray(f.triangles, dtype=np.int64)
        t = new_id[t[t < len(new_id)]]
        t = t[t >= 0]
        if len(t):
            out.append(replace(f, offset=f.offset * scale, rings=[r * scale for r in f.rings],
                               triangles=t))
    return out


def _check_arrays(vertices, faces, path: str, limits: Limits) -> tuple[np.ndarray, np.ndarray]:
    """Shapes, counts, indices and coordinates of a loader's output."""
    try:
        vertices = np.asarray(vertices)
        if vertices.dtype != np.float32:  # (a binary STL's float32 is widened after merging)
            vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces)
    except (TypeError, ValueError) as exc:
        raise InputError(f"loader returned no arrays: {_exc_text(exc)}", path=path) from exc
    if faces.size == 0 or vertices.size == 0:
        raise InputError("mesh has no triangles", path=path, hint="is the file a mesh?")
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError("mesh is not made of triangles in 3-D "
                         f"(vertices {vertices.shape}, faces {faces.shape})", path=path)
    if not np.issubdtype(faces.dtype, np.integer):
        raise InputError("mesh faces are not vertex indices", path=path)
    faces = faces.astype(np.int64, copy=False)
    _check_triangle_count(len(faces), limits, path)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError("mesh refers to vertices that do not exist", path=path)
    finite = np.isfinite(vertices)
    # (the per-row reductions only when some coordinate is not finite: slow on 6 M rows)
    bad = None if finite.all() else ~finite.all(axis=1)[faces].all(axis=1)
    if bad is not None and bad.any():
        raise InputError(
            f"mesh has NaN or infinite coordinates ({int(bad.sum()):,} of {len(faces):,} "
            f"triangles, the first is triangle {int(np.argmax(bad))})",
            path=path, hint="the exporter wrote invalid numbers; export the mesh again",
        )
    return vertices, faces


def _clean(path, vertices, faces, units, tol, warns, content_hash=None) -> Part:
    # issue 19, a 2 M-triangle part: trimesh's merge_vertices, fix_normals and
    # is_watertight took 20-40 s and most of 2 GB there, numpy's sorts of the same steps
    # most of 10 s; the compiled hash tables and counting sorts below (gripdb._meshkernel)
    # give the same vertices, faces and winding in well under a second of their own
    # (trimesh's fix_winding still runs for a mesh whose winding is not consistent, the
    # rare case).  The coordinates are checked before they are merged (their merge keys
    # are integers: 1e9 mm at 8 decimals fits in 64 bits)
    scale = UNITS[units]
    biggest = _reach(vertices, faces) * scale
    if biggest > MAX_COORDINATE_MM:
        raise InputError(f"coordinates reach {biggest:.3g} mm: that is not a part",
                         path=path, hint=f"check the units (now {units})")
    vertices, faces = merge_vertices(vertices, faces, MERGE_DIGITS, scale)
    # (every vertex merge_vertices returns is referenced: the box of all of them)
    lo, hi = box(vertices)
    diag = float(np.linalg.norm(hi - lo))
    if diag == 0:
        raise InputError("mesh is a single point", path=path)
    # wind before dropping degenerate triangles: zero-area slivers at T-junctions are what
    # keeps many CAD exports connected, and winding is fixed along that connectivity
    edges = _Edges(faces, len(vertices))
    watertight = edges.watertight
    if not edges.wound:
        import trimesh

        mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
        trimesh.repair.fix_winding(mesh)
        faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        edges = _Edges(faces, len(vertices))
    faces = _wind_bodies_outwards(vertices, faces, edges)
    n_before = len(faces)
    kept = np.arange(n_before)  # which input triangles survive (a STEP part's B-rep ids follow them)
    area = _mk.triangle_normals(vertices, faces)[1]
    f = faces
    keep = area > tol.degenerate_area_rel * diag * diag
    keep &= (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    n_degenerate = int(len(keep) - np.count_nonzero(keep))
    if n_degenerate:  # (each copy below is tens of MB for a large part: only when needed)
        faces, kept = faces[keep], kept[keep]
    first = _mk.first_triangles(faces)
    if len(first) < len(faces):
        faces, kept = faces[first], kept[first]
    if len(faces) < n_before:  # drop unreferenced vertices, keeping the order of the others
        referenced = np.zeros(len(vertices), dtype=bool)
        referenced[faces] = True
        new_index = np.cumsum(referenced) - 1
        vertices, faces = vertices[referenced], new_index[faces]
    dropped = n_before - len(faces)
    if len(faces) == 0:
        raise InputError("mesh has only degenerate triangles (no area)", path=path)
    if dropped:
        n_dup = dropped - n_degenerate
        what = " and ".join(x for x in (n_degenerate and f"{n_degenerate:,} degenerate",
                                        n_dup and f"{n_dup:,} duplicate") if x)
        warns.append(f"dropped {what} triangles")
    # closed: every edge has two triangles, one each way round (what a solid's volume and
    # centre of mass need); unchanged by per-body flips, so recounted only after drops
    final = edges if not dropped else _Edges(faces, len(vertices))
    closed = final.watertight and final.wound
    if not (watertight or final.watertight):
        warns.append("mesh is not watertight; outward normals are a best guess")
    lo, hi = box(vertices)
    diag = float(np.linalg.norm(hi - lo))
    if units == "mm" and diag < METRES_SUSPECT_DIAGONAL_MM:
        warns.append(f"part is only {diag:.3g} mm across: looks like metres; pass --units m")
    return Part(
        name=part_name(path),
        path=path,
        content_hash=content_hash or file_hash(path),
        units=units,
        vertices=np.asarray(vertices, dtype=np.float64),
        faces=np.asarray(faces, dtype=np.int64),
        warnings=warns,
        dropped_triangles=dropped,
        kept=kept,
        closed=closed,
        edge_pairs=final.pairs if final.watertight else None,
    )


#: the decimals vertices are merged at: trimesh's (``trimesh.tol.merge`` = 1e-8, its
#: ``util.decimal_to_digits``), written here so that a mesh's cleaning does not import
#: trimesh (half a second); tests/test_large_parts.py checks that the two agree
MERGE_DIGITS = 8


def _corners_in_order(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Whether every vertex is used once, in order (an STL's corners): then every row is
    referenced and the faces need no renumbering gather."""
    return len(vertices) == faces.size and _mk.is_range(np.ascontiguousarray(faces, dtype=np.int64).reshape(-1))


def _reach(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The largest absolute coordinate of the referenced vertices (in their own units)."""
    if not _corners_in_order(vertices, faces):
        vertices = vertices[unique_ids(faces)]
    return float(max(vertices.max(), -vertices.min()))


def merge_vertices(vertices: np.ndarray, faces: np.ndarray, digits: int = MERGE_DIGITS,
                   scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """trimesh's ``merge_vertices`` on arrays, in one compiled pass: the referenced
    vertices, times ``scale``, grouped by their position rounded to ``digits`` decimals
    (half to even, as ``np.round``), each group's first occurrence kept, in order of first
    occurrence; ``(vertices (float64, times scale), faces renumbered)``.  ``vertices`` may
    be float32 (a binary STL's, as stored): they are widened here, after the merge."""
    v = np.ascontiguousarray(vertices)
    if v.dtype != np.float32:
        v = np.ascontiguousarray(v, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    corners = _corners_in_order(v, faces)
    if corners:
        used = np.ones(len(v), dtype=np.uint8)
    else:
        used = np.zeros(len(v), dtype=np.uint8)
        used[faces.ravel()] = 1
    first, index = _mk.merge_corners(v, used, float(scale), 10.0**digits)
    out = v[first].astype(np.float64)
    if scale != 1.0:  # (no copy of a large part's vertices for mm)
        out *= scale
    return out, (index.reshape(-1, 3) if corners else index[faces])


class _Edges:
    """The edges of a triangle mesh, counted once: whether every edge has exactly two
    triangles (``watertight``), whether no directed edge repeats (``wound``: neighbours
    agree on the winding), and the pairs of triangles across each two-triangle edge."""

    def __init__(self, faces: np.ndarray, n_vertices: int):
        # one compiled counting sort of the directed edges by their smaller vertex, and one
        # pass over it (gripdb._meshkernel.edge_facts; numpy's sort of the 6 M edge keys
        # and the gathers after it were a fifth of the cleaning's time)
        self.watertight, self.wound, self.pairs, self.open_triangles = _mk.edge_facts(
            np.ascontiguousarray(faces, dtype=np.int64), int(n_vertices))


def _wind_bodies_outwards(vertices: np.ndarray, faces: np.ndarray, edges: _Edges) -> np.ndarray:
    """trimesh's ``fix_inversion(multibody=True)`` on arrays: every body (triangles
    connected across two-triangle edges) that is closed and consistently wound and has a
    negative volume is turned inside out."""
    n = len(faces)
    n_bodies, body = _mk.components(n, edges.pairs)
    closed = np.bincount(body, minlength=n_bodies) >= 4
    if len(edges.open_triangles):
        closed[body[edges.open_triangles]] = False
    if not edges.wound:  # (after fix_winding) a body whose directed edges repeat
        directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        dkey = directed[:, 0] * np.int64(len(vertices)) + directed[:, 1]
        o = np.argsort(dkey, kind="stable")
        dup = np.flatnonzero(dkey[o][1:] == dkey[o][:-1])
        rep = np.repeat(np.arange(n), 3)[o]
        closed[body[rep[dup]]] = False
        closed[body[rep[dup + 1]]] = False
    volume = _mk.body_volumes(vertices, faces, body, n_bodies)
    flip = (closed & (volume < 0))[body]
    if flip.any():
        faces = faces.copy()
        faces[flip] = faces[flip][:, ::-1]
    return faces
