"""Sweep files: how axes expand into cases, and the errors a malformed sweep gets."""

import pytest
import tomli_w

from springmesh.errors import SceneError
from springmesh.experiments.sweep import RangeSpec, load_sweep

from ..conftest import SWEEP


def test_axes_form_a_product_and_keys_in_one_axis_are_zipped(sweep_file, tmp_path):
    data = dict(SWEEP, axes=SWEEP["axes"] + [{"mesh.cells": [[4, 4], [6, 6]], "mesh.spacing": [1.5, 1.0]}])
    sweep_file.write_bytes(tomli_w.dumps(data).encode())
    cases = load_sweep(sweep_file).cases()
    assert len(cases) == 2 * 3 * 2
    combos = {(c.scene.links.stiffness, c.scene.forces[0].force[1], c.scene.mesh.cells[0], c.scene.mesh.spacing)
              for c in cases}
    assert len(combos) == 12
    assert all((cells, spacing) in {(4, 1.5), (6, 1.0)} for *_, cells, spacing in combos)
    assert all(c.scene.links.damping == 2.0 for c in cases)  # overrides reach every case
    assert len({c.key for c in cases}) == 12  # distinct scenes, distinct keys


def test_case_keys_are_stable_and_depend_on_the_resolved_scene(sweep_file):
    a = load_sweep(sweep_file).cases()
    b = load_sweep(sweep_file).cases()
    assert [c.key for c in a] == [c.key for c in b]
    changed = a[0].scene.with_updates({"simulation.dt": 0.01})
    assert type(a[0])(scene=changed).key != a[0].key


def test_ranges():
    assert RangeSpec(start=1, stop=2, num=3).values() == [1.0, 1.5, 2.0]
    assert RangeSpec(start=0, stop=1, step=0.25).values() == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert RangeSpec(start=0, stop=0.9, step=0.25).values() == [0.0, 0.25, 0.5, 0.75]


@pytest.mark.parametrize(
    "change, message",
    [
        ({"axes": [{"links.stiffness": [1.0, 2.0], "links.damping": [1.0]}]}, "zipped keys need equal lengths"),
        ({"axez": []}, "unknown key"),
        ({"axes": [{"links.stiffnes": [1.0]}]}, "links.stiffnes"),
        ({"axes": [{"links.stiffness": [-1.0]}]}, "links.stiffness"),
        ({"axes": [{"bodies.cube.mass": [1.0]}]}, "no list entry 'cube'"),
        ({"axes": [{"links.stiffness": {"start": 1, "stop": 2}}]}, "exactly one of `num`"),
    ],
)
def test_malformed_sweeps_name_the_field(sweep_file, change, message):
    sweep_file.write_bytes(tomli_w.dumps({**SWEEP, **change}).encode())
    with pytest.raises(SceneError, match=message):
        load_sweep(sweep_file).cases()
