"""The command line, end to end in subprocesses: outputs, JSON, exit codes, messages without tracebacks."""

import json
import subprocess
import sys

import numpy as np
import pytest
import tomli_w

from ..conftest import sheet, small_paper_toml

CLI = [sys.executable, "-m", "springmesh"]


def run(*args, cwd=None):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture
def small_scene(tmp_path):
    data = sheet(
        name="cli-small",
        simulation={"dt": 0.01, "duration": 20.0},
        bodies=[{"name": "cube", "shape": "box", "size": [1.0, 1.0, 1.0], "mass": 1.0, "position": [3.0, 0.0, 3.0],
                 "place_on_mesh": True, "lock_position": [True, False, True], "lock_rotation": [True, True, True]}],
    )
    path = tmp_path / "small.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


def test_run_writes_summary_state_and_picture(small_scene, tmp_path):
    out = tmp_path / "out"
    p = run("run", str(small_scene), "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["settled"] is True and summary["status"] == "settled"
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["metrics"] == summary["metrics"]
    state = np.load(out / "state.npz")
    assert state["positions"].shape == (49, 3) and state["velocities"].shape == (49, 3)
    assert state["frozen"].sum() == 24
    # K_eq is m g / |D_mean| of the saved state: recomputed here from the arrays
    dy = state["positions"][~state["frozen"], 1]
    assert summary["metrics"]["d_mean_m"] == pytest.approx(dy.mean())
    assert summary["metrics"]["k_eq_N_per_m"] == pytest.approx(9.81 / abs(dy.mean()))
    assert (out / "sheet.png").stat().st_size > 10_000
    assert summary["state"] == str(out / "state.npz")


def test_run_defaults_to_fast_and_native_stays_the_reference(small_scene, tmp_path):
    """`auto` runs fast where Warp is installed (the base install has it); `--solver native` still runs native, and
    the two rest where the float32 rest-state tests say (D_mean within 0.5%)."""
    pytest.importorskip("warp")
    runs = {}
    for args in ((), ("--solver", "native")):
        p = run("run", str(small_scene), "--out", str(tmp_path / "-".join(args or ("auto",))), "--json",
                "--no-picture", *args)
        assert p.returncode == 0, p.stderr
        summary = json.loads(p.stdout)
        runs[summary["solver"]] = summary["metrics"]["d_mean_m"]
    assert set(runs) == {"fast", "native"}
    assert runs["fast"] == pytest.approx(runs["native"], rel=5e-3)


def test_run_human_output(small_scene, tmp_path):
    p = run("run", str(small_scene), "--out", str(tmp_path / "o"), "--no-picture")
    assert p.returncode == 0
    assert "settled at t =" in p.stdout and "K_eq" in p.stdout


def test_unsettled_run_says_so(small_scene, tmp_path):
    p = run("run", str(small_scene), "--out", str(tmp_path / "o"), "--duration", "0.2", "--json", "--no-picture")
    assert p.returncode == 0
    summary = json.loads(p.stdout)
    assert summary["settled"] is False and summary["status"] == "not settled" and summary["settle_time_s"] is None


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d["mesh"]["nodes"].__setitem__("mass", -1.0), "mesh.nodes.mass"),
        (lambda d: d.__setitem__("bogus", 1), "bogus"),
        (lambda d: d["simulation"].__setitem__("dt", 1.0), "simulation"),
    ],
)
def test_bad_scene_exit_2_no_traceback(tmp_path, edit, field):
    data = sheet()
    edit(data)
    path = tmp_path / "bad.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    p = run("run", str(path), "--out", str(tmp_path / "o"))
    assert p.returncode == 2
    assert f"`{field}`" in p.stderr and "Traceback" not in p.stderr


def test_unknown_preset_and_solver(tmp_path):
    p = run("run", "no-such-preset")
    assert p.returncode == 2 and "no preset named" in p.stderr and "paper-cube-sj" in p.stderr
    p = run("run", "paper-cube-sj", "--solver", "warp")
    assert p.returncode == 2 and "choose one of: auto, native" in p.stderr


def test_topology_counts_json():
    p = run("topology", "grid", "--cells", "6x7", "--json")
    assert json.loads(p.stdout)["links"] == 181
    p = run("topology", "beehive", "--cells", "6x7", "--json")
    c = json.loads(p.stdout)
    assert (c["nodes"], c["links"], c["max_links_per_node"]) == (28, 63, 6)
    p = run("topology", "grid", "--cells", "20x20", "--layers", "3", "--layer-links", "x-brace", "--json")
    assert json.loads(p.stdout)["links_by_kind"] == {"axial": 2520, "diagonal": 2400, "vertical": 882, "brace": 3360}
    p = run("topology", "grid", "--cells", "six")
    assert p.returncode == 2 and "XxZ" in p.stderr


def test_scenes_lists_and_prints_presets():
    p = run("scenes")
    assert p.returncode == 0 and "paper-cube-sj" in p.stdout and "unity-scene3-cj" in p.stdout
    p = run("scenes", "paper-cube-sj")
    assert 'law = "anchor"' in p.stdout


def test_console_script_installed():
    import shutil

    exe = shutil.which("springmesh")
    assert exe, "the console script `springmesh` is not on PATH: install the package (pip install -e .)"
    assert subprocess.run([exe, "version"], capture_output=True, text=True).stdout.strip()


