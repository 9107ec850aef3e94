"""The scene format: presets load with the original's values; bad input names the field and the fix."""

import math

import numpy as np
import pytest

import springmesh as sm
from springmesh.links import LinkLaw

from ..conftest import build, sheet


def test_presets_listed_and_valid():
    names = sm.list_presets()
    assert {"paper-cube-sj", "paper-cube-cj", "unity-scene1-sj", "unity-scene3-cj"} <= set(names)
    for name, description in names.items():
        model = sm.build(sm.load_scene(name))
        assert isinstance(description, str) and len(description.split()) >= 3, f"{name}: no description"
        assert model.node_count > 0 and model.link_count > 0, name
        assert not model.node_lock.all(), f"{name}: nothing can move"


def test_paper_preset_matches_the_protocol():
    m = sm.build(sm.load_scene("paper-cube-sj"))
    assert m.node_count == 441 and m.link_count == 1640
    assert m.topology.spacing == 1.0 and m.node_radius.max() == 1.0  # r = spacing (1_1)
    axial = m.link_kind == 0
    assert set(m.link_stiffness[axial]) == {10.0}
    assert math.isclose(m.link_stiffness[~axial].max(), 10 * math.sqrt(2))
    assert math.isclose(m.link_damping[~axial].max(), math.sqrt(2))  # c = k/10, diagonals x sqrt(2)
    assert set(m.link_law) == {LinkLaw.ANCHOR} and set(m.link_tolerance) == {0.025}
    # perimeter: position frozen, rotation free; interior: rotation frozen
    per = m.topology.perimeter
    assert m.node_lock[per, :3].all() and not m.node_lock[per, 3:].any()
    assert m.node_lock[~per, 3:].all() and not m.node_lock[~per, :3].any()
    assert not m.node_gravity.any() and set(m.node_mass) == {0.01}
    # the cube: 10 kg, 1 m, vertical motion only, released just above the node spheres
    assert m.body_mass[0] == 10.0 and list(m.body_lock[0]) == [True, False, True, True, True, True]
    assert 0 < m.body_position[0, 1] - 0.5 - 1.0 < 0.01


def test_unity_scene1_values():
    m = sm.build(sm.load_scene("unity-scene1-sj"))
    assert m.topology.cells == (20, 20) and m.topology.spacing == 0.5
    assert m.link_count == 1640 and int(m.node_frozen.sum()) == 80
    assert set(m.link_stiffness[m.link_kind == 0]) == {100.0} and set(m.link_damping[m.link_kind == 0]) == {10.0}
    assert m.body_half_extents[0, 0] == 1.0 and m.body_mass[0] == 5.0 and m.body_restitution[0] == 1.0


def test_unity_scene3_values():
    m = sm.build(sm.load_scene("unity-scene3-cj"))
    assert m.node_count == 2601 and m.link_count == 10100 and int(m.node_frozen.sum()) == 200
    axial = m.link_kind == 0
    # angular drive k r^2 = 10 * 0.4^2 = 1.6, diagonals 2.26; limit spring 10k; limit 0.4 m
    assert math.isclose(m.link_angular_stiffness[axial].max(), 1.6)
    assert math.isclose(m.link_angular_stiffness[~axial].max(), 1.6 * math.sqrt(2))
    assert set(m.link_limit_stiffness[axial]) == {100.0} and set(m.link_limit) == {0.4}
    assert m.node_lock[m.topology.perimeter].all()  # FreezeAll


def _error(data) -> str:
    with pytest.raises(sm.SceneError) as info:
        sm.scene_from_dict(data)
    return str(info.value)


@pytest.mark.parametrize(
    "change, field, hint",
    [
        ({"mesh__nodes__mass": -0.01}, "mesh.nodes.mass", "greater than 0"),
        ({"mesh__cells": [0, 5]}, "mesh.cells.0", "greater than or equal to 1"),
        ({"mesh__nodes__colour": "red"}, "mesh.nodes.colour", "unknown key"),
        ({"links__law": "rubber"}, "links.law", "use one of distance, anchor, configurable"),
        ({"simulation__dt": 0.5}, "simulation", "use dt <= 0.01"),
        ({"simulation__dt": float("nan")}, "simulation.dt", "finite"),
        ({"links__law": "configurable"}, "(top level)", 'mesh.nodes.kind = "rigid"'),
        ({"links__min_distance": 1.0, "links__max_distance": 0.5}, "links", "exceeds max_distance"),
    ],
)
def test_bad_values_name_the_field(change, field, hint):
    msg = _error(sheet(**change))
    assert f"`{field}`" in msg and hint in msg, msg


