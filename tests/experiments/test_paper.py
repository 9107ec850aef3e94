"""The paper's protocol: its cases, the published data, the fits and the tables beside the published values."""

import dataclasses
import math
from datetime import datetime, timezone

import pytest

from springmesh.experiments import paper, report


def test_full_protocol_has_every_grid_load_cube_and_joint():
    cases = paper.protocol_cases()
    assert len(cases) == len(paper.GRIDS) * len(paper.LOADS_KG) * len(paper.CUBES_M) * 2 == 120
    c = next(c for c in cases if c.tags["grid"] == "40x40" and c.tags["cube_m"] == 4.0 and c.tags["joint"] == "CJ")
    s = c.scene
    assert s.mesh.cells == (40,
                            40) and s.mesh.spacing == pytest.approx(0.5) and s.mesh.nodes.radius == pytest.approx(0.5)
    assert s.links.law == "configurable" and s.bodies[0].size == (4.0, 4.0, 4.0)
    assert c.tags["grid_meaning"] == "cells"
    assert len({c.key for c in cases}) == 120


def test_quick_cases_are_a_subset_of_the_full_protocol():
    # so a full run after a quick one reuses the quick cases from the database
    full = {c.key for c in paper.protocol_cases()}
    assert {c.key for c in paper.protocol_cases(quick=True)} <= full


def test_published_tables_and_the_typo():
    pub = paper.published_cases()
    assert len(pub) == 40
    assert {p.joint for p in pub} == {"SJ", "CJ"}
    typos = paper.typos()
    assert len(typos) == 1 and "40x40" in typos[0] and "150.582" in typos[0] and "180.7" in typos[0]


def test_power_fit_recovers_known_laws():
    d = [0.1, 0.2, 0.4, 0.8]
    cubic = paper.power_fit([5.0 * x**3 for x in d], d)
    assert cubic["exponent_p"] == pytest.approx(3.0, abs=1e-9) and cubic["coefficient_a"] == pytest.approx(5.0)
    dead = paper.power_fit([200.0 * (x - 0.05) for x in d], d)  # a linear spring behind a 5 cm dead zone
    assert dead["affine_K_N_per_m"] == pytest.approx(200.0) and dead["affine_d0_m"] == pytest.approx(0.05)
    assert dead["exponent_p"] > 1.0  # K_eq = F/d grows with load


def test_point_load_variant_puts_the_weight_on_the_footprint_nodes():
    s = paper.variant_scene("point-load", "SJ", 20, 10.0, 4.0)
    assert not s.bodies and s.metrics.load is None
    (f,) = s.forces
    assert len(f.indices) == 25  # a 4 m cube on a 1 m grid covers 5 x 5 nodes
    assert f.force[1] * len(f.indices) == pytest.approx(-98.1)
    assert paper.variant_scene("no-dead-zone", "SJ", 10, 1.0).links.tolerance == 0.0
    with pytest.raises(ValueError, match="joint"):
        paper.paper_scene("XJ", 10, 1.0, 1.0)


def _rec(joint, cells, load, cube, d, settled=True, variant="original"):
    return {"key": f"{joint}{cells}{load}{cube}{variant}", "status": "ok", "joint": joint, "cells": cells,
            "grid": f"{cells}x{cells}", "load_kg": load, "cube_m": cube, "variant": variant, "role": "protocol",
            "d_mean_m": -d, "k_eq_N_per_m": load * 9.81 / d, "settled": settled}


def test_protocol_table_puts_the_published_value_and_difference_beside_ours():
    recs = [_rec("SJ", 20, 10.0, 1.0, 0.603 / 2), _rec("SJ", 20, 10.0, 2.0, 0.5, settled=False)]
    table = report.protocol_table(recs, "SJ")
    line_d = next(l for l in table.splitlines() if l.startswith("| 20x20 | D_mean"))
    assert "0.301 / 0.603 (-50%)" in line_d  # half the published deflection
    assert "0.500† / 0.605" in line_d  # not settled is flagged
    line_k = next(l for l in table.splitlines() if "150.6" in l)
    assert "‡" in table and "150.6" in line_k  # the typo row is marked


