"""The MuJoCo backend: MJCF compilation, agreement with native, instability detection, export.

Skipped only when the mujoco extra is absent; .ci/run installs it, so CI runs these.
"""

import subprocess
import sys

import pytest

mujoco = pytest.importorskip("mujoco")

import springmesh as sm  # noqa: E402
from springmesh.errors import SceneError  # noqa: E402
from springmesh.experiments import paper  # noqa: E402
from springmesh.solvers.mujoco import to_mjcf  # noqa: E402
from springmesh.validation import agreement  # noqa: E402


@pytest.mark.parametrize("law", agreement.LAWS)
def test_mujoco_agrees_with_native(law):
    """Point loads, no contact, fixed perimeter: the tendons' rest state is native's (both converged)."""
    ref, ok = agreement._d_mean(agreement.agreement_scene(law), "native")
    d, ok_mj = agreement._d_mean(agreement.agreement_scene(law), "mujoco")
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

    k = 1000 N/m on 0.01 kg nodes (the original's stiffest setting) at one MuJoCo step of 0.01 s: omega dt = 3.2,
    beyond what its explicit springs survive (MuJoCo 4.0 already diverged at k = 10; 4.1 no longer does)."""
    scene = paper.paper_scene("SJ", 5, 10.0, 1.0, dt=None).with_updates({"mujoco": {"substeps": 1}, "links.stiffness": 1000.0})
    result = sm.simulator(sm.build(scene), "mujoco").run()
    assert not result.ok and "substeps" in result.error and "step" in result.error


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
    p = subprocess.run([sys.executable, "-m", "springmesh", "agreement", "--physx-iterations", "30", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    text = (tmp_path / "agreement.md").read_text()
    for law in agreement.LAWS:
        assert f"| {law} | mujoco |" in text and f"| {law} | physx | PGS 30/1 |" in text
