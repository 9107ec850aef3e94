"""Height-coloured pictures of a state, headless (matplotlib, Agg), no GPU needed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model import Model, Shape
from ..state import State
from .. import rotations as rot

# The original's Scene 1 mesh gradient (unity-original.md section 3), low to high.
HEIGHT_COLORS = ["#6a0dad", "#1f3fff", "#e0201b", "#ff8c00", "#ffe600", "#2ecc40", "#0b6623", "#ffffff"]


def _box_faces(center, quat, half):
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    corners = center + rot.rotate(np.broadcast_to(quat, (8, 4)), signs * half)
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [[corners[k] for k in f] for f in faces]


def _cmap():
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list("springmesh-height", HEIGHT_COLORS)


def draw_frame(ax, triangles, pos, body_shapes, body_half, body_pos, body_quat, *, limits=None, heights=None):
    """Draw one frame on a 3D axis: the triangles coloured by height, boxes and spheres in grey.

    `limits` ((x, z, y) lows, highs) fixes the view for an animation; `heights` (lo, hi) its colour scale.
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    cmap = _cmap()
    verts = pos[:, [0, 2, 1]]  # world y is up; matplotlib's z is up
    tri_h = pos[triangles, 1].mean(axis=1)
    lo, hi = heights if heights is not None else (float(pos[:, 1].min()), float(pos[:, 1].max()))
    norm = np.clip((tri_h - lo) / (hi - lo), 0, 1) if hi > lo else np.full(tri_h.shape, 0.5)
    ax.add_collection3d(Poly3DCollection(verts[triangles], facecolors=cmap(norm), edgecolors=(0, 0, 0, 0.15),
                                         linewidths=0.3))
    for b in range(len(body_shapes)):
        if body_shapes[b] == Shape.BOX:
            faces = _box_faces(body_pos[b], body_quat[b], body_half[b])
            faces = [[p[[0, 2, 1]] for p in f] for f in faces]
            ax.add_collection3d(Poly3DCollection(faces, facecolors=(0.55, 0.55, 0.6, 0.9), edgecolors="k",
                                                 linewidths=0.5, zorder=10))
        elif body_shapes[b] == Shape.SPHERE:
            u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
            r = body_half[b, 0]
            c = body_pos[b]
            ax.plot_surface(c[0] + r * np.cos(u) * np.sin(v), c[2] + r * np.sin(u) * np.sin(v), c[1] + r * np.cos(v),
                            color=(0.55, 0.55, 0.6, 0.9), linewidth=0, zorder=10)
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
    """(model, state, PNG path) -> the path: the mesh's triangles coloured by height, loads in grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7, 5.5), dpi=110)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    lo, hi = draw_frame(ax, model.topology.triangles, state.positions, model.body_shape, model.body_half_extents,
                        state.body_positions, state.body_rotations)
    sm = plt.cm.ScalarMappable(cmap=_cmap(), norm=plt.Normalize(lo, hi))
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.14, label="height y [m]")
    ax.set_title(title or model.scene.name, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
