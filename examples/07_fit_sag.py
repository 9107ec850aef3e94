"""Fit a sheet's link stiffness to a measured sag curve, and get it back with its uncertainty.

The "measurement" is made here by springmesh itself: a 6x6-cell sheet of zero-length springs (k = 10 N/m,
perimeter frozen) under a point force of 1 to 4 N at its centre, D_mean read at rest, with 2% noise added (seed 1).
The fit starts from k = 20 N/m and returns k with one standard error, the reduced chi-square and a plot of the data
against the fitted curve. The data file it writes is the format `springmesh fit --data` reads (docs/fitting.md).

    python examples/07_fit_sag.py [--quick] [--out results/fit-example]
"""

import argparse
from pathlib import Path

import numpy as np
import tomli_w

import springmesh as sm
from springmesh.experiments.fit import plot

SHEET = {
    "name": "sag-sheet",
    "simulation": {"dt": 0.02, "duration": 20.0},
    "mesh": {"topology": "grid", "cells": [6, 6], "spacing": 1.0,
             "nodes": {"kind": "point", "mass": 0.01, "radius": 0.5, "gravity": False}},
    "links": {"law": "anchor", "stiffness": 20.0, "damping": 1.0, "tolerance": 0.0},
    "freeze": [{"select": "perimeter", "lock": "all"}],
    "forces": [{"select": "indices", "indices": [24], "force": [0.0, -1.0, 0.0]}],
}
K_TRUE = 10.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="three forces instead of five")
    ap.add_argument("--out", type=Path, default=Path("results/fit-example"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    scene = sm.scene_from_dict(SHEET)
    (args.out / "sag-sheet.toml").write_bytes(tomli_w.dumps(SHEET).encode())  # for `springmesh fit` (docs/fitting.md)
    forces = [-1.0, -2.5, -4.0] if args.quick else [-1.0, -1.75, -2.5, -3.25, -4.0]
    sag = []
    for f in forces:  # the "measurement": springmesh at the true k, then 2% noise
        model = sm.build(scene.with_updates({"links.stiffness": K_TRUE, "forces.0.force.1": f}))
        sag.append(sm.metrics.d_mean(model, sm.simulator(model).run().state))
    sag = np.array(sag) * (1.0 + 0.02 * np.random.default_rng(1).standard_normal(len(sag)))
    data = args.out / "sag.csv"
    data.write_text('# protocol = "response"\n# x_field = "forces.0.force.1"\n# y_metric = "d_mean_m"\n'
                    "force_N,d_mean_m\n" + "".join(f"{f:.6g},{d:.6g}\n" for f, d in zip(forces, sag)))

    result = sm.fit(scene, data, ["links.stiffness"], out=args.out)
    (k,), (err,) = result.values, result.uncertainty
    print(f"fitted links.stiffness = {k:.3f} +/- {err:.2g} N/m (made with {K_TRUE:g}); "
          f"reduced chi-square {result.chi2_reduced:.2f}; {result.runs} runs")
    plot(result, args.out / "fit.png", xlabel="force on the centre node [N]", ylabel="D_mean [m]",
         title="sag of a 6x6 sheet: data (2% noise) and the fit")
    print(f"wrote {args.out}/sag-sheet.toml, sag.csv, fit.png and fit.sqlite")


if __name__ == "__main__":
    main()
