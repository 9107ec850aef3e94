"""Would a structure-of-arrays link pass vectorize on the CPU, and what would it save? Figures for planning.

    python benchmarks/vectorize_probe.py [--size 50] [--after 200]

On the paper's SJ sheet (every link an anchor spring whose attachment point turns with its node), after
`after` steps, each kernel's best of 8 captured graphs of 50 launches, in ns per link:

* `kernels.links`, as the fast solver runs it: forces and diagonal blocks of every law, one link a thread;
* the same anchor law split in three, as a structure-of-arrays pass would do it:
  - gather: each link's inputs (x_a - x_b, v_a - v_b, q_b, w_b) copied from its nodes into one plain float
    array per component;
  - law: the arithmetic alone, link-indexed arrays in and out, built three ways: with Warp's CPU flags;
    with LLVM's limit on run-time alias checks raised (36 arrays need more checks than its default allows,
    and LLVM then gives up); and with vectorization off;
  - scatter: forces, torques and 3x3 blocks added into the nodes.

The split's forces and blocks are checked against `kernels.links` (to 1e-3 of the largest: the same law,
rounded in another order) before anything is timed. A kernel that
reads or writes through a node index is not vectorized (LLVM: "cannot identify array bounds"), nor is one
that loads Warp's vec3 or mat33 values ("instruction return type cannot be vectorized"), hence one float
array per component.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp

import springmesh as sm
from springmesh.experiments import bench
from springmesh.solvers.fast import FastSolver
from springmesh.solvers.fast import kernels as K

F1 = wp.array(dtype=float)
V3 = wp.array(dtype=wp.vec3)
GATHERED = 13  # x_a - x_b (3), v_a - v_b (3), q_b (4), w_b (3)
PER_LINK = 9  # rest offset (3), upper and lower bound, k, c, group count, turning (1 or 0)
OUT = 15  # force (3), torque on b (3), direction u (3), s_u, s_i, the geometric bound, turning arm (3)
CHECKS = "-mllvm=-runtime-memory-check-threshold=2000 -mllvm=-vectorize-memory-check-threshold=2000"


def _gather(a: wp.array(dtype=int), b: wp.array(dtype=int), base: V3, x: V3, q: wp.array(dtype=wp.quat), v: V3, w: V3,
            g0: F1, g1: F1, g2: F1, g3: F1, g4: F1, g5: F1, g6: F1, g7: F1, g8: F1, g9: F1, g10: F1, g11: F1, g12: F1):
    e = wp.tid()
    i = a[e]
    j = b[e]
    d = base[e] + (x[i] - x[j])
    dv = v[i] - v[j]
    qj = q[j]
    wj = w[j]
    g0[e] = d[0]
    g1[e] = d[1]
    g2[e] = d[2]
    g3[e] = dv[0]
    g4[e] = dv[1]
    g5[e] = dv[2]
    g6[e] = qj[0]
    g7[e] = qj[1]
    g8[e] = qj[2]
    g9[e] = qj[3]
    g10[e] = wj[0]
    g11[e] = wj[1]
    g12[e] = wj[2]


def _law(dx: F1, dy: F1, dz: F1, gvx: F1, gvy: F1, gvz: F1, gqx: F1, gqy: F1, gqz: F1, gqw: F1, gwx: F1, gwy: F1, gwz: F1,
         p_ox: F1, p_oy: F1, p_oz: F1, p_up: F1, p_lo: F1, p_k: F1, p_c: F1, p_gm: F1, p_turn: F1, h: float,
         o0: F1, o1: F1, o2: F1, o3: F1, o4: F1, o5: F1, o6: F1, o7: F1, o8: F1, o9: F1, o10: F1, o11: F1, o12: F1,
         o13: F1, o14: F1):
    """The anchor law of kernels.links for the Jacobi scheme (majorant on, moving), written out per component."""
    e = wp.tid()
    qx = gqx[e]
    qy = gqy[e]
    qz = gqz[e]
    qw = gqw[e]
    ox = p_ox[e]
    oy = p_oy[e]
    oz = p_oz[e]
    tn = p_turn[e]
    c2 = 2.0 * qw * qw - 1.0  # the rest offset turned by q_b (wp.quat_rotate), where the node turns
    dd = 2.0 * (qx * ox + qy * oy + qz * oz)
    ax = ox + tn * (ox * c2 + qx * dd + 2.0 * qw * (qy * oz - qz * oy) - ox)
    ay = oy + tn * (oy * c2 + qy * dd + 2.0 * qw * (qz * ox - qx * oz) - oy)
    az = oz + tn * (oz * c2 + qz * dd + 2.0 * qw * (qx * oy - qy * ox) - oz)
    ex = dx[e] - ax
    ey = dy[e] - ay
    ez = dz[e] - az
    wx = gwx[e]
    wy = gwy[e]
    wz = gwz[e]
    vx = gvx[e] - (wy * az - wz * ay)
    vy = gvy[e] - (wz * ax - wx * az)
    vz = gvz[e] - (wx * ay - wy * ax)
    length = wp.sqrt(ex * ex + ey * ey + ez * ez)
    inv = 1.0 / wp.max(length, 1.0e-9)
    ux = ex * inv
    uy = ey * inv
    uz = ez * inv
    ext = wp.max(length - p_up[e], 0.0) + wp.min(length - p_lo[e], 0.0)
    kr = p_k[e]
    cu = p_c[e]
    gm = p_gm[e]
    gk = kr * ext
    trans = wp.max(gk * inv, 0.0)
    on = wp.where(ext != 0.0, 1.0, 0.0)
    pull = gk + cu * (ux * vx + uy * vy + uz * vz)
    fx = pull * ux
    fy = pull * uy
    fz = pull * uz
    o0[e] = fx
    o1[e] = fy
    o2[e] = fz
    o3[e] = ay * fz - az * fy
    o4[e] = az * fx - ax * fz
    o5[e] = ax * fy - ay * fx
    o6[e] = ux
    o7[e] = uy
    o8[e] = uz
    o9[e] = gm * (h * cu + h * h * on * (kr - trans))
    o10[e] = gm * h * h * on * trans
    o11[e] = gm * h * h * wp.abs(gk) * wp.sqrt(ax * ax + ay * ay + az * az)
    o12[e] = ax
    o13[e] = ay
    o14[e] = az


def _scatter(a: wp.array(dtype=int), b: wp.array(dtype=int), p_turn: F1,
             o0: F1, o1: F1, o2: F1, o3: F1, o4: F1, o5: F1, o6: F1, o7: F1, o8: F1, o9: F1, o10: F1, o11: F1, o12: F1,
             o13: F1, o14: F1, F: V3, T: V3, Dt: wp.array(dtype=wp.mat33), Dr: wp.array(dtype=wp.mat33)):
    e = wp.tid()
    i = a[e]
    j = b[e]
    f = wp.vec3(o0[e], o1[e], o2[e])
    wp.atomic_sub(F, i, f)
    wp.atomic_add(F, j, f)
    u = wp.vec3(o6[e], o7[e], o8[e])
    s_u = o9[e]
    s_i = o10[e]
    eye = wp.identity(n=3, dtype=float)
    S = s_i * eye + s_u * wp.outer(u, u)
    wp.atomic_add(Dt, i, S)
    wp.atomic_add(Dt, j, S)
    if p_turn[e] != 0.0:
        wp.atomic_add(T, j, wp.vec3(o3[e], o4[e], o5[e]))
        arm = wp.vec3(o12[e], o13[e], o14[e])
        ua = wp.cross(u, arm)
        wp.atomic_add(Dr, j, s_i * (wp.dot(arm, arm) * eye - wp.outer(arm, arm)) + o11[e] * eye + s_u * wp.outer(ua, ua))


def _kernel(func, tag: str, flags: str | None = None) -> wp.Kernel:
    module = wp.get_module(f"vectorize_probe_{tag}")
    module.options.update({"enable_backward": False, **({"cpu_compiler_flags": flags} if flags is not None else {})})
    return wp.Kernel(func, key=f"{func.__name__.strip('_')}_{tag}", module=module)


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
    ap.add_argument("--size", type=int, default=50)
    ap.add_argument("--after", type=int, default=200)
    a = ap.parse_args()
    model = sm.build(bench.sheet("SJ", a.size))
    fs = FastSolver(model, device="cpu", scheme="jacobi")
    fs.advance(a.after)
    saved = wp.zeros(1, dtype=int, device="cpu")
    wp.launch(K.flush_subnormals, 1, [saved], device="cpu")
    wp.launch(K.predict, fs.total, [fs.x, fs.q, fs.v, fs.w, fs.h, fs.xp, fs.qp], device="cpu")
    L = fs.L
    ends = model.link_ends
    tfree, spin = fs.a_tfree.numpy(), fs.a_spin.numpy()
    turning = (spin[ends[:, 1]] != 0).astype(np.int32)
    groups = np.maximum(tfree[ends[:, 0]] + tfree[ends[:, 1]] + turning, 1)
    params = [*model.link_rest_offset.T, model.link_max_distance + model.link_tolerance,
              model.link_min_distance - model.link_tolerance, model.link_stiffness, model.link_damping, groups, turning]
    P = [wp.array(np.asarray(p, dtype=np.float32), dtype=float, device="cpu") for p in params]
    G = [wp.zeros(L, dtype=float, device="cpu") for _ in range(GATHERED)]
    O = [wp.zeros(L, dtype=float, device="cpu") for _ in range(OUT)]
    gather, scatter = _kernel(_gather, "gather"), _kernel(_scatter, "scatter")
    laws = {"Warp's flags": _kernel(_law, "default"), "alias checks raised": _kernel(_law, "checks", "-march=native " + CHECKS),
            "vectorization off": _kernel(_law, "scalar", "-march=native -fno-vectorize -fno-slp-vectorize")}

    def links():
        wp.launch(K.links, L, [fs.l_a, fs.l_b, fs.l_law, fs.l_k, fs.l_c, fs.l_rest, fs.l_off, fs.l_base, fs.l_lower,
                               fs.l_upper, fs.l_limit, fs.l_klim, fs.l_clim, fs.l_kang, fs.l_cang, fs.a_spin, fs.a_tfree,
                               fs.xp, fs.qp, fs.v, fs.w, fs.h, 1.0, 1.0, fs.F, fs.T, fs.Dt, fs.Dr, 0, fs.st_u, fs.st_s,
                               fs.st_arm], device="cpu")

    def clear():
        wp.launch(K.clear, fs.total, [fs.F, fs.T, fs.Dt, fs.Dr, fs.contact, fs.friction], device="cpu")

    runs = {"kernels.links (as run)": links,
            "gather": lambda: wp.launch(gather, L, [fs.l_a, fs.l_b, fs.l_base, fs.xp, fs.qp, fs.v, fs.w, *G], device="cpu"),
            **{f"law, {name}": (lambda k=k: wp.launch(k, L, [*G, *P, fs.h, *O], device="cpu")) for name, k in laws.items()},
            "scatter": lambda: wp.launch(scatter, L, [fs.l_a, fs.l_b, P[-1], *O, fs.F, fs.T, fs.Dt, fs.Dr], device="cpu")}
    clear()
    links()
    expected = [arr.numpy().copy() for arr in (fs.F, fs.T, fs.Dt, fs.Dr)]
    for name, law in laws.items():
        clear()
        runs["gather"]()
        runs[f"law, {name}"]()
        runs["scatter"]()
        for what, want, arr in zip(("forces", "torques", "Dt", "Dr"), expected, (fs.F, fs.T, fs.Dt, fs.Dr)):
            err = np.abs(arr.numpy() - want).max() / max(np.abs(want).max(), 1e-30)
            if err > 1e-3:
                raise SystemExit(f"the split pass ({name}) differs from kernels.links in its {what} by {err:.1e}")
    print(f"SJ {a.size}x{a.size}, {L} links, after {a.after} steps; the split pass equals kernels.links to 1e-3 of the "
          "largest force and block (the same law; float32 rounds it in another order)")
    for _round in range(2):  # twice: this machine's speed drifts, so compare within a round
        cost = {name: _best(run) / L * 1e9 for name, run in runs.items()}
        print("  " + "  ".join(f"{name}: {ns:.1f}" for name, ns in cost.items()) + "  (ns per link)")
    wp.launch(K.restore_subnormals, 1, [saved], device="cpu")


if __name__ == "__main__":
    main()
