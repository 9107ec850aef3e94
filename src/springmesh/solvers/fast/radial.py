r"""The distance and anchor links' pass as plain float arrays, so that the CPU runs its arithmetic 8 links at once.

kernels.links computes a link's forces and diagonal blocks in one thread, reading its two nodes through the
link's ends and adding into them. LLVM vectorizes no loop that does either: it cannot bound an access through
an index ("cannot identify array bounds"), nor load Warp's vec3 and mat33 values as vectors ("instruction
return type cannot be vectorized"). So for the laws without a direction of their own (distance, and anchor:
the SpringJoint), the pass is split in three launches:

* `gather`: each link's inputs copied from its nodes, one float array per component;
* `law`: the arithmetic of kernels.links for these two laws, link-indexed arrays in and out, branches as
  selects. With LLVM's limit on run-time alias checks raised (this module's compiler flags: its 38 arrays
  need more checks than the default allows, and LLVM then gives up) it runs 8 links per vector instruction;
* `scatter`: forces, torques and 3x3 blocks added into the nodes (and, for the CG scheme, each link's blocks
  kept for A p).

On the 50x50 SJ sheet this took the link pass from about 23 ns to 14 ns a link on the project's Xeon
(`python benchmarks/bench_fast.py profile --laws SJ`, with `--links-in-one-kernel` for the other way; the
law itself 2.8 ns against 23 ns built without the raised limit: `python benchmarks/vectorize_probe.py`). On
CUDA the three launches are plain coalesced kernels. ConfigurableJoints keep kernels.links: their angular
drive's rotation vector branches at 90 degrees and beyond it calls atan2, and a split pass for them is
not written yet.

The arrays (`RadialArrays`) hold the links of all scenes of a batch that use these laws; the solver orders
its links so that these come first. On the CPU the three launches go block by block (CPU_BLOCK links), so
that a block's inputs and results stay in cache between them. On larger sheets the gain fades: about par
with kernels.links at 316x316 (10^5 nodes), where the node arrays no longer fit in cache and the gather
and the scatter each read them from memory.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels import rotation_block, translation_block

_CHECKS = "-mllvm=-runtime-memory-check-threshold=2000 -mllvm=-vectorize-memory-check-threshold=2000"
wp.set_module_options({"enable_backward": False,
                       "cpu_compiler_flags": f"{wp.config.cpu_compiler_flags or '-march=native'} {_CHECKS}"})

F1 = wp.array(dtype=float)
V3 = wp.array(dtype=wp.vec3)
EPS_LENGTH = wp.constant(1.0e-9)  # kernels.EPS_LENGTH

GATHERED = ("dx", "dy", "dz", "vx", "vy", "vz", "qx", "qy", "qz", "qw", "wx", "wy", "wz")
"""Per link: x_a - x_b and v_a - v_b (displacements and velocities), the rotation and spin of node b."""
PARAMETERS = ("ox", "oy", "oz", "bx", "by", "bz", "upper", "lower", "rest", "k", "c", "groups", "turning", "distance")
"""Per link, fixed: the rest offset on b (zero for distance links), X0_a - X0_b, the dead zone's bounds, the
rest length, stiffness, damping, the free groups it couples (kernels.links' majorant), 1 where the
attachment point turns with b, 1 for a distance link."""
RESULTS = ("fx", "fy", "fz", "tx", "ty", "tz", "ux", "uy", "uz", "s_u", "s_i", "geo", "ax", "ay", "az")
"""Per link: the force on b, its torque about b, the direction u, the blocks' scalars (s_u u u^T + s_i I and
the turning arm's geometric bound), and the arm."""


@wp.kernel
def gather(a: wp.array(dtype=int), b: wp.array(dtype=int), x: V3, q: wp.array(dtype=wp.quat), v: V3, w: V3, first: int,
           dx: F1, dy: F1, dz: F1, vx: F1, vy: F1, vz: F1, qx: F1, qy: F1, qz: F1, qw: F1, wx: F1, wy: F1, wz: F1):
    """Link first + e's inputs into the block's slot e."""
    e = wp.tid()
    i = a[first + e]
    j = b[first + e]
    d = x[i] - x[j]
    u = v[i] - v[j]
    r = q[j]
    s = w[j]
    dx[e] = d[0]
    dy[e] = d[1]
    dz[e] = d[2]
    vx[e] = u[0]
    vy[e] = u[1]
    vz[e] = u[2]
    qx[e] = r[0]
    qy[e] = r[1]
    qz[e] = r[2]
    qw[e] = r[3]
    wx[e] = s[0]
    wy[e] = s[1]
    wz[e] = s[2]


@wp.kernel
def law(dx: F1, dy: F1, dz: F1, vx: F1, vy: F1, vz: F1, qx: F1, qy: F1, qz: F1, qw: F1, wx: F1, wy: F1, wz: F1,
        ox: F1, oy: F1, oz: F1, bx: F1, by: F1, bz: F1, upper: F1, lower: F1, rest: F1, k: F1, c: F1, groups: F1,
        turning: F1, distance: F1, h: float, moving: float, majorant: float,
        fx: F1, fy: F1, fz: F1, tx: F1, ty: F1, tz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1, geo: F1,
        ax: F1, ay: F1, az: F1):
    """kernels.links for the distance and anchor laws, written per component (see the module docstring)."""
    e = wp.tid()  # the block's slot (the parameters are the block's views)
    # the arm: the rest offset turned by q_b (wp.quat_rotate) where the attachment point turns with b
    rx = qx[e]
    ry = qy[e]
    rz = qz[e]
    rw = qw[e]
    px = ox[e]
    py = oy[e]
    pz = oz[e]
    tn = turning[e]
    c2 = 2.0 * rw * rw - 1.0
    dd = 2.0 * (rx * px + ry * py + rz * pz)
    armx = px + tn * (px * c2 + rx * dd + 2.0 * rw * (ry * pz - rz * py) - px)
    army = py + tn * (py * c2 + ry * dd + 2.0 * rw * (rz * px - rx * pz) - py)
    armz = pz + tn * (pz * c2 + rz * dd + 2.0 * rw * (rx * py - ry * px) - pz)
    # Delta = (X0_a - X0_b - arm) + (x_a - x_b), in kernels.links' order
    ex = (bx[e] - armx) + dx[e]
    ey = (by[e] - army) + dy[e]
    ez = (bz[e] - armz) + dz[e]
    sx = wx[e]
    sy = wy[e]
    sz = wz[e]
    gx = (vx[e] - (sy * armz - sz * army)) * moving
    gy = (vy[e] - (sz * armx - sx * armz)) * moving
    gz = (vz[e] - (sx * army - sy * armx)) * moving
    length = wp.sqrt(ex * ex + ey * ey + ez * ez)
    real = length > EPS_LENGTH
    inv = wp.where(real, 1.0 / wp.max(length, EPS_LENGTH), 0.0)
    nx = ex * inv
    ny = ey * inv
    nz = ez * inv
    dist = distance[e] != 0.0
    dead = wp.max(length - upper[e], 0.0) + wp.min(length - lower[e], 0.0)
    ext = wp.where(real, wp.where(dist, length - rest[e], dead), 0.0)
    kr = k[e]
    cu = c[e]
    stretched = ext != 0.0
    # the radial spring k e along u: k u u^T, plus the tension part k e / L across (dropped in compression)
    trans = wp.where(stretched, wp.max(kr * ext / wp.max(length, EPS_LENGTH), 0.0), 0.0)
    kh_u = wp.where(stretched, kr - trans, wp.where(dist and real, kr, 0.0))
    ke = kr * ext
    cd = cu * (nx * gx + ny * gy + nz * gz)
    f0 = ke * nx + cd * nx
    f1 = ke * ny + cd * ny
    f2 = ke * nz + cd * nz
    gm = 1.0 + majorant * (groups[e] - 1.0)
    fx[e] = f0
    fy[e] = f1
    fz[e] = f2
    tx[e] = army * f2 - armz * f1
    ty[e] = armz * f0 - armx * f2
    tz[e] = armx * f1 - army * f0
    ux[e] = nx
    uy[e] = ny
    uz[e] = nz
    s_u[e] = gm * (h * cu + h * h * kh_u)
    s_i[e] = gm * (h * h * trans)
    geo[e] = majorant * gm * h * h * wp.abs(ke) * wp.sqrt(armx * armx + army * army + armz * armz)
    ax[e] = armx
    ay[e] = army
    az[e] = armz


@wp.kernel
def scatter(a: wp.array(dtype=int), b: wp.array(dtype=int), turning: F1, first: int,
            fx: F1, fy: F1, fz: F1, tx: F1, ty: F1, tz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1, geo: F1,
            ax: F1, ay: F1, az: F1, F: V3, T: V3, Dt: wp.array(dtype=wp.mat33), Dr: wp.array(dtype=wp.mat33),
            store: int, st_u: V3, st_s: V3, st_arm: V3):
    e = wp.tid()  # the block's slot, link first + e
    p = first + e
    i = a[p]
    j = b[p]
    f = wp.vec3(fx[e], fy[e], fz[e])
    wp.atomic_sub(F, i, f)
    wp.atomic_add(F, j, f)
    u = wp.vec3(ux[e], uy[e], uz[e])
    su = s_u[e]
    si = s_i[e]
    S = translation_block(u, su, si)
    wp.atomic_add(Dt, i, S)
    wp.atomic_add(Dt, j, S)
    arm = wp.vec3(0.0)
    if turning[p] != 0.0:
        arm = wp.vec3(ax[e], ay[e], az[e])
        wp.atomic_add(T, j, wp.vec3(tx[e], ty[e], tz[e]))
        wp.atomic_add(Dr, j, rotation_block(u, arm, su, si, geo[e]))
    if store != 0:
        st_u[p] = u
        st_s[p] = wp.vec3(su, si, 0.0)
        st_arm[p] = arm


CPU_BLOCK = 4096
"""Links per launch on the CPU: the gathered inputs and the results of a block (112 bytes a link) stay in
the core's 2 MB L2 cache from gather to scatter. In one block the pass was 1.4x slower than kernels.links on
a 316x316 sheet; on CUDA the pass is one launch each."""


class RadialArrays:
    """The split pass's arrays for `count` links (the first of the solver's ordered links): their fixed
    parameters, and the gathered inputs and results of one block of links at a time."""

    def __init__(self, count: int, params: dict[str, np.ndarray], device: str):
        self.count = count
        self.block = min(count, CPU_BLOCK) if wp.get_device(device).is_cpu else count
        self.gathered = [wp.zeros(self.block, dtype=float, device=device) for _ in GATHERED]
        self.params = [wp.array(np.ascontiguousarray(params[name], dtype=np.float32), dtype=float, device=device)
                       for name in PARAMETERS]
        self.results = [wp.zeros(self.block, dtype=float, device=device) for _ in RESULTS]
        self.turning = self.params[PARAMETERS.index("turning")]
        # the law reads each block's parameters through views starting at the block: an index first + e
        # (32-bit) is one LLVM cannot bound, and the law would not vectorize
        self.blocks = [(first, min(self.block, count - first), [p[first:min(first + self.block, count)] for p in self.params])
                       for first in range(0, count, self.block)]

    def launch(self, a, b, x, q, v, w, h: float, moving: float, majorant: float, F, T, Dt, Dr, store: bool,
               st_u, st_s, st_arm, device: str) -> None:
        for first, n, params in self.blocks:
            wp.launch(gather, n, [a, b, x, q, v, w, first, *self.gathered], device=device)
            wp.launch(law, n, [*self.gathered, *params, h, moving, majorant, *self.results], device=device)
            wp.launch(scatter, n, [a, b, self.turning, first, *self.results, F, T, Dt, Dr, int(store), st_u, st_s,
                                   st_arm], device=device)
