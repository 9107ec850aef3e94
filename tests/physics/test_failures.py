"""A run that goes wrong mid-way keeps what it computed and says where and what to change."""

import numpy as np

import springmesh as sm
from springmesh.errors import SimulationError

from ..conftest import build, sheet


def test_nan_mid_run_keeps_the_last_good_state(monkeypatch):
    model = build(sheet(mesh__nodes__gravity=True))
    sim = sm.simulator(model)
    real = sim.solver.forces

    def poisoned(X, Q, V, W, **kw):
        asm, bf, nf = real(X, Q, V, W, **kw)
        if sim._state.step >= 7:
            asm.force[10, 1] = np.nan
        return asm, bf, nf

    monkeypatch.setattr(sim.solver, "forces", poisoned)
    result = sim.run(1.0)
    assert result.error is not None and "step 8" in result.error and "simulation.dt" in result.error
    assert result.state.step == 7 and result.state.is_finite()
    assert not result.settled


def test_error_carries_step_and_time():
    err = SimulationError("x", step=3, time=0.03)
    assert err.step == 3 and err.time == 0.03
