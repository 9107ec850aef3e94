"""What makes a split pass's link law run 8 links at once: the law kernel built three ways, timed on the same links.

    python benchmarks/vectorize_probe.py [--law SJ|CJ] [--size 50] [--after 200]

On the paper's SJ (or CJ) sheet after `after` steps, the best of 8 captured graphs of 50 launches, in ns per
link, of `radial.law` (SJ) or `configurable.law` (CJ) (springmesh/solvers/fast/) compiled:

* as the solver builds it: Warp's CPU flags with LLVM's limit on run-time alias checks raised
  (split.VECTORIZE_FLAGS);
* with Warp's CPU flags alone: LLVM needs more alias checks for the law's 42 (SJ) or 57 (CJ) arrays than its
  default limit allows, and leaves the loop scalar ("too many memory checks needed");
* with vectorization off;

beside the gather through the links' ends (scalar) and the whole pass as the jacobi scheme runs it, where
runs of links are read and added from consecutive nodes (split.py: one link_run launch a run), and as the
CG scheme runs it (two launches a run, law_run and scatter_run_b). The three builds' results are checked
equal before anything is timed.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp

import springmesh as sm
from springmesh.benchmarks import bench
from springmesh.solvers.fast import FastSolver, common, integration


def _rebuilt(law: wp.Kernel, tag: str, flags: str) -> wp.Kernel:
    module = wp.get_module(f"vectorize_probe_{tag}")
    module.options.update({"enable_backward": False, "cpu_compiler_flags": flags})
    return wp.Kernel(law.func, key=f"law_{tag}", module=module)


def _best(launch, repeats: int = 50, rounds: int = 8) -> float:
    with wp.ScopedCapture(device="cpu") as cap:
        for _ in range(repeats):
            launch()
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        wp.capture_launch(cap.graph)
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--law", choices=["SJ", "CJ"], default="SJ")
    ap.add_argument("--size", type=int, default=50)
    ap.add_argument("--after", type=int, default=200)
    a = ap.parse_args()
    fs = FastSolver(sm.build(bench.sheet(a.law, a.size)), device="cpu", scheme="jacobi")
    fs.advance(a.after)
    saved = wp.zeros(1, dtype=int, device="cpu")
    wp.launch(common.flush_subnormals, 1, [saved], device="cpu")
    wp.launch(integration.predict, fs.total, [fs.x, fs.q, fs.v, fs.w, fs.h, fs.xp, fs.qp], device="cpu")
    (ra,) = fs.passes  # the paper's sheets have links of one law
    mod = ra.module
    warp_flags = wp.config.cpu_compiler_flags or "-march=native"
    laws = {"as built (alias checks raised)": mod.law,
            "Warp's flags alone": _rebuilt(mod.law, f"warp_{a.law}", warp_flags),
            "vectorization off": _rebuilt(mod.law, f"scalar_{a.law}",
                                          "-march=native -fno-vectorize -fno-slp-vectorize")}

    def gather_block(k):  # through the links' ends (a run's block is gathered inside law_run)
        first, n, _params, _flags, _run = ra.blocks[k]
        wp.launch(mod.gather, n, [fs.l_a, fs.l_b, fs.xp, fs.qp, fs.v, fs.w, first, *ra.gathered], device="cpu")

    def gathered():
        for k in range(len(ra.blocks)):
            gather_block(k)

    def law(kernel):  # over the first block: gather once, then the law alone
        _first, n, params, _flags, _run = ra.blocks[0]
        wp.launch(kernel, n, [*ra.gathered, *params, fs.h, 1.0, 1.0, *ra.results], device="cpu")

    from springmesh.solvers.fast.vectorized.flat import merge, predict_rows

    wp.launch(predict_rows, fs.total, [*fs._predict, *fs._row_views], device="cpu")  # the state as rows

    def whole():  # the pass as the jacobi scheme runs it: runs through link_run, node a's side merged in
        ra.launch(fs.l_a, fs.l_b, fs.xp, fs.qp, fs.v, fs.w, fs.h, 1.0, 1.0, fs.F, fs.T, fs.Dt, fs.Dr, False,
                  fs.cg_direction, fs.cg_scales, fs.cg_arm, "cpu", parts=fs.fused_a_side, rows=fs.rows)
        for total, part in fs._merges:
            wp.launch(merge, total.shape[0], [total, part], device="cpu")

    def two_launches():  # runs through law_run and scatter_run_b, with the law's results between them
        ra.launch(fs.l_a, fs.l_b, fs.xp, fs.qp, fs.v, fs.w, fs.h, 1.0, 1.0, fs.F, fs.T, fs.Dt, fs.Dr, False,
                  fs.cg_direction, fs.cg_scales, fs.cg_arm, "cpu")

    gather_block(0)
    results = {}
    for name, kernel in laws.items():
        law(kernel)
        results[name] = np.stack([r.numpy() for r in ra.results])
    first_result = next(iter(results.values()))
    for name, res in results.items():
        if not np.allclose(res, first_result, rtol=1e-5, atol=1e-6 * np.abs(first_result).max()):
            raise SystemExit(f"{mod.__name__}.law built {name} gives other results: not the same computation")
    n_law = ra.blocks[0][1]
    runs = {"indexed gather": (gathered, ra.count),
            **{f"law, {name}": ((lambda k=kernel: law(k)), n_law) for name, kernel in laws.items()},
            "whole pass": (whole, ra.count), "whole pass in two launches a run": (two_launches, ra.count)}
    n_runs = sum(blk[4] is not None for blk in ra.blocks)
    print(f"{a.law} {a.size}x{a.size}, {ra.count} links through {mod.__name__} in {len(ra.blocks)} blocks ({n_runs} of "
          f"them runs), after {a.after} steps "
          "(ns per link; each line one round)")
    for _round in range(2):  # this machine's speed drifts: compare within a round
        print("  " + "   ".join(f"{name}: {_best(run) / count * 1e9:.1f}" for name, (run, count) in runs.items()))
    wp.launch(common.restore_subnormals, 1, [saved], device="cpu")


if __name__ == "__main__":
    main()
