"""Native solver cost on the paper's scenes: figures, not assertions.

    python benchmarks/bench_native.py [--steps 100] [--warmup 50] [--sizes 20 50 100] [--out results/bench]

For each scene: build time, first-step time, steady-state time per step (after `warmup` steps),
wall seconds per simulated second and node-steps per second, with the machine, versions and git
commit in every row. Scenes: the original's Scene 3 (50x50 CJ, 8 m cube dropped onto it) and the
paper's SJ protocol sheet (20 m, r = spacing, 10 kg 1 m cube) at each size in --sizes.
All cases run one after another in the same process, so their ratios are comparable.
`springmesh bench --peers` measures the same sheets on native, PhysX and MuJoCo side by side.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import time
from pathlib import Path

import numpy as np
import scipy

import springmesh as sm
from springmesh.benchmarks.bench import sj_sheet
from springmesh.experiments.runner import cpu_model, git_commit


def measure(scene: sm.Scene, steps: int, warmup: int) -> dict:
    t0 = time.perf_counter()
    model = sm.build(scene)
    sim = sm.simulator(model)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.step()
    t_first = time.perf_counter() - t0
    sim.step(warmup)
    its = []
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
        its.append(sim.solver.newton_iterations)
    per_step = (time.perf_counter() - t0) / steps
    return {
        "scene": scene.name,
        "nodes": model.node_count,
        "links": model.link_count,
        "law": scene.links.law,
        "dt_s": model.dt,
        "build_s": round(t_build, 4),
        "first_step_s": round(t_first, 4),
        "step_s": round(per_step, 5),
        "wall_s_per_sim_s": round(per_step / model.dt, 3),
        "node_steps_per_s": round(model.node_count / per_step),
        "newton_iterations_mean": round(float(np.mean(its)), 2),
        "measured_from_t_s": round((1 + warmup) * model.dt, 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 50, 100])
    ap.add_argument("--no-cj", action="store_true", help="Skip the 50x50 CJ scene.")
    ap.add_argument("--out", type=Path, default=Path("results/bench"))
    args = ap.parse_args()
    meta = {
        "solver": "native", "springmesh": sm.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
        "python": platform.python_version(), "cpu": cpu_model(), "git_commit": git_commit(), "device": "cpu",
    }
    scenes = ([] if args.no_cj else [sm.load_scene("unity-scene3-cj")]) + [sj_sheet(n) for n in args.sizes]
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "bench_native.csv"
    writer = None
    with open(path, "w", newline="") as f:  # row by row: an interrupted run keeps the finished cases
        for sc in scenes:
            row = {**measure(sc, args.steps, args.warmup), **meta}
            if writer is None:
                writer = csv.DictWriter(f, fieldnames=list(row))
                writer.writeheader()
            writer.writerow(row)
            f.flush()
            print(f"{row['scene']:24s} {row['nodes']:6d} nodes  build {row['build_s']:.3f} s  first step "
                  f"{row['first_step_s']:.3f} s  "
                  f"step {row['step_s'] * 1e3:8.1f} ms  {row['wall_s_per_sim_s']:7.2f} wall s/sim s  "
                  f"{row['node_steps_per_s']:9d} node-steps/s  Newton {row['newton_iterations_mean']}", flush=True)
    print(json.dumps(meta))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
