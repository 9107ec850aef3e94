"""The original's Scenes 4-7 as presets, checked value by value against unity-original.md sections 1.5, 1.6 and 2.2.

The counts (nodes, joints, frozen nodes) are the ones that section states for the Unity scenes, an independent
source; the short runs check that each preset runs on the native and the fast solver: its test sphere falls
freely (v = -g t, exact for backward Euler under a constant force) until it reaches the pad.
"""

import importlib.util
import math

import numpy as np
import pytest

import springmesh as sm
from springmesh.topology import LinkKind

SCENES = {
    # preset: (nodes, links, frozen nodes), unity-original.md 1.5 and 1.6
    "unity-scene4-pad-v1": (1323, 4920 + 882, 3 * 80),
    "unity-scene5-pad-v2": (1323, 4920 + 882, 3 * 80 + 441 - 80),
    "unity-scene6-pad-v3": (1323, 9162, 441),
    "unity-scene7-beehive-cj": (1300, 3749, 100),
}


@pytest.mark.parametrize("name", SCENES)
def test_original_scene_counts(name):
    m = sm.build(sm.load_scene(name))
    assert (m.node_count, m.link_count, int(m.node_frozen.sum())) == SCENES[name]


def test_pad_links_and_colliders_as_the_original_sets_them():
    v1, v2, v3 = (sm.build(sm.load_scene(f"unity-scene{k}-pad-v{k - 3}")) for k in (4, 5, 6))
    layer = v1.topology.layer
    assert np.all(v1.node_radius[layer == 0] == 1.0) and np.all(v1.node_radius[layer > 0] == 0.0)  # V1: top only
    assert np.all(v2.node_radius == 1.0) and np.all(v3.node_radius == 1.0)
    for m, k_v in ((v1, (1.0, 1.0)), (v2, (50.0, 55.0))):  # V2: + 5 N/m per interface below the first
        vertical = m.link_kind == LinkKind.VERTICAL
        a_layer = m.topology.layer[m.link_ends[:, 0]]
        assert tuple(m.link_stiffness[vertical & (a_layer == i)].max() for i in (0, 1)) == k_v
    brace = v3.link_kind == LinkKind.BRACE
    assert np.allclose(v3.link_stiffness[brace], 5.0 * math.sqrt(2))
    assert np.allclose(v3.link_damping[brace], 20.0 * math.sqrt(2))
    assert v3.node_frozen[v3.topology.layer == 2].all() and not v3.node_frozen[v3.topology.layer < 2].any()


def test_beehive_scene_cj_drives_and_limit():
    """Section 2.2's Scene 7 values: linear drive 1000 / 100, limit 2 m with 10000 / 1000, angular drive 250 / 25."""
    m = sm.build(sm.load_scene("unity-scene7-beehive-cj"))
    assert set(m.link_stiffness) == {1000.0} and set(m.link_damping) == {100.0}
    assert set(m.link_limit) == {2.0} and set(m.link_limit_stiffness) == {10000.0}
    assert set(m.link_angular_stiffness) == {250.0} and set(m.link_angular_damping) == {25.0}
    assert m.contact.self_collision and m.contact.friction_combine == "maximum"


SOLVERS = ["native", pytest.param("fast", marks=pytest.mark.skipif(importlib.util.find_spec("warp") is None,
                                                                      reason="needs the fast extra"))]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", SCENES)
def test_original_scene_runs_and_its_sphere_falls_freely(name, solver):
    """0.2 s: before the sphere reaches the pad, v = -g t and no node has moved (the meshes have no gravity)."""
    m = sm.build(sm.load_scene(name))
    sim = sm.simulator(m, solver)
    sim.step(20)
    s = sim.state()
    g = float(np.linalg.norm(m.gravity))
    np.testing.assert_allclose(s.body_velocities[0], [0.0, -g * s.time, 0.0], atol=1e-4 * g * s.time)
    assert np.abs(s.positions - m.node_position).max() < 1e-6
