"""Clipping backends: jaw ∩ face areas for a batch of placements."""

from .base import ClippingBackend

__all__ = ["ClippingBackend"]
