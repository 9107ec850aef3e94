"""The PhysX backend (SAPIEN): the original's method reproduces the published values, and agrees
with the native solver wherever both model the same physics.

Skipped only when the physx extra is absent; .ci/run installs it, so CI runs these.
"""

import pytest

pytest.importorskip("sapien")

import springmesh as sm  # noqa: E402
from springmesh.errors import SceneError  # noqa: E402
from springmesh.experiments import paper  # noqa: E402
from springmesh.validation import agreement  # noqa: E402

from ..conftest import build, square_of_nodes  # noqa: E402


@pytest.mark.parametrize("case", [c.name for c in agreement.CASES])
def test_physx_agrees_with_native_once_pgs_converges(case):
    """Point loads, no contact, a fixed perimeter, turning nodes with angular drives and the soft limit reached in
    the turning cases: at CONVERGED_PGS iterations PhysX's rest state is the native one (both solve the same static
    equations; the rest is float32 round-off and the settle test)."""
    ref, ok = agreement._d_mean(agreement.agreement_scene(case), "native")
    d, ok_px = agreement._d_mean(agreement.agreement_scene(case, physx_iterations=agreement.CONVERGED_PGS), "physx")
    assert ok and ok_px
    assert d == pytest.approx(ref, rel=agreement.TOLERANCE)


PUBLISHED = {(r.joint, r.grid, r.cube_m): r.d_mean_m for r in paper.published_cases() if r.load_kg == 10.0}


@pytest.mark.parametrize("joint,cells,cube", [("SJ", 5, 1.0), ("SJ", 10, 8.0), ("CJ", 5, 1.0)])
def test_physx_reproduces_the_published_d_mean(joint, cells, cube):
    """The original's set-up on PhysX (PGS 6/1, dt 0.01, Unity's freeze semantics) gives the paper's
    Table 2/4 values; 3% is the issue's bound (a faithful rebuild reached 2.2% on all 40 rows)."""
    scene = paper.paper_scene(joint, cells, 10.0, cube, dt=None)
    model = sm.build(scene)
    result = sm.simulator(model, "physx").run()
    assert result.settled, result.error
    published = PUBLISHED[(joint, f"{cells}x{cells}", cube)]
    assert abs(sm.metrics.d_mean(model, result.state)) == pytest.approx(published, rel=0.03)


def test_physx_refuses_what_it_cannot_model():
    scene = sm.load_scene("rubber-sheet-cube")
    with pytest.raises(SceneError, match="hinge, area or volume"):
        sm.simulator(sm.build(scene), "physx")


def _two_node_drop(self_collision: bool, gravity, frozen):
    """A 1x1 square of 1.5 m cells, node spheres of radius 0.5, negligible springs: one free node falls 0.5 m
    onto a frozen one along `gravity`."""
    return build(square_of_nodes(spacing=1.5, frozen=frozen, gravity=gravity,
                                 contact={"self_collision": self_collision}))


@pytest.mark.parametrize("self_collision", [True, False])
def test_self_collision_stops_a_node_on_another(self_collision):
    """Node 3 falls along the square's diagonal onto node 0 (the two are not linked). With self-collision it
    rests on it at 2r, within 2% of r (PhysX's contact offset leaves it about 5 mm deep); without, it falls on."""
    import numpy as np

    g = 9.81 / np.sqrt(2.0)
    model = _two_node_drop(self_collision, [-g, 0.0, -g], [0, 1, 2])
    sim = sm.simulator(model, "physx")
    sim.run(2.0, until_settled=False)
    gap = float(np.linalg.norm(sim.state().positions[3] - sim.state().positions[0]))
    if self_collision:
        assert gap == pytest.approx(1.0, abs=0.02 * 0.5)
    else:
        assert sim.state().positions[3, 0] < -5.0


def test_linked_nodes_do_not_collide_on_physx():
    """Node 1 falls along -x onto node 0, the two joined by a link. PhysX leaves collision off between two actors
    a joint joins (SAPIEN has no switch for it; Unity's enableCollision = true turns it on), so on PhysX it passes
    through while native stops it at 2r (docs/engines.md says so)."""
    model = _two_node_drop(True, [-9.81, 0.0, 0.0], [0, 2, 3])
    assert [0, 1] in model.link_ends.tolist()
    physx = sm.simulator(model, "physx")
    physx.run(2.0, until_settled=False)
    native = sm.simulator(model)
    native.run(2.0, until_settled=False)
    assert native.state().positions[1, 0] == pytest.approx(1.0, abs=0.01)
    assert physx.state().positions[1, 0] < -5.0


def test_set_state_moves_the_engine():
    """A state handed to the Simulator reaches PhysX: a free node moved 0.3 m and thrown at 2 m/s is
    0.3 m + 2 m/s x t further on after t (gravity off, springs negligible; float32 positions)."""
    import numpy as np

    model = build(square_of_nodes(gravity=(0.0, 0.0, 0.0), duration=1.0))
    sim = sm.simulator(model, "physx")
    s = sim.state()
    start = s.positions[3].copy()
    s.positions[3] = start + [0.0, 0.3, 0.0]
    s.velocities[3] = [0.0, 2.0, 0.0]
    sim.set_state(s)
    sim.step(10)
    end = sim.state()
    np.testing.assert_allclose(end.positions[3], start + [0.0, 0.5, 0.0], atol=1e-5)
    np.testing.assert_allclose(end.velocities[3], [0.0, 2.0, 0.0], atol=1e-5)


def test_agreement_exits_1_where_a_judged_engine_disagrees(tmp_path):
    """Judged at the original's 6/1 PGS iterations, PhysX is 14% off native on the turning anchor case: the table says
    NO, the summary names the case, and the command exits 1."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "springmesh", "agreement", "--physx-iterations", "6", "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "anchor-turning on physx (PGS 6/1)" in r.stdout
    row = next(line for line in r.stdout.splitlines() if line.startswith("| anchor-turning | physx"))
    assert row.endswith("| **NO** |")
    assert "cannot express" in (tmp_path / "agreement.md").read_text()
