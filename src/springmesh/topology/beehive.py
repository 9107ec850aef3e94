"""The original's "beehive" mesh (MeshDeformation_5_Beehive_Demo): a triangular lattice, 6 links per node."""

from __future__ import annotations

import math

import numpy as np

from .base import LinkKind, Topology

COS30 = math.cos(math.radians(30.0))
SIN30 = 0.5


def beehive(
    x_cells: int,
    z_cells: int,
    spacing: float,
    *,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Topology:
    """(slots, spacing) -> triangular lattice on the slots (x, z) of an (x_cells+1) x (z_cells+1) grid with x+z odd.

    Positions: (x * s*cos30, y0, z * s*sin30); links, all of length s: to (x-1, z+1), (x, z+2),
    (x+1, z+1). 6x7 gives 28 nodes and 63 links (the paper's Table 1). At equal cells and
    spacing it spans 0.866*x_cells*s by 0.5*z_cells*s, about 43% of the grid's area: use
    `beehive_cells_for_extent` to size it by physical extent instead.
    """
    if x_cells < 1 or z_cells < 2:
        raise ValueError(f"a beehive needs at least 1x2 cells, got {x_cells}x{z_cells}")
    if not spacing > 0:
        raise ValueError(f"spacing must be positive [m], got {spacing}")
    w = x_cells + 1
    xs, zs = np.meshgrid(np.arange(w), np.arange(z_cells + 1), indexing="xy")
    valid = ((xs + zs) % 2 == 1).ravel()
    x = xs.ravel()[valid]
    z = zs.ravel()[valid]
    slot = z * w + x
    node_of_slot = np.full(w * (z_cells + 1), -1, dtype=np.int64)
    node_of_slot[slot] = np.arange(slot.size)
    vertices = np.column_stack(
        [origin[0] + x * spacing * COS30, np.full(x.size, float(origin[1])), origin[2] + z * spacing * SIN30]
    )

    rules = [
        (-1, 1, (x > 0) & (z < z_cells)),
        (0, 2, z < z_cells - 1),
        (1, 1, (x < x_cells) & (z < z_cells)),
    ]
    a_parts, b_parts, order_parts = [], [], []
    me = np.arange(x.size)
    for r, (dx, dz, ok) in enumerate(rules):
        a_parts.append(me[ok])
        b_parts.append(node_of_slot[slot[ok] + dz * w + dx])
        order_parts.append(me[ok] * 3 + r)
    order = np.argsort(np.concatenate(order_parts), kind="stable")
    edges = np.column_stack([np.concatenate(a_parts), np.concatenate(b_parts)])[order]

    # Each lattice triangle holds one vertical (x, z)-(x, z+2) edge: a "left" and a "right" one.
    tri = []
    for cond, dx in ((x > 0, -1), (x < x_cells, 1)):
        ok = cond & (z < z_cells - 1)
        i = me[ok]
        up = node_of_slot[slot[ok] + 2 * w]
        side = node_of_slot[slot[ok] + w + dx]
        # left: (i, i+W-1, i+2W); right: (i, i+2W, i+W+1), both with +y normals
        tri.append(np.column_stack([i, side, up]) if dx < 0 else np.column_stack([i, up, side]))
    triangles = np.concatenate(tri)
    perimeter = (x == 0) | (x == x_cells) | (z == 0) | (z == z_cells)
    return Topology(
        vertices=vertices,
        edges=edges.astype(np.int64),
        edge_kind=np.full(edges.shape[0], LinkKind.AXIAL, dtype=np.int8),
        triangles=triangles.astype(np.int64),
        perimeter=perimeter,
        layer=np.zeros(x.size, dtype=np.int64),
        grid_index=np.column_stack([x, z]).astype(np.int64),
        cells=(x_cells, z_cells),
        spacing=float(spacing),
        kind="beehive",
    )


def beehive_cells_for_extent(width: float, depth: float, spacing: float) -> tuple[int, int]:
    """(width, depth, spacing) [m] -> (x_cells, z_cells) whose beehive spans about width x depth.

    The beehive's x step is s*cos30 and its z step s*sin30, so equal cell counts give it
    only ~43% of a grid's area; this picks the counts for the extent instead.
    """
    x_cells = max(1, round(width / (spacing * COS30)))
    z_cells = max(2, round(depth / (spacing * SIN30)))
    return int(x_cells), int(z_cells)
