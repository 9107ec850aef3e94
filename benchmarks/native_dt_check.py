"""Does the native rest state depend on the step? The protocol's cases at a smaller dt against the stored answers.

    python benchmarks/native_dt_check.py [--cells 5,10] [--joints CJ,SJ] [--loads 1,5,10] [--cubes 1,2,4,8]
                                         [--dt 0.01] [--out dt-check.csv] [--converge [--change 0.001]
                                         [--step-file src/springmesh/experiments/data/paper-native-step.csv]]

Each protocol case of the given grids runs on the native solver at --dt until it settles, and its |D_mean| is
compared with the stored answer (springmesh.experiments.paper.native_reference, measured at the protocol's
DEFAULT_DT_S). Backward Euler's rest state does not depend on the step where the rest state is unique; static
friction holds a node wherever the path left it, so where friction holds nodes the rest state moves with the
step. Prints one line per case as it finishes and a Markdown table at the end; --out keeps the rows as CSV.

--converge halves the step from --dt until two halvings in a row each move |D_mean| by less than --change
(relative), or the step falls below --min-dt; the answer is the last run's. Two, because one can stall: CJ 5x5
1 kg 1 m moved 0.07% from dt 0.01 to 0.005 s, then 0.33% to 0.0025 s. Some SJ answers (the dead zone) scatter
by a few tenths of a percent from one step to the next without settling on a value; --step-file keeps an answer
whose last two halvings moved it by at most --accept (half the protocol's 0.5% tolerance), with that change, and
merges it into the packaged step-converged answers (paper.STEP_REFERENCE_FILE), which the protocol's reports check
a run against where they hold a case.
"""

from __future__ import annotations

import argparse
import csv
import math
import subprocess
import time
from pathlib import Path

