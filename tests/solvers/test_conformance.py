"""The solver contract (docs/solvers.md), checked on every installed solver and every link law it accepts.

Each case runs on native, fast, physx and mujoco alike. A solver that cannot express a case is listed in
CANNOT and must refuse it with a clear error; nothing is skipped silently. CI installs every engine
(.ci/run checks it), so there a missing solver fails instead of skipping.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import tomli_w

import springmesh as sm
from springmesh import links, metrics
from springmesh.errors import SceneError
from springmesh.experiments import paper
from springmesh.simulation import SOLVERS, installed_solvers
from springmesh.solvers.base import MEASURED_FIELDS, Solver

from ..conftest import build, sheet

LAWS = links.law_names()

CANNOT = {("mujoco", "configurable"): "angular"}
"""(solver, law) -> the word its refusal must contain: MuJoCo has no spring on two bodies' relative orientation."""


def _solvers():
    here = installed_solvers()
    missing = [s for s in SOLVERS if s not in here]
    if missing and os.environ.get("CI"):
        raise RuntimeError(f"CI must install every solver; missing: {missing}")
    return [pytest.param(s, marks=pytest.mark.skip(reason=f"{s} not installed")) if s in missing else s
            for s in SOLVERS]


def loaded_sheet(law: str):
    """The paper's 5x5 sheet under its 10 kg, 1 m cube (turning perimeter nodes, sphere colliders), with `law`
    links: SJ's preset for distance and anchor, CJ's for configurable (angular drives on turning nodes)."""
    scene = paper.paper_scene("CJ" if law == "configurable" else "SJ", 5, 10.0, 1.0, dt=None)
    return scene.with_updates({"links.law": law}) if law == "distance" else scene


def _make(solver: str, model) -> Solver:
    return sm.simulator(model, solver).solver


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("solver", _solvers())
def test_every_field_is_measured_or_nan(solver, law):
    """After a few steps every State field a solver claims is finite and of the model's shape, every other one is
    NaN; no solver returns a zero it did not compute."""
    model = sm.build(loaded_sheet(law))
    if (solver, law) in CANNOT:
        with pytest.raises(SceneError, match=CANNOT[solver, law]):
            sm.simulator(model, solver)
        return
    sim = sm.simulator(model, solver)
    st = sim.step(30)
    n, b = model.node_count, model.body_count
    shapes = {"rotations": (n, 4), "body_rotations": (b, 4)}
    for name in MEASURED_FIELDS:
        value = getattr(st, name)
        expected = shapes.get(name, (b if name.startswith("body_") else n, 3))
        assert value.shape == expected, f"{solver}/{law}: State.{name} has shape {value.shape}, not {expected}"
        if name not in sim.solver.measures:
            assert np.all(np.isnan(value)), f"{solver}/{law}: State.{name} is not measured but holds numbers"
        elif name == "body_friction_force":
            where = sim.solver.friction_measured()
            assert np.all(np.isfinite(value[where])) and np.all(np.isnan(value[~where])), f"{solver}/{law}: {name}"
        else:
            assert np.all(np.isfinite(value)), f"{solver}/{law}: State.{name} is claimed but not finite"
    assert (~model.node_lock[:, 3:].all(axis=1)).any(), "the case must have turning nodes"
    # the nodes' contact forces and the cube's are one interaction seen from both sides
    node_sum = st.node_contact_force.sum(axis=0)
    assert node_sum == pytest.approx(-st.body_contact_force.sum(axis=0), abs=1e-3 * 98.1 + 1e-6), solver


def sliding_box(solver: str):
    """A 1 kg box (mu_d 0.5 on nodes' 0.4: 0.45 combined) launched at 1 m/s over a fully frozen sheet of touching
    node spheres. Only friction acts along x, so it decelerates at mu g = 4.414 m/s^2 (Coulomb)."""
    d = sheet(name="slide", simulation={"dt": 0.01, "duration": 0.3, "stop_when_settled": False},
              mesh={"topology": "grid", "cells": [10, 10], "spacing": 0.5,
                    "nodes": {"kind": "point", "mass": 0.01, "radius": 0.3, "gravity": False}},
              freeze=[{"select": "all", "lock": "all"}],
              # PhysX's frozen nodes as kinematic actors: as dynamic ones locked in place, the contact solver at
              # 6/1 iterations lets the box sink between them (docs/solvers.md)
              physx={"frozen_nodes": "kinematic"},
              bodies=[{"name": "box", "shape": "box", "size": [1.0, 0.5, 1.0], "mass": 1.0, "position": [1.5, 0.0, 2.5],
                       "place_on_mesh": True, "gap": 0.0, "velocity": [1.0, 0.0, 0.0],
                       "lock_rotation": [True, True, True], "friction_static": 0.5, "friction_dynamic": 0.5}])
    return build(d)


