"""Running cases into the results database: physics of the results, resuming after an interrupt,
failed cases, and the same rows from a Dask cluster as from a local run."""

import os

import pytest

from springmesh.experiments import runner
from springmesh.experiments.store import ResultStore
from springmesh.experiments.sweep import Case, load_sweep


def _metrics(store):
    return {r["key"]: r["metrics"] for r in store.rows()}


def test_sweep_results_follow_the_linear_law(sweep_file, tmp_path):
    # Zero-length springs on point nodes: the static sheet is linear, so D_mean ~ F / k exactly.
    # 1e-3 relative: the settle test stops once the residual force is 1e-4 of the load.
    cases = load_sweep(sweep_file).cases()
    with ResultStore(tmp_path / "r.sqlite") as store:
        counts = runner.execute(cases, store, progress=False)
        assert counts == {"ran": 6, "skipped": 0, "failed": 0}
        by = {(r["scene"]["links"]["stiffness"],
               r["scene"]["forces"][0]["force"][1]): r["metrics"] for r in store.rows()}
    assert all(m["settled"] for m in by.values())
    unit = by[(10.0, -1.0)]["d_mean_m"] * 10.0  # D_mean * k / F
    assert unit < 0
    for (k, f), m in by.items():
        assert m["d_mean_m"] * k / -f == pytest.approx(unit, rel=1e-3)


def test_an_interrupt_keeps_finished_cases_and_a_rerun_runs_only_the_rest(sweep_file, tmp_path, monkeypatch):
    cases = load_sweep(sweep_file).cases()
    real = runner.run_case
    calls = []

    def interrupted_on_third(p):
        calls.append(p["key"])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(p)

    monkeypatch.setattr(runner, "run_case", interrupted_on_third)
    with ResultStore(tmp_path / "r.sqlite") as store:
        with pytest.raises(KeyboardInterrupt):
            runner.execute(cases, store, progress=False)
    with ResultStore(tmp_path / "r.sqlite") as store:  # reopened, as a new process would
        assert len(store.rows()) == 2
        monkeypatch.setattr(runner, "run_case", real)
        counts = runner.execute(cases, store, progress=False)
        assert counts == {"ran": 4, "skipped": 2, "failed": 0}
        resumed = _metrics(store)
    with ResultStore(tmp_path / "ref.sqlite") as ref:
        runner.execute(cases, ref, progress=False)
        reference = _metrics(ref)
    drop = {"wall_time_s"}
    assert {k: {n: v for n, v in m.items() if n not in drop} for k, m in resumed.items()} == \
           {k: {n: v for n, v in m.items() if n not in drop} for k, m in reference.items()}


def test_a_failed_case_is_recorded_and_the_sweep_goes_on(sweep_file, tmp_path):
    cases = load_sweep(sweep_file).cases()[:2]
    bad = cases[0].scene.with_updates({"forces.0.indices": [9999], "name": "bad-index"})
    cases.insert(1, Case(scene=bad))
    with ResultStore(tmp_path / "r.sqlite") as store:
        counts = runner.execute(cases, store, progress=False)
        assert counts == {"ran": 3, "skipped": 0, "failed": 1}
        failed = [r for r in store.rows() if r["status"] == "failed"]
        assert len(failed) == 1 and "9999" in failed[0]["error"]
        assert runner.execute(cases, store, progress=False)["ran"] == 0  # failed counts as finished...
        assert runner.execute(cases, store, progress=False, retry_failed=True)["ran"] == 1  # ...unless retried


def test_dask_local_cluster_gives_the_same_rows_as_a_local_run(sweep_file, tmp_path):
    pytest.importorskip("dask.distributed")
    cases = load_sweep(sweep_file).cases()[:4]
    with ResultStore(tmp_path / "local.sqlite") as a, ResultStore(tmp_path / "dask.sqlite") as b:
        runner.execute(cases, a, progress=False)
        counts = runner.execute(cases, b, executor="dask", workers=2, progress=False)
        assert counts["ran"] == 4
        pids = {r["info"]["pid"] for r in b.rows()}
        local, remote = _metrics(a), _metrics(b)
    assert pids and os.getpid() not in pids  # the cases ran in the cluster's worker processes, not here
    drop = {"wall_time_s"}
    assert {k: {n: v for n, v in m.items() if n not in drop} for k, m in local.items()} == \
           {k: {n: v for n, v in m.items() if n not in drop} for k, m in remote.items()}


def test_process_pool_gives_the_same_rows(sweep_file, tmp_path):
    cases = load_sweep(sweep_file).cases()[:2]
    with ResultStore(tmp_path / "a.sqlite") as a, ResultStore(tmp_path / "b.sqlite") as b:
        runner.execute(cases, a, progress=False)
        runner.execute(cases, b, workers=2, progress=False)
        assert {k: m["d_mean_m"] for k, m in _metrics(a).items()} == {k: m["d_mean_m"] for k, m in _metrics(b).items()}


