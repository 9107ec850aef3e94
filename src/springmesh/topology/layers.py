"""Multi-layer pads: stacked copies of a single-layer lattice (the original's MultiCapa V1-V3)."""

from __future__ import annotations

import enum

import numpy as np

from .base import LinkKind, Topology


class LayerLinks(str, enum.Enum):
    """How consecutive layers are joined."""

    VERTICAL = "vertical"  # node i of layer l to node i of layer l+1 (V1, V2)
    X_BRACE = "x-brace"  # vertical + node i to the axial neighbours of i in layer l+1 (V3)


def stack(base: Topology, layers: int, gap: float, *, links: LayerLinks | str = LayerLinks.VERTICAL) -> Topology:
    """(one layer, L, gap [m]) -> L copies, layer 0 on top and layer l at y0 - l*gap, joined layer to layer.

    With x-brace on a grid each node gets 1 vertical + 4 brace links to the next layer: for
    20x20 cells and 3 layers, 4920 in-layer + 882 vertical + 3360 brace = 9162 links.
    """
    links = LayerLinks(links)
    if layers < 1:
        raise ValueError(f"layers must be at least 1, got {layers}")
    if layers > 1 and not gap > 0:
        raise ValueError(f"layer gap must be positive [m], got {gap}")
    if base.layer_count != 1:
        raise ValueError("stack() takes a single-layer topology")
    n = base.node_count
    offsets = np.arange(layers)[:, None] * n
    vertices = np.concatenate([base.vertices - [0.0, l * gap, 0.0] for l in range(layers)])
    edges = [base.edges + offsets[l] for l in range(layers)]
    kinds = [base.edge_kind] * layers
    axial = base.edges[base.edge_kind == LinkKind.AXIAL]
    for l in range(1, layers):
        up, down = offsets[l - 1, 0], offsets[l, 0]
        me = np.arange(n)
        edges.append(np.column_stack([me + up, me + down]))
        kinds.append(np.full(n, LinkKind.VERTICAL, dtype=np.int8))
        if links is LayerLinks.X_BRACE:
            # Both directions of every axial pair: (i above, j below) and (j above, i below).
            pairs = np.concatenate([axial, axial[:, ::-1]])
            order = np.lexsort((pairs[:, 1], pairs[:, 0]))
            pairs = pairs[order]
            edges.append(np.column_stack([pairs[:, 0] + up, pairs[:, 1] + down]))
            kinds.append(np.full(pairs.shape[0], LinkKind.BRACE, dtype=np.int8))
    return Topology(
        vertices=vertices,
        edges=np.concatenate(edges).astype(np.int64),
        edge_kind=np.concatenate(kinds).astype(np.int8),
        triangles=np.concatenate([base.triangles + offsets[l] for l in range(layers)]),
        perimeter=np.tile(base.perimeter, layers),
        layer=np.repeat(np.arange(layers), n),
        grid_index=np.tile(base.grid_index, (layers, 1)),
        cells=base.cells,
        spacing=base.spacing,
        kind=base.kind,
        layer_gap=float(gap) if layers > 1 else 0.0,
        meta={"layer_links": links.value},
    )
