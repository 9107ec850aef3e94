"""A sheet made of a real material: calibrate, check the prediction, run it under a cube.

Calibrates a 1 mm natural-rubber sheet (the `rubber-sheet-cube` preset: E = 1.5 MPa, nu = 0.45,
1100 kg/m^3) on its 20x20-cell grid, prints the link constants and the effective moduli the
calibrated lattice has (from the numerical homogenisation), runs the 200 g cube on it until it
settles, prints the deflection and K_eq, and saves a height-coloured picture. The closed-form
checks of such materials are `springmesh validate`'s job. With --quick the sheet has 10x10 cells.

    python examples/03_material_sheet.py [--quick] [--out results/example-03]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import springmesh as sm
from springmesh.viewer import sheet_picture


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="10x10 cells instead of 20x20")
    ap.add_argument("--out", type=Path, default=Path("results/example-03"))
    args = ap.parse_args()

    scene = sm.load_scene("rubber-sheet-cube")
    if args.quick:
        scene = scene.with_updates({"mesh.cells": [10, 10], "mesh.spacing": 0.02, "mesh.nodes.radius": 0.01})
    model = sm.build(scene)
    cal = model.calibration
    p = cal.predicted
    mat = scene.material
    print(f"{scene.name}: {model.node_count} nodes, {model.link_count} links, {len(model.hinge_nodes)} hinges, "
          f"{len(model.area_nodes)} area elements")
    print(f"  k from {cal.link_stiffness.min():.4g} to {cal.link_stiffness.max():.4g} N/m, "
          f"node mass up to {model.node_mass.max() * 1e3:.4g} g, Rayleigh beta {cal.rayleigh_beta:.3g} s")
    print(f"  calibrated lattice: E t = {p['E_x']:.5g} N/m (target {mat.youngs_modulus * mat.thickness:.5g}), "
          f"nu = {p['nu_xz']:.4f} (target {mat.poisson_ratio}), anisotropy {p['anisotropy']:+.1e}; "
          f"D = {p['bending']['D_x']:.4g} N m")

    result = sm.simulator(model).run()
    if not result.settled:
        raise SystemExit(f"did not settle in {result.state.time:.2f} s: {result.error or 'raise simulation.duration'}")
    s = sm.metrics.summary(model, result.state)
    print(f"settled at t = {result.settle_time:.3f} s: D_max = {-s['d_max_m'] * 1e3:.3f} mm, "
          f"D_mean = {-s['d_mean_m'] * 1e3:.3f} mm, K_eq = {s['k_eq_N_per_m']:.4g} N/m, "
          f"contact force {s['contact_force_N']:.4g} N (weight {s['load_weight_N']:.4g} N)")
    args.out.mkdir(parents=True, exist_ok=True)
    sheet_picture(model, result.state, args.out / "sheet.png", title=f"{scene.name}, settled")
    print(f"wrote {args.out / 'sheet.png'}")


if __name__ == "__main__":
    main()
