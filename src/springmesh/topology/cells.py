"""Cells and hinges of a lattice: the volume (area) elements that own its links, and bending hinges.

A lattice's links, masses and area/volume terms are assembled cell by cell (see
`springmesh.materials`): each cell hands every link it contains a share of a link constant, so a
link on the boundary, which belongs to fewer cells, gets a proportionally smaller one. That is
what makes a finite sheet respond exactly like the infinite lattice to a uniform strain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Topology


@dataclass(frozen=True)
class Cells:
    """The cells of a lattice, all of one shape."""

    shape: str
    """"quad" (grid), "triangle" (beehive), "hexahedron" (grid layers) or "prism" (beehive layers)."""
    nodes: np.ndarray
    """Node indices per cell, (cell_count, 4 | 3 | 8 | 6); quads counter-clockwise seen from +y
    ((x, z), (x+1, z), (x+1, z+1), (x, z+1)); hexahedra: that quad in the upper layer, then below."""

    @property
    def count(self) -> int:
        return int(self.nodes.shape[0])


def _layer_size(topo: Topology) -> int:
    return topo.node_count // topo.layer_count


def _quads(topo: Topology) -> np.ndarray:
    xc, zc = topo.cells
    w = xc + 1
    cx, cz = np.meshgrid(np.arange(xc), np.arange(zc), indexing="xy")
    v = (cz * w + cx).ravel()
    return np.column_stack([v, v + 1, v + w + 1, v + w]).astype(np.int64)


def cells(topo: Topology) -> Cells:
    """(topology) -> its cells: square cells of a grid, the triangles of a beehive, and for stacks the
    hexahedra or triangular prisms between consecutive layers."""
    n = _layer_size(topo)
    if topo.kind == "grid":
        flat, shape3 = _quads(topo), "hexahedron"
        if topo.layer_count == 1:
            return Cells("quad", flat)
    else:
        flat = topo.triangles[topo.triangles.max(axis=1) < n]  # the first layer's triangles
        shape3 = "prism"
        if topo.layer_count == 1:
            return Cells("triangle", flat.copy())
    blocks = [np.concatenate([flat + l * n, flat + (l + 1) * n], axis=1) for l in range(topo.layer_count - 1)]
    return Cells(shape3, np.concatenate(blocks).astype(np.int64))


def triangulations(topo: Topology) -> list[tuple[np.ndarray, float]]:
    """(single-layer topology) -> [(triangles (T, 3), weight)] covering the sheet, weights summing to 1.

    A beehive is one triangulation. A grid's square cells have two diagonals; splitting every
    cell along one of them favours that direction, so both splits are returned at weight 1/2
    each: an area or hinge energy summed over both is symmetric under the grid's mirror lines.
    """
    if topo.kind != "grid":
        return [(topo.triangles.copy(), 1.0)]
    q = _quads(topo)
    a, b, c, d = q.T  # (x,z), (x+1,z), (x+1,z+1), (x,z+1)
    # both listed counter-clockwise seen from +y, as the render triangles
    split_1 = np.concatenate([np.column_stack([a, d, b]), np.column_stack([b, d, c])])  # along (x+1,z)-(x,z+1)
    split_2 = np.concatenate([np.column_stack([a, d, c]), np.column_stack([a, c, b])])  # along (x,z)-(x+1,z+1)
    return [(split_1, 0.5), (split_2, 0.5)]


def hinges(triangles: np.ndarray) -> np.ndarray:
    """(triangles (T, 3), consistently oriented) -> hinges (H, 4): (edge start, edge end, apex of the
    triangle that runs the edge start->end, apex of the one that runs end->start), one per interior edge."""
    t = np.asarray(triangles, dtype=np.int64)
    directed = np.concatenate([t[:, [0, 1, 2]], t[:, [1, 2, 0]], t[:, [2, 0, 1]]])  # (start, end, apex)
    n = int(t.max()) + 1 if t.size else 0
    key = directed[:, 0] * n + directed[:, 1]
    reverse = directed[:, 1] * n + directed[:, 0]
    order = np.argsort(key)
    pos = np.searchsorted(key[order], reverse)
    pos = np.minimum(pos, len(order) - 1)
    found = key[order][pos] == reverse
    mate = order[pos]
    first = found & (directed[:, 0] < directed[:, 1])  # each interior edge once
    e = directed[first]
    return np.column_stack([e[:, 0], e[:, 1], e[:, 2], directed[mate[first], 2]]).astype(np.int64)


def period(topo: Topology) -> np.ndarray:
    """Edge lengths of the lattice's repeating box along x, y, z [m] (y: the layer gap, 0 for a sheet)."""
    s = topo.spacing
    if topo.kind == "grid":
        px, pz = s, s
    else:
        px, pz = 2 * s * np.cos(np.radians(30.0)), s  # two slots each way
    return np.array([px, topo.layer_gap, pz])


__all__ = ["Cells", "cells", "hinges", "period", "triangulations"]