def test_fast_cases_of_one_shape_run_batched_and_match_one_by_one(sweep_file, tmp_path):
    """batch = 6 puts the six cases (one mesh shape) in one fast launch: same rows as running them one by one.

    The batch checks rest every hold / 10 s instead of every step, so a case may stop up to that much
    later; a settled sheet no longer moves, so D_mean agrees to 1e-4 relative.
    """
    pytest.importorskip("warp")
    cases = [c.with_solver("fast") for c in load_sweep(sweep_file).cases()]
    with ResultStore(tmp_path / "one.sqlite") as store:
        runner.execute(cases, store, progress=False)
        alone = {r["key"]: r for r in store.rows()}
    with ResultStore(tmp_path / "batch.sqlite") as store:
        counts = runner.execute(cases, store, progress=False, batch=6)
        together = {r["key"]: r for r in store.rows()}
    assert counts["ran"] == 6 and counts["failed"] == 0
    assert set(alone) == set(together)
    for key, row in together.items():
        assert row["info"]["batch"] == 6 and row["metrics"]["settled"]
        assert row["metrics"]["d_mean_m"] == pytest.approx(alone[key]["metrics"]["d_mean_m"], rel=1e-4)
    # the cases differ, so the agreement is not one number repeated: D_mean ~ F / k takes 4 values over the 6 cases
    ratios = {r["scene"]["forces"][0]["force"][1] / r["scene"]["links"]["stiffness"] for r in together.values()}
    assert len({round(r["metrics"]["d_mean_m"], 5) for r in together.values()}) == len(ratios) == 4


def test_batches_run_in_the_worker_pool_and_give_the_rows_of_one_process(sweep_file, tmp_path):
    """workers = 2 with batch = 3: the six cases go to the pool as two launches of three, and every row is the one
    the same batches give run in this process (a batch is deterministic on the CPU)."""
    pytest.importorskip("warp")
    cases = [c.with_solver("fast") for c in load_sweep(sweep_file).cases()]
    with ResultStore(tmp_path / "here.sqlite") as store:
        runner.execute(cases, store, progress=False, batch=3)
        here = {r["key"]: r for r in store.rows()}
    with ResultStore(tmp_path / "pool.sqlite") as store:
        counts = runner.execute(cases, store, progress=False, batch=3, workers=2)
        pool = {r["key"]: r for r in store.rows()}
    assert counts == {"ran": 6, "skipped": 0, "failed": 0} and set(here) == set(pool)
    for key, row in pool.items():
        assert row["info"]["batch"] == 3
        assert row["metrics"]["d_mean_m"] == here[key]["metrics"]["d_mean_m"]
        assert row["metrics"]["steps"] == here[key]["metrics"]["steps"]


def test_a_batch_that_cannot_be_built_warns_and_records_why(sweep_file):
    """Two mesh shapes cannot share one fast launch: both cases still run, one by one, and each row says why,
    with a warning, instead of a silent fallback."""
    pytest.importorskip("warp")
    cases = [c.with_solver("fast") for c in load_sweep(sweep_file).cases()[:2]]
    cases[1] = Case(scene=cases[1].scene.with_updates({"mesh.cells": [4, 4], "forces.0.indices": [12]}), solver="fast",
                    params=cases[1].params, tags=cases[1].tags)
    with pytest.warns(RuntimeWarning, match="one by one"):
        rows = runner.run_batch([runner.payload(c, save_state=False) for c in cases])
    assert [r["status"] for r in rows] == ["ok", "ok"]
    for row in rows:
        assert row["info"]["batch_error"] and "batch" not in row["info"]


def test_a_batch_of_scenes_judged_by_drift_runs_one_by_one_and_says_why(sweep_file):
    """A batch judges rest by speeds and residuals only: scenes whose settle test is "drift" run alone, warned."""
    pytest.importorskip("warp")
    cases = [c.with_solver("fast") for c in load_sweep(sweep_file).cases()[:2]]
    cases = [Case(scene=c.scene.with_updates({"simulation.settle.test": "drift"}), solver="fast", params=c.params,
                  tags=c.tags) for c in cases]
    with pytest.warns(RuntimeWarning, match="one by one"):
        rows = runner.run_batch([runner.payload(c, save_state=False) for c in cases])
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all("drift" in r["info"]["batch_error"] for r in rows)


def test_every_solver_and_peer_result_carries_its_engines_version():
    """A benchmark row of each solver and peer names the version of the package behind it (the Newton peers'
    rows once carried none: the precision sweep looked up 'newton', and newton-xpbd had no entry)."""
    from importlib.util import find_spec

    from springmesh.benchmarks.precision import SOLVERS

    for solver in SOLVERS:
        if solver == "native":
            continue
        dist = runner.ENGINE_PACKAGES[solver]
        if find_spec(dist.replace("-lang", "")) is None:
            continue  # the extra is not installed here
        assert runner.versions(solver).get(dist), solver