def test_contact_log_splits_normal_and_friction_every_step(tmp_path):
    """`run --contact-log` writes each body's normal and friction force from the mesh, every step: at rest
    the two add up to the cube's weight (on this coarse sheet the cube sits on the node spheres' tilted
    flanks, so friction carries a share of it)."""
    import csv

    scene = tmp_path / "small.toml"
    scene.write_text(small_paper_toml(6))
    out = tmp_path / "out"
    p = run("run", str(scene), "--contact-log", "--out", str(out), "--no-picture", "--json")
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    rows = list(csv.DictReader(open(out / "contacts.csv")))
    assert len(rows) == summary["steps"]  # one body, one row per step
    last = rows[-1]
    assert last["body"] == "cube" and float(last["t_s"]) == pytest.approx(summary["metrics"]["time_s"])
    assert float(last["normal_y_N"]) + float(last["friction_y_N"]) == pytest.approx(98.1, rel=1e-3)
    assert float(last["normal_y_N"]) > 0.5 * 98.1 and float(last["friction_N"]) > 0


def test_indent_writes_its_curve_and_json_parses(tmp_path):
    """`springmesh indent`: one JSON document on stdout, indent.csv with a row per depth (loading and unloading),
    the plot, and the forces of the library's indent() (tests/physics/test_indent.py checks those against a
    linear solve)."""
    path = tmp_path / "sheet.toml"
    path.write_bytes(tomli_w.dumps(sheet(name="indent-me", contact={"stiffness": 200.0})).encode())
    done = run("indent", str(path), "--size", "0.2", "--depths", "0.05,0.1", "--out", str(tmp_path / "out"), "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert [p["phase"] for p in summary["points"]] == ["load", "load", "unload"]
    rows = (tmp_path / "out" / "indent.csv").read_text().splitlines()
    assert rows[0].startswith("phase,depth_m,force_N") and len(rows) == 4
    forces = [p["force_N"] for p in summary["points"]]
    assert forces[1] > forces[0] > 0 and forces[2] == pytest.approx(forces[0], rel=1e-3)
    assert (tmp_path / "out" / "indent.png").stat().st_size > 0
    bad = run("indent", str(path), "--size", "0.2", "--depths", "0.1,0.05")
    assert bad.returncode == 2 and "increasing" in bad.stderr and "Traceback" not in bad.stderr


def test_fit_from_the_command_line(tmp_path):
    """`springmesh fit`: the stiffness behind an exact sag curve comes back, the JSON parses, and bad data exits 2."""
    scene = sheet(name="fit-me", forces=[{"select": "indices", "indices": [24], "force": [0.0, -1.0, 0.0]}],
                  links={"law": "anchor", "stiffness": 10.0, "damping": 1.0, "tolerance": 0.0})
    path = tmp_path / "sheet.toml"
    path.write_bytes(tomli_w.dumps(scene).encode())
    import springmesh as sm

    base = sm.scene_from_dict(scene)
    rows = []
    for f in (-1.0, -2.0, -3.0):
        model = sm.build(base.with_updates({"forces.0.force.1": f}))
        rows.append(f"{f},{sm.metrics.d_mean(model, sm.simulator(model).run().state)!r}")
    data = tmp_path / "sag.csv"
    data.write_text('# protocol = "response"\n# x_field = "forces.0.force.1"\n# y_metric = "d_mean_m"\n'
                    + "\n".join(rows) + "\n")
    done = run("fit", str(path), "--data", str(data), "--fit", "links.stiffness:2:50", "--out",
               str(tmp_path / "out"), "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["parameters"]["links.stiffness"]["value"] == pytest.approx(10.0, rel=1e-3)
    assert (tmp_path / "out" / "fit.png").exists() and (tmp_path / "out" / "fit.sqlite").exists()
    data.write_text('# protocol = "response"\n# x_field = "forces.0.force.1"\n# y_metric = "d_mean_m"\n-1,nan\n-2,1\n')
    bad = run("fit", str(path), "--data", str(data), "--fit", "links.stiffness")
    assert bad.returncode == 2 and "row 1" in bad.stderr and "Traceback" not in bad.stderr


def test_indent_static_on_a_calibrated_pad(tmp_path):
    """`springmesh indent --static`: the JSON parses, says static, and its forces are the library's static solve;
    asking for it on another solver exits 2 with what to change."""
    from springmesh.experiments.indent import Indenter, indent
    from springmesh.validation import contact

    scene = contact.pad_scene(spacing=1e-3, cells=6, layers=4)
    path = tmp_path / "pad.toml"
    path.write_bytes(tomli_w.dumps(scene.model_dump(mode="json", exclude_none=True)).encode())
    done = run("indent", str(path), "--size", "0.01", "--depths", "0.0002,0.0004", "--centre", "0,0", "--static",
               "--no-unload", "--out", str(tmp_path / "out"), "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["static"] is True
    expected = indent(scene, Indenter("sphere", 0.01, (0.0, 0.0)), [2e-4, 4e-4], static=True, unload=False)
    assert [p["force_N"] for p in summary["points"]] == pytest.approx([p.force_N for p in expected], rel=1e-9)
    assert all(p["settled"] for p in summary["points"])
    bad = run("indent", str(path), "--size", "0.01", "--depths", "0.0002", "--static", "--solver", "fast")
    assert bad.returncode == 2 and "--static" in bad.stderr and "Traceback" not in bad.stderr
