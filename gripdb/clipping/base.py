"""The clipping-backend interface.

A backend computes, for one :class:`~gripdb.geometry.Region` and a whole batch of jaw
placements, the area of ``jaw ∩ region`` at every placement.  It is registered once
through the ``register_backends`` hook and then called once per face and batch -- never
once per placement through pluggy (DESIGN.md).

A backend is *available* only if it works: :meth:`ClippingBackend.unavailable_reason`
imports what it needs and then makes one tiny real call (a square with a hole, three
placements with known areas), once per process.  An installed library whose API moved
under us (manifold3d 4.0 dropped ``FillRule``) is then reported as unavailable with the
package, its version and the error, instead of failing mid-ingest.

*Contact-patch moments* (:meth:`ClippingBackend.patch_moments`, issue 15) are optional:
the exact polygon backends give them, the ``obbtree`` reference and a plugin's backend
need not (the :class:`gripdb.stages.ClippingBackend` protocol does not ask for them).  A
caller asks :func:`has_patch_moments` and, for a backend without them, takes the moments
from the ``fast`` backend instead (they are a property of the geometry, not of the
method that clipped it).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from importlib import metadata

import numpy as np

from ..errors import SettingsError
from ..geometry import Region
from ..moments import grouped_moments

#: the probe: a 10 × 10 square with a 2 × 2 hole at its centre, a 4 × 4 jaw, and the
#: exact overlap areas at three placements (over the hole, on a corner, far away)
_PROBE_REGION = (
    np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]),
    np.array([[4.0, 4.0], [4.0, 6.0], [6.0, 6.0], [6.0, 4.0]]),
)
_PROBE_JAW = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
_PROBE_PLACEMENTS = np.array([[5.0, 5.0, 0.0], [0.0, 0.0, np.pi / 2], [30.0, 30.0, 0.3]])
_PROBE_AREAS = np.array([12.0, 4.0, 0.0])


def versions(packages: tuple[str, ...]) -> str:
    """``"name version, ..."`` of installed distributions (``name missing`` if not)."""
    out = []
    for p in packages:
        try:
            out.append(f"{p} {metadata.version(p)}")
        except metadata.PackageNotFoundError:
            out.append(f"{p} missing")
    return ", ".join(out)


class MomentsUnavailable(SettingsError, NotImplementedError):
    """The backend cannot give contact-patch moments (it has no intersection polygon)."""


def has_patch_moments(backend: object) -> bool:
    """Whether ``backend`` gives contact-patch moments: a subclass of
    :class:`ClippingBackend` that implements them (:attr:`ClippingBackend.gives_moments`),
    or any other object with a callable ``patch_moments``.  When it is False the caller
    takes the moments from the ``fast`` backend."""
    if isinstance(backend, ClippingBackend):
        return backend.gives_moments
    return callable(getattr(backend, "patch_moments", None))


def to_jaw_frame(points: np.ndarray, placement) -> np.ndarray:
    """Region-frame points ``(..., 2)`` in the frame of a jaw at ``placement``
    ``(x, y, angle)`` (or ``(..., 3)`` placements, one per point, broadcast):
    ``R(-angle) · (p - (x, y))``, the inverse of :func:`~gripdb.geometry.place`."""
    pl = np.asarray(placement, dtype=np.float64)
    c, s = np.cos(pl[..., 2]), np.sin(pl[..., 2])
    p = np.asarray(points, dtype=np.float64)
    dx, dy = p[..., 0] - pl[..., 0], p[..., 1] - pl[..., 1]
    return np.stack([c * dx + s * dy, c * dy - s * dx], axis=-1)


class ClippingBackend(ABC):
    """Base class; subclasses set :attr:`name` and implement :meth:`overlap_areas`.

    It has the surface of the :class:`gripdb.stages.ClippingBackend` protocol (what the
    registry checks a registered backend for) and implements
    :meth:`unavailable_reason` with a probe call; a plugin's backend may subclass it or
    just have that surface."""

    #: name used on the command line (``--backend NAME``)
    name: str = ""
    #: one-line description shown by ``gripdb plugins``
    description: str = ""
    #: True when the areas are exact up to floating point (used by tests and bench)
    exact: bool = True
    #: a reference method, too slow to run on every placement (bench times a subset)
    slow: bool = False
    #: the distributions the backend calls into, named in its unavailability reason
    requires: tuple[str, ...] = ()

    def missing(self) -> str | None:
        """``None`` when what the backend imports is there, otherwise what to install.
        Subclasses with optional dependencies override this; it must be cheap."""
        return None

    def unavailable_reason(self) -> str | None:
        """``None`` when usable, otherwise why not: a missing optional dependency, or the
        probe call failing or giving a wrong area.  Computed once per backend object."""
        try:
            return self._reason
        except AttributeError:
            pass
        reason = self.missing()
        if reason is None:
            reason = self._probe()
        self._reason = reason
        return reason

    def _probe(self) -> str | None:
        """One tiny real call; ``None`` when it gives the known areas."""
        region = Region([r.copy() for r in _PROBE_REGION])
        region.triangles = _probe_triangles()
        which = f" ({versions(self.requires)})" if self.requires else ""
        try:
            got = np.asarray(self.overlap_areas(region, _PROBE_JAW.copy(), _PROBE_PLACEMENTS.copy()),
                             dtype=np.float64)
        except Exception as exc:  # whatever a moved or broken library raises
            text = " ".join(str(exc).split())[:200]
            return f"its check call failed{which}: {type(exc).__name__}: {text}"
        if got.shape != _PROBE_AREAS.shape or not np.isfinite(got).all():
            return f"its check call returned {got.shape} values, not 3 finite areas{which}"
        if self.exact and not np.allclose(got, _PROBE_AREAS, rtol=0, atol=1e-9):
            return f"its check call gave areas {got.round(6).tolist()}, not {_PROBE_AREAS.tolist()}{which}"
        return None

    @property
    def gives_moments(self) -> bool:
        """True when :meth:`patch_moments` works: the backend overrides it, or gives the
        intersection polygons (overrides :meth:`intersection_rings` or ``_patch_rings``)."""
        cls = type(self)
        return any(getattr(cls, k) is not getattr(ClippingBackend, k)
                   for k in ("patch_moments", "intersection_rings", "_patch_rings"))

    def _no_moments(self) -> MomentsUnavailable:
        return MomentsUnavailable(
            f"the {self.name or type(self).__name__!r} clipping backend gives no contact-patch "
            "moments (it has no intersection polygon)",
            hint="take them from an exact backend such as fast")

    def patch_moments(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        """The contact patch's moments at each placement (issue 15).

        Parameters
        ----------
        region, jaw, placements
            As for :meth:`overlap_areas`.

        Returns
        -------
        moments : (k, 7) float64
            For each placement ``(x, y, angle_rad)``, the integrals over the patch
            ``P = region ∩ placed jaw`` of ``(1, u, v, u², v², u·v, sqrt(u² + v²)) dA``
            (:data:`gripdb.moments.MOMENT_FIELDS`) in the jaw's own ``(u, v)`` frame, its
            origin at the jaw's reference point (the closing axis): a region point ``p``
            lands at ``R(-angle) · (p - (x, y))``.  Column 0 equals :meth:`overlap_areas`
            at the same placements (up to rounding).

        This default brings the backend's intersection rings (:meth:`intersection_rings`,
        or the batched ``_patch_rings``) into the jaw frame and sums
        :func:`gripdb.moments.polygon_moments` over them.  A backend that gives no
        intersection polygon (``obbtree``, which is not exact) raises
        :class:`MomentsUnavailable`; the caller then takes the moments from the ``fast``
        backend (see :func:`has_patch_moments`).
        """
        if not self.gives_moments:
            raise self._no_moments()
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        verts, groups = [], []
        for k, rings in enumerate(self._patch_rings(region, jaw, placements)):
            for r in rings:
                verts.append(np.asarray(r, dtype=np.float64).reshape(-1, 2))
                groups.append(k)
        if not verts:
            return np.zeros((len(placements), 7))
        lengths = np.array([len(v) for v in verts], dtype=np.int64)
        per_vertex = placements[np.repeat(np.array(groups, dtype=np.int64), lengths)]
        # all rings of the batch moved into their jaw frames and integrated at once
        uv = to_jaw_frame(np.concatenate(verts), per_vertex)
        return grouped_moments(uv, lengths, groups, len(placements))

    def intersection_rings(self, region: Region, jaw: np.ndarray, placement) -> list[np.ndarray]:
        """The rings of ``region ∩ jaw placed at placement`` ``(x, y, angle_rad)``, in the
        *region's* frame, under the non-zero rule (outer rings counter-clockwise, holes
        clockwise), each ``(n, 2)`` without a repeated closing vertex; ``[]`` when they do
        not overlap.  Backends implement this or the batched ``_patch_rings``."""
        if type(self)._patch_rings is ClippingBackend._patch_rings:
            raise self._no_moments()
        return next(iter(self._patch_rings(region, jaw, np.asarray(placement, dtype=np.float64).reshape(1, 3))))

    def _patch_rings(self, region: Region, jaw: np.ndarray,
                     placements: np.ndarray) -> Iterator[list[np.ndarray]]:
        """:meth:`intersection_rings` at each placement in turn.  Backends override this to
        prepare the region once for a batch; the default calls :meth:`intersection_rings`."""
        if type(self).intersection_rings is ClippingBackend.intersection_rings:
            raise self._no_moments()
        for pl in placements:
            yield self.intersection_rings(region, jaw, pl)

    @abstractmethod
    def overlap_areas(
        self, region: Region, jaw: np.ndarray, placements: np.ndarray
    ) -> np.ndarray:
        """Areas of ``jaw`` placed at each placement, intersected with ``region``.

        Parameters
        ----------
        region : Region
            Rings under the non-zero rule (outer CCW, holes CW).
        jaw : (m, 2) float
            Simple jaw polygon, counter-clockwise, in its own (u, v) frame.  It may be
            non-convex.
        placements : (k, 3) float
            ``(x, y, angle_rad)`` rows.

        Returns
        -------
        areas : (k,) float64
        """


def _probe_triangles() -> np.ndarray:
    """The probe region as CCW triangles (for the triangle-triangle reference): the
    square minus its hole, as eight triangles between the two rings."""
    outer, hole = _PROBE_REGION
    inner = hole[[0, 3, 2, 1]]  # CCW like the outer ring, corner k facing outer corner k
    tris = []
    for k in range(4):
        a, b = outer[k], outer[(k + 1) % 4]
        c, d = inner[k], inner[(k + 1) % 4]
        tris += [[a, b, d], [a, d, c]]
    return np.array(tris, dtype=np.float64)
