"""Solver options are values on the Model: each solver reads its own, and `simulator(..., options=)` replaces them.

The scene's [solver], [physx], [mujoco] and [fast] tables reach the solvers only through `model.options`;
these tests change a setting there and check that the solver runs with it, and that no solver reads the
scene (the Model has no scene to read).
"""

import dataclasses
import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

import springmesh as sm

from ..conftest import build, sheet

SOLVERS = Path(sm.__file__).parent / "solvers"


def test_the_model_carries_options_and_provenance_not_the_scene():
    scene = sm.scene_from_dict(sheet(solver={"newton_iterations": 7}, fast={"scheme": "jacobi", "substeps": 3}))
    model = sm.build(scene)
    assert not hasattr(model, "scene")
    assert model.options.native.newton_iterations == 7
    assert (model.options.fast.scheme, model.options.fast.substeps) == ("jacobi", 3)
    assert model.provenance.name == scene.name and model.provenance.scene_hash == scene.hash()
    assert sm.scene_from_dict(__import__("tomllib").loads(model.provenance.scene_toml)).hash() == scene.hash()


def test_no_solver_reads_a_scene_through_the_model():
    """import-linter keeps scene.py out of the solvers' imports; this keeps `model.scene` out of their code."""
    for path in SOLVERS.rglob("*.py"):
        hits = re.findall(r"\b(?:m|m0|mm|model|self\.model)\.scene\b", path.read_text())
        assert not hits, f"{path.name} reads {hits[0]}"


def test_native_runs_with_the_options_it_is_given():
    """Rest-length springs under a point force: the model's options (25 iterations) solve the first step in
    three Newton iterations; options allowing one take one (the step splits into substeps until one is enough)."""
    model = build(sheet(links={"law": "distance"}, forces=[{"select": "indices", "indices": [24],
                                                          "force": [0.0, -5.0, 0.0]}]))
    default = sm.simulator(model, "native")
    assert default.solver.options is model.options.native
    default.step()
    assert default.solver.newton_iterations > 1
    one = dataclasses.replace(model.options.native, newton_iterations=1)
    sim = sm.simulator(model, "native", options=one)
    assert sim.solver.options is one
    sim.step()
    assert sim.solver.newton_iterations == 1


@pytest.mark.skipif(importlib.util.find_spec("warp") is None, reason="the fast solver needs the fast extra")
def test_fast_runs_with_the_options_it_is_given():
    model = build(sheet())
    assert model.options.fast.scheme == "cg"
    jacobi = dataclasses.replace(model.options.fast, scheme="jacobi", substeps=5)
    sim = sm.simulator(model, "fast", options=jacobi)
    assert (sim.solver.scheme, sim.solver.substeps) == ("jacobi", 5)
    sim.step(2)
    assert np.all(np.isfinite(sim.state().positions))
