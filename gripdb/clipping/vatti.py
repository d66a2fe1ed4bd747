"""The paper's method: Vatti clipping through pyclipper (Clipper 6), one placement a call.

The integer scaling and the region-level helpers it shares with other stages live in
:mod:`gripdb.clipping.clipper`."""

from __future__ import annotations

import numpy as np
import pyclipper

from ..geometry import Region, place_many
from .base import ClippingBackend
from .clipper import clipper_scale, to_int_paths


class VattiBackend(ClippingBackend):
    name = "vatti"
    requires = ("pyclipper",)
    description = "Vatti clipping (pyclipper), one library call per placement (the paper's method)"

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(placements))
        if len(placements) == 0 or not region.rings:
            return out
        scale = clipper_scale(region, jaw)
        subject = to_int_paths(region.rings, scale)
        jaws = np.round(place_many(jaw, placements) * scale).astype(np.int64)
        inv = 1.0 / (scale * scale)
        pc = pyclipper.Pyclipper()
        for k in range(len(placements)):
            pc.Clear()
            pc.AddPaths(subject, pyclipper.PT_SUBJECT, True)
            pc.AddPath(jaws[k].tolist(), pyclipper.PT_CLIP, True)
            sol = pc.Execute(pyclipper.CT_INTERSECTION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
            out[k] = sum(pyclipper.Area(p) for p in sol) * inv
        return out
