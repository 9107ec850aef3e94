"""`springmesh experiment pads`: the paper's two pad claims, their verdicts computed from the numbers."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from springmesh.experiments import pads


def _press(variant, test, force, past=(-1.0, -1.0, -1.5), cost=1.0):
    return {"status": "ok", "tags": {"variant": variant, "test": test, "cells": 4}, "info": {"solver": "fast"},
            "metrics": {"depth_m": [0.5, 1.5], "force_N": [force / 3, force], "settled": [True, True],
                        "past_layers_m": [list(past), list(past)], "wall_s_per_sim_s": 2 * cost,
                        "step_s": cost * 1e-3 if test == "press-punch" else float("nan")}}


def _shear(variant, force, tilt=3.0):
    return {"status": "ok", "tags": {"variant": variant, "test": "shear", "cells": 4}, "info": {"solver": "fast"},
            "metrics": {"offset_m": [0.25, 0.5], "lateral_force_N": [force, 1.2 * force], "settled": [True, True],
                        "tilt_deg": [tilt, 2 * tilt], "layer_shift_m": [[0.1, 0.05, 0.0]] * 2}}


@pytest.mark.parametrize("v2_force, v3_force, verdict1, verdict2", [(150.0, 200.0, "holds", "holds"),
                                                                    (105.0, 105.0, "does not hold", "does not hold")])
def test_the_verdicts_follow_the_numbers(v2_force, v3_force, verdict1, verdict2):
    """The same report fed rows on either side of the 10% margin says opposite things, with the numbers it used."""
    rows = [_press("V1", "press-sphere", 100.0), _press("V2", "press-sphere", v2_force),
            _press("V1", "press-punch", 100.0, cost=1.0), _press("V2", "press-punch", v2_force, cost=1.5),
            _shear("V2", 100.0), _shear("V3-SJ", v3_force)]
    found = pads.findings(rows)
    assert found[0].startswith(f"Claim 1 (press-sphere): {verdict1} here.")
    assert f"{v2_force:.4g} N against V1's 100 N" in found[0]
    assert found[1].startswith(f"Claim 1 (press-punch): {verdict1} here.")
    assert found[2].startswith(f"Claim 2 (shear): {verdict2} here.")
    assert found[-1].startswith("Colliders on every layer cost 1.5x the wall time per step")
    assert "not measured" in pads.findings(rows[:2] + rows[4:])[-1]


def test_an_indenter_through_a_layer_counts_for_the_claim():
    """V1 with the sphere past its top layer (positive past_layers_m) and V2 holding it: the claim holds even at
    equal force."""
    rows = [_press("V1", "press-sphere", 100.0, past=(0.2, -0.5, -1.5)), _press("V2", "press-sphere", 100.0)]
    assert "holds here. At 1.5 m the indenter is through 1 layer(s) of V1 and 0 of V2" in pads.findings(rows)[0]


def test_bad_variant_names_the_choices():
    with pytest.raises(Exception, match="V1, V2, V3-SJ, V3-CJ"):
        pads.cases(4, variants=["V4"])


def test_experiment_pads_runs_stores_and_resumes(tmp_path):
    """End to end at CI size: four cases run and stored, the report and CSV written; the same command again runs
    nothing and writes the same verdicts from the database."""
    out = tmp_path / "pads"
    cmd = [sys.executable, "-m", "springmesh", "experiment", "pads", "--cells", "3", "--hold", "0.3", "--variants",
           "V1,V2", "--tests", "press-punch,shear", "--out", str(out)]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stderr[-3000:]
    assert "ran 4 cases (0 failed)" in first.stderr
    report = (out / "report.md").read_text()
    assert "Claim 1 (press-punch):" in report and "| V1 |" in report
    rows = list(csv.DictReader(open(out / "pads.csv")))
    assert {(r["variant"], r["test"]) for r in rows} == {("V1", "press-punch"), ("V2", "press-punch"),
                                                         ("V1", "shear"), ("V2", "shear")}
    assert len([r for r in rows if r["test"] == "press-punch"]) == 2 * len(pads.PRESS_DEPTHS)
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "ran 0 cases (0 failed), skipped 4" in again.stderr
    assert again.stdout.split("wrote")[0] == first.stdout.split("wrote")[0]
