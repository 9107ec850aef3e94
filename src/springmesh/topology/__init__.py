"""Pure geometry: lattices of vertices and edges, with no mass or stiffness."""

from .base import LinkKind, Topology
from .beehive import beehive, beehive_cells_for_extent
from .grid import grid
from .layers import LayerLinks, stack

__all__ = ["LinkKind", "Topology", "LayerLinks", "beehive", "beehive_cells_for_extent", "grid", "stack"]
