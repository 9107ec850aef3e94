"""Run cases (one by one, in local processes, or on a Dask cluster) into a ResultStore.

`run_case` is a pure function of a plain-dict payload, so it can travel to a worker process or a
Dask worker; only the client writes the database, one row as each case finishes.
"""

from __future__ import annotations

import io
import json
import os
import platform
import subprocess
import time
import traceback
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, Callable, Iterable, Literal

import numpy as np

from ..grippers import all_bodies
from ..simulation import SOLVER_PACKAGES
from .store import ResultStore
from .sweep import Case

Executor = Literal["local", "dask"]


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


ENGINE_PACKAGES = {**{solver: dist for solver, (_, dist) in SOLVER_PACKAGES.items()}, "fast-jacobi": "warp-lang",
                   "newton-semi": "newton", "newton-xpbd": "newton", "newton-vbd": "newton"}
"""The package whose version stands behind each solver's (and benchmark peer's) results."""
VERSION_KEYS = ("springmesh", "numpy", "scipy", "python", *dict.fromkeys(ENGINE_PACKAGES.values()))
"""Every version a result row's info can carry, in the order results.csv lists them."""


def versions(solver: str = "native") -> dict[str, str]:
    """Package versions behind a result: springmesh, NumPy, SciPy, Python, and the engine a solver uses."""
    import scipy

    from .. import __version__

    out = {
        "springmesh": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
        "python": platform.python_version(),
    }
    engine = ENGINE_PACKAGES.get(solver)
    if engine:
        from importlib.metadata import PackageNotFoundError, version

        try:
            out[engine] = version(engine)
        except PackageNotFoundError:
            out[engine] = "not installed"
    return out


def git_commit() -> str | None:
    """The source checkout's commit (None for an installed wheel)."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).parent)
        if out.returncode:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, timeout=5, cwd=Path(__file__).parent).stdout.strip()
        return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def centre_profile(model, state) -> tuple[list[float], list[float]]:
    """Vertical displacement along the line through the load's centre, parallel to x: (x [m], dy [m])."""
    from .. import metrics

    rest = model.node_position
    z0 = state.body_positions[model.load_index, 2] if model.load_index >= 0 else rest[:, 2].mean()
    dz = np.abs(rest[:, 2] - z0)
    on_line = dz <= dz.min() + 1e-9
    dy = metrics.displacement(model, state)
    order = np.argsort(rest[on_line, 0])
    return rest[on_line, 0][order].tolist(), dy[on_line][order].tolist()


def payload(case: Case, save_state: bool = True) -> dict[str, Any]:
    return {
        "key": case.key, "label": case.label, "scene": case.scene.model_dump(mode="json"), "solver": case.solver,
        "params": case.params, "tags": case.tags, "save_state": save_state, "relax": case.relax,
    }


