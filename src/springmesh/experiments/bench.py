"""Cost of a simulated second, solver beside solver: figures, not assertions (`springmesh bench`).

Each case is the paper's SJ protocol sheet (20 m, collider radius = spacing, a 10 kg 1 m cube) at one
size, run on each solver in turn, alternating solver by solver within a case so that slow drifts of
the machine fall on all of them alike. Per run: build time, first step, the steady cost per step
after `warmup` steps (the cube landing and pressing), wall seconds per simulated second and
node-steps per second; every row carries the versions, the CPU, the device and the git commit.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import build, load_scene, simulator
from ..errors import SpringmeshError
from ..scene import Scene
from .report import write_csv
from .runner import cpu_model, git_commit, versions

PEERS = ("physx", "mujoco")


def sj_sheet(cells: int, *, dt: float = 0.01) -> Scene:
    """The paper's SJ sheet with `cells` x `cells` cells over 20 m, at dt (the original's 0.01 s)."""
    s = 20.0 / cells
    return load_scene("paper-cube-sj").with_updates(
        {"name": f"paper-cube-sj-{cells}x{cells}", "mesh.cells": [cells, cells], "mesh.spacing": s,
         "mesh.nodes.radius": s, "bodies.0.position": [10.0, 0.0, 10.0], "simulation.dt": dt}
    )


def measure(scene: Scene, solver: str, *, steps: int, warmup: int) -> dict:
    """(scene, solver) -> one benchmark row."""
    t0 = time.perf_counter()
    model = build(scene)
    sim = simulator(model, solver)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.step()
    t_first = time.perf_counter() - t0
    sim.step(warmup)
    t0 = time.perf_counter()
    sim.step(steps)
    per_step = (time.perf_counter() - t0) / steps
    return {
        "scene": scene.name, "solver": solver, "device": "cpu", "nodes": model.node_count, "links": model.link_count,
        "dt_s": model.dt, "build_s": t_build, "first_step_s": t_first, "step_s": per_step,
        "wall_s_per_sim_s": per_step / model.dt, "node_steps_per_s": model.node_count / per_step,
        "steps": steps, "warmup": warmup,
    }


def run(sizes=(10, 20, 50), *, peers: bool = False, steps: int = 50, warmup: int = 100, device: str = "cpu",
        out: Path | None = None, progress=None) -> list[dict]:
    """Every size on native (and, with peers, on each installed engine); rows written to out/bench.csv as they finish."""
    if device != "cpu":
        raise SpringmeshError(f"--device {device}: the native solver has no GPU path yet (issue: fast native solver); use cpu")
    from ..validation.agreement import installed_solvers

    solvers = ["native"] + ([s for s in PEERS if s in installed_solvers()] if peers else [])
    info = {"machine": cpu_model(), "git_commit": git_commit()}
    rows: list[dict] = []
    path = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        path = out / "bench.csv"
    for n in sizes:
        scene = sj_sheet(n)
        for solver in solvers:
            if progress is not None:
                progress(f"{scene.name} on {solver}")
            row = {**measure(scene, solver, steps=steps, warmup=warmup), **versions(solver), **info}
            rows.append(row)
            if path is not None:
                write_csv(rows, path)
    return rows


def plot(rows: list[dict], path: Path) -> Path:
    """Wall seconds per simulated second and node-steps per second against node count, per solver (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for i, solver in enumerate(dict.fromkeys(r["solver"] for r in rows)):
        rs = sorted((r for r in rows if r["solver"] == solver), key=lambda r: r["nodes"])
        n = np.array([r["nodes"] for r in rs])
        ax.loglog(n, [r["wall_s_per_sim_s"] for r in rs], "o-", color=f"C{i}", label=solver)
        bx.loglog(n, [r["node_steps_per_s"] for r in rs], "o-", color=f"C{i}", label=solver)
    if rows:
        n = np.array(sorted({r["nodes"] for r in rows}), dtype=float)
        ref = min(r["wall_s_per_sim_s"] for r in rows if r["nodes"] == n[0])
        ax.loglog(n, ref * n / n[0], "k:", lw=1, label="linear in nodes")
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("nodes")
    ax.set_ylabel("wall s per simulated s (below the dashed line: faster than real time)")
    bx.set_xlabel("nodes")
    bx.set_ylabel("node-steps per second")
    for a in (ax, bx):
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    machine = rows[0]["machine"] if rows else ""
    fig.suptitle(f"The paper's SJ sheet under the 10 kg cube, dt = 0.01 s, one process, {machine}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def markdown(rows: list[dict]) -> str:
    lines = ["| scene | nodes | solver | build [s] | step [ms] | wall s per simulated s | node-steps/s |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['nodes']} | {r['solver']} | {r['build_s']:.3f} | {1e3 * r['step_s']:.2f} | "
                     f"{r['wall_s_per_sim_s']:.3g} | {r['node_steps_per_s']:.3g} |")
    return "\n".join(lines) + "\n"


__all__ = ["PEERS", "markdown", "measure", "plot", "run", "sj_sheet"]
