"""Recordings, offline rendering and mesh export, end to end through the CLI."""

import subprocess
import sys

import numpy as np
import pytest

from springmesh.viewer.recording import Recording

from ..conftest import free_port, small_paper_toml


def run(*args):
    return subprocess.run([sys.executable, "-m", "springmesh", *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The paper's cube on a coarse sheet, run with --record."""
    out = tmp_path_factory.mktemp("rec")
    scene = out / "small.toml"
    scene.write_text(small_paper_toml(6, duration=3.0))
    p = run("run", str(scene), "--record", "--record-every", "10", "--out", str(out), "--no-picture")
    assert p.returncode == 0, p.stderr
    return out


def test_recording_holds_topology_once_and_every_frame(recorded):
    rec = Recording.load(recorded / "recording.npz")
    z = np.load(recorded / "recording.npz")
    assert str(z["format"]) == "springmesh-recording-1"
    assert rec.frame_count == len(rec.times) >= 10 and rec.times[0] == 0.0
    P = np.asarray(rec.positions)
    assert P.shape == (rec.frame_count, 49, 3) and P.dtype == np.float32
    final = np.load(recorded / "state.npz")["positions"]
    assert np.allclose(P[-1], final, atol=1e-6)  # the last frame is the final state
    assert rec.d_mean[0] == 0.0 and rec.d_mean[-1] < 0  # the cube dents the sheet
    assert "paper-cube-sj" in rec.scene_toml and rec.triangles.shape == (72, 3)


@pytest.mark.parametrize("ext", ["png", "gif"])
def test_render_writes_a_picture_or_an_animation(recorded, ext):
    from PIL import Image

    out = recorded / f"sheet.{ext}"
    p = run("render", str(recorded / "recording.npz"), "--out", str(out), "--fps", "10")
    assert p.returncode == 0, p.stderr
    img = Image.open(out)
    frames = getattr(img, "n_frames", 1)
    assert frames == 1 if ext == "png" else frames > 5
    img.seek(frames - 1)  # the dented sheet (the first frame is flat, at the top of the colour scale: white)
    rgb = np.asarray(img.convert("RGB")).astype(int)
    assert np.mean(rgb.max(axis=2) - rgb.min(axis=2) > 80) > 0.02  # height colours, not a blank figure


def test_render_writes_an_mp4(recorded):
    import imageio_ffmpeg

    out = recorded / "sheet.mp4"
    p = run("render", str(recorded / "recording.npz"), "--out", str(out), "--fps", "10")
    assert p.returncode == 0, p.stderr
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    rec = Recording.load(recorded / "recording.npz")
    assert frames == min(rec.frame_count, 120) and seconds == pytest.approx(frames / 10, abs=0.2)


@pytest.mark.parametrize("ext", ["obj", "ply", "vtk"])
def test_export_mesh_round_trips_through_meshio(recorded, ext):
    import meshio

    out = recorded / f"frame.{ext}"
    p = run("export-mesh", str(recorded / "recording.npz"), str(out), "--frame", "-1")
    assert p.returncode == 0, p.stderr
    mesh = meshio.read(out)
    rec = Recording.load(recorded / "recording.npz")
    assert np.allclose(mesh.points, rec.positions[-1], atol=1e-5)
    assert np.array_equal(mesh.cells_dict["triangle"], rec.triangles)


def test_export_every_frame_and_bad_input(recorded):
    p = run("export-mesh", str(recorded / "recording.npz"), str(recorded / "all" / "f.vtk"), "--all-frames")
    assert p.returncode == 0, p.stderr
    rec = Recording.load(recorded / "recording.npz")
    assert len(list((recorded / "all").glob("f_*.vtk"))) == rec.frame_count
    bad = run("export-mesh", str(recorded / "recording.npz"), str(recorded / "x.stl"))
    assert bad.returncode == 2 and ".obj" in bad.stderr
    bad = run("render", str(recorded / "state.npz"), "--out", str(recorded / "x.png"))
    assert bad.returncode == 2 and "not a springmesh recording" in bad.stderr


def test_replay_viewer_plays_a_recording(recorded):
    """The viewer's replay mode walks through the recorded frames (the browser side is in test_web_viewer)."""
    import time

    from springmesh.viewer.web import Viewer

    port = free_port()
    rec = Recording.load(recorded / "recording.npz")
    v = Viewer.for_recording(rec, port=port).start()
    try:
        v.playing = True
        deadline = time.time() + 20
        while v.playing and time.time() < deadline:
            time.sleep(0.1)
        assert v.frame == rec.frame_count - 1 and not v.playing
        assert f"frame {rec.frame_count - 1}" in v.status.content
    finally:
        v.stop()


def test_trousers_pattern_and_a_saved_shape_as_rest_shape(tmp_path):
    """The trousers preset cuts a notch out of a 6x6-node grid; its hanging shape, saved, becomes the
    rest shape of a new material with the same topology (the original's templates)."""
    import springmesh as sm

    scene = sm.load_scene("trousers-cloth")
    model = sm.build(scene)
    assert model.node_count == 36 - 6  # slots x 2..3, z 0..2 cut out
    notch = (model.topology.grid_index[:, 0] == 1) & (model.topology.grid_index[:, 1] == 1)
    assert model.topology.perimeter[notch].all()  # the notch's edge is boundary
    result = sm.simulator(model).run()
    assert result.settled
    shape = tmp_path / "hung.npz"
    result.state.save(shape)
    toml = sm.scene.preset_text("trousers-cloth").replace('remove = [[2, 0, 3, 2]]',
                                                            'remove = [[2, 0, 3, 2]]\nrest_shape = "hung.npz"')
    toml = toml.replace("gravity = true", "gravity = false")  # the new material, unloaded
    (tmp_path / "templated.toml").write_text(toml)
    templated = sm.build(sm.load_scene(tmp_path / "templated.toml"))
    assert np.allclose(templated.node_position, result.state.positions)
    # unloaded in its own rest shape, the new material stays where it is
    r2 = sm.simulator(templated).run(1.0)
    assert np.abs(r2.state.positions - templated.node_position).max() < 1e-9
    with pytest.raises(sm.SceneError, match="rest_shape"):
        sm.build(sm.load_scene("paper-cube-sj").with_updates({"mesh.rest_shape": str(shape)}))
