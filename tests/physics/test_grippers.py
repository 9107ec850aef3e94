"""Two-jaw grippers: the scripted jaw poses against their closed form, the scene checks, and a grasp
that holds a cloth strip through a half-circle flip on the native solver."""

from __future__ import annotations

import numpy as np
import pytest

import springmesh as sm
from springmesh.errors import SceneError
from springmesh.grippers import jaw_bodies, keyframes

STRIP = """
name = "strip-flip"
[simulation]
dt = 0.01
duration = 2.5
stop_when_settled = false
[mesh]
cells = [4, 2]
spacing = 0.5
origin = [0.0, 5.0, 0.0]
[mesh.nodes]
kind = "rigid"
mass = 0.01
radius = 0.25
gravity = true
drag = 0.1
friction_static = 1.0
friction_dynamic = 1.0
[links]
law = "anchor"
stiffness = 1000.0
damping = 100.0
diagonal_factor = 1.4142135623730951
[[grippers]]
name = "g"
position = [-1.68, 5.0, 0.5]   # the jaws' front ends at x = 0.5: the first two columns lie between them
width = 0.3
sequence = [
  { action = "wait", duration = 0.5 },
  { action = "turn", angle = 180.0, axis = [1.0, 0.0, 0.0], pivot = [-1.68, 5.0, 2.5], duration = 1.5 },
  { action = "wait", duration = 0.5 },
]
[contact]
stiffness = 2000.0
[solver]
newton_tolerance = 0.001
"""


def _strip(tmp_path, text=STRIP):
    path = tmp_path / "strip.toml"
    path.write_text(text)
    return sm.load_scene(path)


def test_jaw_paths_follow_the_sequence_in_closed_form():
    g = sm.load_scene("unity-scene2-gripper").grippers[0]
    frames = keyframes(g)
    jaw1, jaw2 = jaw_bodies(g)
    half_gap = {f.t: 0.5 * f.width + 0.5 * g.jaw_size[1] for f in frames}
    times = [w.t for w in jaw1.path]
    assert times == sorted(times) and times[0] == 0.0
    # before the start and through the approach, the gripper frame is the world frame: jaw 1 above, jaw 2 below
    first = jaw1.path[0]
    assert first.position == pytest.approx((-8.0, 11.1 + half_gap[0.0], 7.2))
    assert jaw2.path[0].position == pytest.approx((-8.0, 11.1 - half_gap[0.0], 7.2))
    # closed: the faces are closed_width apart
    closed = [f for f in frames if f.t == pytest.approx(14.0)][0]
    assert closed.width == pytest.approx(g.closed_width)
    # the turn: the pinch point on the circle about the pivot (radius 5.73 m, in the y-z plane),
    # the jaws on the rotated pinch axis, jaw 1 ending below after 180 degrees
    pivot = np.array([-0.68, 11.1, 12.93])
    radius = 12.93 - 7.2
    turn = [f for f in frames if 15.0 <= f.t <= 33.0]
    assert len(turn) == 37  # 180 degrees in 5-degree pieces, both ends included
    for f in turn:
        angle = np.radians(10.0 * (f.t - 15.0))
        expect = pivot + radius * np.array([0.0, np.sin(angle), -np.cos(angle)])
        np.testing.assert_allclose(f.pinch, expect, atol=1e-9)
    k = times.index(33.0)
    np.testing.assert_allclose(jaw1.path[k].position, pivot + [0.0, -half_gap[33.0], radius], atol=1e-9)
    np.testing.assert_allclose(jaw1.path[k].rotation[0], 180.0, atol=1e-6)


def test_jaws_are_bodies_of_the_model_and_names_must_be_unique(tmp_path):
    sc = _strip(tmp_path)
    model = sm.build(sc)
    assert model.body_name == ("g-jaw1", "g-jaw2")
    p, _ = model.body_path[0].pose(2.0)  # after the turn: jaw 1 on the -y side of the pinch point
    np.testing.assert_allclose(p, [-1.68, 5.0 - 0.15 - 0.345, 4.5], atol=1e-9)
    with pytest.raises(SceneError, match="unique"):
        sc.with_updates({"bodies": [{"name": "g-jaw1", "shape": "sphere", "radius": 1.0, "motion": "static"}]})
    with pytest.raises(SceneError, match="`to"):
        sc.with_updates({"grippers.0.sequence": [{"action": "move", "duration": 1.0}]})


def test_the_grasp_holds_a_strip_through_a_flip_on_the_native_solver(tmp_path):
    """The jaws squeeze each gripped node sphere 0.1 m deep on both sides, so each jaw pushes with
    n_gripped x k x 0.1 m (the C1 skin, 1e-3 of the radius, changes that by 0.1%; the strip's weight,
    0.15 N against 200 N a node, by less). Through the flip the gripped nodes must stay in the jaws
    (their distance to the pinch point is fixed by the jaw length) and ride the arc to its far end."""
    sc = _strip(tmp_path)
    model = sm.build(sc)
    sim = sm.simulator(model)
    gripped = np.flatnonzero(model.node_position[:, 0] < 0.6)
    assert gripped.size == 6
    k = model.contact_stiffness
    start = np.linalg.norm(model.node_position[gripped] - [-1.68, 5.0, 0.5], axis=1)
    samples = []
    result = sim.run(on_step=lambda s: samples.append(
        (s.time, s.positions[gripped].copy(), s.body_contact_force[0].copy(), s.body_friction_force[0].copy())))
    assert result.ok, result.error
    for t, x, force, friction in samples:
        pinch, _ = model.body_path[0].pose(t)
        pinch = 0.5 * (pinch + model.body_path[1].pose(t)[0])
        np.testing.assert_allclose(np.linalg.norm(x - pinch, axis=1), start, atol=0.05, err_msg=f"t = {t:.2f} s")
        normal = np.linalg.norm(force - friction)
        assert normal == pytest.approx(gripped.size * k * 0.1, rel=0.02), f"t = {t:.2f} s"
    # the far end of the arc: the pinch point moved 4 m along z, and the strip came with it
    assert samples[-1][1][:, 2].mean() == pytest.approx(4.5, abs=0.3)
    assert result.state.positions[:, 2].mean() > 3.5
