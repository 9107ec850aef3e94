"""When a run has come to rest: the one settle test, used by the Simulator, batches and the experiments.

A state is quiet when the largest speed and the static residual force are under the scene's thresholds (or
under the solver's round-off floors, where those are larger). A run is settled once it has been quiet for
`simulation.settle.hold` seconds, and never before the scene's last scripted event: a kinematic body still
on its path (a gripper's sequence is one) is not a rest state, however still the mesh is meanwhile.
A solver without a static residual, or a scene whose `simulation.settle.test` is "drift", is judged quiet by
DriftWatch instead: the answer (D_mean, the load's height) has stopped moving.
"""

from __future__ import annotations

import math

import numpy as np

from .model import Model, Motion


def last_scripted_event(model: Model) -> float:
    """Time of the scene's last scripted event [s]: the end of the latest kinematic path; infinite where a
    kinematic body moves at a constant velocity for ever; 0 when nothing is scripted."""
    end = 0.0
    for i, path in enumerate(model.body_path):
        if model.body_motion[i] != Motion.KINEMATIC:
            continue
        if path is not None:
            end = max(end, float(path.times[-1]))
        elif np.any(model.body_velocity[i] != 0):
            return math.inf
    return end


def is_quiet(model: Model, speed: float, force: float | None, *, speed_floor: float = 0.0,
             force_floor: float = 0.0) -> bool:
    """(largest speed [m/s], static residual force [N] or None where the solver has none) -> quiet now?"""
    if not speed <= max(model.settle_speed, speed_floor):
        return False
    return force is None or force <= max(model.settle_force, force_floor)


class SettleClock:
    """Counts how long a run has been quiet; settled once `hold` seconds have passed after the last event."""

    def __init__(self, model: Model):
        self.hold = model.settle.hold
        self.after = last_scripted_event(model)
        self.quiet_since: float | None = None

    def update(self, t: float, quiet: bool) -> bool:
        """(time [s], quiet at t?) -> settled at t?"""
        if not quiet or t < self.after - 1e-9:
            self.quiet_since = None
            return False
        if self.quiet_since is None:
            self.quiet_since = t
        return t - self.quiet_since >= self.hold - 1e-9

    def reset(self) -> None:
        self.quiet_since = None


class DriftWatch:
    """Quiet test for a solver without a static residual (an engine's unconverged solve jitters its lightest
    nodes forever): quiet once the window-averaged D_mean and load height move less than settle_speed x hold
    from one window of `hold` seconds to the next."""

    def __init__(self, hold: float, speed: float):
        self.hold = max(hold, 1e-9)
        self.limit = speed * self.hold
        self.start = None
        self.sums = np.zeros(2)
        self.count = 0
        self.previous = None
        self.quiet = False

    def update(self, t: float, d_mean: float, load_y: float) -> bool:
        if self.start is None:
            self.start = t
        self.sums += (d_mean, load_y)
        self.count += 1
        if t - self.start >= self.hold - 1e-9:
            mean = self.sums / self.count
            if self.previous is not None:
                self.quiet = bool(np.all(np.abs(mean - self.previous) <= self.limit))
            self.previous, self.start, self.sums, self.count = mean, None, np.zeros(2), 0
        return self.quiet


__all__ = ["DriftWatch", "SettleClock", "is_quiet", "last_scripted_event"]