def test_load_table_means_and_growth():
    recs = [_rec("SJ", n, m, e, m * 9.81 / (100.0 * (1 + (m == 10.0)))) for n in (10, 20) for e in paper.CUBES_M
            for m in paper.LOADS_KG]
    rows = {s["load_kg"]: s for s in report.load_summary(recs, "SJ")}
    assert rows[1.0]["k_mean"] == pytest.approx(100.0) and rows[10.0]["k_mean"] == pytest.approx(200.0)
    assert rows[10.0]["delta_percent"] == pytest.approx(100.0) and rows[10.0]["cases"] == 8
    assert math.isclose(rows[5.0]["delta_percent"], 0.0, abs_tol=1e-9)


def test_a_cube_that_went_through_the_sheet_gets_no_k_eq():
    """A load-growth series where the heaviest cube ended carrying nothing (contact force 0 of its weight: it
    fell through): the table says so instead of K_eq = m g / |D_mean| with D_mean ~ 0, the fit leaves it out,
    and the findings name it. The other loads follow F = 50 N/m x d exactly, so the fit must return p = 1."""
    recs = []
    for load in (1.0, 2.0, 5.0, 10.0):
        r = _rec("CJ", 20, load, 1.0, load * 9.81 / 50.0, variant="no-limit")
        r.update(role="load-growth", load="cube", load_weight_N=load * 9.81, contact_force_N=load * 9.81)
        recs.append(r)
    gone = _rec("CJ", 20, 20.0, 1.0, 1e-36, settled=False, variant="no-limit")
    gone.update(role="load-growth", load="cube", load_weight_N=20 * 9.81, contact_force_N=0.0)
    recs.append(gone)
    assert report.fell_through(gone) and not report.fell_through(recs[0])
    series = report.load_growth(recs)[("CJ", "no-limit")]
    assert series["loads"] == [1.0, 2.0, 5.0, 10.0] and series["fell"] == [20.0]
    assert series["fit"]["exponent_p"] == pytest.approx(1.0, abs=1e-6)
    row = next(line for line in report.load_growth_table(recs).splitlines() if "no-limit" in line)
    assert "fell through" in row and "e+" not in row
    assert "under 20 kg the cube went through" in report.growth_findings(recs)


def _synthetic(factor: float, solver: str = "native", joints=("SJ", "CJ")):
    """Protocol records whose |D_mean| is the published one divided by `factor` (> 1: ours stiffer)."""
    recs = []
    for p in paper.published_cases():
        if p.joint not in joints:
            continue
        n = int(p.grid.split("x")[0])
        recs.append({"status": "ok", "joint": p.joint, "variant": "original", "cells": n, "grid": p.grid,
                     "cube_m": p.cube_m, "load_kg": 10.0, "d_mean_m": -p.d_mean_m / factor, "solver": solver,
                     "load": "cube", "load_weight_N": 98.1, "contact_force_N": 98.1})
    return recs


@pytest.mark.parametrize("factor,word", [(1.3, "stiffer"), (0.8, "softer"), (1.01, "agrees")])
def test_the_comparison_with_the_published_values_follows_the_numbers(factor, word):
    """Rows 20% softer than published must not read "stiffer" (the report used to print it whatever the data)."""
    text = report.explanations(_synthetic(factor))
    for joint in ("SJ", "CJ"):
        line = next(l for l in text.splitlines() if l.startswith(f"- **{joint} on native"))
        assert word in line, line
        others = {"stiffer", "softer", "agrees"} - {word}
        assert not any(o in line for o in others), line
    if word == "stiffer":
        assert "unity-original.md section 9" in text and f"{1.3:.2f}" in text
    if word == "softer":
        assert "does not explain this gap" in text


def test_the_size_of_the_gap_is_the_range_of_the_ratios():
    """Published D_mean / ours from 1.1 (50x50) to 1.5 (5x5): "stiffer by 1.10-1.50x" (it read 0.67-1.50x, the
    inverse of the largest ratio taken as the smallest); the same rows 1.1-1.5x deeper read "softer by 1.10-1.50x"."""
    by_grid = dict(zip(paper.GRIDS, (1.5, 1.4, 1.3, 1.2, 1.1)))

    def rows(up):
        out = []
        for r in _synthetic(1.0):
            f = by_grid[r["cells"]]
            out.append({**r, "d_mean_m": r["d_mean_m"] / f if up else r["d_mean_m"] * f})
        return out

    stiff = report.explanations(rows(True))
    assert "ours is stiffer** by 1.10-1.50x" in stiff and "widest on the 5x5 grid" in stiff
    soft = report.explanations(rows(False))
    assert "ours is softer** by 1.10-1.50x" in soft
    assert "ours is stiffer** by 1.30x" in report.explanations(_synthetic(1.3))


