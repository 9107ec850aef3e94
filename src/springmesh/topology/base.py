"""The geometry every lattice produces: vertices, edges, render triangles. No mass, no stiffness."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class LinkKind(enum.IntEnum):
    """What an edge is in the lattice; link laws scale stiffness per kind."""

    AXIAL = 0  # along a lattice row or column (every beehive edge is axial)
    DIAGONAL = 1  # across a square cell
    VERTICAL = 2  # between a node and the node directly below it in the next layer
    BRACE = 3  # between a node and an axial neighbour of the node below it (the original's V3)


@dataclass(frozen=True)
class Topology:
    """A lattice: pure geometry, y up, SI units.

    Edges are stored once each, as (a, b) with a < b inside a layer and a in the upper layer
    between layers: `a` is the node that owns the joint in the Unity original, `b` its
    `connectedBody`.
    """

    vertices: np.ndarray
    """Initial node positions [m], shape (node_count, 3)."""
    edges: np.ndarray
    """Node index pairs, shape (edge_count, 2), int64."""
    edge_kind: np.ndarray
    """`LinkKind` per edge, shape (edge_count,), int8."""
    triangles: np.ndarray
    """Render triangles with +y normals, shape (triangle_count, 3), int64."""
    perimeter: np.ndarray
    """True for nodes on the outer boundary of their layer, shape (node_count,)."""
    layer: np.ndarray
    """Layer of each node, 0 = top, shape (node_count,), int64."""
    grid_index: np.ndarray
    """(x, z) slot of each node in its layer's index grid, shape (node_count, 2)."""
    cells: tuple[int, int]
    """(x_cells, z_cells) of one layer."""
    spacing: float
    """Link length of axial edges in a layer [m]."""
    kind: str
    """"grid" or "beehive"."""
    layer_gap: float = 0.0
    """Vertical distance between layers [m] (0 for one layer)."""
    meta: dict = field(default_factory=dict)

    @property
    def node_count(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def edge_count(self) -> int:
        return int(self.edges.shape[0])

    @property
    def layer_count(self) -> int:
        return int(self.layer.max()) + 1 if self.layer.size else 0

    def edge_lengths(self) -> np.ndarray:
        """Initial edge lengths [m], shape (edge_count,)."""
        a, b = self.edges.T
        return np.linalg.norm(self.vertices[b] - self.vertices[a], axis=1)

    def degree(self) -> np.ndarray:
        """Links per node, shape (node_count,)."""
        return np.bincount(self.edges.ravel(), minlength=self.node_count)

    def counts(self) -> dict:
        """Nodes, links, links by kind and the largest links-per-node, as the paper's Table 1 reports them."""
        by_kind = {k.name.lower(): int(np.sum(self.edge_kind == k)) for k in LinkKind}
        return {
            "kind": self.kind,
            "cells": list(self.cells),
            "layers": self.layer_count,
            "nodes": self.node_count,
            "links": self.edge_count,
            "links_by_kind": {k: v for k, v in by_kind.items() if v},
            "max_links_per_node": int(self.degree().max()) if self.edge_count else 0,
            "triangles": int(self.triangles.shape[0]),
        }
