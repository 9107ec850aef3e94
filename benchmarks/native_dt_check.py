"""Does the native rest state depend on the step? The protocol's cases at a smaller dt against the stored answers.

    python benchmarks/native_dt_check.py [--cells 5,10] [--joints CJ,SJ] [--loads 1,5,10] [--cubes 1,2,4,8]
                                         [--dt 0.01] [--out dt-check.csv]

Each protocol case of the given grids runs on the native solver at --dt until it settles, and its |D_mean| is
compared with the stored answer (springmesh.experiments.paper.native_reference, measured at the protocol's
DEFAULT_DT_S). Backward Euler's rest state does not depend on the step where the rest state is unique; static
friction holds a node wherever the path left it, so where friction holds nodes the rest state moves with the
step. Prints one line per case as it finishes and a Markdown table at the end; --out keeps the rows as CSV.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import time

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
    a = ap.parse_args()
    refs, notes = paper.native_reference()
    rows = []
    for joint in a.joints.split(","):
        for cells in (int(c) for c in a.cells.split(",")):
            for load in (float(m) for m in a.loads.split(",")):
                for cube in (float(e) for e in a.cubes.split(",")):
                    ref = refs[paper.reference_key(joint, "original", cells, load, cube)]
                    model = sm.build(paper.paper_scene(joint, cells, load, cube, dt=a.dt))
                    t = time.perf_counter()
                    r = sm.simulator(model, "native").run()
                    d = abs(sm.metrics.d_mean(model, r.state)) if r.ok else float("nan")
                    row = {"joint": joint, "cells": cells, "load_kg": load, "cube_m": cube,
                           "stored_d_mean_m": ref.d_mean_m, "d_mean_m": d, "difference": d / ref.d_mean_m - 1,
                           "settled": int(r.settled), "wall_s": time.perf_counter() - t}
                    rows.append(row)
                    print(f"{joint} {cells}x{cells} {load:g} kg {cube:g} m: {d:.5f} m at dt {a.dt:g} s, stored "
                          f"{ref.d_mean_m:.5f} m ({row['difference']:+.2%}), {row['wall_s']:.1f} s", flush=True)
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
    print("| case | stored [m] | at dt {:g} s [m] | difference |".format(a.dt))
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['joint']} {r['cells']}x{r['cells']} {r['load_kg']:g} kg {r['cube_m']:g} m | "
              f"{r['stored_d_mean_m']:.5f} | {r['d_mean_m']:.5f} | {r['difference']:+.2%} |")
    off = [r for r in rows if abs(r["difference"]) > paper.REFERENCE_TOLERANCE]
    print(f"\n{len(off)} of {len(rows)} cases move by more than {paper.REFERENCE_TOLERANCE:.1%} with the step.")


if __name__ == "__main__":
    main()
