"""Loading a part's mesh: file → merged, cleaned, outward-wound triangles in millimetres."""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .tolerances import DEFAULT, Tolerances

#: factors from a unit name to millimetres
UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "inch": 25.4, "ft": 304.8, "um": 1e-3}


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
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def diagonal(self) -> float:
        b = self.bounds
        return float(np.linalg.norm(b[1] - b[0]))


class MeshLoader:
    """A loading stage: reads some file types into vertices and triangles (file units)."""

    name = "trimesh"
    description = "STL, OBJ, PLY, OFF, GLB, 3MF … through trimesh"
    extensions = (".stl", ".obj", ".ply", ".off", ".glb", ".gltf", ".3mf")

    def load(self, path: str) -> tuple[np.ndarray, np.ndarray]:
        import trimesh

        try:
            # several bodies in one file are concatenated into one mesh: grasps across
            # bodies are real (an assembly held as one piece)
            mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise InputError(f"cannot read mesh: {exc}".strip(), path=path) from exc
        if not isinstance(mesh, trimesh.Trimesh):
            raise InputError("file holds no triangle mesh", path=path)
        return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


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
    loader: MeshLoader | None = None,
    units: str = "mm",
    tol: Tolerances = DEFAULT,
) -> Part:
    """Load ``path`` as a :class:`Part` in millimetres.

    Drops degenerate and duplicate triangles (counted in ``dropped_triangles``), merges
    coincident vertices, and winds every body so its normals point outwards.
    """
    import trimesh

    if units not in UNITS:
        raise InputError(f"unknown units {units!r}", hint="use one of " + ", ".join(UNITS))
    if not os.path.isfile(path):
        raise InputError("no such file", path=path)
    if os.path.getsize(path) == 0:
        raise InputError("file is empty", path=path)
    loader = loader or MeshLoader()
    vertices, faces = loader.load(path)
    if len(faces) == 0 or len(vertices) == 0:
        raise InputError("mesh has no triangles", path=path)
    if not np.isfinite(vertices).all():
        raise InputError("mesh has NaN or infinite coordinates", path=path)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError("mesh refers to vertices that do not exist", path=path)

    vertices = vertices * UNITS[units]
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    mesh.merge_vertices()
    diag = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    if diag == 0:
        raise InputError("mesh is a single point", path=path)
    # wind before dropping degenerate triangles: zero-area slivers at T-junctions are what
    # keeps many CAD exports connected, and winding is fixed along that connectivity
    watertight = bool(mesh.is_watertight)
    trimesh.repair.fix_normals(mesh, multibody=True)
    n_before = len(mesh.faces)
    keep = mesh.area_faces > tol.degenerate_area_rel * diag * diag
    keep &= mesh.faces[:, 0] != mesh.faces[:, 1]
    keep &= mesh.faces[:, 1] != mesh.faces[:, 2]
    keep &= mesh.faces[:, 0] != mesh.faces[:, 2]
    mesh.update_faces(keep)
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    dropped = n_before - len(mesh.faces)
    if len(mesh.faces) == 0:
        raise InputError("mesh has only degenerate triangles", path=path)
    warnings = []
    if dropped:
        warnings.append(f"dropped {dropped} degenerate or duplicate triangles")
    if not watertight:
        warnings.append("mesh is not watertight; outward normals are a best guess")
    return Part(
        name=part_name(path),
        path=path,
        content_hash=file_hash(path),
        units=units,
        vertices=np.asarray(mesh.vertices, dtype=np.float64),
        faces=np.asarray(mesh.faces, dtype=np.int64),
        warnings=warnings,
        dropped_triangles=dropped,
    )
