"""Height-coloured pictures of a state, headless (matplotlib, Agg), no GPU needed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import rotations as rot
from ..model import Model, Shape
from ..state import State

# The original's Scene 1 mesh gradient (unity-original.md section 3), low to high.
HEIGHT_COLORS = ["#6a0dad", "#1f3fff", "#e0201b", "#ff8c00", "#ffe600", "#2ecc40", "#0b6623", "#ffffff"]


def box_faces(center, quat, half):
    """(centre, quaternion, half extents) -> the box's six faces, four corners each [m]."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    corners = center + rot.rotate(np.broadcast_to(quat, (8, 4)), signs * half)
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [[corners[k] for k in f] for f in faces]


def height_cmap():
    """The height colour map: the original's Scene 1 gradient, low to high."""
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list("springmesh-height", HEIGHT_COLORS)


LIGHT = np.array([-0.4, -0.5, 0.77])  # toward the light, in the drawing's axes (x, z, y up)


def _shaded(polys, rgb=(0.55, 0.55, 0.6), alpha=0.9):
    """Grey faces lit from LIGHT (Lambert, either side of a face): solid bodies read as solids."""
    out = []
    light = LIGHT / np.linalg.norm(LIGHT)
    for p in polys:
        n = np.cross(p[1] - p[0], p[2] - p[0])
        n = n / max(float(np.linalg.norm(n)), 1e-12)
        k = 0.45 + 0.55 * abs(float(n @ light))
        out.append((*(k * np.asarray(rgb)), alpha))
    return out


def draw_frame(ax, triangles, pos, body_shapes, body_half, body_pos, body_quat, *, limits=None, heights=None,
               values=None):
    """Draw one frame on a 3D axis: the triangles coloured by height (or by `values` per node), bodies in grey.

    Mesh and bodies go into one polygon collection, so matplotlib sorts all their faces by depth together
    and a body is hidden where the cloth passes in front of it (drawn as separate collections, one of the
    two always lay on top). `limits` ((x, z, y) lows, highs) fixes the view for an animation; `heights`
    (lo, hi) its colour scale. Returns the colour scale's (lo, hi).
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    cmap = height_cmap()
    verts = pos[:, [0, 2, 1]]  # world y is up; matplotlib's z is up
    colour = pos[:, 1] if values is None else np.asarray(values, dtype=float)
    tri_h = colour[triangles].mean(axis=1)
    lo, hi = heights if heights is not None else (float(colour.min()), float(colour.max()))
    norm = np.clip((tri_h - lo) / (hi - lo), 0, 1) if hi > lo else np.full(tri_h.shape, 0.5)
    polys = list(verts[triangles])
    faces_rgba = list(cmap(norm))
    edges_rgba = [(0.0, 0.0, 0.0, 0.15)] * len(polys)
    widths = [0.3] * len(polys)
    edge = (0.0, 0.0, 0.0, 1.0)
    for b in range(len(body_shapes)):
        if body_shapes[b] == Shape.BOX:
            faces = [np.array([p[[0, 2, 1]] for p in f]) for f in box_faces(body_pos[b], body_quat[b], body_half[b])]
            polys += faces
            faces_rgba += _shaded(faces)
            edges_rgba += [edge] * len(faces)
            widths += [0.5] * len(faces)
        elif body_shapes[b] == Shape.SPHERE:
            u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
            r, c = body_half[b, 0], body_pos[b]
            grid = np.stack([c[0] + r * np.cos(u) * np.sin(v), c[2] + r * np.sin(u) * np.sin(v), c[1] + r * np.cos(v)],
                            axis=-1)
            quads = [np.array([grid[i, j], grid[i + 1, j], grid[i + 1, j + 1], grid[i, j + 1]])
                     for i in range(grid.shape[0] - 1) for j in range(grid.shape[1] - 1)]
            polys += quads
            faces_rgba += _shaded(quads)
            edges_rgba += [(0.0, 0.0, 0.0, 0.0)] * len(quads)
            widths += [0.0] * len(quads)
    ax.add_collection3d(Poly3DCollection(polys, facecolors=faces_rgba, edgecolors=edges_rgba, linewidths=widths))
    if limits is None:
        lo_xyz, hi_xyz = verts.min(axis=0), verts.max(axis=0)
    else:
        lo_xyz, hi_xyz = limits
    span = float(max(hi_xyz[0] - lo_xyz[0], hi_xyz[1] - lo_xyz[1]))
    mid = (np.asarray(lo_xyz) + np.asarray(hi_xyz)) / 2
    ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax.set_zlim(mid[2] - span / 4, mid[2] + span / 4)
    ax.set_box_aspect((1, 1, 0.5))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_zlabel("y [m]", labelpad=2)
    ax.view_init(elev=28, azim=-60)
    return lo, hi


def sheet_picture(model: Model, state: State, path: str | Path, *, title: str | None = None) -> Path:
    """(model, state, PNG path) -> the path: the mesh's triangles coloured by height, loads in grey. A layered pad is
    coloured by vertical displacement instead: by height, its lower layers' colours would hide the dent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7, 5.5), dpi=110)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    layered = model.topology.layer_count > 1
    values = state.positions[:, 1] - model.node_position[:, 1] if layered else None
    lo, hi = draw_frame(ax, model.topology.triangles, state.positions, model.body_shape, model.body_half_extents,
                        state.body_positions, state.body_rotations, values=values)
    sm = plt.cm.ScalarMappable(cmap=height_cmap(), norm=plt.Normalize(lo, hi))
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.14, label="vertical displacement [m]" if layered else "height y [m]")
    ax.set_title(title or model.provenance.name, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
