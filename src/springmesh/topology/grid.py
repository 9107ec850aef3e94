"""Square grid by cells, node index i = z*(x_cells+1) + x, as the original's MeshDeformation_1_1."""

from __future__ import annotations

import numpy as np

from .base import LinkKind, Topology


def grid(
    x_cells: int,
    z_cells: int,
    spacing: float,
    *,
    connectivity: int = 8,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Topology:
    """(cells, spacing) -> square lattice with 4 (axial) or 8 (axial + both diagonals) links per node.

    Edges come in the original's creation order: for each node i at (x, z), to (x-1, z+1)
    [diagonal], (x, z+1) [axial], (x+1, z+1) [diagonal], (x+1, z) [axial]; each once, a < b.
    Total links for 8-connectivity: 4*x*z + x + z (181 for 6x7 cells, the paper's Table 1).
    """
    if x_cells < 1 or z_cells < 1:
        raise ValueError(f"a grid needs at least 1x1 cells, got {x_cells}x{z_cells}")
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    if not spacing > 0:
        raise ValueError(f"spacing must be positive [m], got {spacing}")
    w = x_cells + 1
    xs, zs = np.meshgrid(np.arange(w), np.arange(z_cells + 1), indexing="xy")
    x = xs.ravel()
    z = zs.ravel()
    idx = z * w + x
    vertices = np.column_stack(
        [origin[0] + x * spacing, np.full(x.size, float(origin[1])), origin[2] + z * spacing]
    )

    rules = [  # (dx, dz, kind, condition), in the original's order
        (-1, 1, LinkKind.DIAGONAL, (x > 0) & (z < z_cells)),
        (0, 1, LinkKind.AXIAL, z < z_cells),
        (1, 1, LinkKind.DIAGONAL, (x < x_cells) & (z < z_cells)),
        (1, 0, LinkKind.AXIAL, x < x_cells),
    ]
    if connectivity == 4:
        rules = [r for r in rules if r[2] == LinkKind.AXIAL]
    # Interleave per node to keep the original's order: node-major, rule-minor.
    a_parts, b_parts, k_parts, order_parts = [], [], [], []
    for r, (dx, dz, kind, ok) in enumerate(rules):
        a = idx[ok]
        a_parts.append(a)
        b_parts.append(a + dz * w + dx)
        k_parts.append(np.full(a.size, kind, dtype=np.int8))
        order_parts.append(a * len(rules) + r)
    order = np.argsort(np.concatenate(order_parts), kind="stable")
    edges = np.column_stack([np.concatenate(a_parts), np.concatenate(b_parts)])[order]
    kinds = np.concatenate(k_parts)[order]

    cx, cz = np.meshgrid(np.arange(x_cells), np.arange(z_cells), indexing="xy")
    v = (cz * w + cx).ravel()
    # Two triangles per cell, split from (x+1, z) to (x, z+1); listed so their normal is +y.
    triangles = np.concatenate(
        [np.column_stack([v, v + w, v + 1]), np.column_stack([v + 1, v + w, v + w + 1])]
    )
    perimeter = (x == 0) | (x == x_cells) | (z == 0) | (z == z_cells)
    return Topology(
        vertices=vertices,
        edges=edges.astype(np.int64),
        edge_kind=kinds,
        triangles=triangles.astype(np.int64),
        perimeter=perimeter,
        layer=np.zeros(x.size, dtype=np.int64),
        grid_index=np.column_stack([x, z]).astype(np.int64),
        cells=(x_cells, z_cells),
        spacing=float(spacing),
        kind="grid",
    )
