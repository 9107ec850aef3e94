"""The settle test (springmesh.settle): a run rests only after its last scripted event."""

import pytest

import springmesh as sm
from springmesh.settle import last_scripted_event

from ..conftest import build, sheet


def pressed_sheet(**over):
    """A still sheet (no gravity on its nodes) and a kinematic box that waits 0.6 s above it, then presses it 0.2 m
    by t = 1 s: quiet from the start, yet the scene is not over until the path ends."""
    return build(sheet(
        simulation={"dt": 0.01, "duration": 3.0, "settle": {"hold": 0.3}},
        bodies=[{"name": "press", "shape": "box", "size": [2.0, 0.5, 2.0], "motion": "kinematic",
                 "path": [{"t": 0.0, "position": [3.0, 1.0, 3.0]}, {"t": 0.6, "position": [3.0, 1.0, 3.0]},
                          {"t": 1.0, "position": [3.0, 0.55, 3.0]}]}], **over))


def test_the_last_scripted_event_is_the_end_of_the_latest_path():
    assert last_scripted_event(pressed_sheet()) == pytest.approx(1.0)


@pytest.mark.parametrize("solver", ["native", "fast"])
def test_a_run_does_not_settle_while_a_body_is_on_its_path(solver):
    """Before the fix this stopped as settled at t = 0.3 s, with the box still waiting above the sheet."""
    model = pressed_sheet()
    result = sm.simulator(model, solver).run()
    assert result.settled, result.error
    assert result.settle_time >= 1.0 - 1e-9
    assert result.state.time >= 1.0 + 0.3 - 1e-6
    # the box did reach the sheet: its nodes carry it
    assert result.state.body_contact_force[0, 1] > 0


def test_a_batch_does_not_settle_while_a_body_is_on_its_path():
    from springmesh.experiments.batch import BatchRun
    from springmesh.solvers.fast import FastSolver

    models = [pressed_sheet(), pressed_sheet()]
    for res in BatchRun(FastSolver(models)).run():
        assert res.settled and res.settle_time >= 1.0 - 1e-9
