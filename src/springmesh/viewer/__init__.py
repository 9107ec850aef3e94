"""Seeing the material: pictures now; the live web viewer comes in its own module."""

from .picture import HEIGHT_COLORS, sheet_picture

__all__ = ["HEIGHT_COLORS", "sheet_picture"]