MOMENTUM_TOLERANCE = 0.02
"""How closely the reported friction impulse matches m dv: every solver matches to 0.01% here (PhysX's friction is
derived from momentum; MuJoCo's and fast's forces are averaged over the substeps that applied them, fast's as its
implicit solve applied them). 2% leaves room for float32 and the window's ends."""


COULOMB_TOLERANCE = 0.01
"""How closely sliding friction over normal force matches mu_d, on every solver (fast: 0.17% here; 4% under Coulomb
while its implicit sliding drag acted along the slip too, contacts.sliding_drag)."""


@pytest.mark.parametrize("solver", _solvers())
def test_friction_is_measured_where_the_scene_has_friction(solver):
    """The friction each solver reports on the box is the box's momentum change: over its landing and 0.13 s of
    sliding, the sum of friction x dt equals m dv_x (only friction acts along x; MOMENTUM_TOLERANCE), and its ratio to
    the normal force once it slides (after 3 steps) is the scene's combined mu_d, 0.45 (COULOMB_TOLERANCE; Coulomb's
    law while sliding; MuJoCo's soft contact bounces the box, so its normal force comes and goes, but the ratio holds).
    In the landing steps fast's applied friction exceeds the cone: it caps the force at the substep's prediction
    (docs/solvers.md)."""
    model = sliding_box(solver)
    sim = sm.simulator(model, solver)
    v0 = sim.state().body_velocities[0, 0]
    impulse = sliding = normal = 0.0
    for k in range(13):
        st = sim.step()
        impulse += st.body_friction_force[0, 0] * model.dt
        if k >= 3:
            sliding += st.body_friction_force[0, 0] * model.dt
            normal += metrics.normal_force(st, 0)[1] * model.dt
    dv = st.body_velocities[0, 0] - v0
    assert impulse < -0.1, f"{solver}: no friction on a sliding box"
    assert impulse == pytest.approx(model.body_mass[0] * dv, rel=MOMENTUM_TOLERANCE), solver
    assert -sliding / normal == pytest.approx(0.45, rel=COULOMB_TOLERANCE), solver


@pytest.mark.parametrize("solver", _solvers())
def test_spins_survive_set_state(solver):
    """A state's angular velocities go into the solver and come back: a free node spun at 2 rad/s about y with
    no torque on it (distance links pull at the centres, gravity off) still spins at 2 rad/s one step later (1%:
    float32 and the nodes' angular drag of 0.05/s)."""
    model = build(sheet(links={"law": "distance", "stiffness": 10.0, "damping": 0.0},
                        mesh={"topology": "grid", "cells": [2, 2], "spacing": 1.0,
                              "nodes": {"kind": "rigid", "mass": 0.01, "radius": 0.0, "gravity": False}}))
    sim = sm.simulator(model, solver)
    centre = 4
    assert not model.node_lock[centre].any()
    st = sim.state()
    st.angular_velocities[centre] = [0.0, 2.0, 0.0]
    sim.set_state(st)
    out = sim.step()
    assert out.angular_velocities[centre] == pytest.approx([0.0, 2.0, 0.0], abs=0.02), solver


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "springmesh", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=600)


@pytest.mark.parametrize("solver", _solvers())
def test_json_contact_log_and_recording_are_well_formed(solver, tmp_path):
    """`run --json` prints exactly one JSON document on stdout on every solver (no engine banners), the contact log
    parses with a row per body and step, and the recording loads."""
    from springmesh.viewer.recording import Recording

    scene = loaded_sheet("anchor").with_updates({"simulation.duration": 0.1})
    path = tmp_path / "scene.toml"
    path.write_bytes(tomli_w.dumps(scene.model_dump(mode="json", exclude_none=True)).encode())
    out = tmp_path / "out"
    r = _cli("run", str(path), "--solver", solver, "--json", "--contact-log", "--record", "--out", str(out),
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["solver"] == solver and summary["steps"] == 10
    assert "CUDA driver" not in r.stderr
    with open(out / "contacts.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 10 * len(scene.bodies)
    for row in rows:
        for key in ("t_s", "normal_y_N", "normal_N", "friction_N"):
            value = float(row[key])  # NaN is written as "nan" where friction is not measured
            assert key == "friction_N" or math.isfinite(value), (solver, key, row[key])
    rec = Recording.load(out / "recording.npz")
    assert len(rec.times) >= 2


@pytest.mark.parametrize("solver,law", sorted(CANNOT))
def test_cli_refuses_what_a_solver_cannot_express(solver, law, tmp_path):
    """A case in CANNOT is refused by `run` with exit 2 and the reason, not a traceback."""
    if solver not in installed_solvers():
        if os.environ.get("CI"):
            raise RuntimeError(f"CI must install every solver; missing: {solver}")
        pytest.skip(f"{solver} not installed")
    path = tmp_path / "scene.toml"
    path.write_bytes(tomli_w.dumps(loaded_sheet(law).model_dump(mode="json", exclude_none=True)).encode())
    r = _cli("run", str(path), "--solver", solver, "--duration", "0.01", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert CANNOT[solver, law] in r.stderr and "Traceback" not in r.stderr
