"""Kinematic bodies follow their scripted path and push the material; node-node self-collision."""

import numpy as np
import pytest

import springmesh as sm
from springmesh.model import combine

from ..conftest import build, sheet, square_of_nodes


def test_kinematic_body_follows_waypoints_and_presses_the_sheet():
    """A kinematic sphere driven down 0.5 m into a 6x6 sheet in 1 s, then held: it moves exactly on
    its path (linear interpolation), and the node under it ends tangent to it (pressed, not pierced).
    contact.stiffness = 1e5 N/m: the push takes some 50 N, so a penetration under 1% of r = 5 mm."""
    data = sheet(
        simulation={"dt": 0.01, "duration": 3.0, "gravity": [0.0, -9.81, 0.0]},
        bodies=[{"name": "finger", "shape": "sphere", "radius": 0.5, "motion": "kinematic",
                 "path": [{"t": 0.0, "position": [3.0, 1.0, 3.0]}, {"t": 1.0, "position": [3.0, 0.5, 3.0]},
                          {"t": 1.5, "position": [3.0, 0.0, 3.0]}]}],
        metrics={"load": "finger"},
        contact={"stiffness": 1e5},
    )
    model = build(data)
    sim = sm.simulator(model)
    sim.step(50)
    assert sim._state.body_positions[0] == pytest.approx([3.0, 0.75, 3.0])
    assert sim._state.body_velocities[0] == pytest.approx([0.0, -0.5, 0.0])
    sim.run(2.5, until_settled=False)
    s = sim._state
    assert s.body_positions[0] == pytest.approx([3.0, 0.0, 3.0])
    centre = 3 * 7 + 3
    gap = np.linalg.norm(s.positions[centre] - s.body_positions[0]) - (0.5 + 0.5)
    assert -0.01 * 0.5 < gap < 0.01 * 0.5
    # the mesh pushes back on the finger: an upward reaction
    assert sm.metrics.contact_force(model, s)[1] > 0


@pytest.mark.parametrize("self_collision", [True, False])
def test_self_collision_stops_a_node_on_another(self_collision):
    """Node 3 of a 1x1 square (negligible springs), placed above frozen node 0, falls under gravity:
    with self-collision it rests on node 0 at 2r; without, it falls past it."""
    model = build(square_of_nodes(contact={"self_collision": self_collision}))
    sim = sm.simulator(model)
    s = sim.state()
    s.positions[3] = [0.0, 1.5, 0.0]
    sim.set_state(s)
    sim.run(2.0, until_settled=False)
    y = sim._state.positions[3, 1]
    if self_collision:
        assert y == pytest.approx(1.0, abs=0.01 * 0.5)
    else:
        assert y < -5.0


def test_combine_rules():
    a, b = np.array([0.3]), np.array([0.6])
    assert combine(a, b, "average") == pytest.approx(0.45)
    assert combine(a, b, "minimum") == 0.3 and combine(a, b, "maximum") == 0.6
    assert combine(a, b, "multiply") == pytest.approx(0.18)
