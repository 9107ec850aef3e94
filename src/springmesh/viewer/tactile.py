"""Tactile images: the contact forces on a sheet's or pad's top layer, node by node, as a pressure image per frame.

    log = TactileLog(model); sim.run(on_record=log); log.save("tactile.npz"); picture(log, "tactile.png")

A frame is the top layer's nodes on their layer's index grid (rows along z, columns along x): the normal force
each node receives, positive pressing into the material (-y), and the shear force in x and z [N], from the
solver's per-node contact forces (State.node_contact_force; NaN where a solver does not measure them,
docs/solvers.md), with the nodes' positions. Slots of the grid that hold no node (a beehive's, a cut-out's) are NaN.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def top_layer_grid(model) -> np.ndarray:
    """(rows, cols) of top-layer node indices on their layer's index grid, -1 where no node sits."""
    topo = model.topology
    top = np.flatnonzero(topo.layer == 0)
    slots = topo.grid_index[top]
    grid = -np.ones((int(slots[:, 1].max()) + 1, int(slots[:, 0].max()) + 1), dtype=np.int64)
    grid[slots[:, 1], slots[:, 0]] = top
    return grid


class TactileLog:
    """Frames of the top layer's contact forces; call it with a State (an on_record or on_step callback)."""

    def __init__(self, model):
        self.grid = top_layer_grid(model)
        self.times: list[float] = []
        self.normal: list[np.ndarray] = []
        self.shear: list[np.ndarray] = []
        self.positions: list[np.ndarray] = []

    def _on_grid(self, values: np.ndarray) -> np.ndarray:
        out = np.full(self.grid.shape + values.shape[1:], np.nan)
        has = self.grid >= 0
        out[has] = values[self.grid[has]]
        return out

    def __call__(self, state) -> None:
        f = np.asarray(state.node_contact_force, dtype=float)
        self.times.append(float(state.time))
        self.normal.append(self._on_grid(-f[:, 1]))
        self.shear.append(self._on_grid(f[:, [0, 2]]))
        self.positions.append(self._on_grid(np.asarray(state.positions, dtype=float)))

    def total_normal(self, frame: int = -1) -> float:
        """The sum of a frame's normal forces [N] (NaN slots left out)."""
        return float(np.nansum(self.normal[frame]))

    def save(self, path: str | Path) -> Path:
        """tactile.npz: time [s] (F,), normal [N] (F, rows, cols), shear [N] (F, rows, cols, 2: x, z),
        positions [m] (F, rows, cols, 3), node (rows, cols) the node index of each slot (-1: none)."""
        path = Path(path)
        np.savez_compressed(path, time=np.array(self.times), normal=np.array(self.normal),
                            shear=np.array(self.shear), positions=np.array(self.positions), node=self.grid)
        return path


def image(normal: np.ndarray, top: float, *, pixels: int = 192) -> np.ndarray:
    """One frame's normal forces (rows, cols) as an RGB image (uint8), z up as in `picture`: magma from 0 to `top`
    [N] (larger forces saturate), empty slots grey, each slot a square block about pixels / max(rows, cols) wide."""
    from matplotlib import colormaps

    rows, cols = normal.shape
    block = max(1, pixels // max(rows, cols))
    scaled = np.clip(np.nan_to_num(normal, nan=0.0) / top, 0.0, 1.0) if top > 0 else np.zeros(normal.shape)
    rgb = (255 * colormaps["magma"](scaled)[..., :3]).astype(np.uint8)
    rgb[np.isnan(normal)] = 128
    return np.repeat(np.repeat(rgb[::-1], block, axis=0), block, axis=1)


def picture(log: TactileLog, path: str | Path, *, frame: int | None = None, title: str = "") -> Path:
    """A PNG of one frame (default: the last): normal force as colour, shear as arrows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not log.times:
        raise ValueError("the tactile log has no frames")
    k = len(log.times) - 1 if frame is None else frame
    normal, shear = log.normal[k], log.shear[k]
    fig, ax = plt.subplots(figsize=(5.0, 4.2))
    image = ax.imshow(normal, origin="lower", cmap="magma", interpolation="nearest")
    rows, cols = np.mgrid[0:normal.shape[0], 0:normal.shape[1]]
    largest = float(np.nanmax(np.hypot(shear[..., 0], shear[..., 1]))) if np.any(np.isfinite(shear)) else 0.0
    if largest > 0:  # the largest shear one and a half slots long; none drawn where there is none
        some = np.hypot(shear[..., 0], shear[..., 1]) > 1e-3 * largest
        ax.quiver(cols[some], rows[some], shear[..., 0][some], shear[..., 1][some], color="cyan", angles="xy",
                  scale_units="xy", scale=largest / 1.5, width=0.004)
    fig.colorbar(image, ax=ax, label="normal force on the node [N]")
    ax.set(xlabel="x slot", ylabel="z slot",
           title=title or f"t = {log.times[k]:.2f} s, total normal force {np.nansum(normal):.3g} N")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def animation(log: TactileLog, path: str | Path, *, fps: int = 10, every: int = 1) -> Path:
    """A GIF of the frames (every `every`-th), on one colour scale, the largest normal force of any frame, so that
    colours compare across frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    if not log.times:
        raise ValueError("the tactile log has no frames")
    frames = list(range(0, len(log.times), max(1, every)))
    top = max(float(np.nanmax(log.normal[k])) if np.any(np.isfinite(log.normal[k])) else 0.0 for k in frames)
    fig, ax = plt.subplots(figsize=(5.0, 4.2))
    image = ax.imshow(log.normal[frames[0]], origin="lower", cmap="magma", interpolation="nearest", vmin=0.0,
                      vmax=top if top > 0 else 1.0)
    fig.colorbar(image, ax=ax, label="normal force on the node [N]")
    ax.set(xlabel="x slot", ylabel="z slot")

    def draw(k):
        image.set_data(log.normal[k])
        ax.set_title(f"t = {log.times[k]:.2f} s, total normal force {np.nansum(log.normal[k]):.3g} N", fontsize=9)
        return (image,)

    FuncAnimation(fig, draw, frames=frames, blit=False).save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return Path(path)


__all__ = ["TactileLog", "animation", "image", "picture", "top_layer_grid"]
