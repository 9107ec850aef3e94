"""Errors a user can act on: each names the field or the step, and the fix."""


class SpringmeshError(Exception):
    """Base class; the CLI prints these without a traceback."""


class SceneError(SpringmeshError, ValueError):
    """A scene file or spec is malformed; the message names the field, the value and what is allowed."""


class SimulationError(SpringmeshError, RuntimeError):
    """A run went wrong (NaN, divergence); carries the step and time it happened at."""

    def __init__(self, message: str, *, step: int | None = None, time: float | None = None):
        super().__init__(message)
        self.step = step
        self.time = time
