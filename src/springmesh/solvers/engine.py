"""What the engine backends (PhysX, MuJoCo) share: no static residual, and the settle speed."""

from __future__ import annotations

from ..state import State
from .base import Solver


class EngineSolver(Solver):
    """Base of a solver that runs a Model on an external engine and owns the engine's state.

    Engines do not expose a converged static residual (PhysX's PGS is not converged at the original's
    iteration counts), so `static_residual` returns None and the Simulator settles them on drift.
    """

    has_residual = False

    def static_residual(self, s: State) -> None:
        return None


__all__ = ["EngineSolver"]
