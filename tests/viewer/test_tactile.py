"""Tactile images (springmesh.viewer.tactile): the top layer's per-node contact forces as a pressure image.

A 0.2 kg sphere resting on a frozen-perimeter sheet: at rest the image's total normal force equals the sphere's
weight and the mesh's normal force on the sphere (its reaction), on each solver that reports node contact forces.
The tolerance is the settle test's: the residual force at rest is under 1e-4 of the load, on float32 (fast) too.
"""

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest
import tomli_w

import springmesh as sm
from springmesh.viewer.tactile import TactileLog, top_layer_grid

from ..conftest import sheet

SOLVERS = ["native", pytest.param("fast", marks=pytest.mark.skipif(importlib.util.find_spec("warp") is None,
                                                                      reason="needs the fast extra"))]


def _resting_sphere() -> dict:
    return sheet(name="tactile-sheet", mesh__nodes__radius=0.5,
                 bodies=[{"name": "ball", "shape": "sphere", "radius": 1.0, "mass": 0.2, "position": [3.0, 0.0, 3.0],
                          "place_on_mesh": True, "gap": 0.0, "lock_position": [True, False, True]}])


@pytest.mark.parametrize("solver", SOLVERS)
def test_the_tactile_image_carries_the_load(solver):
    model = sm.build(sm.scene_from_dict(_resting_sphere()))
    log = TactileLog(model)
    result = sm.simulator(model, solver).run(on_record=log)
    assert result.settled, result.error
    log(result.state)
    weight = 0.2 * 9.81
    assert log.total_normal() == pytest.approx(weight, rel=1e-3)
    assert log.total_normal() == pytest.approx(sm.metrics.normal_force(result.state, 0)[1], rel=1e-3)
    assert np.nanmax(log.normal[-1]) > 0 and np.all(np.isfinite(log.normal[-1]))


def test_top_layer_grid_maps_every_top_node_once():
    pad = sm.build(sm.scene_from_dict(sheet(mesh__layers=3, mesh__layer_gap=1.0)))
    grid = top_layer_grid(pad)
    assert grid.shape == (7, 7)
    assert sorted(grid.ravel()) == sorted(np.flatnonzero(pad.topology.layer == 0))


def test_run_tactile_writes_the_images(tmp_path):
    path = tmp_path / "s.toml"
    path.write_bytes(tomli_w.dumps(_resting_sphere()).encode())
    done = subprocess.run([sys.executable, "-m", "springmesh", "run", str(path), "--tactile", "--json", "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    data = np.load(summary["tactile"])
    assert data["normal"].shape[1:] == (7, 7) and data["shear"].shape[-1] == 2
    assert data["time"].size == data["normal"].shape[0] >= 2
    assert np.nansum(data["normal"][-1]) == pytest.approx(0.2 * 9.81, rel=1e-3)
    assert (tmp_path / "out" / "tactile.png").stat().st_size > 0
