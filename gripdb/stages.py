"""What each kind of stage offers: one :class:`typing.Protocol` per hook.

A plugin's stage need not subclass anything: it needs the attributes and methods of its
kind's protocol (structural typing).  The registry checks that when the plugin registers
it (:func:`missing_members`), so a stage that lacks a method fails at start, naming the
plugin, and not half-way through an ingest.

========================================  ==========================  ======================
hook                                      protocol                    built-in
========================================  ==========================  ======================
``register_loaders``                      :class:`Loader`             ``TrimeshLoader``
``register_clusterers``                   :class:`Clusterer`          ``PlaneClusterer``
``register_contour_extractors``           :class:`ContourExtractor`   ``BoundaryContours``
``register_backends``                     :class:`ClippingBackend`    ``FastBackend`` …
``register_filters``                      :class:`Filter`             ``MinOverlap`` …
``register_grippers``                     :class:`GripperSource`      ``Gripper``
========================================  ==========================  ======================

Arrays are numpy arrays; shapes are written as in trimesh's docstrings:
``faces : (n, 3) int64`` is an array of ``n`` rows of 3 integers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # only for the annotations: importing them here would be circular
    from .contours import Frame
    from .faces import PlanarFace
    from .geometry import Region
    from .mesh import Part
    from .tolerances import Tolerances

__all__ = [
    "Loader",
    "Clusterer",
    "ContourExtractor",
    "ClippingBackend",
    "Filter",
    "GripperSource",
    "PROTOCOLS",
    "members",
    "missing_members",
]


@runtime_checkable
class Loader(Protocol):
    """Reads mesh files of some types into vertices and triangles, in file units.

    Registered by ``register_loaders``; the built-in is
    :class:`gripdb.mesh.TrimeshLoader` (``trimesh``).  gripdb picks the first loader
    whose :attr:`extensions` holds the file's extension, lower-cased.

    A loader may also have ``warnings``, a list of strings about the last file read
    (shown with the part), and may accept a keyword ``limits``
    (:class:`gripdb.limits.Limits`) to refuse a huge file before reading it all; gripdb
    checks the limits on the arrays returned either way.  Everything after loading
    (unit conversion, merging vertices, dropping degenerate triangles, winding normals
    outwards) is done by :func:`gripdb.mesh.load_part`, not by the loader.
    """

    #: the loader's name, unique among loaders
    name: str
    #: one line for ``gripdb plugins``
    description: str
    #: lower-case file extensions with their dot, e.g. ``(".stl", ".obj")``
    extensions: tuple[str, ...]

    def load(self, path: str) -> tuple[np.ndarray, np.ndarray]:
        """Read one mesh file.

        Parameters
        ----------
        path : str
            The file to read.

        Returns
        -------
        vertices : (v, 3) float
            Vertex coordinates in the file's units.
        faces : (n, 3) int
            Vertex indices of each triangle (any winding: it is fixed later).

        Raises
        ------
        gripdb.errors.InputError
            When the file cannot be read; any other exception is reported as
            ``cannot read mesh: ...`` about the file.
        """
        ...


@runtime_checkable
class Clusterer(Protocol):
    """Groups a part's triangles into planar faces.

    Registered by ``register_clusterers``; chosen with ``--clusterer NAME``; the built-in
    is :class:`gripdb.faces.PlaneClusterer` (``plane``).  Faces that share one plane and
    normal are then joined into surfaces by :func:`gripdb.faces.group_surfaces`.
    """

    #: the clusterer's name (``--clusterer NAME``)
    name: str
    #: one line for ``gripdb plugins``
    description: str

    def cluster(self, part: Part, tol: Tolerances) -> list[PlanarFace]:
        """The planar faces of ``part``.

        Parameters
        ----------
        part : gripdb.mesh.Part
            ``part.vertices : (v, 3) float64`` in mm, ``part.faces : (n, 3) int64`` wound
            outwards, ``part.triangles : (n, 3, 3) float64``.
        tol : gripdb.tolerances.Tolerances
            ``tol.plane_tol(part.diagonal)`` is the distance within which points are in
            one plane; ``tol.coplanar_angle_deg`` the angle within which normals agree.

        Returns
        -------
        faces : list of gripdb.faces.PlanarFace
            Each with ``triangles : (t,) int64`` (indices into ``part.faces``),
            ``normal : (3,) float64`` (unit, outward), ``offset`` (the plane is
            ``normal · p = offset``) and ``area``; ``index`` numbers them from 0.  Every
            triangle belongs to at most one face.
        """
        ...


@runtime_checkable
class ContourExtractor(Protocol):
    """Turns one planar face's triangles into closed 2-D rings in the face's frame.

    Registered by ``register_contour_extractors``; chosen with ``--contours NAME``; the
    built-in is :class:`gripdb.contours.BoundaryContours` (``boundary``).  It is called
    once per surface that belongs to a face pair (never for a single triangle: that
    triangle is its own ring).
    """

    #: the extractor's name (``--contours NAME``)
    name: str
    #: one line for ``gripdb plugins``
    description: str

    def rings(
        self, vertices: np.ndarray, faces: np.ndarray, frame: Frame, eps: float
    ) -> list[np.ndarray]:
        """The rings of the triangle set ``faces``.

        Parameters
        ----------
        vertices : (v, 3) float64
            The part's vertices, in mm.
        faces : (n, 3) int64
            The surface's triangles, indices into ``vertices``, wound outwards.
        frame : gripdb.contours.Frame
            The surface's 2-D frame: ``frame.to_2d(points (..., 3)) -> (..., 2)``.
        eps : float
            Length tolerance (mm): vertices closer than this to a straight line through
            their neighbours may be dropped; rings of area below ``eps²`` are dropped.

        Returns
        -------
        rings : list of (k, 2) float64
            Not closed (first vertex not repeated), read with the non-zero rule: outer
            rings counter-clockwise, holes clockwise.
        """
        ...


@runtime_checkable
class ClippingBackend(Protocol):
    """Areas of ``jaw ∩ region`` for a whole batch of jaw placements.

    Registered by ``register_backends``; chosen with ``--backend NAME``.  The abstract
    base class :class:`gripdb.clipping.ClippingBackend` has this surface and implements
    :meth:`unavailable_reason` (a tiny real call, cached); subclassing it is the easy
    way to write a backend.  It is called once per face and batch of placements, never
    once per placement.
    """

    #: the backend's name (``--backend NAME``)
    name: str
    #: one line for ``gripdb plugins``
    description: str
    #: areas exact up to floating point (tests and ``gripdb bench`` compare with it)
    exact: bool
    #: a reference method too slow for every placement (``gripdb bench`` times a subset)
    slow: bool
    #: distributions the backend calls into, named when it is unavailable
    requires: tuple[str, ...]

    def unavailable_reason(self) -> str | None:
        """``None`` when the backend can be used, otherwise one line saying why not (a
        missing optional dependency, a library whose API moved).  Cheap after the first
        call: gripdb calls it before every run and in ``gripdb plugins``."""
        ...

    def overlap_areas(
        self, region: Region, jaw: np.ndarray, placements: np.ndarray
    ) -> np.ndarray:
        """Area of ``jaw`` placed at each placement, intersected with ``region``.

        Parameters
        ----------
        region : gripdb.geometry.Region
            ``region.rings : list of (k, 2) float64`` under the non-zero rule (outer
            counter-clockwise, holes clockwise); ``region.triangles : (t, 3, 2) float64``
            the same surface as counter-clockwise triangles; ``region.cache`` a dict the
            backend may keep its own form of the region in.
        jaw : (m, 2) float64
            One simple counter-clockwise ring in the jaw's own (u, v) frame; it may be
            non-convex.
        placements : (k, 3) float64
            Rows ``(x, y, angle_rad)``: jaw vertex ``(u, v)`` lands at
            ``(x, y) + R(angle) @ (u, v)``.

        Returns
        -------
        areas : (k,) float64
            ``area(place(jaw, placements[i]) ∩ region)`` for each ``i``.
        """
        ...


@runtime_checkable
class Filter(Protocol):
    """A query-time restriction on stored grasps (the paper's Table 1).

    Registered by ``register_filters``; its :attr:`name` is also the query option's
    name.  The abstract base class :class:`gripdb.filters.Filter` has this surface, with
    a :meth:`sql` that returns ``None``.
    """

    #: the filter's name, also the query option (``min-overlap``)
    name: str
    #: one line for ``gripdb plugins``
    description: str

    def apply(self, grasps: dict[str, np.ndarray], value: Any) -> np.ndarray:
        """Which grasps to keep.

        Parameters
        ----------
        grasps : dict of str to (g,) arrays
            The candidates of one query as columns, sorted best first: ``id``, ``run``,
            ``pair``, ``reversed``, ``x``, ``y``, ``angle_deg``, ``overlap_a``,
            ``overlap_b``, ``min_overlap`` (percent), ``width`` (mm).
        value
            The option's value as the user gave it (convert it yourself).  The built-in
            ``min-overlap`` gets a :class:`gripdb.filters.OverlapThreshold` (``float()``
            of it is the percentage; it carries each run's contact-tolerance allowance).

        Returns
        -------
        keep : (g,) bool
        """
        ...

    def sql(self, table: Any, value: Any) -> Any:
        """The same test as a SQLAlchemy clause on ``table`` (the grasps table's mapped
        class), or ``None`` when it cannot be said row by row in SQL; then :meth:`apply`
        runs on the rows read."""
        ...


@runtime_checkable
class GripperSource(Protocol):
    """A parallel-jaw gripper, as the registry, the pipeline and the database read it.

    Registered by ``register_grippers``; :class:`gripdb.grippers.Gripper` is the one to
    register (it checks and orients the jaws, and computes the definition and its
    hash).  Jaw polygons are in the (u, v) frame of DESIGN.md: u across the finger, v from
    the palm toward the fingertip, both fingers seen looking along finger A's closing
    direction.
    """

    #: the gripper's name (``--gripper NAME``)
    name: str
    #: finger A's contact polygon: one simple counter-clockwise ring, ``(m, 2) float64`` (mm)
    jaw_a: np.ndarray
    #: finger B's polygon, ``(m, 2) float64``, or ``None`` when both fingers are alike
    jaw_b: np.ndarray | None
    #: the smallest and largest distance between the jaws (mm)
    opening_min: float
    opening_max: float
    #: where the figures come from (a datasheet), stored with the gripper
    source: str
    #: one line for ``gripdb grippers``
    description: str
    #: a mesh of the finger body, or ``None`` (kept from 0.1; collisions use ``body``)
    finger_mesh: str | None
    #: fingers, palm, clearance and TCP for the collision check
    #: (:class:`gripdb.body.GripperBody`), or ``None`` for pads only
    body: object | None

    @property
    def finger_b(self) -> np.ndarray:
        """Finger B's polygon ``(m, 2) float64``: ``jaw_b``, or ``jaw_a`` when alike."""
        ...

    @property
    def symmetric(self) -> bool:
        """Both fingers alike (``jaw_b is None``): each pair is evaluated one way round."""
        ...

    @property
    def definition_hash(self) -> str:
        """sha256 hex of :meth:`definition`: stored runs are found by it."""
        ...

    @property
    def pads_hash(self) -> str:
        """sha256 hex of the pads and openings alone (the definition without the body):
        grippers sharing it share their overlaps."""
        ...

    def definition(self) -> dict:
        """What makes the gripper what it is, as JSON-able values: ``jaw_a``, ``jaw_b``
        (lists of ``[u, v]``), ``opening_min``, ``opening_max`` and, with a body, ``body``."""
        ...


#: the protocol of each registry kind (the keys of :data:`gripdb.plugins.KINDS`)
PROTOCOLS: dict[str, type] = {
    "loader": Loader,
    "clusterer": Clusterer,
    "contours": ContourExtractor,
    "backend": ClippingBackend,
    "filter": Filter,
    "gripper": GripperSource,
}


def members(protocol: type) -> list[str]:
    """The attribute and method names ``protocol`` requires, in the order declared."""
    names = list(vars(protocol).get("__annotations__", {}))
    for k, v in vars(protocol).items():
        if not k.startswith("_") and (callable(v) or isinstance(v, property)) and k not in names:
            names.append(k)
    return names


def missing_members(obj: object, protocol: type) -> list[str]:
    """The members of ``protocol`` that ``obj`` lacks (a method that is not callable
    counts as missing); empty when ``obj`` satisfies it."""
    out = []
    for k in members(protocol):
        declared = vars(protocol).get(k)
        if not hasattr(obj, k) or (callable(declared) and not callable(getattr(obj, k))):
            out.append(k)
    return out
