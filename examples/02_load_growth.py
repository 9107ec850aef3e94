"""Why the paper's K_eq grows with load, from the Python API: the SpringJoint sheet with and without
its 0.025 m dead zone, a few loads each, results in a resumable database, a power-law fit.

    python examples/02_load_growth.py [--quick] [--out DIR]
"""

import argparse
from pathlib import Path

from springmesh.experiments import ResultStore, paper, runner
from springmesh.experiments.sweep import Case

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--quick", action="store_true", help="a 5x5-cell sheet and two loads")
parser.add_argument("--out", type=Path, default=Path("results/load-growth-example"))
args = parser.parse_args()

cells, loads = (5, [1.0, 10.0]) if args.quick else (10, [1.0, 2.0, 5.0, 10.0])
cases = [Case(scene=paper.variant_scene(v, "SJ", cells, m), tags={"variant": v, "load_kg": m})
         for v in ("original", "no-dead-zone") for m in loads]
with ResultStore(args.out / "results.sqlite") as store:
    runner.execute(cases, store)
    rows = store.rows({c.key for c in cases})
for variant in ("original", "no-dead-zone"):
    sel = sorted((r for r in rows if r["tags"]["variant"] == variant), key=lambda r: r["tags"]["load_kg"])
    force = [r["tags"]["load_kg"] * 9.81 for r in sel]
    d = [abs(r["metrics"]["d_mean_m"]) for r in sel]
    fit = paper.power_fit(force, d)
    ks = ", ".join(f"{r['tags']['load_kg']:g} kg: {r['metrics']['k_eq_N_per_m']:.1f}" for r in sel)
    print(f"{variant:13s} K_eq [N/m] {ks};  F ~ d^{fit['exponent_p']:.2f}, F = K (d - d0) with K = "
          f"{fit['affine_K_N_per_m']:.0f} N/m, d0 = {fit['affine_d0_m']:+.3f} m")
print(f"results in {args.out}/results.sqlite")
