"""The work-precision benchmark (springmesh.benchmarks.precision): its reference, its fronts and its report."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import pytest

from springmesh.benchmarks import precision as P


def _row(case, solver, setting, error, cost, default=False):
    return {"case": case, "cells": 4, "solver": solver, "setting": setting, "default": default, "error": error,
            "d_mean_error": error, "load_height_error": error, "wall_s_per_sim_s": cost, "first_step_s": 0.0,
            "reference_substeps": 64, "reference_halving_change": 1e-5, "stopped": ""}


def test_the_front_keeps_only_runs_nothing_beats():
    rows = [_row("SJ", "fast", "a", 0.05, 1.0), _row("SJ", "fast", "b", 0.02, 2.0),
            _row("SJ", "fast", "c", 0.03, 3.0),  # dearer and less accurate than b
            _row("SJ", "fast", "d", 0.01, 4.0), _row("SJ", "fast", "e", math.inf, 0.1)]  # e stopped early
    assert [r["setting"] for r in P.pareto(rows)] == ["a", "b", "d"]
    assert P.cheapest(rows, 0.025)["setting"] == "b"
    assert P.cheapest(rows, 0.001) is None


@pytest.mark.parametrize("peer_cost, verdict", [(5.0, "at least 3x less wall time than the cheapest peer at 10%"),
                                                (1.5, "short of 3x at 10%")])
def test_the_findings_follow_the_numbers(peer_cost, verdict):
    """The same report fed a peer 5x and 1.5x dearer at 10% error says opposite things; the default's verdict
    follows its own error."""
    rows = [_row("SJ", "fast", "substeps=2", 0.08, 1.0, default=True), _row("SJ", "physx", "PGS 6/1", 0.09, peer_cost),
            _row("CJ", "fast", "substeps=3", 0.015, 1.0, default=True)]
    md = P.markdown(rows)
    assert f"- SJ: {verdict}" in md
    assert "fast's default (substeps=2): 8% dynamics error, outside the 2% target" in md
    assert "fast's default (substeps=3): 1.5% dynamics error, within the 2% target" in md
    assert "no peer's sweep reaches" in md.split("- CJ:")[1]


@pytest.mark.parametrize("case", P.CASES)
def test_the_sweep_marks_as_default_what_the_solver_takes(case):
    """A row marked default is the run a user who changes nothing gets: on cg it once marked auto_substeps, the
    jacobi count (5 on `distance`), where the solver took 2."""
    pytest.importorskip("warp")
    import springmesh as sm

    scene = P.case_scene(case, 4, duration=0.1)
    for solver, scheme in (("fast", "cg"), ("fast-jacobi", "jacobi")):
        marked = [s for s in P.settings(solver, scene) if s.default]
        assert len(marked) == 1, (case, solver)
        taken = sm.Simulator(sm.build(scene.with_updates({"fast": {"scheme": scheme}})), "fast").solver.substeps
        assert marked[0].options["substeps"] == taken, (case, solver)


def _trace(t, d, y, dt):
    import numpy as np

    return P.Trace(P.Setting("fast", "", dt), np.asarray(t), np.asarray(d), np.asarray(y), 1.0, 0.0, 0.0)


def test_a_run_stepping_coarser_than_the_samples_is_scored_between_its_steps():
    """A run at dt = 0.1 s is sampled at its steps and compared, where the reference samples fall between two of
    them, along the straight line between the two: a motion linear in t scores 0 wherever it is sampled, and a
    constant offset scores offset / largest |D_mean|. The start (t = 0, the same for every run) is not scored."""
    import numpy as np

    fine_t = np.arange(0, 101) * P.SAMPLE_S
    ref = _trace(fine_t, -0.5 * fine_t, 1.0 - 0.25 * fine_t, 0.01)  # largest |D_mean| 1.0
    coarse_t = np.arange(0, 21) * 0.1
    assert P.difference(_trace(coarse_t, -0.5 * coarse_t, 1.0 - 0.25 * coarse_t, 0.1), ref) == pytest.approx((0, 0))
    off = P.difference(_trace(coarse_t, -0.5 * coarse_t + 0.01, 1.0 - 0.25 * coarse_t - 0.03, 0.1), ref)
    assert off == pytest.approx((0.01, 0.03))
    short = _trace(coarse_t[:-1], -0.5 * coarse_t[:-1], 1.0 - 0.25 * coarse_t[:-1], 0.1)  # stopped before 2 s
    assert P.difference(short, ref) == (math.inf, math.inf)
    assert P.sample_interval(0.05) == 0.05 and P.sample_interval(0.005) == P.SAMPLE_S
    with pytest.raises(P.SpringmeshError, match="does not divide"):
        P.sample_interval(0.003)


def test_the_cg_sweep_runs_longer_steps_and_fewer_iterations_over_the_whole_duration():
    """The coarse settings run at their own step and CG count; each covers the duration (a step that does not
    divide it runs one step past) and is scored against the fine reference."""
    pytest.importorskip("warp")
    scene = P.case_scene("SJ", 4, duration=0.3)
    coarse = [s for s in P.settings("fast", scene) if s.dt > scene.simulation.dt]
    assert {s.dt for s in coarse} == {m * scene.simulation.dt for m in P.COARSE_STEPS}
    assert all(s.options["substeps"] == 1 and s.options["cg_iterations"] >= 2 for s in coarse)
    st = next(s for s in coarse if abs(s.dt - 0.1) < 1e-12)
    tr = P.trace(scene, st, duration=0.3)
    assert list(tr.t) == pytest.approx([0.0, 0.1, 0.2, 0.3]) and not tr.error
    ref = P.reference(scene, duration=0.3, target=1e-3)
    assert 0 < max(P.difference(tr, ref.trace)) < math.inf


def test_native_converges_on_the_reference_at_first_order():
    """The reference is the fast solver's backward Euler refined; the native solver's backward Euler (float64, an
    independent implementation) must converge on it as dt: halving native's dt halves its error (ratio 2 for a
    first-order scheme; 1.6-2.6 allows the contact's and friction's non-smooth moments). The reference's own
    halving change must be far below native's smallest error, or that error would be the reference's."""
    scene = P.case_scene("SJ", 4, duration=0.5)
    ref = P.reference(scene, duration=0.5, target=1e-4)
    errors = [max(P.difference(P.trace(scene, P.Setting("native", "", dt), duration=0.5), ref.trace))
              for dt in (0.01, 0.005)]
    assert 1.6 <= errors[0] / errors[1] <= 2.6, errors
    assert ref.halving_change < 0.1 * errors[1], (ref.halving_change, errors)


def test_bench_precision_writes_a_csv_a_table_and_a_plot(tmp_path):
    """The CLI end to end at a small size: every row parses, each solver's default is there, an engine that cannot
    express a case is listed as such, and the table names the reference."""
    out = tmp_path / "p"
    r = subprocess.run([sys.executable, "-m", "springmesh", "bench", "--precision", "--sizes", "4", "--duration", "0.2",
                        "--quick", "--solvers", "native,fast,mujoco", "--cases", "SJ,CJ", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = list(csv.DictReader(open(out / "precision.csv")))
    measured = [x for x in rows if x["setting"]]
    assert {(x["case"], x["solver"]) for x in measured} == {("SJ", "native"), ("SJ", "fast"), ("SJ", "mujoco"),
                                                            ("CJ", "native"), ("CJ", "fast")}
    assert all(float(x["error"]) >= 0 and float(x["wall_s_per_sim_s"]) > 0 for x in measured)
    assert sum(x["default"] == "True" for x in measured) == 5
    refused = [x for x in rows if not x["setting"]]
    assert [(x["case"], x["solver"]) for x in refused] == [("CJ", "mujoco")]
    assert "cannot express" in refused[0]["stopped"]
    md = (out / "precision.md").read_text()
    assert "Reference: fast cg at" in md and "| mujoco | - | cannot express" in md
    assert (out / "precision.png").stat().st_size > 10_000
    again = P.read_csv(out / "precision.csv")
    assert P.markdown(again) == md.split("\n\n", 1)[1]  # the report is rebuilt from the CSV alone
    json.dumps(again, default=str)


def test_time_to_an_answer_names_the_quickest_within_half_a_percent():
    """The statics sentence is chosen by the numbers: the quickest settled run within 0.5% of native's D_mean, or
    none; a run that did not settle, or that is 1% off, is never chosen however quick."""
    def r(solver, wall, d, settled=True):
        return {"case": "SJ", "solver": solver, "settled": settled, "simulated_s": 20.0, "wall_s": wall,
                "d_mean_m": d, "statics_error": abs(d / -0.5 - 1.0), "stopped": ""}

    rows = [r("native", 100.0, -0.5), r("fast", 5.0, -0.501), r("physx", 1.0, -0.3), r("mujoco", 0.5, -0.5, False)]
    rows[0]["reference"], rows[0]["statics_error"] = True, float("nan")  # as statics() writes it
    assert "quickest answer within 0.5% of native's is fast's, 5 s" in P.statics_markdown(rows)
    rows[1]["d_mean_m"], rows[1]["statics_error"] = -0.505, 0.01
    assert "quickest answer within 0.5% of native's is native's" in P.statics_markdown(rows)


def test_statics_runs_each_solver_until_settled_and_scores_it_against_native(tmp_path):
    """Plumbing at CI size: a 4x4 SJ sheet given 3 s does not settle, so no error is computed (NaN, not 0); the CSV
    is written as the runs finish, after the rows it was asked to keep."""
    rows = P.statics(("SJ",), 4, solvers=["fast-jacobi"], duration=3.0, out=tmp_path, keep=[{"case": "earlier"}])
    written = list(csv.DictReader(open(tmp_path / "statics.csv")))
    assert [w["case"] for w in written] == ["earlier", "SJ", "SJ"] and written[2]["solver"] == "fast-jacobi"
    assert [x["solver"] for x in rows] == ["native", "fast-jacobi"]
    assert all(x["simulated_s"] == pytest.approx(3.0, abs=0.02) and not x["settled"] for x in rows)
    assert all(math.isnan(x["statics_error"]) for x in rows)
    assert [x["reference"] for x in rows] == [True, False]


def test_a_killed_sweep_keeps_every_finished_case(tmp_path, monkeypatch):
    """precision.csv is rewritten as each case finishes, after the earlier sizes' rows: a run killed in its second
    case leaves the first case's rows and the kept ones. The runs are stand-ins (the CLI test runs real ones)."""
    from types import SimpleNamespace

    class Killed(Exception):
        pass

    def fake_trace(scene, setting, **_):
        if "cj" in scene.name.lower():
            raise Killed
        return SimpleNamespace(setting=setting)

    monkeypatch.setattr(P, "trace", fake_trace)
    monkeypatch.setattr(P, "reference", lambda *a, **k: SimpleNamespace(halving_change=0.0, substeps=1))
    monkeypatch.setattr(P, "row", lambda case, cells, tr, ref, duration: {"case": case, "cells": cells,
                                                                          "solver": tr.setting.solver, "error": 0.01})
    kept = [{"case": "SJ", "cells": 2, "solver": "native", "error": 0.02}]
    with pytest.raises(Killed):
        P.run(["SJ", "CJ"], 4, solvers=["native"], quick=True, out=tmp_path, keep=kept)
    rows = list(csv.DictReader(open(tmp_path / "precision.csv")))
    assert [(r["case"], r["cells"]) for r in rows][0] == ("SJ", "2")
    assert len(rows) > 1 and all((r["case"], r["cells"]) == ("SJ", "4") for r in rows[1:])


