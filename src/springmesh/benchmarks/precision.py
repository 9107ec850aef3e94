"""Work-precision: error against cost, each solver swept over its accuracy knob (`springmesh bench --precision`).

A speed figure means something only beside the accuracy it was bought at. For each case every solver is run
at several settings of its accuracy knobs (the time step, substeps, CG or PGS iterations); each run records
the load's height and D_mean every SAMPLE_S seconds (or every step, where its step is longer) over the first
`duration` seconds (the cube landing) and its wall time, and is scored against a reference run of the same case:

* dynamics error: the RMS difference of D_mean(t) from the reference's, and of the load's height, each
  divided by the reference's largest |D_mean| over the run; the larger of the two is the run's error;
* cost: wall seconds per simulated second of the stepping (build and the first step, which compiles the
  fast solver's kernels, are reported apart), the least of TIMING_REPEATS runs of the setting: on a shared
  machine one run's time can be a third above another's, and the least is the one least disturbed.

The reference is the fast solver's backward Euler (the native solver's dynamics) at substeps refined by
doubling until one more halving changes the motion by less than a tenth of the smallest error of the sweep, or
of the smallest error level compared (ERROR_LEVELS), whichever is larger (REFERENCE_MAX_LEVEL caps it). An error
below ten times that change is not resolved, and the report marks it. The native solver's own
sweep converging on it is the independent check that it is the model's motion, and the report shows it.

Cases with the same physics on every solver (engines that cannot express one are listed, not skipped):
`distance`, the paper's sheet with rest-length springs between point nodes (k x 10, so that the membrane
carries the cube inside the 20 m sheet); `SJ` and `CJ`, the paper's Table 2 and Table 4 sheets.

A solver's Pareto front is its runs that no other run of it beats on both error and cost; `fronts` then
says, at each error level, how much less wall time springmesh's best setting needs than each peer's.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..build import build
from ..errors import SceneError, SpringmeshError
from ..scene import MujocoSpec, Scene
from ..simulation import simulator
from .bench import sheet

CASES = ("distance", "SJ", "CJ")
SAMPLE_S = 0.02
"""[s] between samples of D_mean and the load's height: twice the paper's dt, which every swept step divides."""
DURATION_S = 2.0
"""[s] of simulated time per run: the cube's landing and first swings (issue 22)."""
ERROR_LEVELS = (0.10, 0.05, 0.02, 0.01, 0.005)
"""Dynamics errors at which the fronts are compared."""
REFERENCE_MAX_LEVEL = 6
"""The reference's substeps go up to 2**REFERENCE_MAX_LEVEL times the fast solver's automatic count."""
COARSE_STEPS = (10, 5, 2)
"""The fast cg sweep's longer steps, in multiples of the case's dt (implicit Euler stays stable at any step; what it
loses is accuracy, which the error column shows)."""
COARSE_CG_DIVISORS = (1, 2, 4, 8)
"""At each of those steps (and at one substep of the case's dt) the sweep also runs the solver's CG iteration count
(fast.solver.auto_cg_iterations) divided by these: a coarser step needs a less exact solve."""
TIMING_REPEATS = 3
"""Runs of each setting whose least wall time is its cost (the samples are the first run's: the CPU runs repeat
them exactly); a setting whose first run took more than REPEAT_BELOW_S runs once (its time averages the noise)."""
REPEAT_BELOW_S = 10.0
OURS = ("native", "fast", "fast-jacobi")
SOLVERS = ("native", "fast", "fast-jacobi", "physx", "mujoco", "newton-semi", "newton-xpbd", "newton-vbd")


def case_scene(case: str, cells: int, *, duration: float = DURATION_S) -> Scene:
    """A work-precision case at `cells` x `cells`, named precision-<case>-<cells>x<cells>."""
    if case not in CASES:
        raise SpringmeshError(f"work-precision case {case!r}: choose from {', '.join(CASES)}")
    scene = sheet("SJ" if case == "distance" else case, cells)
    updates: dict = {"name": f"precision-{case.lower()}-{cells}x{cells}", "simulation.duration": duration}
    if case == "distance":
        updates.update({"links.law": "distance", "links.stiffness": 100.0, "links.damping": 10.0,
                        "mesh.nodes.kind": "point", "freeze": [{"select": "perimeter", "lock": "position"}]})
    return scene.with_updates(updates)


