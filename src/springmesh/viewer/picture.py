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


def sheet_picture(model: Model, state: State, path: str | Path, *, title: str | None = None) -> Path:
    """(model, state, PNG path) -> the path: the mesh's triangles coloured by height, loads in grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LinearSegmentedColormap
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    cmap = LinearSegmentedColormap.from_list("springmesh-height", HEIGHT_COLORS)
    pos = state.positions
    tris = model.topology.triangles
    fig = plt.figure(figsize=(7, 5.5), dpi=110)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    # world y is up; matplotlib's z is up
    verts = pos[:, [0, 2, 1]]
    heights = pos[tris, 1].mean(axis=1)
    lo, hi = float(pos[:, 1].min()), float(pos[:, 1].max())
    norm = (heights - lo) / (hi - lo) if hi > lo else np.full(heights.shape, 0.5)
    mesh = Poly3DCollection(verts[tris], facecolors=cmap(norm), edgecolors=(0, 0, 0, 0.15), linewidths=0.3)
    ax.add_collection3d(mesh)
    for b in range(model.body_count):
        if model.body_shape[b] == Shape.BOX:
            faces = _box_faces(state.body_positions[b], state.body_rotations[b], model.body_half_extents[b])
            faces = [[p[[0, 2, 1]] for p in f] for f in faces]
            ax.add_collection3d(Poly3DCollection(faces, facecolors=(0.55, 0.55, 0.6, 0.9), edgecolors="k", linewidths=0.5, zorder=10))
        elif model.body_shape[b] == Shape.SPHERE:
            u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
            r = model.body_half_extents[b, 0]
            c = state.body_positions[b]
            ax.plot_surface(c[0] + r * np.cos(u) * np.sin(v), c[2] + r * np.sin(u) * np.sin(v), c[1] + r * np.cos(v),
                            color=(0.55, 0.55, 0.6, 0.9), linewidth=0, zorder=10)
    lo_xyz = verts.min(axis=0)
    hi_xyz = verts.max(axis=0)
    span = float(max(hi_xyz[0] - lo_xyz[0], hi_xyz[1] - lo_xyz[1]))
    mid = (lo_xyz + hi_xyz) / 2
    ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax.set_zlim(mid[2] - span / 4, mid[2] + span / 4)
    ax.set_box_aspect((1, 1, 0.5))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_zlabel("y [m]", labelpad=2)
    ax.view_init(elev=28, azim=-60)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(lo, hi))
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.14, label="height y [m]")
    ax.set_title(title or model.scene.name, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
