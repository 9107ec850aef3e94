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


@pytest.mark.parametrize("law", agreement.LAWS)
def test_physx_agrees_with_native_once_pgs_converges(law):
    """Point loads, no contact, a fully fixed perimeter: at 30 PGS iterations PhysX's rest state is the
    native one (both solve the same static equations; the rest is float32 round-off and the settle test)."""
    ref, ok = agreement._d_mean(agreement.agreement_scene(law), "native")
    d, ok_px = agreement._d_mean(agreement.agreement_scene(law, physx_iterations=30), "physx")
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