@dataclass(frozen=True)
class Setting:
    """One point of a solver's sweep: its accuracy knob at one value."""

    solver: str
    knob: str
    """What was varied and its value, as a label: 'dt=0.005 s', 'substeps=8', 'PGS 12/2'."""
    dt: float
    """[s] the scene's time step for this run."""
    options: dict = field(default_factory=dict)
    """Fields replaced in the solver's options (springmesh.options), or Newton's knob under 'knob'."""
    default: bool = False
    """The solver's settings as shipped: springmesh's defaults, the original's PGS 6/1 for PhysX, MuJoCo's
    discrete integrator at springmesh's 4 substeps, Newton's documented defaults."""


def settings(solver: str, scene: Scene, *, quick: bool = False) -> list[Setting]:
    """The sweep of one solver on one case: its default and settings on either side of it (never below the
    engine's own defaults: PhysX's 4/1 PGS iterations, XPBD's 2 iterations)."""
    dt = float(scene.simulation.dt)
    if solver == "native":
        out = [Setting(solver, f"dt={d:g} s", d, default=d == dt) for d in (2 * dt, dt, dt / 2, dt / 4)]
    elif solver in ("fast", "fast-jacobi"):
        from ..solvers.fast.solver import auto_cg_iterations, default_substeps

        scheme = "jacobi" if solver == "fast-jacobi" else "cg"
        model = build(scene)
        auto = default_substeps(model, scheme)  # the solver's own default, what a user gets
        counts = (1, auto, 2 * auto, 4 * auto, 8 * auto) if scheme == "cg" else (auto, 4 * auto, 16 * auto, 64 * auto)
        out = [Setting(solver, f"substeps={n}", dt, {"scheme": scheme, "substeps": n}, default=n == auto)
               for n in dict.fromkeys(counts)]
        if scheme == "cg":  # backward Euler is stable at any step: longer steps and fewer CG iterations, each cheaper
            coarse = []
            for m in (*COARSE_STEPS, 1):
                full = auto_cg_iterations(model, m * dt)
                for it in dict.fromkeys(max(2, full // d) for d in COARSE_CG_DIVISORS if m > 1 or d > 1):
                    coarse.append(Setting(solver, f"substeps=1{f', dt={m * dt:g} s' if m > 1 else ''}, CG {it}",
                                          m * dt, {"scheme": scheme, "substeps": 1, "cg_iterations": it}))
            out = coarse + out
    elif solver == "physx":
        out = [Setting(solver, f"PGS {p}/{v}", dt, {"position_iterations": p, "velocity_iterations": v},
                       default=(p, v) == (6, 1)) for p, v in ((6, 1), (12, 2), (24, 4), (48, 8))]
        out += [Setting(solver, f"PGS 6/1, dt={d:g} s", d, {"position_iterations": 6, "velocity_iterations": 1})
                for d in (dt / 4, dt / 16)]
    elif solver == "mujoco":
        spec = MujocoSpec()
        out = [Setting(solver, f"substeps={n}", dt, {"substeps": n, "integrator": spec.integrator},
                       default=n == spec.substeps) for n in (1, 2, 4, 8, 16, 32)]
    elif solver.startswith("newton"):
        from . import newton_peer

        base = newton_peer.DEFAULT_KNOB[solver]
        name = newton_peer.KNOBS[solver]
        out = [Setting(solver, f"{name}={n}", dt, {"knob": n}, default=n == base) for n in (base, 2 * base, 4 * base)]
    else:
        raise SpringmeshError(f"work-precision solver {solver!r}: choose from {', '.join(SOLVERS)}")
    if quick:  # the default and the next finer setting: enough to draw a front in a test
        i = next(k for k, s_ in enumerate(out) if s_.default)
        out = out[i:i + 2]
    return out


@dataclass
class Trace:
    """One run's samples and cost."""

    setting: Setting
    t: np.ndarray
    d_mean: np.ndarray
    load_y: np.ndarray
    wall_s: float
    """Wall seconds of the stepping after the first step."""
    first_s: float
    build_s: float
    error: str = ""
    """Why the run stopped early (non-finite state), or ''."""


def _solver_options(model, solver: str, device: str, changes: dict | None = None):
    """(model, a SOLVERS name but Newton's, device, option fields to replace) -> (springmesh solver name, its options
    or None for the model's own): fast-jacobi is the fast solver with scheme jacobi."""
    name = "fast" if solver in ("fast", "fast-jacobi") else solver
    changes = dict(changes or {})
    if name == "fast":
        changes.setdefault("scheme", "jacobi" if solver == "fast-jacobi" else "cg")
        changes["device"] = device
    if not changes or name not in ("fast", "physx", "mujoco"):
        return name, None
    return name, replace(getattr(model.options, name), **changes)


def _stepper(scene: Scene, model, setting: Setting, device: str):
    """(advance(k), sample() -> (node heights, load height), build seconds) for one setting."""
    t0 = time.perf_counter()
    if setting.solver.startswith("newton"):
        from . import newton_peer

        prep = newton_peer.prepare(scene, setting.solver, warmup=0, device=device, knob=setting.options["knob"],
                                   same_law=True)
        return prep.advance, prep.sample, prep.row["build_s"]
    name, opts = _solver_options(model, setting.solver, device, setting.options)
    sim = simulator(model, name, options=opts)
    load = model.load_index
    if name == "fast":
        fs = sim.solver
        nodes = fs.n

        def sample():  # positions only: the harness's reads should cost every solver as little as they can
            y = fs.positions()[:, 1]
            return y[:nodes], float(y[nodes + load]) if load >= 0 else float("nan")

        return fs.advance, sample, time.perf_counter() - t0

    def sample():
        st = sim._state
        return st.positions[:, 1], float(st.body_positions[load, 1]) if load >= 0 else float("nan")

    return sim.step, sample, time.perf_counter() - t0


def trace(scene: Scene, setting: Setting, *, duration: float = DURATION_S, device: str = "cpu",
          repeats: int = TIMING_REPEATS) -> Trace:
    """Run one setting for `duration` seconds, sampling every SAMPLE_S; a state that turns non-finite ends the run
    and is kept as the run's error (the samples so far are kept). Its cost is the least wall time of `repeats`
    runs (one where the first took over REPEAT_BELOW_S or stopped early)."""
    scene = scene.with_updates({"simulation.dt": setting.dt})
    first = _run(scene, setting, duration, device)
    for _ in range(repeats - 1):
        if first.error or first.wall_s > REPEAT_BELOW_S:
            break
        again = _run(scene, setting, duration, device)
        first.wall_s = min(first.wall_s, again.wall_s)
    return first


def _run(scene: Scene, setting: Setting, duration: float, device: str) -> Trace:
    t0 = time.perf_counter()
    model = build(scene)
    t_model = time.perf_counter() - t0
    y0, frozen = model.node_position[:, 1], model.node_frozen
    interval = sample_interval(setting.dt)
    per = int(round(interval / setting.dt))
    n = math.ceil(duration / interval - 1e-9)
    advance, sample, t_build = _stepper(scene, model, setting, device)
    t_build += t_model
    ts, ds, ys = [0.0], [0.0], [sample()[1]]
    t0 = time.perf_counter()
    advance(1)
    first = time.perf_counter() - t0
    error = ""
    t0 = time.perf_counter()
    try:
        for i in range(n):
            advance(per - 1 if i == 0 else per)
            y, load_y = sample()
            if not (np.isfinite(y).all() and math.isfinite(load_y)):
                raise FloatingPointError("non-finite state")
            ts.append((i + 1) * interval)
            ds.append(float(np.mean((y - y0)[~frozen])))
            ys.append(load_y)
    except (FloatingPointError, SpringmeshError) as err:
        error = f"stopped at t = {ts[-1]:.3g} s: {err}"
    wall = time.perf_counter() - t0
    return Trace(setting, np.array(ts), np.array(ds), np.array(ys), wall, first, t_build, error)


def sample_interval(dt: float) -> float:
    """[s] between a run's samples: SAMPLE_S, which a step up to SAMPLE_S must divide, or every step where the step
    is longer (the reference's samples then fall between two of the run's, difference() interpolates)."""
    if dt > SAMPLE_S:
        return dt
    per = SAMPLE_S / dt
    if abs(per - round(per)) > 1e-9 * per:
        raise SpringmeshError(f"dt {dt:g} s does not divide the {SAMPLE_S:g} s sampling interval")
    return SAMPLE_S


def simulated_s(tr: Trace) -> float:
    """[s] of simulated time a trace covers (its first sample is the start, t = 0)."""
    return float(tr.t[-1]) if len(tr.t) else 0.0


def difference(run: Trace, ref: Trace) -> tuple[float, float]:
    """(D_mean error, load-height error): RMS differences over the reference's samples divided by the reference's
    largest |D_mean|; inf where the run stopped early."""
    scale = float(np.max(np.abs(ref.d_mean), initial=0.0))
    if not scale > 0:
        raise SpringmeshError("the reference run's sheet never moves (the load misses the nodes at this size): "
                              "use more cells (--sizes)")
    if run.error or simulated_s(run) < simulated_s(ref) - 1e-9:
        return math.inf, math.inf
    t = ref.t[1:]  # the start is the same state for every run
    if len(run.t) == len(ref.t):
        d, y = run.d_mean[1:], run.load_y[1:]
    else:  # a run stepping coarser than SAMPLE_S: what it shows between its steps is the straight line
        d, y = np.interp(t, run.t, run.d_mean), np.interp(t, run.t, run.load_y)
    e_d = float(np.sqrt(np.mean((d - ref.d_mean[1:]) ** 2))) / scale
    e_y = float(np.sqrt(np.mean((y - ref.load_y[1:]) ** 2))) / scale
    return e_d, e_y


@dataclass
class Reference:
    trace: Trace
    substeps: int
    halving_change: float
    """Relative RMS change of D_mean(t) (and the load's height, the larger) when its substeps were last halved."""


def reference(scene: Scene, *, duration: float = DURATION_S, target: float = 0.0, device: str = "cpu",
              progress=None, start: Reference | None = None) -> Reference:
    """The fast solver's cg scheme refined by doubling its substeps until a halving changes the motion by at most
    `target` (or REFERENCE_MAX_LEVEL is reached); `start` continues an earlier refinement."""
    from ..solvers.fast.solver import auto_substeps

    auto = auto_substeps(build(scene))
    dt = float(scene.simulation.dt)

    def run(n):
        if progress is not None:
            progress(f"{scene.name}: reference, fast cg at {n} substeps")
        return trace(scene, Setting("fast", f"substeps={n}", dt, {"scheme": "cg", "substeps": n}), duration=duration,
                     device=device)

    if start is None:
        coarse, n = run(4 * auto), 8 * auto
        fine = run(n)
        ref = Reference(fine, n, max(difference(coarse, fine)))
    else:
        ref = start
    while ref.halving_change > target and ref.substeps < 2 ** REFERENCE_MAX_LEVEL * auto:
        n = 2 * ref.substeps
        fine = run(n)
        ref = Reference(fine, n, max(difference(ref.trace, fine)))
    return ref


def row(case: str, cells: int, tr: Trace, ref: Reference, duration: float) -> dict:
    e_d, e_y = difference(tr, ref.trace)
    simulated = max(simulated_s(tr), SAMPLE_S)
    return {"case": case, "cells": cells, "solver": tr.setting.solver, "setting": tr.setting.knob,
            "default": tr.setting.default, "dt_s": tr.setting.dt, "duration_s": duration,
            "error": max(e_d, e_y), "d_mean_error": e_d, "load_height_error": e_y,
            "wall_s_per_sim_s": tr.wall_s / simulated, "wall_s": tr.wall_s, "first_step_s": tr.first_s,
            "build_s": tr.build_s, "final_d_mean_m": float(tr.d_mean[-1]) if len(tr.d_mean) else math.nan,
            "reference_substeps": ref.substeps, "reference_halving_change": ref.halving_change,
            "stopped": tr.error}


def run(cases=CASES, cells: int = 20, *, solvers=None, duration: float = DURATION_S, quick: bool = False,
        device: str = "cpu", progress=None, out: Path | None = None, keep: list[dict] = ()) -> list[dict]:
    """Every case x solver x setting -> rows (the module's docstring says what each holds); out/precision.csv is
    rewritten as each case finishes, after the rows in `keep` (earlier sizes'). A solver that cannot express a case
    gets one row saying so."""
    from ..experiments.report import write_csv
    from ..experiments.runner import cpu_model, git_commit, versions

    solvers = list(solvers or available_solvers())
    info = {"machine": cpu_model(), "git_commit": git_commit()}
    rows: list[dict] = []
    for case in cases:
        scene = case_scene(case, cells, duration=duration)
        traces: list[Trace] = []
        for solver in solvers:
            for st in settings(solver, scene, quick=quick):
                if progress is not None:
                    progress(f"{scene.name} on {solver}, {st.knob}")
                try:
                    traces.append(trace(scene, st, duration=duration, device=device))
                except SceneError as err:  # an engine that cannot express the case, said when it is built
                    rows.append({"case": case, "cells": cells, "solver": solver, "setting": "",
                                 "stopped": f"cannot express this case: {err}", **info})
                    break
        ref = reference(scene, duration=duration, device=device, progress=progress, target=math.inf)
        while True:
            errors = [row(case, cells, tr, ref, duration)["error"] for tr in traces]
            smallest = max(min((e for e in errors if e > 0 and math.isfinite(e)), default=math.inf), ERROR_LEVELS[-1])
            if ref.halving_change <= 0.1 * smallest or not math.isfinite(smallest):
                break
            before = ref.substeps
            ref = reference(scene, duration=duration, device=device, progress=progress, target=0.1 * smallest,
                            start=ref)
            if ref.substeps == before:
                break
        for tr in traces:
            rows.append({**row(case, cells, tr, ref, duration), **versions(tr.setting.solver), **info})
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            write_csv([*keep, *rows], out / "precision.csv")
    return rows


STATICS_SOLVERS = ("native", "fast", "fast-jacobi", "physx", "mujoco")
"""Solvers of the statics part: those with springmesh's settle test (Newton is a benchmark peer only)."""


def time_to_answer(scene: Scene, solver: str, *, device: str = "cpu", duration: float | None = None) -> dict:
    """One solver at its default settings run until its settle test holds: the wall time from building the model
    to the answer (first-run compilation included: what a user waits for), the simulated time, and D_mean."""
    t0 = time.perf_counter()
    model = build(scene if duration is None else scene.with_updates({"simulation.duration": duration}))
    name, opts = _solver_options(model, solver, device)
    from ..simulation import Simulator

    result = Simulator(model, name, options=opts).run(until_settled=True)
    wall = time.perf_counter() - t0
    from .. import metrics

    return {"solver": solver, "settled": bool(result.settled), "simulated_s": float(result.state.time),
            "wall_s": wall, "d_mean_m": metrics.d_mean(model, result.state), "stopped": result.error or ""}


def statics(cases=("SJ", "CJ"), cells: int = 20, *, solvers=None, device: str = "cpu", progress=None,
            duration: float | None = None, out: Path | None = None, keep: list[dict] = ()) -> list[dict]:
    """Per case: every solver's time to an answer, and its settled D_mean against the native solver's (the float64
    Newton solve, converged to its settle test's residual force: the reference of the rest-state tests).
    out/statics.csv is rewritten as each run finishes (its error against native is filled in at the case's end),
    after the rows in `keep` (earlier sizes')."""
    from ..experiments.report import write_csv
    from ..experiments.runner import cpu_model, git_commit

    chosen = [s_ for s_ in (solvers or STATICS_SOLVERS) if s_ in STATICS_SOLVERS]
    if "native" not in chosen:
        chosen = ["native", *chosen]
    info = {"machine": cpu_model(), "git_commit": git_commit()}
    rows = []
    for case in cases:
        from ..experiments.paper import DURATION_S as PROTOCOL_DURATION_S

        longest = duration or PROTOCOL_DURATION_S["CJ" if case == "CJ" else "SJ"]  # the paper protocol's
        scene = case_scene(case, cells, duration=longest).with_updates(
            {"name": f"statics-{case.lower()}-{cells}x{cells}", "simulation.stop_when_settled": True})
        found = []
        for solver in chosen:
            if progress is not None:
                progress(f"{scene.name} on {solver}: until settled")
            try:
                found.append(time_to_answer(scene, solver, device=device))
            except SceneError as err:
                found.append({"solver": solver, "stopped": f"cannot express this case: {err}"})
            if out is not None:
                out.mkdir(parents=True, exist_ok=True)
                write_csv([*keep, *rows, *({"case": case, "cells": cells, **r, **info} for r in found)],
                          out / "statics.csv")
        ref = next(r for r in found if r["solver"] == "native")
        for r in found:
            d = r.get("d_mean_m", math.nan)
            err = abs(d / ref["d_mean_m"] - 1.0) if ref.get("settled") and math.isfinite(d) else math.nan
            if r is ref:
                err = math.nan  # the reference: no error of its own to report
            rows.append({"case": case, "cells": cells, **r, "statics_error": err, "reference": r is ref,
                         "reference_d_mean_m": ref.get("d_mean_m", math.nan), **info})
        if out is not None:
            write_csv([*keep, *rows], out / "statics.csv")
    return rows


def statics_markdown(rows: list[dict]) -> str:
    """Time to an answer: each solver's settled D_mean against native's and the wall time it took."""
    lines = ["### Time to an answer", "",
             "Each solver at its defaults, run until its settle test holds; wall time from building the model "
             "(first-run compilation included); D_mean against the native solver's converged rest state.", "",
             "| case | solver | settled | at t [s] | wall time [s] | D_mean [m] | against native |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        if "wall_s" not in r:
            lines.append(f"| {r['case']} | {r['solver']} | {r['stopped']} | | | | |")
            continue
        err = "reference" if r.get("reference") else _fmt(r["statics_error"], True)
        lines.append(f"| {r['case']} | {r['solver']} | {'yes' if r['settled'] else 'no'} | {r['simulated_s']:.4g} | "
                     f"{r['wall_s']:.3g} | {r['d_mean_m']:.5g} | {err} |")
    lines.append("")
    for case in dict.fromkeys(r["case"] for r in rows):
        ok = [r for r in rows if r["case"] == case and r.get("settled")
              and (r.get("reference") or r.get("statics_error", math.nan) <= 0.005)]
        if ok:
            best = min(ok, key=lambda r: r["wall_s"])
            lines.append(f"- {case}: the quickest answer within 0.5% of native's is {best['solver']}'s, "
                         f"{best['wall_s']:.3g} s of wall time.")
        else:
            lines.append(f"- {case}: no solver settled within 0.5% of native's answer.")
    return "\n".join(lines) + "\n"


def read_csv(path: Path) -> list[dict]:
    """Rows of a precision.csv back (to rewrite the report and plot without rerunning)."""
    from .bench import read_csv as read

    rows = read(path)
    for r in rows:
        r["default"] = str(r.get("default", "")) == "True"
        r["stopped"] = "" if r.get("stopped") in (None, "") else str(r["stopped"])
        for k in ("error", "d_mean_error", "load_height_error", "wall_s_per_sim_s"):
            if k in r and r[k] == "":
                r[k] = math.inf
        if r.get("setting", "") == "":  # a row saying that a solver cannot express the case
            for k in ("error", "d_mean_error", "load_height_error", "wall_s_per_sim_s", "default"):
                r.pop(k, None)
    return rows


def available_solvers() -> list[str]:
    """SOLVERS whose packages are installed."""
    from ..validation.agreement import installed_solvers
    from . import newton_peer

    engines = installed_solvers()
    return [s for s in SOLVERS if s in OURS or s in engines or (s.startswith("newton") and newton_peer.installed())]


def pareto(points: list[dict]) -> list[dict]:
    """The rows no other row beats on both error and cost, by increasing cost."""
    ok = sorted((p for p in points if math.isfinite(p.get("error", math.inf))),
                key=lambda p: (p["wall_s_per_sim_s"], p["error"]))
    front, best = [], math.inf
    for p in ok:
        if p["error"] < best:
            front.append(p)
            best = p["error"]
    return front


def cheapest(rows: list[dict], level: float) -> dict | None:
    """The least costly row with error <= level, or None."""
    ok = [r for r in rows if math.isfinite(r.get("error", math.inf)) and r["error"] <= level]
    return min(ok, key=lambda r: r["wall_s_per_sim_s"]) if ok else None


def fronts(rows: list[dict], levels=ERROR_LEVELS) -> list[dict]:
    """Per case and error level: springmesh's cheapest run at that error and each peer's, and their cost ratio
    (how many times less wall time springmesh needs; NaN where a side never reaches the error)."""
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        rs = [r for r in rows if r["case"] == case and "error" in r]
        peers = [s for s in dict.fromkeys(r["solver"] for r in rs) if s not in OURS]
        for level in levels:
            ours = cheapest([r for r in rs if r["solver"] in OURS], level)
            entry = {"case": case, "error_level": level,
                     "ours": f"{ours['solver']} {ours['setting']}" if ours else "",
                     "ours_wall_s_per_sim_s": ours["wall_s_per_sim_s"] if ours else math.nan}
            for p in peers:
                best = cheapest([r for r in rs if r["solver"] == p], level)
                entry[f"{p}_wall_s_per_sim_s"] = best["wall_s_per_sim_s"] if best else math.nan
                entry[f"{p}_ratio"] = (best["wall_s_per_sim_s"] / ours["wall_s_per_sim_s"]
                                       if best and ours else math.nan)
            out.append(entry)
    return out


def _fmt(v: float, pct: bool = False) -> str:
    if not math.isfinite(v):
        return "-" if not (isinstance(v, float) and v == math.inf) else "failed"
    return f"{100 * v:.3g}%" if pct else f"{v:.3g}"


def markdown(rows: list[dict]) -> str:
    """Each case's runs (front runs in bold), then the fronts compared at each error level, each sentence chosen by
    the numbers."""
    lines = []
    for case in dict.fromkeys(r["case"] for r in rows):
        rs = [r for r in rows if r["case"] == case]
        measured = [r for r in rs if "error" in r]
        cells = rs[0]["cells"]
        lines += [f"### {case}, {cells}x{cells} cells", ""]
        floor = 10 * measured[0]["reference_halving_change"] if measured else 0.0
        if measured:
            r0 = measured[0]
            unresolved = sum(1 for r in measured if r["error"] < floor)
            lines.append(f"Reference: fast cg at {r0['reference_substeps']} substeps; halving its step changes the "
                         f"motion by {_fmt(r0['reference_halving_change'], True)}, so errors above "
                         f"{_fmt(floor, True)} are resolved; "
                         + (f"{unresolved} run(s) below that are marked †." if unresolved
                            else "every error below is."))
            lines.append("")
        lines += ["| solver | setting | dynamics error | D_mean error | load height error | wall s / simulated s | "
                  "first step [s] | on front |", "|---|---|---|---|---|---|---|---|"]
        for solver in dict.fromkeys(r["solver"] for r in rs):
            mine = [r for r in rs if r["solver"] == solver]
            front = pareto([r for r in mine if "error" in r])
            for r in mine:
                if "error" not in r:
                    lines.append(f"| {solver} | - | {r['stopped']} | | | | | |")
                    continue
                star = " (default)" if r["default"] else ""
                stop = f" ({r['stopped']})" if r["stopped"] else ""
                mark = " †" if r["error"] < floor else ""
                lines.append(f"| {solver} | {r['setting']}{star} | {_fmt(r['error'], True)}{mark}{stop} | "
                             f"{_fmt(r['d_mean_error'], True)} | {_fmt(r['load_height_error'], True)} | "
                             f"{_fmt(r['wall_s_per_sim_s'])} | {_fmt(r['first_step_s'])} | "
                             f"{'yes' if r in front else ''} |")
        lines.append("")
    comp = fronts(rows)
    if comp:
        lines += ["### springmesh's front against each peer's", "",
                  "At each dynamics error, the least wall time per simulated second that reaches it: springmesh's "
                  "best run (native, fast or fast-jacobi) and each peer's, and how many times less springmesh needs "
                  "(never: that peer's sweep does not reach the error; n/a: it cannot express the case; -: "
                  "springmesh's sweep does not reach it).", ""]
        peers = sorted({k[:-len("_ratio")] for e in comp for k in e if k.endswith("_ratio")})
        lines += ["| case | error | springmesh | wall s / sim s | " + " | ".join(f"{p} (x less)" for p in peers) + " |",
                  "|---|---|---|---|" + "---|" * len(peers)]
        for e in comp:
            cells = ["n/a" if f"{p}_wall_s_per_sim_s" not in e else "never"
                     if not math.isfinite(e[f"{p}_wall_s_per_sim_s"]) else
                     f"{_fmt(e[f'{p}_wall_s_per_sim_s'])} ({_fmt(e[f'{p}_ratio'])})" for p in peers]
            lines.append(f"| {e['case']} | {_fmt(e['error_level'], True)} | {e['ours'] or '-'} | "
                         f"{_fmt(e['ours_wall_s_per_sim_s'])} | " + " | ".join(cells) + " |")
        lines += ["", *_findings(rows, comp)]
    return "\n".join(lines) + "\n"


def _times(ratio: float) -> str:
    """A peer's cost over ours as words: '4.5x less wall time' or '1.3x more wall time'."""
    return f"{_fmt(ratio)}x less wall time" if ratio >= 1 else f"{_fmt(1 / ratio)}x more wall time"


def _findings(rows: list[dict], comp: list[dict]) -> list[str]:
    """Sentences computed from the fronts: at which errors springmesh needs at least 3x less wall time than every
    peer, where it does not, where only one side reaches the error, and whether each of our defaults is within 2%."""
    out = []
    for case in dict.fromkeys(e["case"] for e in comp):
        es = [e for e in comp if e["case"] == case]
        won, short, alone, unreached = [], [], [], []
        for e in es:
            lv = e["error_level"]
            peer_costs = [v for k, v in e.items() if k.endswith("_wall_s_per_sim_s") and k != "ours_wall_s_per_sim_s"]
            reached = [v for v in peer_costs if math.isfinite(v)]
            if not math.isfinite(e["ours_wall_s_per_sim_s"]):
                unreached.append(lv)
            elif not reached:
                alone.append(lv)
            else:
                ratio = min(reached) / e["ours_wall_s_per_sim_s"]
                (won if ratio >= 3.0 else short).append((lv, ratio))
        parts = []
        if won:
            parts.append("at least 3x less wall time than the cheapest peer at "
                         + ", ".join(f"{_fmt(lv, True)} ({_fmt(r)}x)" for lv, r in won))
        if short:
            parts.append("short of 3x at " + ", ".join(f"{_fmt(lv, True)} ({_fmt(r)}x)" for lv, r in short))
        if alone:
            parts.append("no peer's sweep reaches " + ", ".join(_fmt(lv, True) for lv in alone))
        if unreached:
            parts.append("springmesh's sweep does not reach " + ", ".join(_fmt(lv, True) for lv in unreached))
        out.append(f"- {case}: " + "; ".join(parts) + ".")
        for peer_default in [r for r in rows if r["case"] == case and r.get("default") and r["solver"] not in OURS
                             and math.isfinite(r.get("error", math.inf))]:
            ours = cheapest([r for r in rows if r["case"] == case and r["solver"] in OURS], peer_default["error"])
            if ours is not None:
                out.append(f"  - at {peer_default['solver']}'s default's own error "
                           f"({_fmt(peer_default['error'], True)}, {peer_default['setting']}): springmesh's cheapest "
                           f"run ({ours['solver']} {ours['setting']}, {_fmt(ours['error'], True)}) needs "
                           + _times(peer_default["wall_s_per_sim_s"] / ours["wall_s_per_sim_s"]) + ".")
        for solver in OURS:
            d = [r for r in rows if r["case"] == case and r["solver"] == solver and r.get("default")]
            if d:
                r = d[0]
                verdict = "within" if r["error"] <= 0.02 else "outside"
                out.append(f"  - {solver}'s default ({r['setting']}): {_fmt(r['error'], True)} dynamics error, "
                           f"{verdict} the 2% target, at {_fmt(r['wall_s_per_sim_s'])} wall s per simulated s.")
    return out


def plot(rows: list[dict], path: Path) -> Path:
    """Error against cost (log-log), one panel per case, each solver's runs and its Pareto front; defaults starred."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(r["case"] for r in rows))
    fig, axes = plt.subplots(1, len(cases), figsize=(5.2 * len(cases), 4.4), squeeze=False)
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    for ax, case in zip(axes[0], cases):
        for i, solver in enumerate(solvers):
            rs = [r for r in rows if r["case"] == case and r["solver"] == solver and "error" in r
                  and math.isfinite(r["error"]) and r["error"] > 0]
            if not rs:
                continue
            front = pareto(rs)
            marker = "o" if solver in OURS else "s"
            ax.loglog([r["error"] for r in rs], [r["wall_s_per_sim_s"] for r in rs], marker, color=f"C{i}",
                      alpha=0.45, ms=5)
            ax.loglog([r["error"] for r in front], [r["wall_s_per_sim_s"] for r in front], marker + "-",
                      color=f"C{i}", label=solver, lw=1.5 if solver in OURS else 1.0)
            for r in rs:
                if r["default"]:
                    ax.loglog([r["error"]], [r["wall_s_per_sim_s"]], "*", color=f"C{i}", ms=13, mec="k", mew=0.6)
        for lv in (0.02,):
            ax.axvline(lv, color="grey", lw=0.8, ls=":")
        ax.set_title(f"{case}, {rows[0]['cells']}x{rows[0]['cells']} cells", fontsize=10)
        ax.set_xlabel("dynamics error (RMS, fraction of the largest |D_mean|)")
        ax.set_ylabel("wall s per simulated s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    machine = rows[0].get("machine", "") if rows else ""
    fig.suptitle(f"Work-precision over the first {rows[0].get('duration_s', DURATION_S):g} s of the cube's landing "
                 f"(lines: Pareto fronts; stars: defaults), {machine}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


__all__ = ["CASES", "ERROR_LEVELS", "SOLVERS", "STATICS_SOLVERS", "Reference", "Setting", "Trace", "case_scene",
           "cheapest", "difference", "fronts", "markdown", "pareto", "plot", "reference", "run", "settings", "statics",
           "statics_markdown", "time_to_answer", "trace"]
