"""The clipping-backend interface.

A backend computes, for one :class:`~gripdb.geometry.Region` and a whole batch of jaw
placements, the area of ``jaw ∩ region`` at every placement.  It is registered once
through the ``register_backends`` hook and then called once per face and batch -- never
once per placement through pluggy (DESIGN.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..geometry import Region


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

    def unavailable_reason(self) -> str | None:
        """``None`` when usable, otherwise why not (a missing optional dependency)."""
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
