"""Offline pictures and animations of a recording, headless (matplotlib, Agg), no GPU needed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SpringmeshError
from .recording import Recording


def render(rec: Recording, out: str | Path, *, fps: int = 20, max_frames: int = 120) -> Path:
    """(recording, FILE.png | .gif | .mp4) -> the file: the last frame, or an animation of up to
    `max_frames` evenly spaced frames, height-coloured like the viewer on one fixed scale and view."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    from .picture import draw_frame, height_cmap

    out = Path(out)
    kind = out.suffix.lower()
    if kind not in (".png", ".gif", ".mp4"):
        raise SpringmeshError(f"{out}: render writes .png, .gif or .mp4")
    if rec.frame_count == 0:
        raise SpringmeshError(f"recording '{rec.name}' has no frames")
    P = np.asarray(rec.positions, dtype=float)
    heights = (float(P[..., 1].min()), float(P[..., 1].max()))
    verts = P[..., [0, 2, 1]].reshape(-1, 3)
    limits = (verts.min(axis=0), verts.max(axis=0))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(7, 5.5), dpi=100)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    sm = plt.cm.ScalarMappable(cmap=height_cmap(), norm=plt.Normalize(*heights))
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.14, label="height y [m]")

    def frame(k):
        ax.clear()
        draw_frame(ax, rec.triangles, P[k], rec.body_shapes, rec.body_half_extents, np.asarray(rec.body_positions[k]),
                   np.asarray(rec.body_rotations[k]), limits=limits, heights=heights)
        ax.set_title(f"{rec.name}, t = {rec.times[k]:.2f} s, D_mean = {rec.d_mean[k]:.4g} m", fontsize=10)

    if kind == ".png":
        frame(rec.frame_count - 1)
        fig.savefig(out, bbox_inches="tight")
        plt.close(fig)
        return out
    picks = np.unique(np.linspace(0, rec.frame_count - 1, min(max_frames, rec.frame_count)).round().astype(int))
    anim = animation.FuncAnimation(fig, frame, frames=picks, interval=1000 / fps)
    if kind == ".gif":
        writer = animation.PillowWriter(fps=fps)
    else:
        try:
            import imageio_ffmpeg

            matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        except ImportError:
            pass
        if not animation.FFMpegWriter.isAvailable():
            plt.close(fig)
            raise SpringmeshError("writing .mp4 needs ffmpeg: pip install imageio-ffmpeg (or apt install ffmpeg), or "
                                  "write a .gif")
        writer = animation.FFMpegWriter(fps=fps)
    anim.save(out, writer=writer)
    plt.close(fig)
    return out


__all__ = ["render"]