def test_a_physx_report_tells_the_physx_story():
    text = report.explanations(_synthetic(1.3, solver="physx"))
    assert "on physx" in text and "published values' engine" in text and "6/1 PGS" not in text


def test_growth_findings_follow_the_numbers():
    """The dead zone is named as the cause only when switching it off removes most of the growth."""
    def series(variant, k_at_1, k_at_10, joint="SJ"):
        return [{"status": "ok", "joint": joint, "variant": variant, "cells": 10, "cube_m": 1.0, "load_kg": kg,
                 "d_mean_m": -kg * 9.81 / k, "k_eq_N_per_m": k, "k_eq_1mm_N_per_m": k, "load": "cube",
                 "load_weight_N": kg * 9.81, "contact_force_N": kg * 9.81}
                for kg, k in ((1.0, k_at_1), (10.0, k_at_10))]

    most = report.growth_findings(series("original", 100.0, 150.0) + series("no-dead-zone", 100.0, 102.0))
    assert "accounts for 96% of the growth" in most
    little = report.growth_findings(series("original", 100.0, 150.0) + series("no-dead-zone", 100.0, 140.0))
    assert "less than half" in little and "accounts for 9" not in little


def test_results_csv_has_iso_times_and_the_engines_version():
    """finished_at was Unix seconds, and the fast solver's Warp version was left out of results.csv."""
    from datetime import datetime

    row = {"key": "k", "status": "ok", "error": None, "tags": {}, "params": {}, "metrics": {"d_mean_m": -0.1},
           "info": {"solver": "fast", "warp-lang": "1.20.1", "springmesh": "0.1.0"}, "scene": {"name": "s"},
           "finished_at": 1_800_000_000.0}
    rec = report.records([row])[0]
    assert datetime.fromisoformat(rec["finished_at"]).timestamp() == 1_800_000_000.0
    assert rec["warp-lang"] == "1.20.1" and "newton" in rec


def _answers(*rows):
    """A stored native reference as the packaged CSV holds it (paper.native_reference parses the text)."""
    text = "# source: measured by a test\n# joint,variant,cells,load_kg,cube_m,d_mean_m,settled\n" + "".join(
        f"{j},original,{n},{m:g},{e:g},{d},1\n" for j, n, m, e, d in rows)
    return paper.native_reference(text)


def test_the_reference_comparison_counts_what_the_numbers_show():
    """Two cases 0.2% and 1.0% off their stored answers: one within the 0.5% tolerance, the other listed as
    outside it with its difference; a case that fell through has no rest state and is said so."""
    ref = _answers(("CJ", 10, 10.0, 1.0, 0.5), ("CJ", 20, 10.0, 1.0, 1.0), ("CJ", 40, 10.0, 1.0, 1.2))
    recs = [_rec("CJ", 10, 10.0, 1.0, 0.5 * 1.002), _rec("CJ", 20, 10.0, 1.0, 1.0 * 0.99),
            _rec("CJ", 40, 10.0, 1.0, 1e-30)]
    recs[2].update(load="cube", load_weight_N=98.1, contact_force_N=0.0)
    for r, end in zip(recs, (100.0, 160.0, 170.0)):
        r.update(solver="fast", title=f"CJ {r['cells']}", wall_time_s=50.0,
                 finished_at=datetime.fromtimestamp(end, timezone.utc).isoformat())
    text = report.reference_comparison(recs, ref)
    assert "1 of 3 cases on fast are within 0.5%" in text and "1 has no rest state" in text
    assert "largest -1.00% (CJ 20)" in text
    assert "| CJ 20 | 0.9900 | 1.0000 | protocol's | -1.00% | yes |" in text
    assert "| CJ 40 | — | 1.2000 | protocol's | fell through |" in text
    assert "CJ 10 |" not in text  # within the tolerance: not listed
    assert "2.0 min from the first case's start" in text and "measured by a test" in text
    recs[1]["d_mean_m"] = -0.999
    assert "2 of 3 cases" in report.reference_comparison(recs, ref)


