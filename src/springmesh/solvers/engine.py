"""What the engine backends (PhysX, MuJoCo) share: no static residual, and the settle speed."""

from __future__ import annotations

import numpy as np

from ..model import Model, Motion
from ..state import State


class EngineSolver:
    """Base of a solver that runs a Model on an external engine and owns the engine's state.

    Engines do not expose a converged static residual (PhysX's PGS is not converged at the original's
    iteration counts), so `static_residual` returns None and the Simulator settles them on drift.
    """

    has_residual = False
    model: Model

    def static_residual(self, s: State):
        return None

    def max_speed(self, s: State) -> float:
        """Largest speed of a node that can move, or of a dynamic body [m/s]."""
        m = self.model
        free_nodes = ~m.node_lock[:, :3].all(axis=1)
        v = np.linalg.norm(s.velocities, axis=1)[free_nodes]
        bv = np.linalg.norm(s.body_velocities, axis=1)[m.body_motion == Motion.DYNAMIC]
        return float(np.concatenate([v, bv]).max(initial=0.0))


__all__ = ["EngineSolver"]
