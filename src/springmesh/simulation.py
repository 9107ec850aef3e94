"""Simulator: one model, one solver, a loop that knows when the material has come to rest."""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import SceneError, SimulationError
from .model import Model
from .settle import DriftWatch, SettleClock, is_quiet
from .solvers.base import Solver
from .state import State

SOLVER_HELP = {
    "native": "the float64 implicit reference",
    "fast": "the same model on Warp kernels, float32, CPU or CUDA",
    "physx": "PhysX rigid bodies and joints through SAPIEN, the original's engine",
    "mujoco": "bodies and tendons in MuJoCo",
}
SOLVERS = tuple(SOLVER_HELP)
"""Every solver by name; physx and mujoco come with an extra, fast's Warp with the base install (SOLVER_MODULES)."""
SOLVERS_TEXT = "; ".join(f"{name} ({text})" for name, text in SOLVER_HELP.items())
AUTO = "auto"
"""Not a solver but a choice of one (`springmesh run`'s default): fast where Warp is installed and the scene runs
on it, native otherwise. On the paper's sheets fast gives native's rest state sooner, first compilation included
(docs/performance.md, "Time to an answer")."""
AUTO_TEXT = f"{AUTO} (fast where Warp is installed and the scene runs on it, else native)"


SOLVER_PACKAGES = {"fast": ("warp", "warp-lang"), "physx": ("sapien", "sapien"), "mujoco": ("mujoco", "mujoco")}
"""Each optional solver's package (its extra installs it): (import name, distribution name)."""
SOLVER_MODULES = {solver: module for solver, (module, _) in SOLVER_PACKAGES.items()}
"""The module each optional solver imports."""


def installed_solvers() -> list[str]:
    """The solvers whose extra is importable here, native first."""
    import importlib.util

    return [s for s in SOLVERS if s not in SOLVER_MODULES or importlib.util.find_spec(SOLVER_MODULES[s]) is not None]


def _make_solver(model: Model, name: str, options=None) -> Solver:
    """The solver `name` on `model`, with `options` (that solver's options object) in place of the model's."""
    if name == AUTO:
        if options is not None:
            raise ValueError("options belong to one solver: name it instead of 'auto'")
        if "fast" in installed_solvers():
            try:
                return _make_solver(model, "fast")
            except SceneError:  # what fast cannot express (a law without a Warp function), native runs
                pass
        return _make_solver(model, "native")
    if name == "native":
        from .solvers.native import NativeSolver

        return NativeSolver(model, options)
    if name == "fast":
        from .solvers.fast import FastSolver

        return FastSolver(model, options=options)
    if name == "physx":
        from .solvers.physx import PhysxSolver

        return PhysxSolver(model, options)
    if name == "mujoco":
        from .solvers.mujoco import MujocoSolver

        return MujocoSolver(model, options)
    raise ValueError(f"unknown solver '{name}'; available: {', '.join(SOLVERS)}")


@dataclass
class RunResult:
    """What a run produced; `state` is the last good state even when the run failed."""

    state: State
    settled: bool
    """True only if speeds and residual forces stayed under the thresholds for `hold` seconds."""
    settle_time: float | None
    """Start of the final quiet window [s], None if never settled."""
    steps: int
    wall_time: float
    """[s]"""
    error: str | None = None
    residual_force: float = float("nan")
    """Largest unbalanced static force at the end [N]."""
    max_speed: float = float("nan")
    """Largest node or body speed at the end [m/s]."""
    history: dict = field(default_factory=dict)
    interrupted: bool = False
    """True when Ctrl-C (KeyboardInterrupt) ended the run early; `error` then says when."""

    @property
    def ok(self) -> bool:
        return self.error is None


