"""The Robotiq 2F-85 (MuJoCo Menagerie's model, on MuJoCo) grasps a hanging cloth's bottom edge, lifts it
10 cm and holds it 5.5 s; the finger-pad forces read every step are checked against MuJoCo's own body
forces and against each other."""

from __future__ import annotations

import numpy as np
import pytest

import springmesh as sm

mujoco = pytest.importorskip("mujoco")

from springmesh.errors import SceneError  # noqa: E402
from springmesh.grasping import robotiq  # noqa: E402

try:
    robotiq.robotiq_2f85_xml()
except SceneError as err:  # pragma: no cover - CI installs the gripper extra
    pytest.skip(str(err), allow_module_level=True)


@pytest.fixture(scope="module")
def grasp():
    model = sm.build(sm.load_scene("robotiq-cloth"))
    plan = robotiq.GraspPlan(target=robotiq.default_target(model))
    return model, plan, robotiq.run(model, plan)


def test_the_cloth_stays_grasped_through_the_lift_and_five_seconds_of_hold(grasp):
    model, plan, res = grasp
    dt = res.mujoco[0].opt.timestep
    assert res.held_for >= plan.lift_time + plan.hold - 2 * dt
    # the nodes the pads held when the lift began rose with the fingers; some slip while the
    # friction builds up is expected, but most of the 10 cm must be there
    assert 0.6 * plan.lift < res.lift_reached <= plan.lift + 0.01
    rows = np.asarray(res.rows)
    before = rows[rows[:, 0] < plan.times()[2]]
    assert np.all(before[:, 3:7] == 0.0)  # no contact before the fingers close


def test_pad_forces_match_mujocos_body_forces_and_balance(grasp):
    """The readout sums mj_contactForce per finger. Independently, mj_rnePostConstraint gives each pad
    body's external force (cfrc_ext: every contact on it, in world axes); it must equal the vector sum
    of the readout's contacts on that pad. At the top, at rest, the two fingers squeeze the cloth
    between them: their normal forces balance to within the links' pull across the grasp (25%)."""
    model, plan, res = grasp
    mjm, d = res.mujoco
    mujoco.mj_forward(mjm, d)  # contacts and their forces at the final state, then the body forces
    mujoco.mj_rnePostConstraint(mjm, d)
    f6 = np.zeros(6)
    nodes = {int(mjm.body_geomadr[mjm.body(f"n{i}").id]) for i in range(model.node_count)}
    rows = np.asarray(res.rows)
    for col, side in ((3, "left"), (5, "right")):
        body = mjm.body(f"{robotiq.PREFIX}{side}_pad").id
        geoms = {mjm.geom(f"{robotiq.PREFIX}{side}_pad{k}").id for k in (1, 2)}
        total = np.zeros(3)
        normal_on_cloth = 0.0
        for c in range(d.ncon):
            con = d.contact[c]
            if con.geom1 in geoms or con.geom2 in geoms:
                mujoco.mj_contactForce(mjm, d, c, f6)
                f = con.frame.reshape(3, 3).T @ f6[:3]  # on geom2, world axes
                total += f if con.geom2 in geoms else -f
                if (con.geom2 if con.geom1 in geoms else con.geom1) in nodes:
                    normal_on_cloth += f6[0]
        # every contact on the pad (the cloth's, and the other pad's where they meet beside it). The two
        # sums agree to 0.7% on MuJoCo 4.1 (not to round-off: why cfrc_ext differs is not established),
        # so 2% of the force is the bar; a pad matched to the wrong geoms or a sign error is off by 100%
        np.testing.assert_allclose(d.cfrc_ext[body, 3:], total, atol=0.02 * np.linalg.norm(total))
        # the logged normal force is the cloth's share (one step earlier: at rest, within 1%)
        assert rows[-1, col] == pytest.approx(normal_on_cloth, rel=0.01)
        assert normal_on_cloth > 1.0
    top = rows[rows[:, 0] > plan.duration - 1.0]
    left, right = top[:, 3].mean(), top[:, 5].mean()
    assert left == pytest.approx(right, rel=0.25)
    # friction carries the lifted part of the cloth: far below the cone (MuJoCo's pads: mu 0.7 and 0.6 against 1)
    assert 0.0 < top[:, 4].mean() < 0.7 * left


def test_grasp_cli_writes_the_force_log(tmp_path):
    from typer.testing import CliRunner

    from springmesh.cli import app

    r = CliRunner().invoke(app, ["grasp", "--out", str(tmp_path), "--lift", "0.05", "--hold", "1.0"])
    assert r.exit_code == 0, r.output
    assert "held for" in r.output
    header = (tmp_path / "grasp.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,pinch_z_m,control,left_normal_N,left_friction_N")
    assert (tmp_path / "grasp.png").exists() and (tmp_path / "summary.json").exists()


def test_the_model_files_are_checked_against_their_recorded_sha256(tmp_path, monkeypatch):
    """A copy of the loaded files passes; one changed byte in a mesh is refused, naming the file."""
    import shutil

    folder = robotiq.robotiq_2f85_xml().parent
    copy = tmp_path / "robotiq_2f85"
    shutil.copytree(folder, copy)
    monkeypatch.setenv("SPRINGMESH_ROBOTIQ_2F85", str(copy / "2f85.xml"))
    assert robotiq.robotiq_2f85_xml() == copy / "2f85.xml"
    pad = copy / "assets" / "pad.stl"
    data = bytearray(pad.read_bytes())
    data[100] ^= 0xFF
    pad.write_bytes(bytes(data))
    with pytest.raises(SceneError, match="pad.stl has SHA-256"):
        robotiq.robotiq_2f85_xml()
