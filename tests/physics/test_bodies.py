"""Kinematic bodies follow their scripted path and push the material; node-node self-collision."""

import numpy as np
import pytest

import springmesh as sm
from springmesh.model import combine

from ..conftest import build, sheet, square_of_nodes


def _box_path(*rotations, times=None):
    times = times or [float(k) for k in range(len(rotations))]
    return sheet(bodies=[{"name": "jaw", "shape": "box", "size": [1.0, 0.2, 0.5], "motion": "kinematic",
                          "path": [{"t": t, "position": [3.0, 2.0, 3.0], "rotation": list(r)}
                                   for t, r in zip(times, rotations)]}])


def test_a_path_turns_about_one_axis_between_waypoints_even_at_gimbal_lock():
    """Near a pitch of 90 degrees (gimbal lock) two orientations 4 degrees apart about the world x axis have
    Euler angles that differ by tens of degrees; between them the body must turn at a constant rate about
    that axis (spherical interpolation), not through the pose the interpolated Euler angles give."""
    from springmesh import rotations as rot

    q0 = rot.from_euler_xyz(np.array([10.0, 88.0, 0.0]))[0]
    q1 = rot.multiply(rot.from_rotation_vector(np.array([[np.radians(4.0), 0.0, 0.0]])), q0[None])[0]
    e1 = rot.to_euler_xyz(q1[None])[0]
    assert np.max(np.abs(e1 - [10.0, 88.0, 0.0])) > 30.0  # the Euler angles swing far for a 4-degree turn
    model = build(_box_path((10.0, 88.0, 0.0), tuple(e1)))
    path = model.body_path[0]
    for s in (0.25, 0.5, 0.75):
        _, q = path.pose(s)
        want = rot.multiply(rot.from_rotation_vector(np.array([[np.radians(4.0 * s), 0.0, 0.0]])), q0[None])[0]
        assert abs(abs(float(np.dot(q, want))) - 1.0) < 1e-12, s
    _, q_end = path.pose(1.0)
    assert abs(abs(float(np.dot(q_end, q1))) - 1.0) < 1e-12


@pytest.mark.parametrize("rotations", [((0.0, 0.0, 0.0), (0.0, 0.0, 200.0)), ((0.0, 0.0, 0.0), (180.0, 0.0, 0.0))])
def test_a_turn_of_half_a_circle_or_more_between_two_waypoints_is_refused(rotations):
    """Between waypoints a body takes the shortest turn, so 200 degrees about z would silently become
    160 degrees the other way, and 180 degrees has no one shortest turn: the error says to add a waypoint."""
    with pytest.raises(sm.SceneError, match=r"bodies\.0\.path: waypoints 0 and 1 .* needs a waypoint in between"):
        build(_box_path(*rotations))
    build(_box_path(rotations[0], tuple(0.5 * np.array(rotations[1])), rotations[1], times=[0.0, 1.0, 2.0]))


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
