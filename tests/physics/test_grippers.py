"""Two-jaw grippers: the scripted jaw poses against their closed form, the scene checks, and a grasp
that holds a cloth strip through a half-circle flip on the native solver."""

from __future__ import annotations

import numpy as np
import pytest

import springmesh as sm
from springmesh import metrics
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
    """A gripper tilted 35 degrees about z approaches, closes and makes a half turn about its own
    approach axis through a pivot 5.73 m away: the jaws' waypoints against R_z(35) and the circle."""
    from springmesh.scene import GripperSpec

    tilt = np.radians(35.0)
    along = np.array([np.cos(tilt), np.sin(tilt), 0.0])   # local x, the approach
    pinch_axis = np.array([-np.sin(tilt), np.cos(tilt), 0.0])  # local y
    grasp = np.array([-0.14, 9.885, 7.1])
    pivot = grasp + [0.0, 0.0, 5.73]
    g = GripperSpec(name="g", position=tuple(grasp - 6.0 * along), rotation=(0.0, 0.0, 35.0), start=8.0, sequence=[
        {"action": "move", "to": tuple(grasp), "duration": 4.0},
        {"action": "close", "duration": 1.0},
        {"action": "turn", "angle": 180.0, "axis": tuple(along), "pivot": tuple(pivot), "duration": 18.0},
        {"action": "open", "duration": 1.0},
    ])
    frames = keyframes(g)
    jaw1, jaw2 = jaw_bodies(g)
    times = [w.t for w in jaw1.path]
    assert times == sorted(times) and times[0] == 0.0 and times[-1] == 32.0
    offset_open = 0.5 * g.open_width + 0.5 * g.jaw_size[1]
    offset_closed = 0.5 * g.closed_width + 0.5 * g.jaw_size[1]
    # held at the start pose until `start`, jaw 1 on the +y side of the tilted frame
    np.testing.assert_allclose(jaw1.path[0].position, grasp - 6.0 * along + offset_open * pinch_axis, atol=1e-9)
    np.testing.assert_allclose(jaw2.path[1].position, grasp - 6.0 * along - offset_open * pinch_axis, atol=1e-9)
    np.testing.assert_allclose(jaw1.path[0].rotation, (0.0, 0.0, 35.0), atol=1e-9)
    # closed at the grasp
    k = times.index(13.0)
    np.testing.assert_allclose(jaw1.path[k].position, grasp + offset_closed * pinch_axis, atol=1e-9)
    # the turn: the pinch point on the circle about the pivot, in the plane normal to the approach axis
    turn = [f for f in frames if 13.0 <= f.t <= 31.0]
    assert len(turn) == 37  # 180 degrees in 5-degree pieces, both ends included
    for f in turn:
        a = np.radians(10.0 * (f.t - 13.0))
        r0 = grasp - pivot
        # Rodrigues' formula about `along` (r0 is normal to it)
        expect = pivot + np.cos(a) * r0 + np.sin(a) * np.cross(along, r0)
        np.testing.assert_allclose(f.pinch, expect, atol=1e-9)
        assert f.width == pytest.approx(g.closed_width)
    # after half a turn the jaws have swapped sides, and the jaw's Euler angles reproduce its pose
    k = times.index(31.0)
    end = pivot - (grasp - pivot)
    np.testing.assert_allclose(jaw1.path[k].position, end - offset_closed * pinch_axis, atol=1e-9)
    from springmesh import rotations as rot

    q = rot.from_euler_xyz(np.array(jaw1.path[k].rotation))
    np.testing.assert_allclose(rot.rotate(q, np.array([[0.0, 1.0, 0.0]]))[0], -pinch_axis, atol=1e-9)
    np.testing.assert_allclose(rot.rotate(q, np.array([[1.0, 0.0, 0.0]]))[0], along, atol=1e-9)
    assert jaw1.path[-1].position == pytest.approx(tuple(end - offset_open * pinch_axis))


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


@pytest.fixture(scope="module")
def scene2_on_fast():
    """The original's Scene 2 (the preset) on the fast solver, 33 s: the run, the jaws' least normal force
    during the flip (t = 15..33 s), their largest during the approach and close (t = 12..15 s), and the nodes
    within 2.5 m of the pinch point at the end."""
    pytest.importorskip("warp")
    model = sm.build(sm.load_scene("unity-scene2-gripper"))
    sim = sm.simulator(model, "fast")
    jaws = [model.body_name.index("gripper-jaw1"), model.body_name.index("gripper-jaw2")]
    least, touch = [np.inf], [0.0]

    def watch(s):
        normal = [np.linalg.norm(metrics.normal_force(s, j)) for j in jaws]
        if 15.0 <= s.time <= 33.0:
            least[0] = min(least[0], *normal)
        if 12.0 <= s.time < 15.0:
            touch[0] = max(touch[0], *normal)

    result = sim.run(33.0, on_step=watch)
    pinch = 0.5 * (result.state.body_positions[jaws[0]] + result.state.body_positions[jaws[1]])
    near = int((np.linalg.norm(result.state.positions - pinch, axis=1) < 2.5).sum())
    return model, result, pinch, least[0], touch[0], near


def test_scene2_gripper_reaches_the_cloth_and_turns_on_its_path_on_the_fast_solver(scene2_on_fast):
    """What holds whatever the drape: the 33 s run completes (the cloth folding over the sphere and squeezed
    between turning jaws stays finite), the jaws press on the cloth by the end of the close (each squeezed
    node 0.1 m deep carries contact.stiffness x 0.1 m = 200 N: at least half a node's worth), and the pinch
    point ends at the far end of the half-circle, 11.46 m along z, as the path says."""
    model, result, pinch, _, touch, _ = scene2_on_fast
    assert result.ok, result.error
    assert np.all(np.isfinite(result.state.positions))
    assert np.abs(result.state.positions).max() < 100.0  # no node thrown out of the scene
    assert touch > 100.0
    np.testing.assert_allclose(pinch, [-0.14, 9.885, 7.1 + 2 * 5.73], atol=1e-6)


def test_scene2_grasp_holds_through_the_flip_on_the_fast_solver(scene2_on_fast):
    """Both jaws squeeze several nodes all through the 180-degree turn (each 200 N) and the grasped edge
    comes along to the far end of the arc. Where the falling cloth's edge lands is chaotic (a micrometre's
    shift of the sphere moves it); the preset's jaws open 3 m wide so that they close on it wherever it lands:
    benchmarks/scene2_grasp.py runs ten such drapes, and all held (docs/grippers.md)."""
    _, _, _, least, _, near = scene2_on_fast
    assert least > 3 * 200.0
    assert near >= 6