import springmesh as sm
from springmesh.experiments import paper
from springmesh.experiments.runner import cpu_model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", default="5,10", help="grids, comma-separated (of paper.GRIDS)")
    ap.add_argument("--joints", default="CJ,SJ")
    ap.add_argument("--loads", default=",".join(f"{m:g}" for m in paper.LOADS_KG), help="loads [kg] (of LOADS_KG)")
    ap.add_argument("--cubes", default=",".join(f"{e:g}" for e in paper.CUBES_M), help="cube edges [m] (of CUBES_M)")
    ap.add_argument("--dt", type=float, default=0.01, help="the step to compare with the stored answers' [s]")
    ap.add_argument("--out", default=None, help="CSV of the rows")
    ap.add_argument("--converge", action="store_true", help="halve the step until the answer stops moving")
    ap.add_argument("--change", type=float, default=0.001, help="--converge: relative change that ends the halving")
    ap.add_argument("--min-dt", type=float, default=0.0003, help="--converge: the smallest step tried [s]")
    ap.add_argument("--step-file", default=None, help="--converge: merge the answers into this step-reference CSV")
    ap.add_argument("--accept", type=float, default=0.0025,
                    help="--step-file: keep an answer whose last two halvings moved it by at most this (relative)")
    a = ap.parse_args()
    refs, notes = paper.native_reference(step_text="")  # the protocol step's
    rows = []
    for joint in a.joints.split(","):
        for cells in (int(c) for c in a.cells.split(",")):
            for load in (float(m) for m in a.loads.split(",")):
                for cube in (float(e) for e in a.cubes.split(",")):
                    ref = refs[paper.reference_key(joint, "original", cells, load, cube)]
                    row = converge(joint, cells, load, cube, a.dt, a.change if a.converge else math.inf, a.min_dt)
                    row = {"joint": joint, "cells": cells, "load_kg": load, "cube_m": cube,
                           "stored_d_mean_m": ref.d_mean_m, **row, "difference": row["d_mean_m"] / ref.d_mean_m - 1}
                    rows.append(row)
                    print(f"{joint} {cells}x{cells} {load:g} kg {cube:g} m: {row['d_mean_m']:.6g} m at dt "
                          f"{row['dt_s']:g} s, stored {ref.d_mean_m:.5f} m ({row['difference']:+.2%}), "
                          f"{row['wall_s']:.1f} s", flush=True)
                    if a.step_file and row["settled"] and row["halving_change"] <= a.accept:
                        write_step_file(Path(a.step_file), [row])  # case by case: a stopped run keeps its answers
    if a.out:
        with open(a.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    print(f"\nnative at dt {a.dt:g} s against the stored answers ({' '.join(notes)}); git {commit}, "
          f"{cpu_model()}\n")
    print("| case | stored [m] | dt [s] | native [m] | difference |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['joint']} {r['cells']}x{r['cells']} {r['load_kg']:g} kg {r['cube_m']:g} m | "
              f"{r['stored_d_mean_m']:.5f} | {r['dt_s']:g} | {r['d_mean_m']:.5f} | {r['difference']:+.2%} |")
    off = [r for r in rows if abs(r["difference"]) > paper.REFERENCE_TOLERANCE]
    print(f"\n{len(off)} of {len(rows)} cases move by more than {paper.REFERENCE_TOLERANCE:.1%} with the step.")


def run_native(joint: str, cells: int, load: float, cube: float, dt: float) -> tuple[float, bool]:
    """(|D_mean| [m] of the native rest state at step dt (NaN if the run failed), whether it settled)."""
    model = sm.build(paper.paper_scene(joint, cells, load, cube, dt=dt))
    r = sm.simulator(model, "native").run()
    return (abs(sm.metrics.d_mean(model, r.state)) if r.ok else float("nan")), bool(r.settled)


def converge(joint: str, cells: int, load: float, cube: float, dt: float, change: float, min_dt: float) -> dict:
    """The native answer at dt, then at halved steps until two halvings in a row each move it by at most `change`
    (math.inf: dt alone) or the step would fall below min_dt; halving_change is the larger of the last two."""
    t = time.perf_counter()
    d, settled = run_native(joint, cells, load, cube, dt)
    moved, last = math.inf, math.inf
    while change < math.inf and max(moved, last) > change and dt / 2 >= min_dt and math.isfinite(d):
        finer, settled = run_native(joint, cells, load, cube, dt / 2)
        last, moved = moved, abs(finer / d - 1)
        d, dt = finer, dt / 2
        print(f"  {joint} {cells}x{cells} {load:g} kg {cube:g} m: {d:.5f} m at dt {dt:g} s ({moved:.3%} from the "
              f"step before)", flush=True)
    return {"dt_s": dt, "d_mean_m": d, "halving_change": max(moved, last), "settled": int(settled),
            "wall_s": time.perf_counter() - t}


def write_step_file(path: Path, rows: list[dict]) -> None:
    """Merge rows into the step-converged answers at `path` (a case already there is replaced)."""
    old, _ = paper.step_reference(path.read_text() if path.is_file() else "")
    merged = {paper.reference_key(r.joint, r.variant, r.cells, r.load_kg, r.cube_m): r for r in old.values()}
    for r in rows:
        merged[paper.reference_key(r["joint"], "original", r["cells"], r["load_kg"], r["cube_m"])] = paper.Reference(
            r["joint"], "original", r["cells"], r["load_kg"], r["cube_m"], r["d_mean_m"], bool(r["settled"]),
            r["dt_s"], r["halving_change"])
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    lines = ["# The native solver's answers converged in the step, for protocol cases whose rest state moves with it",
             "# (static friction holds nodes wherever the path left them): D_mean as a magnitude [m] at dt_s, the step",
             "# whose last two halvings each moved it by at most halving_change (relative).",
             f"# source: `python benchmarks/native_dt_check.py --converge`, git {commit}, machine {cpu_model()}.",
             "# joint,variant,cells,load_kg,cube_m,d_mean_m,settled,dt_s,halving_change"]
    for r in sorted(merged.values(), key=lambda r: (r.joint, r.cells, r.load_kg, r.cube_m)):
        lines.append(f"{r.joint},{r.variant},{r.cells},{r.load_kg:g},{r.cube_m:g},{r.d_mean_m:.6g},{int(r.settled)},"
                     f"{r.dt_s:g},{r.halving_change:.3g}")
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {len(merged)} answers to {path}")


if __name__ == "__main__":
    main()