def _new_row(p: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {k: p[k] for k in ("key", "label", "params", "tags", "scene")}
    row["info"] = {"solver": p["solver"], **versions(p["solver"]), "machine": cpu_model(), "host": platform.node(),
                   "pid": os.getpid()}
    return row


def _fill_row(row: dict[str, Any], p: dict[str, Any], model, state, *, settled: bool, settle_time, steps: int,
              wall_time: float, residual_force: float, max_speed: float, error: str | None) -> None:
    """Write a finished run's metrics (and its state, if asked) into a result row."""
    from .. import metrics

    m = metrics.summary(model, state)
    m.update(
        settled=settled, settle_time_s=settle_time, steps=steps, wall_time_s=wall_time,
        residual_force_N=residual_force, max_speed_m_per_s=max_speed,
        nodes=model.node_count, frozen_nodes=int(model.node_frozen.sum()), links=model.link_count,
    )
    if model.load_index >= 0:
        m["profile_x_m"], m["profile_dy_m"] = centre_profile(model, state)
    row["metrics"] = m
    row["status"] = "failed" if error else "ok"
    row["error"] = error
    if p.get("save_state"):
        buf = io.BytesIO()
        state.save(buf, frozen=model.node_frozen)
        row["state_npz"] = buf.getvalue()


def _failed(row: dict[str, Any], err: Exception, wall_time: float) -> None:
    row["status"] = "failed"
    row["error"] = f"{type(err).__name__}: {err}"
    row["metrics"] = {"wall_time_s": wall_time}
    row["info"]["traceback"] = traceback.format_exc(limit=5)


def run_case(p: dict[str, Any]) -> dict[str, Any]:
    """(payload) -> result row; a failure becomes a row with status "failed", never an exception.

    KeyboardInterrupt is re-raised so that an interrupted case is not recorded (it reruns next time).
    """
    from ..build import build
    from ..scene import scene_from_dict
    from ..simulation import Simulator

    row = _new_row(p)
    t0 = time.perf_counter()
    try:
        scene = scene_from_dict(p["scene"], source=p["label"])
        row["info"]["dt_s"] = scene.simulation.dt
        model = build(scene)
        relax = p.get("relax")
        first = Simulator(model, solver=p["solver"]).run(relax["after_s"] if relax else None)
        result, steps, wall = first, first.steps, first.wall_time
        if relax and not (first.settled or first.error or first.interrupted):
            # dynamic relaxation: the rest of the run from the same state, with the scene's relaxation updates
            model = build(scene.with_updates(relax["updates"]))
            sim = Simulator(model, solver=p["solver"])
            sim.set_state(first.state)
            result = sim.run(scene.simulation.duration - first.state.time)
            steps, wall = steps + result.steps, wall + result.wall_time
            row["info"]["relaxed_from_s"] = first.state.time
        if result.interrupted:
            raise KeyboardInterrupt
        _fill_row(row, p, model, result.state, settled=result.settled, settle_time=result.settle_time,
                  steps=steps, wall_time=wall, residual_force=result.residual_force,
                  max_speed=result.max_speed, error=result.error)
    except KeyboardInterrupt:
        raise
    except Exception as err:  # noqa: BLE001 - any failure of one case is recorded, the sweep goes on
        _failed(row, err, time.perf_counter() - t0)
    row["finished_at"] = time.time()
    return row


def run_batch(payloads: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """(payloads of fast-solver cases of one shape) -> their rows, all run in one FastSolver launch.

    Each scene is judged at rest on its own (the Simulator's criteria: speed and static residual held
    for `hold` s) and its row takes the state of that moment; the batch runs until every scene has
    settled or the longest duration is reached. A batch that cannot be built (shapes differ, an
    unsupported feature) falls back to running its cases one by one, so every case still gets a row; the
    reason is warned about and recorded in each row's info["batch_error"].
    """
    from ..build import build
    from ..scene import scene_from_dict
    from ..solvers.fast import FastSolver
    from .batch import BatchRun

    t0 = time.perf_counter()
    try:
        models = [build(scene_from_dict(p["scene"], source=p["label"])) for p in payloads]
        if any(mm.settle.test != "residual" for mm in models):
            raise ValueError("a batch judges rest by speeds and residuals; simulation.settle.test = 'drift' runs alone")
        solver = FastSolver(models)
    except Exception as err:  # noqa: BLE001 - one by one instead, each failure recorded on its own row
        reason = f"{type(err).__name__}: {err}"
        warnings.warn(f"{len(payloads)} cases could not run as one fast-solver batch ({reason}); running them one by "
                      "one", RuntimeWarning, stacklevel=2)
        rows = [run_case(p) for p in payloads]
        for row in rows:
            row["info"]["batch_error"] = reason
        return rows
    results = BatchRun(solver).run()
    wall = time.perf_counter() - t0
    rows = []
    for p, model, res in zip(payloads, models, results):
        row = _new_row(p)
        row["info"]["dt_s"] = model.dt
        row["info"]["batch"] = len(payloads)
        _fill_row(row, p, model, res.state, settled=res.settled, settle_time=res.settle_time, steps=res.steps,
                  wall_time=wall, residual_force=res.residual_force, max_speed=res.max_speed, error=res.error)
        row["finished_at"] = time.time()
        rows.append(row)
    return rows


class _Sink:
    """Writes each finished row: the database first, then the state file."""

    def __init__(self, store: ResultStore, state_dir: Path | None, on_row: Callable[[dict], None] | None):
        self.store, self.state_dir, self.on_row = store, state_dir, on_row
        self.commit = git_commit()

    def __call__(self, row: dict) -> None:
        blob = row.pop("state_npz", None)
        row["info"]["git_commit"] = self.commit
        self.store.put(row)
        if blob is not None and self.state_dir is not None:
            self.state_dir.mkdir(parents=True, exist_ok=True)
            (self.state_dir / f"{row['key']}.npz").write_bytes(blob)
        if self.on_row is not None:
            self.on_row(row)


def execute(
    cases: Iterable[Case],
    store: ResultStore,
    *,
    executor: Executor = "local",
    workers: int = 1,
    scheduler: str | None = None,
    state_dir: Path | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    on_row: Callable[[dict], None] | None = None,
    batch: int = 0,
) -> dict[str, int]:
    """Run every case not yet in `store`; returns {"ran", "skipped", "failed"}.

    local, workers = 1: in this process. local, workers > 1: a process pool. dask: the cluster at
    `scheduler` (tcp://HOST:PORT), or a LocalCluster with `workers` workers when none is given.
    batch > 1 (fast-solver cases, local executor): up to `batch` cases of one shape share one launch, and with
    workers > 1 the launches run in the process pool.
    """
    cases = list(cases)
    unique = {c.key: c for c in cases}
    done = store.done_keys(include_failed=not retry_failed)
    todo = [c for k, c in unique.items() if k not in done]
    counts = {"ran": 0, "skipped": len(unique) - len(todo), "failed": 0}
    sink = _Sink(store, state_dir, on_row)
    bar = _Bar(len(todo), enabled=progress and bool(todo))

    def finish(row):
        sink(row)
        counts["ran"] += 1
        counts["failed"] += row["status"] != "ok"
        bar.advance(row)

    try:
        if not todo:
            return counts
        if executor == "dask":
            _run_dask(todo, finish, workers, scheduler)
            return counts
        # a unit of work is one case, or (batch > 1) one group of same-shape fast cases in one launch
        units = [([payload(c) for c in group], group) for group in (batches(todo, batch) if batch > 1 else
                                                                     [[c] for c in todo])]
        if workers > 1:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                pending = {pool.submit(_run_unit, payloads) for payloads, _ in units}
                try:
                    while pending:
                        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                        for f in finished:
                            for row in f.result():
                                finish(row)
                except KeyboardInterrupt:
                    for f in pending:
                        f.cancel()
                    raise
        else:
            for payloads, group in units:
                for c in group:
                    bar.start(c)
                for row in _run_unit(payloads):
                    finish(row)
    finally:
        bar.close()
    return counts


def _run_unit(payloads: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One case alone, or a group of them as one fast-solver batch -> their rows."""
    return run_batch(payloads) if len(payloads) > 1 else [run_case(payloads[0])]


def batches(cases: list[Case], size: int) -> list[list[Case]]:
    """Cases grouped for run_batch: fast-solver cases of one shape, at most `size` a group; others alone."""
    groups: dict[Any, list[Case]] = {}
    out: list[list[Case]] = []
    for c in cases:
        if c.solver != "fast" or c.relax is not None:  # a relaxed case changes its scene mid-run: alone
            out.append([c])
            continue
        sc = c.scene
        mesh = {k: v for k, v in sc.mesh.model_dump(mode="json").items() if k not in ("spacing", "size", "nodes")}
        shape = json.dumps([mesh, [b.shape for b in all_bodies(sc)], sc.simulation.dt], sort_keys=True)
        groups.setdefault(shape, []).append(c)
    for g in groups.values():
        out += [g[i:i + size] for i in range(0, len(g), size)]
    return out


def dask_client(workers: int, scheduler: str | None):
    """(client, cluster or None): a client of the scheduler at `scheduler`, or of a local cluster of `workers`
    single-threaded processes."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise RuntimeError(
            "--executor dask needs dask.distributed: pip install 'springmesh[cluster]'"
        ) from None
    if scheduler:
        return Client(scheduler), None
    cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster


def _run_dask(todo: list[Case], finish, workers: int, scheduler: str | None, *, save_state: bool = True,
              client=None) -> None:
    """Run the cases on Dask, calling finish(row) as each completes; `client`: an open client to use (and leave
    open), else one is made for this call and closed after it."""
    from dask.distributed import as_completed

    own = client is None
    cluster = None
    if own:
        client, cluster = dask_client(workers, scheduler)
    try:
        futures = [client.submit(run_case, payload(c, save_state), key=f"springmesh-{c.key}", pure=False)
                   for c in todo]
        for fut in as_completed(futures):
            finish(fut.result())
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


class _Bar:
    """A rich progress bar over cases, with an ETA, on stderr."""

    def __init__(self, total: int, enabled: bool):
        self.progress = None
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.progress = Progress(
            TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("cases"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True),
        )
        self.progress.start()
        self.task = self.progress.add_task("running", total=total)

    def start(self, case: Case) -> None:
        if self.progress is not None:
            self.progress.update(self.task, description=f"running {case.label[:60]}")

    def advance(self, row: dict) -> None:
        if self.progress is not None:
            self.progress.update(self.task, advance=1)
            if row["status"] != "ok":
                self.progress.console.print(f"[yellow]failed[/]: {row['label']}: {row['error']}")

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None