def test_a_settings_cost_is_its_least_disturbed_run(monkeypatch):
    """The cost is the least wall time of TIMING_REPEATS runs, the samples the first run's; a run that stopped early
    or took over REPEAT_BELOW_S is not repeated."""
    import numpy as np

    walls = []

    def fake_run(scene, setting, duration, device):
        wall, error = walls.pop(0)
        return P.Trace(setting, np.zeros(2), np.full(2, wall), np.zeros(2), wall, 0.0, 0.0, error)

    monkeypatch.setattr(P, "_run", fake_run)
    scene = P.case_scene("SJ", 4, duration=0.1)
    st = P.Setting("fast", "substeps=1", 0.01, {"scheme": "cg", "substeps": 1})
    walls[:] = [(3.0, ""), (1.0, ""), (2.0, "")]
    tr = P.trace(scene, st, repeats=3)
    assert tr.wall_s == 1.0 and tr.d_mean[0] == 3.0 and not walls  # the least wall, the first run's samples
    walls[:] = [(3.0, "stopped at t = 0.05 s: non-finite state"), (1.0, "")]
    assert P.trace(scene, st, repeats=3).wall_s == 3.0 and len(walls) == 1
    walls[:] = [(P.REPEAT_BELOW_S + 1, ""), (1.0, "")]
    assert P.trace(scene, st, repeats=3).wall_s == P.REPEAT_BELOW_S + 1 and len(walls) == 1


def test_the_fast_samples_are_the_states_positions():
    """The harness reads the fast solver's positions() alone (cheaper than states()); they are the states'."""
    pytest.importorskip("warp")
    import numpy as np

    import springmesh as sm

    model = sm.build(P.case_scene("SJ", 4, duration=0.1))
    fs = sm.Simulator(model, "fast").solver
    fs.advance(5)
    pos, st = fs.positions(), fs.states()[0]
    n = model.node_count
    assert np.array_equal(pos[:n], st.positions) and np.array_equal(pos[n:], st.body_positions)
    assert np.abs(st.positions - model.node_position).max() > 1e-4  # it moved: the comparison is not of rest states
