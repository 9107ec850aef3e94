"""benchmarks/native_dt_check.py --converge: when it stops halving the step, and the step-converged answers it writes
(read back by paper.native_reference)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

from springmesh.experiments import paper

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "native_dt_check.py"


@pytest.fixture
def tool():
    spec = importlib.util.spec_from_file_location("native_dt_check", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _answers(tool, monkeypatch, by_step):
    asked = []

    def run_native(joint, cells, load, cube, dt):
        asked.append(dt)
        return by_step[dt], True

    monkeypatch.setattr(tool, "run_native", run_native)
    return asked


def test_one_small_halving_is_not_convergence(tool, monkeypatch):
    """CJ 5x5 1 kg 1 m's measured answers: 0.07% from 0.01 to 0.005 s, then 0.33%; the halving goes on until two in
    a row move less than 0.1% (0.0025 -> 0.00125 -> 0.000625 s), and reports the larger of those two changes."""
    by_step = {0.01: 0.03988, 0.005: 0.03985, 0.0025: 0.03972, 0.00125: 0.03969, 0.000625: 0.03966, 0.0003125: 0.0}
    asked = _answers(tool, monkeypatch, by_step)
    row = tool.converge("CJ", 5, 1.0, 1.0, 0.01, 0.001, 0.0003)
    assert asked == [0.01, 0.005, 0.0025, 0.00125, 0.000625]
    assert row["dt_s"] == 0.000625 and row["d_mean_m"] == 0.03966
    assert row["halving_change"] == pytest.approx(max(1 - 0.03969 / 0.03972, 1 - 0.03966 / 0.03969))
    asked.clear()
    assert tool.converge("CJ", 5, 1.0, 1.0, 0.01, math.inf, 0.0003)["dt_s"] == 0.01 and asked == [0.01]


def test_a_scattering_answer_stops_at_the_smallest_step_and_its_file_reads_back(tool, monkeypatch, tmp_path):
    """An answer that keeps moving 0.2-0.4% per halving runs down to min_dt; write_step_file keeps what it is given
    with its change, and paper.native_reference reads it back over the protocol step's answer."""
    by_step = {0.01: 0.0880, 0.005: 0.0884, 0.0025: 0.0880, 0.00125: 0.0883}
    asked = _answers(tool, monkeypatch, by_step)
    row = tool.converge("SJ", 5, 1.0, 1.0, 0.01, 0.001, 0.001)
    assert asked == [0.01, 0.005, 0.0025, 0.00125] and row["halving_change"] > 0.003
    path = tmp_path / "step.csv"
    rows = [{**row, "joint": "SJ", "cells": 5, "load_kg": 1.0, "cube_m": 1.0},
            {"joint": "CJ", "cells": 5, "load_kg": 1.0, "cube_m": 2.0, "d_mean_m": 0.03921, "dt_s": 0.000625,
             "halving_change": 0.00066, "settled": 1}]
    tool.write_step_file(path, rows[1:])
    tool.write_step_file(path, [{**rows[1], "d_mean_m": 0.03922}])  # a case already there is replaced
    answers, notes = paper.step_reference(path.read_text())
    [ref] = answers.values()
    assert (ref.d_mean_m, ref.dt_s, ref.halving_change) == (0.03922, 0.000625, 0.00066)
    assert any("--converge" in n for n in notes)
    protocol = "# source: test\nCJ,original,5,1,2,0.04024,1\n"
    merged, _ = paper.native_reference(protocol, path.read_text())
    assert merged[paper.reference_key("CJ", "original", 5, 1.0, 2.0)].d_mean_m == 0.03922
