"""K_eq against the load, every load in one launch of the fast solver.

The paper's SJ protocol sheet (20 m, 20x20 cells, frozen perimeter, the 1 m cube) with ten cube masses
from 1 to 10 kg, run as one batch (springmesh.solvers.fast.FastSolver on a list of models) until each
sheet settles on its own (springmesh.experiments.batch.BatchRun). Prints D_mean and K_eq per load, the
batch's wall time beside the time one scene takes alone, and plots K_eq against the load. K_eq grows
with the load: a membrane without pre-tension stiffens as it deflects (docs/experiments.md).
On the CPU a batch costs about what its scenes cost one after another (the kernels run on one core);
on a GPU (--device cuda) the whole batch is one launch, which is where batching pays.

    python examples/04_fast_batch.py [--quick] [--device cpu|cuda|auto] [--out results/example-04]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import springmesh as sm
from springmesh import metrics
from springmesh.experiments.batch import BatchRun
from springmesh.solvers.fast import FastSolver


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="10x10 cells and four loads")
    ap.add_argument("--device", default="cpu", help="cpu, cuda or auto")
    ap.add_argument("--out", type=Path, default=Path("results/example-04"))
    args = ap.parse_args()

    base = sm.load_scene("paper-cube-sj")
    if args.quick:
        base = base.with_updates({"mesh.cells": [10, 10], "mesh.spacing": 2.0, "mesh.nodes.radius": 2.0})
    masses = np.linspace(1.0, 10.0, 4 if args.quick else 10)
    models = [sm.build(base.with_updates({"bodies.cube.mass": float(m)})) for m in masses]

    t0 = time.perf_counter()
    solver = FastSolver(models, device=args.device)
    results = BatchRun(solver).run()
    wall = time.perf_counter() - t0
    print(f"{len(models)} scenes of {models[0].node_count} nodes in one launch on {solver.device}, "
          f"{solver.substeps} substeps per step: {wall:.2f} s wall")
    k_eq = []
    for m, model, res in zip(masses, models, results):
        d = metrics.d_mean(model, res.state)
        k_eq.append(metrics.k_eq(model, res.state))
        state = "settled" if res.settled else f"not settled ({res.error or 'duration reached'})"
        print(f"  {m:5.2f} kg: D_mean = {d:+.4f} m, K_eq = {k_eq[-1]:7.2f} N/m, {state} at t = {res.state.time:.1f} s")

    t0 = time.perf_counter()
    alone = sm.Simulator(models[-1], "fast").run()
    print(f"the heaviest load alone on the same solver: {time.perf_counter() - t0:.2f} s wall "
          f"(settled: {alone.settled})")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    args.out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.plot(masses * 9.81, k_eq, "o-")
    ax.set_xlabel("load m g [N]")
    ax.set_ylabel("K_eq [N/m]")
    ax.set_title(f"{base.name}, {models[0].node_count} nodes, one fast-solver batch", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = args.out / "k_eq_vs_load.png"
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