def test_a_step_converged_answer_replaces_the_protocol_steps():
    """Where the step-converged answers hold a case, a run is checked against theirs and the report says at which
    step; the other cases keep the protocol step's answer. The same run is inside the tolerance against one and
    outside against the other, so the comparison is the merged answer's."""
    protocol = "# source: protocol run\n" + "".join(
        f"CJ,original,{n},1,1,{d},1\n" for n, d in ((5, 0.0420), (10, 0.0612)))
    step = "# source: `native_dt_check --converge`\nCJ,original,5,1,1,0.0397,1,0.000625,0.0004\n"
    answers, notes = paper.native_reference(protocol, step)
    five, ten = (answers[paper.reference_key("CJ", "original", n, 1.0, 1.0)] for n in (5, 10))
    assert (five.d_mean_m, five.dt_s, five.halving_change) == (0.0397, 0.000625, 0.0004)
    assert (ten.d_mean_m, ten.dt_s) == (0.0612, None) and math.isnan(ten.halving_change)
    assert "Of them, 1 is converged in the step (`native_dt_check --converge`)." in notes
    assert paper.native_reference(protocol)[0][paper.reference_key("CJ", "original", 5, 1.0, 1.0)].d_mean_m == 0.0420
    recs = [_rec("CJ", 5, 1.0, 1.0, 0.0398), _rec("CJ", 10, 1.0, 1.0, 0.0612)]
    for r in recs:
        r.update(solver="fast", title=f"CJ {r['cells']}")
    merged = report.reference_comparison(recs, (answers, notes))
    assert "2 of 2 cases on fast are within 0.5%" in merged and "for 1 of the 2 compared here" in merged
    alone = report.reference_comparison(recs, paper.native_reference(protocol))
    assert "1 of 2 cases" in alone and "| CJ 5 | 0.0398 | 0.0420 | protocol's | -5.24% |" in alone
    recs[0]["d_mean_m"] = 0.0420
    assert "| CJ 5 | 0.0420 | 0.0397 | 0.000625 (converged) | +5.79% |" in report.reference_comparison(
        recs, (answers, notes))


def test_the_packaged_step_converged_answers_parse_and_are_finer_than_the_protocol_step():
    """Every packaged step-converged answer names a protocol case, a step below the protocol's and last halvings
    within what the tool keeps (0.25%, half the protocol's tolerance)."""
    merged, _ = paper.native_reference()
    answers = {k: r for k, r in merged.items() if r.dt_s is not None}
    protocol, _ = paper.native_reference(step_text="")
    assert answers and set(answers) <= set(protocol)
    for ref in answers.values():
        assert ref.dt_s < paper.DEFAULT_DT_S and ref.halving_change <= 0.0025 and ref.d_mean_m > 0


def test_a_native_run_writes_the_reference_it_is_checked_against():
    """reference_csv's text read back by paper.native_reference gives the same answers, keyed as the report looks
    them up; a run without a rest state (fell through) is left out."""
    recs = [_rec("SJ", 20, 5.0, 2.0, 0.2681, settled=False), _rec("CJ", 50, 10.0, 1.0, 1.4801)]
    gone = _rec("CJ", 20, 20.0, 1.0, 1e-30, variant="no-limit")
    gone.update(role="load-growth", load="cube", load_weight_N=196.2, contact_force_N=0.0)
    for r in (*recs, gone):
        r.update(solver="native", machine="test cpu")
    answers, notes = paper.native_reference(report.reference_csv([*recs, gone], command="springmesh x"))
    assert set(answers) == {paper.reference_key("SJ", "original", 20, 5.0, 2.0),
                            paper.reference_key("CJ", "original", 50, 10.0, 1.0)}
    sj = answers[paper.reference_key("SJ", "original", 20, 5, 2)]
    assert sj.d_mean_m == pytest.approx(0.2681) and not sj.settled
    assert any("springmesh x" in n for n in notes) and any("test cpu" in n for n in notes)
    assert "nothing to compare" in report.reference_comparison([_rec("SJ", 5, 1.0, 1.0, 0.1)], ({}, []))


