"""What the engine backends (PhysX, MuJoCo) share: no static residual, and the settle speed."""

from __future__ import annotations

import numpy as np

from .. import links
from ..errors import SceneError
from ..model import Model
from ..state import State
from .base import Solver


def refuse_unexpressed_laws(model: Model, engine: str) -> None:
    """SceneError naming the first link law of `model` that `engine` cannot express (springmesh.links.Law.engines)."""
    for code in np.unique(model.link_law):
        law = links.law(int(code))
        if engine in law.engines:
            raise SceneError(f"links.law = {law.name!r} on the {engine} solver: {law.engines[engine]}")


class EngineSolver(Solver):
    """Base of a solver that runs a Model on an external engine and owns the engine's state.

    Engines do not expose a converged static residual (PhysX's PGS is not converged at the original's
    iteration counts), so `static_residual` returns None and the Simulator settles them on drift.
    """

    has_residual = False

    def static_residual(self, s: State) -> None:
        return None


__all__ = ["EngineSolver", "refuse_unexpressed_laws"]
