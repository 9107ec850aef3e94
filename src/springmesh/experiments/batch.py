"""Many scenes of one shape in one fast-solver launch, each judged at rest on its own (used by sweeps).

    from springmesh.solvers.fast import FastSolver
    results = BatchRun(FastSolver([model_a, model_b, ...])).run()

The settle test is springmesh.settle's, as in the Simulator (speed and static residual under the thresholds
or the float32 floors, held for `hold` s after the last scripted event), checked every few steps rather than
every step: a scene's rest state is the state at the first check that completes its quiet window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..settle import SettleClock, is_quiet
from ..state import State

CHECKS_PER_HOLD = 10
"""Rest checks per settle `hold` window (hold 0.5 s at dt 0.01 s: every 5 steps)."""


@dataclass
class SceneResult:
    state: State
    settled: bool
    settle_time: float | None
    steps: int
    residual_force: float
    max_speed: float
    error: str | None = None


class BatchRun:
    """Steps a batch FastSolver until every scene has settled (or reached its duration, or failed)."""

    def __init__(self, solver):
        self.solver = solver
        m = solver.model
        self.hold = m.settle.hold
        self.every = max(1, int(round(self.hold / m.dt / CHECKS_PER_HOLD)))

    def run(self) -> list[SceneResult]:
        fs = self.solver
        models = fs.models
        B = fs.batch
        start = fs.time
        ends = np.array([start + mm.duration for mm in models])
        stop_when_settled = [mm.settle.stop_when_settled for mm in models]
        clocks = [SettleClock(mm) for mm in models]
        results: list[SceneResult | None] = [None] * B
        last_good = fs.states()
        steps0 = fs.steps
        while any(r is None for r in results):
            fs.advance(self.every)
            t = fs.time
            states = fs.states()
            residuals = fs.scene_residuals()
            for r, (mm, st) in enumerate(zip(models, states)):
                if results[r] is not None:
                    continue
                if not st.is_finite():
                    results[r] = SceneResult(
                        last_good[r], False, None, last_good[r].step - steps0, float("nan"), float("nan"),
                        error=f"the fast solver's state became non-finite between t = {last_good[r].time:.4g} s and "
                              f"{t:.4g} s with {fs.substeps} substeps; set fast.substeps higher "
                              f"(try {2 * fs.substeps})")
                    continue
                last_good[r] = st
                free = ~mm.node_lock[:, :3].all(axis=1)
                speed = float(np.linalg.norm(st.velocities[free], axis=1).max(initial=0.0))
                dyn = (mm.body_motion == 0) & ~mm.body_lock[:, :3].all(axis=1)
                speed = max(speed, float(np.linalg.norm(st.body_velocities[dyn], axis=1).max(initial=0.0)))
                force = float(residuals[r].max())
                quiet = is_quiet(mm, speed, force, speed_floor=fs.speed_floor, force_floor=fs.force_floor)
                settled = clocks[r].update(t, quiet)
                if (settled and stop_when_settled[r]) or t >= ends[r] - 1e-9:
                    results[r] = SceneResult(st, settled, clocks[r].quiet_since if settled else None, st.step - steps0,
                                             force, speed)
        return results  # type: ignore[return-value]


__all__ = ["BatchRun", "SceneResult"]