def test_bad_bodies():
    msg = _error(sheet(bodies=[{"name": "cube", "shape": "box", "mass": 1.0}]))
    assert "needs `size" in msg
    msg = _error(sheet(bodies=[{"name": "c", "shape": "sphere", "radius": 1.0}]))
    assert "needs `mass`" in msg
    msg = _error(sheet(metrics={"load": "nothing"}))
    assert "names no body" in msg


def test_index_out_of_range_is_a_scene_error():
    with pytest.raises(sm.SceneError, match=r"freeze.0.indices.*out of range"):
        build(sheet(freeze=[{"select": "indices", "indices": [999], "lock": "all"}]))


def test_toml_syntax_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[mesh\ncells = [2, 2]\n")
    with pytest.raises(sm.SceneError, match="not valid TOML"):
        sm.load_scene(bad)
    with pytest.raises(sm.SceneError, match="no such scene file"):
        sm.load_scene(tmp_path / "missing.toml")
    with pytest.raises(sm.SceneError, match="no preset named"):
        sm.load_scene("no-such-preset")


def test_hash_is_stable_and_resolves_defaults():
    a = sm.scene_from_dict(sheet())
    b = sm.scene_from_dict(sheet(links__damping=1.0))  # the same value written out
    c = sm.scene_from_dict(sheet(links__damping=2.0))
    assert a.hash() == b.hash() != c.hash()
    assert a.with_updates({"links.damping": 2.0}).hash() == c.hash()


def test_a_settle_test_left_at_its_default_leaves_the_hash_of_scenes_written_before_it():
    """simulation.settle.test came later than most results databases: at its default ("residual") a scene keeps
    the hash it had without the key (the golden preset's stored hash is one such), so stored cases still resume;
    "drift" is another scene."""
    a = sm.scene_from_dict(sheet())
    b = sm.scene_from_dict(sheet(simulation={"dt": 0.01, "duration": 20.0, "gravity": [0.0, -9.81, 0.0],
                                             "settle": {"test": "residual"}}))
    assert a.hash() == b.hash() != a.with_updates({"simulation.settle.test": "drift"}).hash()


def test_scene_reference_is_current_and_complete():
    """docs/scene-format.md is generated from the field docstrings: every key documented, file current."""
    from pathlib import Path

    from springmesh.scene import reference_markdown

    text = reference_markdown()
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    undocumented = [r.split("|")[1].strip() for r in rows if r.rstrip().endswith("|  |")]
    assert not undocumented, f"fields without a docstring: {undocumented}"
    doc = Path(__file__).parents[2] / "docs" / "scene-format.md"
    assert doc.read_text() == text + "\n", "regenerate with: python docs/make_scene_reference.py"


def test_multilayer_pad_like_the_original_v2_and_v3():
    """V2: vertical k = k_v + (interface) * increment, colliders and freeze options per layer;
    V3: x-brace links get the vertical k and c times length / layer gap (sqrt(2) at gap = spacing)."""
    base = sheet(
        mesh={"topology": "grid", "cells": [4, 4], "spacing": 1.0, "layers": 3, "layer_links": "x-brace",
              "nodes": {"kind": "point", "mass": 0.1, "radius": 1.0, "colliders": "top-layer"}},
        links={"law": "anchor", "stiffness": 1000.0, "damping": 100.0, "vertical_stiffness": 50.0,
               "vertical_damping": 2.0, "vertical_stiffness_increment": 5.0},
        freeze=[{"select": "bottom-layer", "lock": "all"}],
    )
    m = build(base)
    kind, layer_a = m.link_kind, m.topology.layer[m.link_ends[:, 0]]
    vertical = kind == 2
    assert set(m.link_stiffness[vertical & (layer_a == 0)]) == {50.0}
    assert set(m.link_stiffness[vertical & (layer_a == 1)]) == {55.0}
    brace = kind == 3
    assert np.allclose(m.link_stiffness[brace & (layer_a == 0)], 50.0 * np.sqrt(2))
    assert np.allclose(m.link_damping[brace & (layer_a == 0)], 2.0 * np.sqrt(2))
    assert np.all(m.node_radius[m.topology.layer == 0] == 1.0) and np.all(m.node_radius[m.topology.layer > 0] == 0.0)
    assert m.node_frozen.sum() == 25 and m.node_frozen[m.topology.layer == 2].all()


def test_beehive_sized_by_extent_in_a_scene():
    m = build(sheet(mesh={"topology": "beehive", "size": [20.0, 20.0], "spacing": 1.0,
                          "nodes": {"kind": "point", "mass": 0.01}}))
    span = m.node_position.max(axis=0) - m.node_position.min(axis=0)
    assert span[0] == pytest.approx(20.0, abs=1.0) and span[2] == pytest.approx(20.0, abs=1.0)
