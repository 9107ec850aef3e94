"""`springmesh sweep` and `springmesh experiment paper` end to end, in subprocesses."""

import csv
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

CLI = [sys.executable, "-m", "springmesh"]


def run(*args):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=900)


def _rows(db):
    if not db.exists():
        return 0
    with sqlite3.connect(db) as con:
        try:
            return con.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
        except sqlite3.OperationalError:
            return 0


def test_sweep_killed_midway_resumes_without_losing_cases(sweep_file, tmp_path):
    out = tmp_path / "out"
    db = out / "results.sqlite"
    proc = subprocess.Popen([*CLI, "sweep", str(sweep_file), "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while _rows(db) < 2 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)  # no chance to clean up: what is in the database must survive
    proc.wait()
    kept = _rows(db)
    assert 2 <= kept <= 6
    p = run("sweep", str(sweep_file), "--out", str(out), "--report-only")  # what survived, exported
    assert p.returncode == 0 and "nothing run" in p.stderr
    with open(out / "results.csv") as fh:
        assert len(list(csv.DictReader(fh))) == kept
    p = run("sweep", str(sweep_file), "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert f"skipped {kept} already in the database" in p.stderr
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 and all(r["status"] == "ok" and r["settled"] == "True" for r in rows)
    assert "param:links.stiffness" in rows[0] and rows[0]["solver"] == "native" and rows[0]["springmesh"]
    assert "| links.stiffness |" in (out / "report.md").read_text()


def test_rows_exported_from_one_database_resume_the_run_in_another(sweep_file, tmp_path):
    """A fresh checkout continues a run from the rows another database exported: the imported cases are skipped,
    their metrics come back as they were, and a file that is not an export is refused with the line it fails on."""
    rows_file = tmp_path / "rows.jsonl"
    p = run("sweep", str(sweep_file), "--out", str(tmp_path / "a"), "--export-rows", str(rows_file))
    assert p.returncode == 0 and "exported 6 of 6 cases" in p.stderr, p.stderr
    lines = rows_file.read_text().splitlines()
    assert len(lines) == 6
    rows_file.write_text("\n".join(lines[:4]) + "\n")  # a run stopped after four cases
    p = run("sweep", str(sweep_file), "--out", str(tmp_path / "b"), "--import-rows", str(rows_file))
    assert p.returncode == 0, p.stderr
    assert "imported 4 cases" in p.stderr and "skipped 4 already in the database" in p.stderr
    assert "ran 2 cases" in p.stderr
    with open(tmp_path / "a" / "results.csv") as fh:
        first = {r["key"]: r for r in csv.DictReader(fh)}
    with open(tmp_path / "b" / "results.csv") as fh:
        second = {r["key"]: r for r in csv.DictReader(fh)}
    assert first.keys() == second.keys()
    assert all(first[k]["d_mean_m"] == second[k]["d_mean_m"] for k in first)
    p = run("sweep", str(sweep_file), "--out", str(tmp_path / "b"), "--import-rows", str(rows_file))
    assert p.returncode == 0 and "imported 0 cases" in p.stderr and "4 already in the database" in p.stderr
    bad = tmp_path / "bad.jsonl"
    bad.write_text(lines[0] + "\nnot a row\n")
    p = run("sweep", str(sweep_file), "--out", str(tmp_path / "c"), "--import-rows", str(bad))
    assert p.returncode == 2 and "line 2" in p.stderr and "--export-rows" in p.stderr and "Traceback" not in p.stderr
    p = run("sweep", str(sweep_file), "--out", str(tmp_path / "c"), "--import-rows", str(tmp_path / "none.jsonl"))
    assert p.returncode == 2 and "no such file" in p.stderr


def test_sweep_dry_run_and_bad_input(sweep_file, tmp_path):
    p = run("sweep", str(sweep_file), "--dry-run")
    assert p.returncode == 0 and p.stdout.strip().endswith("6 cases")
    p = run("sweep", str(tmp_path / "missing.toml"))
    assert p.returncode == 2 and "no such sweep file" in p.stderr and "Traceback" not in p.stderr
    p = run("experiment", "paper", "--joint", "XJ", "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and "--joint 'XJ'" in p.stderr
    p = run("sweep", str(sweep_file), "--scheduler", "tcp://127.0.0.1:1")
    assert p.returncode == 2 and "--executor dask" in p.stderr


@pytest.mark.slow
def test_paper_quick_writes_tables_plots_and_csv(tmp_path):
    out = tmp_path / "paper"
    p = run("experiment", "paper", "--quick", "--out", str(out), "--workers", "2")
    assert p.returncode == 0, p.stderr
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 12 and all(r["status"] == "ok" for r in rows)
    assert {"solver", "dt_s", "git_commit", "springmesh", "numpy", "machine", "grid_meaning"} <= set(rows[0])
    # Every case settles but one: in SJ 10x10 under the 8 m cube the centre node sits inside all its
    # dead zones, where only the link dampers (along nearly horizontal links) slow its vertical drift;
    # it still moves at about 2e-4 m/s (settle speed 1e-4) when the 90 s run ends. The report must say so.
    unsettled = [r["title"] for r in rows if r["settled"] != "True"]
    assert unsettled in ([], ["SJ 10x10 10 kg 8 m"]), unsettled
    md = (out / "report.md").read_text()
    if unsettled:
        assert "| 10x10 | D_mean [m] |" in md and "†" in md.split("| 10x10 | D_mean [m] |")[1].split("\n")[0]
    assert "| 5x5 | D_mean [m] |" in md and "/ 1.399 (" in md  # ours beside the published Table 2 value
    assert "150.582" in md and "180.7" in md  # the Table 2 typo is flagged
    for png in ("k_eq_vs_resolution.png", "k_eq_vs_load.png", "profiles.png", "sheet.png"):
        assert (out / png).stat().st_size > 10_000
    # a native run writes its answers in the packaged reference's form, and the report checks them against it
    from springmesh.experiments import paper

    answers, notes = paper.native_reference((out / "native-reference.csv").read_text())
    assert len(answers) == 12 and any("--quick --workers 2" in n for n in notes)
    assert "## Against the stored native answers" in md
    # the ten protocol cases of the subset are stored in the package (the full native run's answers): the same solver
    # must rest where it did then; the two 10x10 load-growth reruns are not part of the full run. Three of the ten
    # (5x5, 1 m cube) have answers converged in the step; native at the protocol's 0.05 s rests within 0.5% of them
    # but on CJ 5x5 1 kg 1 m, where friction between node spheres sets the rest state (0.0420 m, converged 0.0397)
    assert "9 of 10 cases on native are within 0.5% of the stored native" in md and "2 have no stored answer" in md
    assert "for 3 of the 10 compared here, converged in the step" in md
    assert "| CJ 5x5 1 kg 1 m | 0.0420 | 0.0397 | 0.000625 (converged) | +5.9" in md

    def k(variant, load):
        (r,) = [r for r in rows if r["joint"] == "SJ" and r["grid"] == "10x10" and r["cube_m"] == "1.0"
                and r["variant"] == variant and float(r["load_kg"]) == load]
        return float(r["k_eq_N_per_m"])

    # The anchor law is a zero-length spring: without its 0.025 m dead zone the sheet is linear, so K_eq
    # hardly moves between 1 and 10 kg (5%: the cube's contact patch and the turning perimeter nodes
    # are the only nonlinear parts left); with the dead zone K_eq more than doubles.
    assert k("no-dead-zone", 10.0) == pytest.approx(k("no-dead-zone", 1.0), rel=0.05)
    assert k("original", 10.0) > 2 * k("original", 1.0)


def test_paper_relaxed_on_fast_in_a_pool_of_batches_says_how_its_answers_were_reached(tmp_path):
    """`--relax --solver fast --batch 4 --workers 2` on the quick CJ subset: relaxed cases run one by one (their
    scene changes mid-run) in the pool; every row records its relaxation, the command line names it, and the
    report's note is counted from the rows."""
    pytest.importorskip("warp")
    out = tmp_path / "relaxed"
    p = run("experiment", "paper", "--quick", "--joint", "cj", "--solver", "fast", "--relax", "--batch", "4",
            "--workers", "2", "--no-load-growth", "--out", str(out))
    assert p.returncode == 0, p.stderr
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 and all(r["status"] == "ok" and r["settled"] == "True" for r in rows)
    assert {r["relax_drag_per_s"] for r in rows} == {"2.0"}
    # the quick CJ subset's cubes are all 1 m on 5x5 and 10x10 grids, narrower than the spacing: a tenth of 0.05 s
    assert {r["dt_s"] for r in rows} == {"0.005"} and all(float(r["cube_m"]) < 20 / int(r["cells"]) for r in rows)
    went_on = sum(bool(r.get("relaxed_from_s")) for r in rows)
    md = (out / "report.md").read_text()
    assert "--solver fast --relax --batch 4 --workers 2" in md
    assert f"3 of 3 cases ran under dynamic relaxation (`--relax`): {went_on} of them" in md
