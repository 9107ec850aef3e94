"""Recordings: the topology once, then positions per frame, in one .npz file.

Format (version 1), every array under its key in `numpy.load(path)`:

    format            "springmesh-recording-1"
    name              scene name; scene_toml: the scene as TOML text (rerunnable)
    triangles (T, 3)  render triangles (node indices); edges (E, 2): links; frozen (N,): locked nodes
    body_names (B,)   body_shapes (B,): 0 box, 1 sphere, 2 plane; body_half_extents (B, 3) [m]
    times (F,)        [s]
    positions (F, N, 3) float32 [m]; body_positions (F, B, 3) [m]; body_rotations (F, B, 4) (w, x, y, z)
    d_mean (F,)       [m]; contact_force (F,): vertical contact force on the load [N] (0 without one)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT = "springmesh-recording-1"


@dataclass
class Recording:
    name: str
    scene_toml: str
    triangles: np.ndarray
    edges: np.ndarray
    frozen: np.ndarray
    body_names: list[str]
    body_shapes: np.ndarray
    body_half_extents: np.ndarray
    times: list = field(default_factory=list)
    positions: list = field(default_factory=list)
    body_positions: list = field(default_factory=list)
    body_rotations: list = field(default_factory=list)
    d_mean: list = field(default_factory=list)
    contact_force: list = field(default_factory=list)

    @classmethod
    def for_model(cls, model) -> "Recording":
        return cls(
            name=model.provenance.name, scene_toml=model.provenance.scene_toml,
            triangles=model.topology.triangles.copy(),
            edges=model.link_ends.copy(), frozen=model.node_frozen.copy(), body_names=list(model.body_name),
            body_shapes=np.asarray(model.body_shape).copy(), body_half_extents=model.body_half_extents.copy(),
        )

    def add(self, model, state) -> None:
        """Append one frame of `state`."""
        from .. import metrics

        self.times.append(state.time)
        self.positions.append(state.positions.astype(np.float32))
        self.body_positions.append(state.body_positions.copy())
        self.body_rotations.append(state.body_rotations.copy())
        self.d_mean.append(metrics.d_mean(model, state))
        self.contact_force.append(float(metrics.contact_force(model, state)[1]))

    @property
    def frame_count(self) -> int:
        return len(self.times)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        n, b, f = self.frozen.shape[0], len(self.body_names), len(self.times)
        np.savez_compressed(
            path, format=FORMAT, name=self.name, scene_toml=self.scene_toml, triangles=self.triangles,
            edges=self.edges, frozen=self.frozen, body_names=np.array(self.body_names, dtype=str),
            body_shapes=self.body_shapes, body_half_extents=self.body_half_extents,
            times=np.array(self.times, dtype=float),
            positions=np.array(self.positions, dtype=np.float32).reshape(f, n, 3),
            body_positions=np.array(self.body_positions, dtype=float).reshape(f, b, 3),
            body_rotations=np.array(self.body_rotations, dtype=float).reshape(f, b, 4),
            d_mean=np.array(self.d_mean, dtype=float), contact_force=np.array(self.contact_force, dtype=float),
        )
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Recording":
        from ..errors import SpringmeshError

        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as err:
            raise SpringmeshError(f"{path}: not a springmesh recording ({err})") from None
        if "format" not in z or str(z["format"]) != FORMAT:
            raise SpringmeshError(f"{path}: not a springmesh recording (no format key '{FORMAT}')")
        return cls(
            name=str(z["name"]), scene_toml=str(z["scene_toml"]), triangles=z["triangles"], edges=z["edges"],
            frozen=z["frozen"], body_names=[str(s) for s in z["body_names"]], body_shapes=z["body_shapes"],
            body_half_extents=z["body_half_extents"], times=list(z["times"]), positions=list(z["positions"]),
            body_positions=list(z["body_positions"]), body_rotations=list(z["body_rotations"]),
            d_mean=list(z["d_mean"]), contact_force=list(z["contact_force"]),
        )


__all__ = ["FORMAT", "Recording"]