class Simulator:
    """sim = Simulator(model); sim.run() -> RunResult; or sim.step() and sim.state() by hand."""

    def __init__(self, model: Model, solver: str = "native", options=None):
        """`options`: the solver's options object (springmesh.options), replacing `model.options.<solver>`."""
        self.model = model
        self.solver = _make_solver(model, solver, options)
        self.solver_name = self.solver.name
        """the solver that runs (what `auto` chose)"""
        self._state = State.initial(model)
        self._clock = SettleClock(model)

    def state(self) -> State:
        """A copy of the current state."""
        return self._state.copy()

    def set_state(self, state: State) -> None:
        """Continue from `state` (for example a perturbed copy of `state()`)."""
        self._state = state.copy()
        self._clock.reset()

    def step(self, count: int = 1) -> State:
        for _ in range(count):
            self._state = self.solver.step(self._state)
        return self._state

    def equilibrium(self, *, tolerance: float | None = None, hold: dict[int, tuple[float, float, float]] | None = None
                    ) -> tuple[bool, float]:
        """Solve for the static equilibrium near the current state, with the bodies held where they are and
        frictionless contacts (native solver only) -> (converged, largest unbalanced force [N]); the state becomes
        that equilibrium, at rest. `hold` {body index: position [m]} moves those bodies there first (an indenter
        pressed to a depth)."""
        if hold:
            state = self._state.copy()
            for body, position in hold.items():
                state.body_positions[body] = position
            self._state = state
        self._state, converged, residual = self.solver.equilibrium(self._state, tolerance=tolerance)
        self._clock.reset()
        return converged, residual

    def at_rest(self) -> tuple[bool, float, float]:
        """(is this instant quiet?, max speed [m/s], residual force [N]).

        A solver without a static residual (an engine whose solve is not converged, such as PhysX PGS)
        is judged on speeds alone; its residual force is NaN.
        """
        m, solver = self.model, self.solver
        speed = solver.max_speed(self._state)
        # a float32 solver (fast) cannot hold a node stiller, or balance it closer, than its position round-off
        if not is_quiet(m, speed, None, speed_floor=solver.speed_floor):
            return False, speed, float("nan")
        residual = solver.static_residual(self._state)
        if residual is None:
            return True, speed, float("nan")
        force = max(residual)
        return is_quiet(m, speed, force, speed_floor=solver.speed_floor, force_floor=solver.force_floor), speed, force

    def run(
        self,
        duration: float | None = None,
        *,
        until_settled: bool | None = None,
        progress: Callable[[float, float], None] | None = None,
        record_every: int = 10,
        on_record: Callable[[State], None] | None = None,
        on_step: Callable[[State], None] | None = None,
    ) -> RunResult:
        """(duration [s]) -> RunResult; stops early when settled unless until_settled=False.

        Errors mid-run (NaN, a diverging solve) are caught: the result carries the message and
        the last good state, so nothing computed is lost. `on_record(state)` is called every
        `record_every` steps (a recording, a live view), `on_step(state)` after every step (force logs).
        """
        from . import metrics

        m = self.model
        duration = m.duration if duration is None else duration
        stop = m.settle.stop_when_settled if until_settled is None else until_settled
        hold = m.settle.hold
        clock = self._clock
        t_end = self._state.time + duration
        t0 = _time.perf_counter()
        steps0 = self._state.step
        settled = False
        error = None
        interrupted = False
        speed = force = float("nan")
        hist = {"time_s": [], "d_mean_m": [], "load_y_m": [], "contact_force_N": []}
        drift = DriftWatch(hold, m.settle_speed) if m.settle.test == "drift" or not self.solver.has_residual else None
        try:
            while self._state.time < t_end - 1e-9:
                self.step()
                if on_step is not None:
                    on_step(self._state)
                t = self._state.time
                if drift is None:
                    quiet, speed, force = self.at_rest()
                else:
                    speed = self.solver.max_speed(self._state)
                    load_y = float(self._state.body_positions[m.load_index, 1]) if m.load_index >= 0 else 0.0
                    quiet = drift.update(t, metrics.d_mean(m, self._state), load_y)
                settled = clock.update(t, quiet)
                if (self._state.step - steps0) % record_every == 0:
                    if on_record is not None:
                        on_record(self._state)
                    hist["time_s"].append(t)
                    hist["d_mean_m"].append(metrics.d_mean(m, self._state))
                    if m.load_index >= 0:
                        hist["load_y_m"].append(float(self._state.body_positions[m.load_index, 1]))
                        hist["contact_force_N"].append(float(self._state.body_contact_force[m.load_index, 1]))
                if progress is not None:
                    progress(t, t_end)
                if settled and stop:
                    break
        except SimulationError as err:
            error = str(err)
        except KeyboardInterrupt:
            error = f"interrupted at t = {self._state.time:.4g} s"
            interrupted = True
        if error is None and not np.isfinite(force):
            residual = self.solver.static_residual(self._state)
            force = max(residual) if residual is not None else float("nan")
        return RunResult(
            state=self.state(),
            settled=settled and error is None,
            settle_time=clock.quiet_since if settled else None,
            steps=self._state.step - steps0,
            wall_time=_time.perf_counter() - t0,
            error=error,
            residual_force=force,
            max_speed=speed,
            history={k: v for k, v in hist.items() if v},
            interrupted=interrupted,
        )


def simulator(model: Model, solver: str = "native", options=None) -> Simulator:
    """(model, solver name or "auto", that solver's options or None for the model's) -> Simulator.

        sim = simulator(model, "fast", options=dataclasses.replace(model.options.fast, scheme="jacobi"))
    """
    return Simulator(model, solver=solver, options=options)
