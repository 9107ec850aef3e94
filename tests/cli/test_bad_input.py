"""Bad input gets a clear error naming the field and the fix (exit 2, no traceback), and outputs say what they
cannot measure instead of printing a number that reads as one."""

import math
import subprocess
import sys

import pytest
import tomli_w

import springmesh as sm
from springmesh.errors import SceneError

from ..conftest import build, sheet

CLI = [sys.executable, "-m", "springmesh"]


def run_cli(data: dict, tmp_path, *args):
    path = tmp_path / "scene.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    return subprocess.run([*CLI, "run", str(path), "--out", str(tmp_path / "out"), *args], capture_output=True,
                          text=True, timeout=600)


def test_a_mesh_too_large_for_memory_is_refused_before_allocating(tmp_path):
    """3.6e9 nodes: the estimate (about a kB a node to build) names mesh.cells and the memory available."""
    r = run_cli(sheet(mesh__cells=[60000, 60000]), tmp_path)
    assert r.returncode == 2
    assert "mesh.cells" in r.stderr and "GiB" in r.stderr and "available" in r.stderr
    assert "Traceback" not in r.stderr and "MemoryError" not in r.stderr


def test_a_mesh_that_builds_but_the_solver_cannot_hold_is_refused(monkeypatch):
    """The native solver needs about 16 kB a node: with 500 kB available, a 49-node sheet (800 kB) is refused by the
    solver, naming the field, while building it (about 50 kB) still works."""
    import springmesh.model

    model = build(sheet())
    monkeypatch.setattr(springmesh.model, "available_memory", lambda: 500e3)
    with pytest.raises(SceneError, match="`mesh.cells`: the native solver needs"):
        sm.simulator(model)
    build(sheet())


def test_every_node_locked_and_no_body_is_refused():
    with pytest.raises(SceneError, match="`freeze`.*nothing can move"):
        build(sheet(freeze=[{"select": "all", "lock": "all"}]))


@pytest.mark.parametrize("section", ["freeze", "forces"])
def test_a_selection_that_matches_no_node_is_refused(section):
    entry = {"select": "indices", "indices": []}
    entry.update({"lock": "all"} if section == "freeze" else {"force": [0.0, -1.0, 0.0]})
    extra = [{"select": "perimeter", "lock": "all"}] if section == "freeze" else []
    with pytest.raises(SceneError, match=f"`{section}.{len(extra)}.select`.*matches no node"):
        build(sheet(**{section: extra + [entry]}))


def test_a_load_that_missed_the_mesh_has_no_k_eq(tmp_path):
    """A cube dropped beside the sagging sheet carries nothing: before, K_eq = m g / |D_mean| of the sag alone."""
    data = sheet(simulation={"dt": 0.01, "duration": 0.2},
                 mesh={"topology": "grid", "cells": [6, 6], "spacing": 1.0,
                       "nodes": {"kind": "point", "mass": 0.01, "radius": 0.5, "gravity": True}},
                 bodies=[{"name": "cube", "shape": "box", "size": [1.0, 1.0, 1.0], "mass": 1.0,
                          "position": [20.0, 2.0, 20.0]}])
    model = build(data)
    result = sm.simulator(model).run()
    m = sm.metrics.summary(model, result.state)
    assert m["d_mean_m"] < 0  # the sheet did sag under its own weight
    assert math.isnan(m["k_eq_N_per_m"]) and m["load_carried_fraction"] == 0
    assert any("missed the mesh" in w for w in m["warnings"])
    r = run_cli(data, tmp_path)
    assert "warning: the load 'cube'" in r.stdout and "K_eq = n/a" in r.stdout


def test_not_settled_is_said_beside_the_metrics_without_advice_the_user_overrode(tmp_path):
    data = sheet(simulation={"dt": 0.01, "duration": 5.0})
    data["forces"] = [{"select": "indices", "indices": [24], "force": [0.0, -1.0, 0.0]}]
    r = run_cli(data, tmp_path, "--duration", "0.05")
    assert r.returncode == 0
    assert "NOT SETTLED" in r.stdout and "raise simulation.duration" not in r.stdout
    assert "-0 " not in r.stdout
    r = run_cli(data.copy() | {"simulation": {"dt": 0.01, "duration": 0.05}}, tmp_path)
    assert "NOT SETTLED" in r.stdout and "raise simulation.duration" in r.stdout


def test_a_batch_on_a_solver_that_cannot_batch_is_refused(tmp_path):
    r = subprocess.run([sys.executable, "-m", "springmesh", "experiment", "paper", "--quick", "--batch", "4",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--solver fast" in r.stderr, r.stderr
    assert not (tmp_path / "results.sqlite").exists()
