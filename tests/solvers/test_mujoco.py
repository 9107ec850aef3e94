"""The MuJoCo backend: MJCF compilation, agreement with native, instability detection, export.

Skipped only when the mujoco extra is absent; .ci/run installs it, so CI runs these.
"""

import subprocess
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import springmesh as sm  # noqa: E402
from springmesh.errors import SceneError  # noqa: E402
from springmesh.experiments import paper  # noqa: E402
from springmesh.solvers.mujoco import to_mjcf  # noqa: E402
from springmesh.validation import agreement  # noqa: E402

from ..conftest import build, square_of_nodes  # noqa: E402


@pytest.mark.parametrize("case", [c.name for c in agreement.CASES if c.name != "configurable-turning"])
def test_mujoco_agrees_with_native(case):
    """Point loads, no contact, fixed perimeter, anchors turning with their nodes in the turning case: the tendons'
    rest state is native's (both converged). The turning CJ case is one MuJoCo cannot express (angular drives)."""
    ref, ok = agreement._d_mean(agreement.agreement_scene(case), "native")
    d, ok_mj = agreement._d_mean(agreement.agreement_scene(case), "mujoco")
    assert ok and ok_mj
    assert d == pytest.approx(ref, rel=agreement.TOLERANCE)


def test_paper_case_on_mujoco_matches_native():
    """The paper's SJ 5x5 sheet under the 10 kg cube: dead-zone tendons, turning perimeter nodes, contact.
    Both solvers converge, so they agree within 2% (MuJoCo's soft contact sinks the cube 17 mm deeper
    into the node spheres than native's penalty, which D_mean does not see)."""
    scene = paper.paper_scene("SJ", 5, 10.0, 1.0, dt=None)
    native = sm.build(paper.paper_scene("SJ", 5, 10.0, 1.0))
    r_native = sm.simulator(native).run()
    model = sm.build(scene)
    r = sm.simulator(model, "mujoco").run()
    assert r.settled and r_native.settled, r.error
    assert sm.metrics.d_mean(model, r.state) == pytest.approx(sm.metrics.d_mean(native, r_native.state), rel=0.02)
    assert sm.metrics.contact_force(model, r.state)[1] == pytest.approx(98.1, rel=0.01)


def test_instability_is_reported_with_the_fix():
    """MuJoCo silently resets a diverging state; the backend turns that into an error naming the setting.

    k = 1000 N/m on 0.01 kg nodes (the original's stiffest setting) at one MuJoCo step of 0.01 s on implicitfast,
    which integrates tendons explicitly: omega dt = 3.2, beyond what explicit springs survive (the default discrete
    integrator is implicit in them and stays stable there)."""
    scene = paper.paper_scene("SJ", 5, 10.0, 1.0, dt=None).with_updates(
        {"mujoco": {"substeps": 1, "integrator": "implicitfast"}, "links.stiffness": 1000.0})
    result = sm.simulator(sm.build(scene), "mujoco").run()
    assert not result.ok and "substeps" in result.error and "step" in result.error
    assert sm.simulator(sm.build(scene.with_updates({"mujoco.integrator": "discrete"})), "mujoco").run().settled


def test_angular_drives_on_turning_nodes_are_refused():
    scene = sm.load_scene("paper-cube-cj")
    with pytest.raises(SceneError, match="angular"):
        to_mjcf(sm.build(scene))


def test_export_mjcf_writes_a_model_mujoco_loads(tmp_path):
    out = tmp_path / "sheet.xml"
    p = subprocess.run([sys.executable, "-m", "springmesh", "export-mjcf", "paper-cube-sj", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.ntendon == 1640 and m.nbody == 1 + 441 + 1  # world, nodes, cube


def test_agreement_command_writes_the_table(tmp_path):
    """At its default settings (PhysX judged at CONVERGED_PGS) every engine agrees where it models the case; MuJoCo's
    row for the turning CJ case says it cannot express it."""
    p = subprocess.run([sys.executable, "-m", "springmesh", "agreement", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    text = (tmp_path / "agreement.md").read_text()
    for case in agreement.CASES:
        assert f"| {case.name} | mujoco |" in text
        assert f"| {case.name} | physx | PGS {agreement.CONVERGED_PGS}/1 |" in text
    assert "| configurable-turning | mujoco |" in text and "cannot express" in text
    judged = 2 * len(agreement.CASES) - 1  # every case on PhysX, all but the turning CJ on MuJoCo
    assert f"{judged} of {judged} judged rows agree" in text


@pytest.mark.parametrize("self_collision", [True, False])
def test_self_collision_stops_a_node_on_another(self_collision):
    """The native solver's self-collision test on MuJoCo: node 3 of a 1x1 square (negligible springs) falls
    0.5 m onto frozen node 0. With contact.self_collision the node spheres collide and it rests on node 0
    at 2r, within 2% of r (MuJoCo's soft contact sinks it a few millimetres, where native's penalty sinks
    it 0.1%); without, the nodes pass through each other and it falls on."""
    model = build(square_of_nodes(contact={"self_collision": self_collision}))
    assert ('conaffinity="2"' in to_mjcf(model)) == self_collision
    sim = sm.simulator(model, "mujoco")
    s = sim.state()
    s.positions[3] = [0.0, 1.5, 0.0]
    sim.set_state(s)
    sim.run(2.0, until_settled=False)
    y = sim.state().positions[3, 1]
    if self_collision:
        assert y == pytest.approx(1.0, abs=0.02 * 0.5)
    else:
        assert y < -5.0


def test_set_state_moves_mujoco_data():
    """A state handed to the Simulator (the viewer's push and kick do this) reaches MuJoCo's own data: a free
    node moved 0.3 m and thrown at 2 m/s is 0.3 m + 2 m/s x t further on after t (gravity off, springs
    negligible; 1e-9 m is round-off), and the next step's velocity readout is the throw's."""
    model = build(square_of_nodes(gravity=(0.0, 0.0, 0.0), duration=1.0))
    sim = sm.simulator(model, "mujoco")
    s = sim.state()
    start = s.positions[3].copy()
    s.positions[3] = start + [0.0, 0.3, 0.0]
    s.velocities[3] = [0.0, 2.0, 0.0]
    sim.set_state(s)
    sim.step(10)
    end = sim.state()
    np.testing.assert_allclose(end.positions[3], start + [0.0, 0.3 + 2.0 * 0.1, 0.0], atol=1e-9)
    np.testing.assert_allclose(end.velocities[3], [0.0, 2.0, 0.0], atol=1e-6)
