"""The fast solver's targets, measured: speed beside PhysX and the peers, accuracy at rest, scaling, GPU.

    python benchmarks/bench_fast.py speed    [--sizes 50] [--laws SJ,CJ]      # fast vs native, PhysX, MuJoCo, Newton
    python benchmarks/bench_fast.py accuracy [--size 20] [--laws SJ,CJ]       # D_mean at rest vs the converged native
    solve
    python benchmarks/bench_fast.py scaling  [--sizes 10,32,100,316,1000]     # cost against node count, 1e2..1e6 nodes
    python benchmarks/bench_fast.py gpu                                       # 1e6 nodes, 1000 batched sheets and the
    work-precision cases on CUDA
    python benchmarks/bench_fast.py precision [--sizes 20]                    # error against cost, every solver swept
    python benchmarks/bench_fast.py subnormals [--size 50] [--laws SJ,CJ]     # flushing subnormals to zero, on and off
    python benchmarks/bench_fast.py profile  [--size 50] [--laws SJ,CJ] [--after 200] [--keep-subnormals]
                                             [--links-in-one-kernel] [--scheme jacobi|cg] [--flat off]
                                                                          # kernel by kernel
    python benchmarks/bench_fast.py friction [--size 20] [--laws CJ]          # both schemes' rest states, friction on
    and off
    python benchmarks/bench_fast.py split    [--sizes 20,50,100,316] [--laws SJ,CJ]  # split passes against one kernel
    python benchmarks/bench_fast.py fused    [--sizes 32,50,70,100,140,316] [--laws SJ,CJ]  # a run in one launch or two

Figures, not assertions: each mode prints a table and writes results/bench-fast/<mode>/. The speed and
scaling modes are `springmesh bench` with the matching options; accuracy runs every solver until its
settle test holds and compares its D_mean with the native solver's (float64, converged to 1e-4 of the load),
which is what "equal or better accuracy" is measured against. The native solve of the 50x50 CJ sheet takes
hours to settle (benchmarks/native_hard_cases.py cj50), so CJ accuracy is measured at 20x20 by default.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import springmesh as sm
from springmesh import metrics
from springmesh.benchmarks import bench
from springmesh.experiments.report import write_csv
from springmesh.validation.agreement import installed_solvers


def _bench(args: list[str]) -> int:
    return subprocess.call([sys.executable, "-m", "springmesh", "bench", *args])


def accuracy(size: int, laws: list[str], out: Path) -> None:
    solvers = ["native", "fast", "fast-jacobi"] + [s for s in ("physx", "mujoco") if s in installed_solvers()]
    rows = []
    for law in laws:
        scene = bench.sheet(law, size).with_updates({"simulation.duration": 120.0})
        model = sm.build(scene)
        jacobi = sm.build(scene.with_updates({"fast": {"scheme": "jacobi"}}))  # the scheme of the speed figures
        ref = None
        for solver in solvers:
            t0 = time.perf_counter()
            try:
                if solver == "fast-jacobi":
                    res = sm.Simulator(jacobi, "fast").run()
                else:
                    res = sm.Simulator(model, solver).run()
            except sm.SpringmeshError as err:  # an engine that cannot express the scene
                print(f"{scene.name} on {solver}: {err}")
                continue
            d = metrics.d_mean(model, res.state)
            if solver == "native":
                ref = d if res.settled else None
            rows.append({"scene": scene.name, "solver": solver, "settled": res.settled,
                         "settle_time_s": res.settle_time,
                         "d_mean_m": d, "d_mean_vs_native": (d - ref) / abs(ref) if ref else float("nan"),
                         "wall_s": time.perf_counter() - t0, "error": res.error or ""})
            r = rows[-1]
            print(f"{r['scene']:24s} {solver:8s} settled={r['settled']!s:5s} D_mean={d:+.5f} m "
                  f"vs native {100 * r['d_mean_vs_native']:+.2f}%  wall {r['wall_s']:.1f} s {r['error']}")
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "accuracy.csv")
    print(f"wrote {out / 'accuracy.csv'}")


def subnormals(size: int, laws: list[str], steps: int = 300, rounds: int = 3) -> None:
    """The first `steps` steps from rest on the jacobi scheme, with subnormal floats flushed to zero and kept,
    alternating: wall time per step (the mean, since subnormals come and go as the first wave crosses the sheet)."""
    from springmesh.solvers.fast import FastSolver

    for law in laws:
        model = sm.build(bench.sheet(law, size))
        for _ in range(rounds):
            for flush in (True, False):
                options = replace(model.options.fast, flush_subnormals=flush)
                fs = FastSolver(model, options=options, device="cpu", scheme="jacobi")
                fs.advance(1)  # compile and capture
                t0 = time.perf_counter()
                fs.advance(steps)
                ms = (time.perf_counter() - t0) / steps * 1e3
                print(f"{law} {size}x{size} jacobi, subnormals {'flushed' if flush else 'kept   '}: {ms:.3f} ms per "
                      f"step "
                      f"over the first {steps} steps, D_mean {fs.metrics()[0][0]:+.6f} m")


def profile(size: int, laws: list[str], scheme: str = "jacobi", repeats: int = 50, rounds: int = 6, *,
            after: int = 200, keep_subnormals: bool = False, one_kernel: bool = False, flat: bool = True) -> None:
    """Each kernel launch of one substep, after `after` steps (200: the cube resting on the sheet), replayed alone in a
    captured graph of `repeats` launches: the best of `rounds` replays, per launch, summed per kernel. A
    kernel replayed alone finds its data in cache, so the sum runs below a real substep's time; compare
    kernels with each other, and variants of a kernel in one process (this machine drifts by up to 2x).
    keep_subnormals: the run and the replays keep IEEE subnormals (flush_subnormals off), to see what they cost.
    one_kernel: every link goes through forces.links (split_passes off), to compare with the split passes.
    flat = False: the general per-body kernels (flat_kernels off), to compare with vectorized/flat.py and cgnodes.py."""
    import warp as wp

    from springmesh.solvers.fast import FastSolver, common

    for law in laws:
        model = sm.build(bench.sheet(law, size))
        options = replace(model.options.fast, flush_subnormals=not keep_subnormals, split_passes=not one_kernel,
                          flat_kernels=flat)
        fs = FastSolver(model, options=options, device="cpu", scheme=scheme)
        fs.advance(after)
        launches = []
        real = wp.launch

        def record(kernel, dim, inputs=None, **kw):
            launches.append((kernel, dim, inputs, kw))
            return real(kernel, dim, inputs, **kw)

        wp.launch = record
        try:
            (fs._cg_substep if scheme == "cg" else fs._substep)()
        finally:
            wp.launch = real
        saved = wp.zeros(1, dtype=int, device="cpu")
        if not keep_subnormals:
            wp.launch(common.flush_subnormals, 1, [saved], device="cpu")
        cost: dict[str, float] = {}
        for kernel, dim, inputs, kw in launches:
            with wp.ScopedCapture(device="cpu") as cap:
                for _ in range(repeats):
                    real(kernel, dim, inputs, **kw)
            best = float("inf")
            for _ in range(rounds):
                t0 = time.perf_counter()
                wp.capture_launch(cap.graph)
                best = min(best, (time.perf_counter() - t0) / repeats)
            cost[kernel.key] = cost.get(kernel.key, 0.0) + best
        if not keep_subnormals:
            wp.launch(common.restore_subnormals, 1, [saved], device="cpu")
        total = sum(cost.values())
        kept = ((", subnormals kept" if keep_subnormals else "")
                + (", every link in forces.links" if one_kernel else "") + ("" if flat else ", general kernels"))
        print(f"{law} {size}x{size}, {scheme}, {fs.substeps} substeps of {fs.h * 1e3:.3g} ms, {fs.L} links, {fs.N} "
              f"nodes, "
              f"after {after} steps{kept}:")
        for name, t in sorted(cost.items(), key=lambda kv: -kv[1]):
            print(f"  {name:20s} {t * 1e6:8.1f} us  {100 * t / total:4.0f}%")
        print(f"  {'a substep':20s} {total * 1e6:8.1f} us")


def _alternate(sizes: list[int], laws: list[str], settings: dict[str, dict], rounds: int = 8) -> None:
    """A jacobi step of the paper's sheets with the fast solver's options set two ways (settings: label ->
    {option: value}), both solvers built in one process and timed in alternating chunks of about 0.03 s each, so
    that the machine's drift falls on both alike. Prints each way's median step and the ratio of the second to
    the first."""
    from springmesh.solvers.fast import FastSolver

    (first, _), (second, _) = settings.items()
    for law in laws:
        for size in sizes:
            model = sm.build(bench.sheet(law, size))
            solvers = {}
            for label, way in settings.items():
                options = replace(model.options.fast, **way)
                solvers[label] = FastSolver(model, options=options, device="cpu", scheme="jacobi")
                solvers[label].advance(20)
            t0 = time.perf_counter()
            solvers[first].advance(5)
            chunk = max(1, int(0.03 / ((time.perf_counter() - t0) / 5)))
            cost: dict[str, list[float]] = {label: [] for label in settings}
            for r in range(rounds):
                for label in (list(settings) if r % 2 == 0 else list(settings)[::-1]):
                    t0 = time.perf_counter()
                    solvers[label].advance(chunk)
                    solvers[label].metrics()
                    cost[label].append((time.perf_counter() - t0) / chunk)
            one, two = (float(np.median(cost[label])) for label in (first, second))
            print(f"{law} {size}x{size} ({model.node_count} nodes, {model.link_count} links): a step {one * 1e6:.0f} "
                  f"us "
                  f"{first}, {two * 1e6:.0f} us {second}: {two / one:.2f}x")


def split_passes(sizes: list[int], laws: list[str]) -> None:
    """A jacobi step with split.py's vectorized passes (radial.py for distance and anchor links, configurable.py
    for ConfigurableJoints) and with every link in forces.links (split_passes off)."""
    _alternate(sizes, laws, {"with the split passes": {"split_passes": True},
                             "with every link in forces.links": {"split_passes": False}})


def fused_runs(sizes: list[int], laws: list[str]) -> None:
    """A jacobi step with a run of links in one launch on the state's rows (fused_runs, at any size: the solver
    uses it up to fused_max_nodes) and in two launches (law_run, scatter_run_b): where the limit comes from."""
    _alternate(sizes, laws, {"in one launch a run": {"fused_runs": True, "fused_max_nodes": 1 << 62},
                             "in two launches a run": {"fused_runs": False}})


def friction(size: int, laws: list[str]) -> None:
    """Rest states of both fast schemes with the scene's friction and with none: where friction holds the load,
    the rest state depends on the path the scheme takes to it; without friction the statics alone decide."""
    off = {"mesh.nodes.friction_static": 0.0, "mesh.nodes.friction_dynamic": 0.0,
           "bodies.0.friction_static": 0.0, "bodies.0.friction_dynamic": 0.0}
    for law in laws:
        for with_friction in (True, False):
            for scheme in ("cg", "jacobi"):
                updates = {"fast": {"scheme": scheme}, "simulation.duration": 200.0, **({} if with_friction else off)}
                model = sm.build(bench.sheet(law, size).with_updates(updates))
                res = sm.Simulator(model, "fast").run()
                at = f"settled at {res.settle_time:.1f} s" if res.settled else "not settled at 200 s"
                print(f"{law} {size}x{size}, friction {'on ' if with_friction else 'off'}, {scheme:6s}: "
                      f"D_mean {metrics.d_mean(model, res.state):+.5f} m, {at}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["speed", "accuracy", "scaling", "gpu", "precision", "subnormals", "profile",
                                     "friction", "split", "fused"])
    ap.add_argument("--sizes", default=None)
    ap.add_argument("--size", type=int, default=None,
                    help="grid cells per side (accuracy and friction: 20, subnormals and profile: 50)")
    ap.add_argument("--laws", default=None, help="SJ, CJ or both, comma-separated (friction: CJ, the others: SJ,CJ)")
    ap.add_argument("--out", type=Path, default=Path("results/bench-fast"))
    ap.add_argument("--after", type=int, default=200, help="profile: steps run before the kernels are timed")
    ap.add_argument("--keep-subnormals", action="store_true", help="profile: run and time with IEEE subnormals")
    ap.add_argument("--links-in-one-kernel", action="store_true",
                    help="profile: every link through forces.links, not split.py's vectorized passes")
    ap.add_argument("--scheme", choices=["jacobi", "cg"], default="jacobi", help="profile: the scheme's substep")
    ap.add_argument("--flat", choices=["on", "off"], default="on",
                    help="profile: off: the general per-body kernels, not the vectorized flat ones")
    a = ap.parse_args()
    a.laws = a.laws or {"friction": "CJ"}.get(a.mode, "SJ,CJ")
    out = a.out / a.mode
    if a.mode == "speed":
        sys.exit(_bench(["--peers", "--laws", a.laws, "--sizes", a.sizes or "50", "--steps", "100", "--warmup", "100",
                         "--out", str(out)]))
    if a.mode == "scaling":
        sys.exit(_bench(["--solvers", "fast,fast-jacobi", "--sizes", a.sizes or "10,32,100,316,1000", "--steps", "20",
                         "--warmup", "20", "--out", str(out)]))
    if a.mode == "precision":
        sys.exit(_bench(["--precision", "--sizes", a.sizes or "20", "--out", str(out)]))
    if a.mode == "gpu":
        code = _bench(["--solvers", "fast", "--device", "cuda", "--sizes", "1000", "--steps", "100", "--warmup", "20",
                       "--out", str(out / "1M")])
        code = code or _bench(["--solvers", "fast", "--device", "cuda", "--sizes", "50", "--batch", "1000",
                               "--steps", "100", "--warmup", "20", "--out", str(out / "batch")])
        # the fast solver's and Newton's work-precision fronts on the GPU, against a reference run there too
        sys.exit(code or _bench(["--precision", "--device", "cuda", "--sizes", a.sizes or "50", "--solvers",
                                 "fast,fast-jacobi,newton-semi,newton-xpbd,newton-vbd", "--out",
                                 str(out / "precision")]))
    laws = [v.strip().upper() for v in a.laws.split(",")]
    if a.mode == "split":
        split_passes([int(v) for v in (a.sizes or "20,50,100,316").split(",")], laws)
        return
    if a.mode == "fused":
        fused_runs([int(v) for v in (a.sizes or "32,50,70,100,140,316").split(",")], laws)
        return
    if a.mode == "friction":
        friction(a.size or 20, laws)
        return
    if a.mode == "subnormals":
        subnormals(a.size or 50, laws)
        return
    if a.mode == "profile":
        profile(a.size or 50, laws, a.scheme, after=a.after, keep_subnormals=a.keep_subnormals,
                one_kernel=a.links_in_one_kernel, flat=a.flat == "on")
        return
    accuracy(a.size or 20, laws, out)


if __name__ == "__main__":
    main()
