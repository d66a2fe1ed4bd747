"""Clipping backends: jaw ∩ face areas (and contact-patch moments) for a batch of placements."""

from .base import ClippingBackend, MomentsUnavailable, has_patch_moments

__all__ = ["ClippingBackend", "MomentsUnavailable", "has_patch_moments"]
