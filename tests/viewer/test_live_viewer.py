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


def test_the_tactile_panel_shows_the_top_layers_contact_forces():
    """A cube resting on the sheet: the panel's image is lit where nodes carry it and its legend's total is the sum
    of the solver's node contact forces (the cube's weight at rest, 1 kg x 9.81, within the settle test's 1%)."""
    v = Viewer.for_scene(small_scene(), port=free_port(), solver="native")
    try:
        v.sim.run(10.0)
        v.draw(force=True)
        st = v.sim._state
        total = float(-np.asarray(st.node_contact_force)[:, 1].sum())
        assert total == pytest.approx(9.81, rel=0.01)
        assert f"total normal force {total:.4g} N" in v.tactile_legend.content
        img = np.asarray(v.tactile.image)
        assert img.ndim == 3 and img.shape[2] == 3 and img.max() > 200  # the most loaded node at the top of the scale
    finally:
        v.server.stop()


def test_the_tactile_image_maps_force_to_colour_and_empty_slots_to_grey():
    from springmesh.viewer.tactile import image

    normal = np.array([[0.0, 2.0], [np.nan, 4.0]])
    img = image(normal, 4.0, pixels=4)
    assert img.shape == (4, 4, 3)
    # rows are flipped so that z points up: the bottom-left block is slot (0, 0), black (no force)
    assert tuple(img[3, 0]) == tuple(img[2, 1]) and img[3, 0].max() < 10
    assert tuple(img[0, 0]) == (128, 128, 128)  # the NaN slot (1, 0), drawn at the top left
    assert img[0, 2, 0] > 240 and img[0, 2, 0] > img[2, 2, 0]  # 4 N of 4 N: the top of the scale, above 2 N