def test_relaxation_is_part_of_a_cases_identity_and_spares_a_scene_without_a_cube():
    """A relaxed case is another case (its own database row); its updates drag every node, and the cube where the
    scene has one (the point-load variants carry the load as forces)."""
    plain, relaxed = paper.protocol_cases(["CJ"], quick=True)[0], paper.protocol_cases(["CJ"], quick=True,
                                                                                        relax=True)[0]
    assert plain.scene == relaxed.scene and plain.key != relaxed.key and plain.relax is None
    assert relaxed.relax["after_s"] == paper.RELAX_AFTER_S
    assert relaxed.relax["updates"]["bodies.cube.drag"] == paper.RELAX_DRAG_PER_S
    assert relaxed.with_solver("fast").relax == relaxed.relax
    point = next(c for c in paper.load_growth_cases(["CJ"], relax=True) if c.tags["variant"] == "point-load")
    assert "bodies.cube.drag" not in point.relax["updates"] and not point.scene.bodies
    point.scene.with_updates(point.relax["updates"])  # applies: no key names a missing body


@pytest.mark.slow
def test_a_relaxed_case_rests_at_the_stored_answer_and_a_drag_from_the_start_does_not():
    """The 20x20 CJ sheet under the 10 kg, 1 m cube on fast: relaxed after the protocol's 10 s it settles long before
    the undamped run's 70 s and rests within the 0.5% tolerance of the stored native answer (0.05% when measured).
    The same drag from t = 0 damps the first swings, while static friction is still setting where the nodes under
    the cube rest: it settled 2.3% shallower. The test holds the second outside 1%, so that the first's agreement
    is the delay's doing, not a drag too weak to matter."""
    pytest.importorskip("warp")
    from springmesh.experiments import runner

    [case] = [c for c in paper.protocol_cases(["CJ"], relax=True)
              if (c.tags["cells"], c.tags["load_kg"], c.tags["cube_m"]) == (20, 10.0, 1.0)]
    ref = paper.native_reference()[0][paper.reference_key("CJ", "original", 20, 10.0, 1.0)].d_mean_m
    rows = {}
    for after in (paper.RELAX_AFTER_S, 0.0):
        relaxed = dataclasses.replace(case, solver="fast", relax={**case.relax, "after_s": after})
        row = runner.run_case(runner.payload(relaxed, save_state=False))
        assert row["status"] == "ok" and row["metrics"]["settled"], row["error"]
        rows[after] = row
    late, early = rows[paper.RELAX_AFTER_S], rows[0.0]
    assert late["info"]["relaxed_from_s"] == pytest.approx(paper.RELAX_AFTER_S)
    assert late["metrics"]["settle_time_s"] < 30.0
    assert abs(late["metrics"]["d_mean_m"]) == pytest.approx(ref, rel=paper.REFERENCE_TOLERANCE)
    assert abs(abs(early["metrics"]["d_mean_m"]) / ref - 1) > 0.01


def test_a_cube_narrower_than_the_spacing_runs_at_the_divided_step():
    """wedged_divisor divides the step of exactly the cases whose cube is narrower than the node spacing (20 m /
    cells): on the full protocol the 5x5 grids' 1 and 2 m cubes and the 10x10 grids' 1 m cube, 18 of 120."""
    plain = paper.protocol_cases()
    divided = paper.protocol_cases(wedged_divisor=10)
    assert [c.tags["title"] for c in plain] == [c.tags["title"] for c in divided]
    steps = {c.tags["title"]: c.scene.simulation.dt for c in divided}
    small = {t for t, dt in steps.items() if dt == pytest.approx(paper.DEFAULT_DT_S / 10)}
    assert len(small) == 18 and all(dt == paper.DEFAULT_DT_S for t, dt in steps.items() if t not in small)
    assert "CJ 5x5 1 kg 2 m" in small and "CJ 5x5 1 kg 4 m" not in small  # 4 m = the spacing: rests on a face
    assert "SJ 10x10 5 kg 1 m" in small and "SJ 10x10 5 kg 2 m" not in small
    assert all(c.scene.simulation.dt == paper.DEFAULT_DT_S for c in plain)
    assert paper.protocol_cases(["CJ"], dt=None, wedged_divisor=10)[0].scene.simulation.dt == 0.01  # the preset's
    assert paper.wedged_divisor("fast") == paper.WEDGED_STEP_DIVISOR and paper.wedged_divisor("native") == 1.0


