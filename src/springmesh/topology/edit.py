"""Edits of a generated lattice: cut nodes out (patterns such as the trousers), or move its rest shape."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .base import Topology


def remove_nodes(topo: Topology, remove: np.ndarray) -> Topology:
    """(single-layer topology, (node_count,) bool of nodes to cut out) -> the lattice without them.

    Links and triangles that touch a removed node go; every node that lost a neighbour is on the new
    boundary (the perimeter), so a notch's edge is frozen or free exactly as the outer edge is.
    """
    if topo.layer_count != 1:
        raise ValueError("remove_nodes() takes a single-layer topology")
    keep = ~np.asarray(remove, dtype=bool)
    if keep.sum() < 3:
        raise ValueError("removing these nodes leaves fewer than 3")
    new_index = np.full(topo.node_count, -1, dtype=np.int64)
    new_index[keep] = np.arange(int(keep.sum()))
    edge_ok = keep[topo.edges].all(axis=1)
    tri_ok = keep[topo.triangles].all(axis=1)
    lost = np.zeros(topo.node_count, dtype=bool)
    cut = topo.edges[~edge_ok]
    lost[cut.ravel()] = True
    perimeter = (topo.perimeter | lost)[keep]
    return replace(
        topo,
        vertices=topo.vertices[keep],
        edges=new_index[topo.edges[edge_ok]],
        edge_kind=topo.edge_kind[edge_ok],
        triangles=new_index[topo.triangles[tri_ok]],
        perimeter=perimeter,
        layer=topo.layer[keep],
        grid_index=topo.grid_index[keep],
        meta={**topo.meta, "removed_nodes": int((~keep).sum())},
    )


def with_vertices(topo: Topology, vertices: np.ndarray) -> Topology:
    """The same lattice with another rest shape: positions (node_count, 3) [m] (a saved template)."""
    vertices = np.asarray(vertices, dtype=float)
    if vertices.shape != topo.vertices.shape:
        raise ValueError(f"the shape has {vertices.shape[0]} nodes, the lattice {topo.node_count}")
    return replace(topo, vertices=vertices.copy())


__all__ = ["remove_nodes", "with_vertices"]
