"""The live viewer's model side, without a browser: the solver it runs, that it idles with nobody watching, a
colour scale that keeps its meaning, and a calibrated material's own k and c."""

import numpy as np
import pytest

pytest.importorskip("viser")

import springmesh as sm  # noqa: E402
from springmesh.viewer.web import Viewer  # noqa: E402

from ..conftest import free_port, sheet  # noqa: E402


def small_scene():
    return sm.scene_from_dict(sheet(bodies=[{"name": "cube", "shape": "box", "size": [1.0, 1.0, 1.0], "mass": 1.0,
                                             "position": [3.0, 0.0, 3.0], "place_on_mesh": True}]))


@pytest.fixture
def viewer():
    v = Viewer.for_scene(small_scene(), port=free_port(), solver="fast")
    yield v
    v.server.stop()


def test_the_view_runs_on_the_solver_asked_for(viewer):
    assert viewer.sim.solver.name == "fast"


def test_nothing_steps_while_no_browser_is_connected(viewer):
    viewer.playing = True
    before = viewer.sim.state().step
    for _ in range(5):
        viewer._tick()
    assert viewer.sim.state().step == before


def test_the_colour_scale_only_widens_and_the_legend_says_it(viewer):
    m = viewer.model
    rest = m.node_position.astype(np.float32)
    dented = rest.copy()
    dented[10, 1] -= 0.3
    viewer._sheet(dented, rest)
    assert viewer._scale == pytest.approx(0.3, rel=1e-6)
    assert "-0.3 m" in viewer.legend.content and "+0.3 m" in viewer.legend.content
    less = rest.copy()
    less[10, 1] -= 0.1
    viewer._sheet(less, rest)
    assert viewer._scale == pytest.approx(0.3, rel=1e-6)


def test_a_calibrated_material_shows_its_own_k_and_c():
    """[material] scenes used to show the unused defaults k = 10, c = 1."""
    scene = sm.load_scene("rubber-sheet-cube")
    model = sm.build(scene)
    v = Viewer.for_scene(scene, port=free_port())
    try:
        assert v.p_k.value == pytest.approx(float(np.mean(model.link_stiffness)))
        assert v.p_c.value == pytest.approx(float(np.mean(model.link_damping)))
        assert v.p_k.value != pytest.approx(10.0) and v.p_k.disabled
    finally:
        v.server.stop()


def test_a_layered_pad_picture_is_coloured_by_displacement(tmp_path):
    """By height, a pad's lower layers take the low colours and hide the top layer's dent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from springmesh.viewer.picture import draw_frame

    model = sm.build(sm.scene_from_dict(sheet(mesh__layers=3)))
    st = sm.State.initial(model)
    st.positions[model.topology.layer == 0, 1] -= 0.05
    ax = plt.figure().add_subplot(projection="3d")
    dy = st.positions[:, 1] - model.node_position[:, 1]
    lo, hi = draw_frame(ax, model.topology.triangles, st.positions, model.body_shape, model.body_half_extents,
                        st.body_positions, st.body_rotations, values=dy)
    assert (lo, hi) == pytest.approx((-0.05, 0.0))
    from springmesh.viewer import sheet_picture

    assert sheet_picture(model, st, tmp_path / "pad.png").stat().st_size > 0
    plt.close("all")
