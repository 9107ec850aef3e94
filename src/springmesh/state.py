"""State: what changes during a run, the exchange format between solvers, recorders and metrics."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import rotations as rot


@dataclass
class State:
    """Positions and velocities of nodes and rigid bodies at one instant. SI units."""

    time: float
    """Simulated time [s]."""
    step: int
    """Steps taken since the start."""
    positions: np.ndarray
    """Node positions [m], (node_count, 3)."""
    velocities: np.ndarray
    """Node velocities [m/s], (node_count, 3)."""
    rotations: np.ndarray
    """Node orientations, quaternions (w, x, y, z), (node_count, 4)."""
    angular_velocities: np.ndarray
    """Node angular velocities, world frame [rad/s], (node_count, 3)."""
    body_positions: np.ndarray
    """Rigid-body centres [m], (body_count, 3)."""
    body_rotations: np.ndarray
    """(body_count, 4)"""
    body_velocities: np.ndarray
    """[m/s], (body_count, 3)"""
    body_angular_velocities: np.ndarray
    """[rad/s], (body_count, 3)"""
    body_contact_force: np.ndarray = field(default=None)  # type: ignore[assignment]
    """Total contact force the nodes exert on each body during the last step [N], (body_count, 3)."""
    node_contact_force: np.ndarray = field(default=None)  # type: ignore[assignment]
    """Total contact force on each node from bodies and other nodes during the last step [N], (node_count, 3)."""
    body_friction_force: np.ndarray = field(default=None)  # type: ignore[assignment]
    """The friction part of body_contact_force [N], (body_count, 3); the rest is normal force."""

    def __post_init__(self):
        # a force nobody measured is NaN, never a zero that reads as a measurement (docs/solvers.md)
        if self.body_contact_force is None:
            self.body_contact_force = np.full_like(self.body_positions, np.nan, dtype=float)
        if self.node_contact_force is None:
            self.node_contact_force = np.full_like(self.positions, np.nan, dtype=float)
        if self.body_friction_force is None:
            self.body_friction_force = np.full_like(self.body_positions, np.nan, dtype=float)

    @classmethod
    def initial(cls, model) -> "State":
        n, b = model.node_count, model.body_count
        return cls(
            time=0.0,
            step=0,
            positions=model.node_position.copy(),
            velocities=np.zeros((n, 3)),
            rotations=rot.identity(n),
            angular_velocities=np.zeros((n, 3)),
            body_positions=model.body_position.copy(),
            body_rotations=model.body_rotation.copy(),
            body_velocities=np.where(model.body_motion[:, None] == 0, model.body_velocity, 0.0),
            body_angular_velocities=np.zeros((b, 3)),
            # before the first step no contact has been resolved: nothing measured yet
        )

    @classmethod
    def load(cls, path) -> "State":
        """Read a file written by `save` (a path or an open binary file)."""
        with np.load(path) as data:
            names = [f.name for f in cls.__dataclass_fields__.values() if f.name not in ("time", "step")]
            arrays = {k: data[k] for k in names if k in data}
            return cls(time=float(data["time"]), step=int(data["step"]), **arrays)

    def copy(self) -> "State":
        return replace(self, **{k: np.array(v, copy=True) for k, v in self.__dict__.items() if isinstance(v,
            np.ndarray)})

    def is_finite(self) -> bool:
        return all(np.all(np.isfinite(v)) for v in self.__dict__.values() if isinstance(v, np.ndarray))

    def save(self, path, *, frozen: np.ndarray | None = None, **extra):
        """Write an .npz with `positions` (N, 3) [m], `velocities` (N, 3) [m/s], `frozen` (N,) and the rest.

        `path` is a file name or an open binary file; returns it.
        """
        if isinstance(path, str):
            path = Path(path)
        arrays = {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)}
        arrays["time"] = np.array(self.time)
        arrays["step"] = np.array(self.step)
        if frozen is not None:
            arrays["frozen"] = frozen
        arrays.update(extra)
        np.savez_compressed(path, **arrays)
        return path
