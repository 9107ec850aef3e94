"""Where the native solver struggles, measured: figures, not assertions.

    python benchmarks/native_hard_cases.py impact [--steps 10]   # Scene 2's cloth meeting the sphere
    python benchmarks/native_hard_cases.py factor [--steps 3]    # the same steps' LUs, both pivot rules
    python benchmarks/native_hard_cases.py cj50 [--until 1.5]    # the 50x50 CJ sheet under the 10 kg cube
    python benchmarks/native_hard_cases.py protocol [--cells 40] [--until 3]   # a paper protocol CJ case

impact: the unity-scene2-gripper cloth (961 rigid nodes, k = 1000 N/m; no gripper, newton_tolerance
1e-3 N) run to t = 0.66 s, when it reaches the sphere, then per step: wall time, Newton iterations (of its
last substep), its substeps beyond one and its failed Newton solves, and the totals (docs/grippers.md, "On
the native solver").
factor: every matrix those steps factor, factored by springmesh.solvers.native._factor (diagonal pivots
first) and by SuperLU's default threshold pivoting: time and fill of each (the reason _factor exists).
cj50: springmesh.benchmarks.bench.sheet("CJ", 50) stepped until --until [s] or a failure: the time
reached and the wall seconds per simulated second (the native solver used to fail here at t = 1.33 s,
before links.LIMIT_DAMPER_RAMP).
protocol: the paper protocol's CJ case at --cells (10 kg, 1 m cube, dt 0.05 s as `springmesh experiment
paper` runs it) stepped to --until [s]: wall time, Newton iterations and halved steps, every 0.5 s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import springmesh as sm
from springmesh.errors import SimulationError


def _impact_sim():
    scene = sm.load_scene("unity-scene2-gripper").with_updates({"grippers": [], "solver.newton_tolerance": 1e-3})
    sim = sm.simulator(sm.build(scene))
    while sim.state().time < 0.66 - 1e-9:
        sim.step()
    return sim


def impact(steps: int) -> None:
    sim = _impact_sim()
    native = sim.solver
    print("t [s]  wall [s]  Newton iterations  substeps  failed solves")
    total = time.perf_counter()
    failed = 0
    for _ in range(steps):
        t0 = time.perf_counter()
        sim.step()
        fails = getattr(native, "failures", None)  # counted since the split memory (CALM_STEPS)
        failed += fails or 0
        print(f"{sim.state().time:5.2f}  {time.perf_counter() - t0:8.2f}  {native.newton_iterations:17d}  "
              f"{native.substeps:8d}"
              f"  {fails if fails is not None else '-':>13}", flush=True)
    print(f"{steps} steps in {time.perf_counter() - total:.1f} s of wall time, {failed} failed Newton solves")


def factor(steps: int) -> None:
    import scipy.sparse.linalg as spla

    from springmesh.solvers import native as N

    sim = _impact_sim()
    captured = []
    real = N._factor

    def record(A, r):
        captured.append((A.copy(), r.copy()))
        return real(A, r)

    N._factor = record
    try:
        for _ in range(steps):
            sim.step()
    finally:
        N._factor = real
    print(f"{len(captured)} factorizations of {captured[0][0].shape[0]} DOF over {steps} steps")
    print("matrix  diagonal pivots first [s]  fill  |  threshold pivoting [s]  fill")
    worst = []
    for k, (A, r) in enumerate(captured):
        t0 = time.perf_counter()
        lu = real(A, r)
        t1 = time.perf_counter()
        ref = spla.splu(A, permc_spec="MMD_AT_PLUS_A")
        t2 = time.perf_counter()
        worst.append((t2 - t1, t1 - t0))
        print(f"{k:6d}  {t1 - t0:26.3f}  {lu.L.nnz + lu.U.nnz:8d}  |  {t2 - t1:22.3f}  {ref.L.nnz + ref.U.nnz:8d}")
    slow = max(worst)
    print(f"slowest threshold-pivoting LU: {slow[0]:.3f} s (diagonal pivots first on the same matrix: {slow[1]:.3f} s)")


def cj50(until: float) -> None:
    from springmesh.benchmarks.bench import sheet

    sim = sm.simulator(sm.build(sheet("CJ", 50)))
    t0 = time.perf_counter()
    error = None
    try:
        while sim.state().time < until - 1e-9:
            sim.step()
    except SimulationError as err:
        error = str(err)
    t = sim.state().time
    wall = time.perf_counter() - t0
    print(f"50x50 CJ sheet on native: reached t = {t:.2f} s in {wall:.0f} s of wall time "
          f"({wall / max(t, 1e-9):.0f} s per simulated second)" + (f"; FAILED: {error}" if error else ""))


def protocol(cells: int, until: float) -> None:
    from springmesh.experiments.paper import paper_scene

    sim = sm.simulator(sm.build(paper_scene("CJ", cells, 10.0, 1.0)))
    native = sim.solver
    print(f"CJ {cells}x{cells}, 10 kg, 1 m cube, dt {sim.model.dt} s on native")
    print("t [s]  wall [s]  Newton iterations  halved steps  cube height [m]")
    t0 = time.perf_counter()
    iterations = halved = 0
    every = round(0.5 / sim.model.dt)
    k = 0
    while sim.state().time < until - 1e-9:
        sim.step()
        k += 1
        iterations += native.newton_iterations
        halved += native.failures > 0
        if k % every == 0:
            s = sim.state()
            print(f"{s.time:5.2f}  {time.perf_counter() - t0:8.1f}  {iterations:17d}  {halved:12d}  "
                  f"{s.body_positions[0, 1]:15.3f}",
                  flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["impact", "factor", "cj50", "protocol"])
    ap.add_argument("--cells", type=int, default=40)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--until", type=float, default=1.5)
    args = ap.parse_args()
    np.set_printoptions(precision=3)
    if args.mode == "impact":
        impact(args.steps or 10)
    elif args.mode == "factor":
        factor(args.steps or 3)
    elif args.mode == "cj50":
        cj50(args.until)
    else:
        protocol(args.cells, args.until)


if __name__ == "__main__":
    main()
