"""Cost of a simulated second, solver beside solver: figures, not assertions (`springmesh bench`).

Each case is one of the paper's sheets (20 m, collider radius = spacing, a 10 kg 1 m cube; SJ or CJ) at
one size. Every solver of a case is built and run for `warmup` steps (the cube landing and pressing),
then the solvers are timed chunk by chunk in turn, so that slow drifts of the machine fall on all of
them alike, and ratios are taken round by round (paired_ratio). Per run: build time, first step, the
steady cost per step (median and best chunk), wall seconds per simulated second and node-steps per
second; every row carries the versions, the CPU, the device and the git commit.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..build import build
from ..errors import SpringmeshError
from ..experiments.paper import paper_scene
from ..experiments.report import write_csv
from ..experiments.runner import cpu_model, git_commit, versions
from ..scene import Scene
from ..simulation import simulator
from .prepared import Prepared

PEERS = ("physx", "mujoco", "newton-semi", "newton-vbd")
"""Peers for --peers: the engine backends, and Newton as a benchmark-only peer (benchmarks/newton_peer.py)."""
LAWS = ("SJ", "CJ")


def sheet(law: str, cells: int, *, dt: float = 0.01) -> Scene:
    """law 'SJ' or 'CJ' -> the paper's protocol sheet of that law (experiments.paper.paper_scene) with the 10 kg,
    1 m cube, at `cells` x `cells` and dt (the original's 0.01 s), named paper-cube-<law>-<cells>x<cells>."""
    if law not in LAWS:
        raise SpringmeshError(f"link law {law!r}: choose SJ or CJ")
    scene = paper_scene(law, cells, 10.0, 1.0, dt=dt)
    return scene.with_updates({"name": f"paper-cube-{law.lower()}-{cells}x{cells}"})


def sj_sheet(cells: int, *, dt: float = 0.01) -> Scene:
    """The paper's SJ sheet (Table 2) at `cells` x `cells`."""
    return sheet("SJ", cells, dt=dt)


def cj_sheet(cells: int, *, dt: float = 0.01) -> Scene:
    """The paper's CJ sheet (Table 4: perimeter frozen, interior free to turn, angular drives) at `cells` x `cells`."""
    return sheet("CJ", cells, dt=dt)


CHUNKS = 10
"""Timed steps are run in this many chunks: a row keeps the median chunk's cost per step and the best one's."""
WARM_STEPS = 1
"""Untimed steps of a solver before each of its chunks, where solvers take turns: the chunk then starts with
its own data in the cache, as in a run of its own, not with what the solver before it left there (on the
50x50 SJ sheet a 10-step chunk of the fast solver is about 3 ms, and the native solver's chunk before it
works through tens of megabytes)."""


def _timed(advance, steps: int) -> tuple[float, float]:
    """(advance(k) runs k steps, steps) -> (median, best) wall seconds per step over CHUNKS chunks.

    The best chunk is the figure least disturbed by other work on the machine (as timeit advises); the
    median says how typical it is.
    """
    times = _chunks({"one": advance}, steps)["one"]
    return float(np.median(times)), float(min(times))


def _chunks(advances: dict, steps: int) -> dict[str, list[float]]:
    """{name: advance} -> {name: wall seconds per step of each chunk}, chunk by chunk in turn.

    Each round runs one chunk of every solver, starting with a different one each round, so a slow spell of
    the machine (this one's timings drift by up to 2x over seconds) falls on all of them alike, and the chunks
    of one round can be compared pair by pair. Each chunk follows WARM_STEPS untimed steps of its solver.
    """
    chunk = max(1, steps // CHUNKS)
    names = list(advances)
    times: dict[str, list[float]] = {n: [] for n in names}
    for r in range(max(1, steps // chunk)):
        for name in names[r % len(names):] + names[:r % len(names)]:
            if len(names) > 1 and WARM_STEPS:
                advances[name](WARM_STEPS)  # untimed: the chunk starts with its own data in the cache
            t0 = time.perf_counter()
            advances[name](chunk)
            times[name].append((time.perf_counter() - t0) / chunk)
    return times


def prepare(scene: Scene, solver: str, *, warmup: int, device: str = "cpu") -> Prepared:
    """(scene, solver) -> the solver built, stepped once and warmed up, ready to be timed.

    The fast solver is timed with its state kept on the device (FastSolver.advance), as batches and
    GPU runs use it; `springmesh run` copies the state back every step on top of that.
    """
    if solver.startswith("newton"):
        from . import newton_peer

        return newton_peer.prepare(scene, solver, warmup=warmup, device=device)
    t0 = time.perf_counter()
    model = build(scene)
    if solver in ("fast", "fast-jacobi"):
        from ..solvers.fast import FastSolver

        fs = FastSolver(model, device=device, scheme="jacobi" if solver == "fast-jacobi" else None)
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        fs.advance(1)
        fs.metrics()
        t_first = time.perf_counter() - t0
        fs.advance(warmup)
        fs.metrics()  # waits for the device
        advance = lambda k: (fs.advance(k), fs.metrics())  # noqa: E731
        device_name, substeps, scheme = fs.device, fs.substeps, fs.scheme
    else:
        sim = simulator(model, solver)
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        sim.step()
        t_first = time.perf_counter() - t0
        sim.step(warmup)
        advance = sim.step
        device_name, substeps, scheme = "cpu", "", ""
    return Prepared({"scene": scene.name, "solver": solver, "device": device_name, "substeps": substeps,
                     "scheme": scheme,
                     "nodes": model.node_count, "links": model.link_count, "dt_s": model.dt, "build_s": t_build,
                     "first_step_s": t_first, "warmup": warmup}, advance)


def timed_row(prep: Prepared, times: list[float]) -> dict:
    """A prepared run and its chunks' seconds per step -> its benchmark row."""
    per_step, best = float(np.median(times)), float(min(times))
    dt = prep.row["dt_s"]
    return {**prep.row, "step_s": per_step, "step_best_s": best, "wall_s_per_sim_s": per_step / dt,
            "best_wall_s_per_sim_s": best / dt, "node_steps_per_s": prep.row["nodes"] / per_step,
            "chunk_step_s": ";".join(f"{t:.6g}" for t in times), **prep.finish()}


def measure(scene: Scene, solver: str, *, steps: int, warmup: int, device: str = "cpu") -> dict:
    """(scene, solver) -> one benchmark row, the solver timed alone (run() times a case's solvers in turn)."""
    prep = prepare(scene, solver, warmup=warmup, device=device)
    return {**timed_row(prep, _chunks({solver: prep.advance}, steps)[solver]), "steps": steps}


def measure_batch(scene: Scene, count: int, *, steps: int, warmup: int, device: str = "cpu") -> dict:
    """`count` copies of a scene (each with its own load mass, so they differ) in one FastSolver launch -> one row.

    scene_steps_per_s is the batch's throughput; compare it with one scene's 1 / step_s on the CPU.
    """
    from ..solvers.fast import FastSolver

    t0 = time.perf_counter()
    base = build(scene)
    masses = np.linspace(1.0, 10.0, count)
    models = [build(scene.with_updates({"bodies.0.mass": float(mk)}))
              for mk in masses]
    fs = FastSolver(models, device=device)
    t_build = time.perf_counter() - t0
    fs.advance(warmup + 1)
    fs.metrics()
    per_step, best = _timed(lambda k: (fs.advance(k), fs.metrics()), steps)
    return {
        "scene": f"{scene.name} x{count}", "solver": "fast-batch", "device": fs.device, "substeps": fs.substeps,
        "nodes": base.node_count * count, "links": base.link_count * count, "batch": count,
        "dt_s": base.dt, "build_s": t_build, "first_step_s": float("nan"), "step_s": per_step, "step_best_s": best,
        "wall_s_per_sim_s": per_step / base.dt, "best_wall_s_per_sim_s": best / base.dt,
        "node_steps_per_s": base.node_count * count / per_step,
        "scene_steps_per_s": count / per_step, "steps": steps, "warmup": warmup,
    }


def installed_peers() -> list[str]:
    """The peers whose packages are installed, in PEERS order."""
    from ..validation.agreement import installed_solvers
    from . import newton_peer

    engines = installed_solvers()
    return [p for p in PEERS if p in engines or (p.startswith("newton") and newton_peer.installed())]


def run(sizes=(10, 20, 50), *, peers: bool = False, steps: int = 50, warmup: int = 100, device: str = "cpu",
        out: Path | None = None, progress=None, laws=("SJ",), solvers=None, batch: int = 0) -> list[dict]:
    """Every law and size on native and fast (and, with peers, on each installed engine): each case's solvers are
    set up and warmed up, then timed chunk by chunk in turn (_chunks); with batch > 0 also `batch` copies in one
    fast launch. Rows go to out/bench.csv as each case finishes."""
    if solvers is None:
        solvers = ["native", "fast", "fast-jacobi"] + (installed_peers() if peers else [])
    info = {"machine": cpu_model(), "git_commit": git_commit()}
    rows: list[dict] = []
    path = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        path = out / "bench.csv"
    for law in laws:
        for n in sizes:
            scene = sheet(law, n)
            prepared: dict[str, Prepared] = {}
            for solver in solvers:
                if progress is not None:
                    progress(f"{scene.name} on {solver}: build and warm-up")
                try:
                    prepared[solver] = prepare(scene, solver, warmup=warmup, device=device)
                except SpringmeshError as err:  # an engine that cannot express the scene (MuJoCo and CJ drives)
                    if progress is not None:
                        progress(f"  skipped: {err}")
            if progress is not None and prepared:
                progress(f"{scene.name}: timing {', '.join(prepared)} chunk by chunk in turn")
            times = _chunks({k: p.advance for k, p in prepared.items()}, steps)
            for solver, prep in prepared.items():
                rows.append({**timed_row(prep, times[solver]), "steps": steps, **versions(solver), **info})
            del prepared
            if path is not None and rows:
                write_csv(rows, path)
            if batch:
                if not any(r["solver"] == "fast" and r["device"] == "cpu" and r["scene"] == scene.name for r in rows):
                    # the batch speed-up is against one scene after another on the CPU: measure that too
                    if progress is not None:
                        progress(f"{scene.name} on fast (cpu), the batch's reference")
                    rows.append({**measure(scene, "fast", steps=steps, warmup=warmup, device="cpu"), **versions("fast"),
                                 **info})
                if progress is not None:
                    progress(f"{scene.name} x{batch} batched on fast ({device})")
                rows.append({**measure_batch(scene, batch, steps=steps, warmup=warmup, device=device),
                             **versions("fast"), **info})
                if path is not None:
                    write_csv(rows, path)
    return rows


def scaling_slope(rows: list[dict], solver: str = "fast") -> float:
    """Least-squares slope of log(step time) against log(nodes) for one solver (1 = linear in the node count)."""
    rs = [r for r in rows if r["solver"] == solver]
    if len(rs) < 2:
        return float("nan")
    n = np.log([r["nodes"] for r in rs])
    t = np.log([r["step_s"] for r in rs])
    return float(np.polyfit(n, t, 1)[0])


def plot(rows: list[dict], path: Path) -> Path:
    """Wall seconds per simulated second and node-steps per second against node count, per solver (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    solvers = list(dict.fromkeys(r["solver"] for r in rows if r["solver"] != "fast-batch"))
    laws = list(dict.fromkeys(_law(r) for r in rows))
    for i, solver in enumerate(solvers):
        for law in laws:
            rs = sorted((r for r in rows if r["solver"] == solver and _law(r) == law), key=lambda r: r["nodes"])
            if not rs:
                continue
            n = np.array([r["nodes"] for r in rs])
            style = "o-" if law != "CJ" else "s--"
            label = f"{solver} {law}" if len(laws) > 1 else solver
            ax.loglog(n, [r["wall_s_per_sim_s"] for r in rs], style, color=f"C{i}", label=label)
            bx.loglog(n, [r["node_steps_per_s"] for r in rs], style, color=f"C{i}", label=label)
    if rows:
        n = np.array(sorted({r["nodes"] for r in rows}), dtype=float)
        ref = min(r["wall_s_per_sim_s"] for r in rows if r["nodes"] == n[0])
        ax.loglog(n, ref * n / n[0], "k:", lw=1, label="linear in nodes")
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("nodes")
    ax.set_ylabel("wall s per simulated s (< 1: faster than real time)")
    bx.set_xlabel("nodes")
    bx.set_ylabel("node-steps per second")
    for a in (ax, bx):
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    machine = rows[0]["machine"] if rows else ""
    fig.suptitle("The paper's sheets (solid: SJ, dashed: CJ) under the 10 kg cube, dt = 0.01 s, one process, "
                 f"{machine}",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _law(row: dict) -> str:
    return "CJ" if "-cj-" in str(row["scene"]) else "SJ"


def read_csv(path: Path) -> list[dict]:
    """Rows of a bench.csv back as numbers where they are numbers (to redraw the plot without rerunning)."""
    import csv

    out = []
    for r in csv.DictReader(open(path)):
        row = {}
        for k, v in r.items():
            try:
                row[k] = int(v) if v.isdigit() else float(v)
            except ValueError:
                row[k] = v
        out.append(row)
    return out


def paired_ratio(fast: dict, peer: dict) -> float:
    """How many times less wall time per step `fast` took than `peer`: the median over the rounds of their chunks'
    ratio (chunks of one round ran one after the other, _chunks), or the ratio of medians for rows without chunks."""
    a, b = str(fast.get("chunk_step_s", "")), str(peer.get("chunk_step_s", ""))
    if a and b and a.count(";") == b.count(";"):
        ta = np.array([float(x) for x in a.split(";")])
        tb = np.array([float(x) for x in b.split(";")])
        return float(np.median(tb / ta))
    return peer["step_s"] / fast["step_s"]


def markdown(rows: list[dict]) -> str:
    lines = ["| scene | nodes | solver | device | step [ms], median | wall s per simulated s, median | best | "
             "node-steps/s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        best = r.get("best_wall_s_per_sim_s", float("nan"))
        lines.append(f"| {r['scene']} | {r['nodes']} | {r['solver']} | {r['device']} | {1e3 * r['step_s']:.2f} | "
                     f"{r['wall_s_per_sim_s']:.3g} | {best:.3g} | {r['node_steps_per_s']:.3g} |")
    out = "\n".join(lines) + "\n"
    ratios = []
    for r in rows:
        if r["solver"] not in ("fast", "fast-jacobi"):
            continue
        for q in rows:
            if q["scene"] == r["scene"] and q["solver"] not in ("fast", "fast-jacobi", "fast-batch"):
                ratios.append(f"{r['scene']}: {r['solver']} {paired_ratio(r, q):.3g}x faster than {q['solver']} "
                              f"(median of the rounds' ratios; best chunks {q['step_best_s'] / r['step_best_s']:.3g}x)")
    if ratios:
        out += "\n" + "\n".join(f"- {x}" for x in ratios) + "\n"
    solvers = dict.fromkeys(r["solver"] for r in rows)
    slopes = [f"{s_} {scaling_slope(rows, s_):.2f}" for s_ in solvers if s_ != "fast-batch"
              and len({r["nodes"] for r in rows if r["solver"] == s_}) > 2]
    if slopes:
        out += "\nLog-log slope of step time against node count (1 = linear): " + ", ".join(slopes) + "\n"
    for r in rows:
        if r["solver"] == "fast-batch":
            one = [q for q in rows
                   if q["solver"] == "fast" and q["device"] == "cpu" and q["scene"] == r["scene"].split(" x")[0]]
            if one:
                ratio = r["scene_steps_per_s"] * one[0]["step_s"]
                out += (f"\n{r['scene']} on {r['device']}: {r['scene_steps_per_s']:.3g} scene-steps/s, "
                        f"{ratio:.3g}x one scene after another on the CPU fast solver\n")
    return out


__all__ = ["LAWS", "PEERS", "Prepared", "cj_sheet", "markdown", "measure", "measure_batch", "paired_ratio", "plot",
           "prepare", "run", "scaling_slope", "sheet", "sj_sheet", "timed_row"]
