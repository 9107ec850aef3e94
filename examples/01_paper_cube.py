"""The paper's cube-on-sheet experiment through the Python API.

Loads the `paper-cube-sj` preset (20 m sheet, 20x20 cells, SpringJoint links, 10 kg cube), runs it
until it settles, prints D_mean, K_eq and the contact force, compares the paper's D_mean variant
with the original chart script's (nodes that moved >= 1 mm), and saves a height-coloured picture.
With --quick the sheet has 10x10 cells (2 m spacing, r = 2 m), which settles in a few seconds.

    python examples/01_paper_cube.py [--quick] [--out results/example-01]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import springmesh as sm
from springmesh.viewer import sheet_picture


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="10x10 cells instead of 20x20")
    ap.add_argument("--out", type=Path, default=Path("results/example-01"))
    args = ap.parse_args()

    scene = sm.load_scene("paper-cube-sj")
    if args.quick:
        scene = scene.with_updates({"mesh.cells": [10, 10], "mesh.spacing": 2.0, "mesh.nodes.radius": 2.0})
    model = sm.build(scene)
    print(f"{scene.name}: {model.node_count} nodes, {model.link_count} links, "
          f"{int(model.node_frozen.sum())} frozen, cube {model.body_mass[0]:g} kg")

    result = sm.simulator(model).run()
    if not result.settled:
        raise SystemExit(f"did not settle in {result.state.time:.1f} s: {result.error or 'raise simulation.duration'}")
    state = result.state
    print(f"settled at t = {result.settle_time:.2f} s after {result.steps} steps ({result.wall_time:.1f} s wall)")

    d_paper = sm.metrics.d_mean(model, state)  # all non-frozen nodes (the paper's definition)
    d_chart = sm.metrics.d_mean(model, state, threshold=0.001)  # the chart script's 1 mm cut
    print(f"D_mean = {d_paper:.4f} m  (1 mm cut: {d_chart:.4f} m)")
    print(f"K_eq   = {sm.metrics.k_eq(model, state):.2f} N/m  (1 mm cut: "
          f"{sm.metrics.k_eq(model, state, threshold=0.001):.2f} N/m)")
    print(f"D_max  = {sm.metrics.d_max(model, state):.4f} m")
    print(f"contact force on the cube = {sm.metrics.contact_force(model, state)[1]:.3f} N "
          f"(its weight: {sm.metrics.load_weight(model):.3f} N)")

    args.out.mkdir(parents=True, exist_ok=True)
    path = sheet_picture(model, state, args.out / "sheet.png", title=f"{scene.name}: D_mean = {d_paper:.3f} m")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