def test_the_relaxation_note_counts_the_rows():
    recs = [_rec("CJ", 10, 10.0, 1.0, 0.5), _rec("CJ", 20, 10.0, 1.0, 1.0), _rec("CJ", 40, 10.0, 1.0, 1.2)]
    assert report.relaxation_note(recs) == ""
    for r in recs[1:]:
        r.update(relax_after_s=10.0, relax_drag_per_s=2.0, relax_fast="3 substeps of 7 CG iterations")
    recs[2]["relaxed_from_s"] = 10.0
    text = report.relaxation_note(recs)
    assert text.startswith("2 of 3 cases ran under dynamic relaxation") and "1 of them, not at rest after 10 s" in text
    assert "drag of 2/s" in text and "1 settled before" in text and "3 substeps of 7 CG iterations" in text


@pytest.mark.slow
def test_a_relaxed_case_whose_nodes_jitter_settles_once_its_answer_stops_moving():
    """The 20x20 CJ sheet under the 5 kg, 8 m cube on fast: relaxing on 2 substeps of 10 CG iterations, a few nodes
    under the cube's edge keep jittering at about 2e-4 m/s (the speed threshold is 1e-4), so judged by speeds and
    residuals it ran its whole 180 s unsettled. The relaxation judges rest by the answer instead (settle test
    "drift"): it settles within 30 s, within the 0.5% tolerance of the stored native answer."""
    pytest.importorskip("warp")
    from springmesh.experiments import runner

    [case] = [c for c in paper.protocol_cases(["CJ"], relax=True)
              if (c.tags["cells"], c.tags["load_kg"], c.tags["cube_m"]) == (20, 5.0, 8.0)]
    assert case.relax["updates"]["simulation.settle.test"] == "drift"
    ref = paper.native_reference()[0][paper.reference_key("CJ", "original", 20, 5.0, 8.0)].d_mean_m
    rows = {}
    for test in ("drift", "residual"):
        updates = {**case.relax["updates"], "simulation.settle.test": test}
        relaxed = dataclasses.replace(case, solver="fast", relax={**case.relax, "updates": updates})
        rows[test] = runner.run_case(runner.payload(relaxed, save_state=False))
    drift, residual = rows["drift"]["metrics"], rows["residual"]["metrics"]
    assert drift["settled"] and drift["settle_time_s"] < 30.0
    assert abs(drift["d_mean_m"]) == pytest.approx(ref, rel=paper.REFERENCE_TOLERANCE)
    assert not residual["settled"] and residual["max_speed_m_per_s"] > 1e-4


def test_the_report_header_counts_each_time_step_the_cases_ran_at(tmp_path):
    """The protocol runs its wedged cases at a tenth of the step: the header named the first row's step alone
    (dt 0.005 s for a run of 102 cases at 0.05 s), where it must say each with its count."""
    def row(key, dt):
        return {"key": key, "status": "ok", "error": None, "tags": {}, "params": {}, "metrics": {"d_mean_m": -0.1},
                "info": {"solver": "fast", "dt_s": dt, "springmesh": "0.1.0", "git_commit": "abc"},
                "scene": {"name": key}, "finished_at": 1_800_000_000.0}

    rows = [row("wedged", 0.005)] + [row(f"c{k}", 0.05) for k in range(3)]
    report.write_report(rows, tmp_path, title="t", paper_tables=False)
    header = (tmp_path / "report.md").read_text()
    assert "dt 0.05 s (3 cases), 0.005 s (1 case)" in header and "Solver fast," in header
    report.write_report(rows[1:], tmp_path, title="t", paper_tables=False)
    assert "Solver fast, dt 0.05 s;" in (tmp_path / "report.md").read_text()
