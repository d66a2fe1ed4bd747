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
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from importlib import metadata

import numpy as np

from ..geometry import Region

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


class ClippingBackend(ABC):
    """Base class; subclasses set :attr:`name` and implement :meth:`overlap_areas`."""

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
