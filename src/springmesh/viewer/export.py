"""Mesh export of any frame, or all frames, as OBJ, PLY or VTK (through meshio)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import SpringmeshError
from .recording import Recording

FORMATS = {".obj": "obj", ".ply": "ply", ".vtk": "vtk"}


def write_frame(path: str | Path, points: np.ndarray, triangles: np.ndarray, *, d_mean: float | None = None) -> Path:
    """(file.obj|.ply|.vtk, positions (N, 3) [m], triangles (T, 3)) -> the file; VTK also carries the height."""
    try:
        import meshio
    except ImportError:
        raise SpringmeshError("mesh export needs meshio: pip install 'springmesh[viewer]' "
                              "(or pip install meshio)") from None
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise SpringmeshError(f"{path}: mesh export writes {', '.join(FORMATS)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    point_data = {"height_m": np.asarray(points[:, 1], dtype=float)} if fmt == "vtk" else {}
    mesh = meshio.Mesh(np.asarray(points, dtype=float), [("triangle", np.asarray(triangles, dtype=np.int64))],
                       point_data=point_data)
    meshio.write(path, mesh, file_format=fmt)
    return path


def export(rec: Recording, out: str | Path, *, frame: int | None = -1) -> list[Path]:
    """(recording, out file, frame index or None for every frame) -> files written (name_0000.ext ... for all)."""
    out = Path(out)
    if rec.frame_count == 0:
        raise SpringmeshError(f"recording '{rec.name}' has no frames")
    if frame is not None:
        if not -rec.frame_count <= frame < rec.frame_count:
            raise SpringmeshError(f"--frame {frame}: the recording has frames 0..{rec.frame_count - 1}")
        return [write_frame(out, rec.positions[frame], rec.triangles)]
    return [write_frame(out.with_name(f"{out.stem}_{k:04d}{out.suffix}"), rec.positions[k], rec.triangles)
            for k in range(rec.frame_count)]


__all__ = ["FORMATS", "export", "write_frame"]
