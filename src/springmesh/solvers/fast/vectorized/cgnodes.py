r"""The CG iteration's per-body passes on flat float views, written so that the CPU runs them 8 bodies at a time.

cg.cg_dot, cg_advance and cg_direction each read a body's free axes through common.free_masks (branches on its
locks, motion and spin), its blocks as Warp mat33 values, and add a dot product into its scene's scalar with an
atomic add: LLVM vectorizes none of it, and on the paper's 50x50 sheet the three cost more than the links' product.
Here:

* `rows` (once a substep, after cg.cg_setup) writes the inverse diagonal blocks with the locked rows and columns
  zeroed, P' = D P D (D the free axes), and the inertia blocks M, each symmetric, as six rows of floats. With P'
  the masks drop out of the iteration: z = P' r is zero on the locked axes, so is p = z + beta p, and so the dot
  products p.A p and r.z take in no locked axis, as cg's masked ones do;
* each pass writes its body's term of a dot product into `part`, and `reduce_alpha` or `reduce_beta` (one thread
  a scene, the scene's nodes then its bodies, the order the CPU's atomic adds take) sums it and writes the
  scene's alpha or beta to each of its bodies (`coef`), which the next pass reads at consecutive addresses;
* `dot` (y += the link runs' a side, p.A p), `advance` (x, r, z = P' r, r.z) and `direction` (p = z + beta p,
  then y = M p for the next product) read and write flat views.

The solver uses them on the CPU (FastOptions.flat_kernels); on CUDA the atomic adds of cg.py cost nothing like
a one-thread sum over a scene. The arithmetic is cg's, to the order of a block's products.
"""

from __future__ import annotations

from ..common import DYNAMIC
from ..runtime import wp
from . import split

wp.set_module_options(split.module_options())

F1 = wp.array(dtype=float)


@wp.kernel
def rows(free_t: wp.array(dtype=wp.vec3), free_r: wp.array(dtype=wp.vec3), motion: wp.array(dtype=int),
         spin: wp.array(dtype=int), Pt: wp.array(dtype=wp.mat33), Pr: wp.array(dtype=wp.mat33),
         Mt: wp.array(dtype=wp.mat33), Mr: wp.array(dtype=wp.mat33), out: wp.array2d(dtype=float)):
    """out rows 0-5: P't, 6-11: P'r, 12-17: Mt, 18-23: Mr, each block's upper triangle (00, 01, 02, 11, 12, 22)."""
    i = wp.tid()
    ft = free_t[i]
    fr = free_r[i]
    if motion[i] != DYNAMIC:
        ft = wp.vec3(0.0)
        fr = wp.vec3(0.0)
    if spin[i] == 0:
        fr = wp.vec3(0.0)
    put(out, 0, i, Pt[i], ft)
    put(out, 6, i, Pr[i], fr)
    put(out, 12, i, Mt[i], wp.vec3(1.0))
    put(out, 18, i, Mr[i], wp.vec3(1.0))


@wp.func
def put(out: wp.array2d(dtype=float), row: int, i: int, m: wp.mat33, f: wp.vec3):
    out[row, i] = m[0, 0] * f[0] * f[0]
    out[row + 1, i] = m[0, 1] * f[0] * f[1]
    out[row + 2, i] = m[0, 2] * f[0] * f[2]
    out[row + 3, i] = m[1, 1] * f[1] * f[1]
    out[row + 4, i] = m[1, 2] * f[1] * f[2]
    out[row + 5, i] = m[2, 2] * f[2] * f[2]


@wp.func
def sym(s00: float, s01: float, s02: float, s11: float, s12: float, s22: float, v0: float, v1: float, v2: float):
    return (s00 * v0 + s01 * v1 + s02 * v2, s01 * v0 + s11 * v1 + s12 * v2, s02 * v0 + s12 * v1 + s22 * v2)


@wp.kernel
def dot(pt: F1, pr: F1, yt: F1, yr: F1, at: F1, ar: F1, part: F1):
    """y += a (zeroed for the next product); part = p.y."""
    i = wp.tid()
    i3 = 3 * i
    s = float(0.0)
    for c in range(3):
        t = yt[i3 + c] + at[i3 + c]
        r = yr[i3 + c] + ar[i3 + c]
        yt[i3 + c] = t
        yr[i3 + c] = r
        at[i3 + c] = 0.0
        ar[i3 + c] = 0.0
        s = s + pt[i3 + c] * t + pr[i3 + c] * r
    part[i] = s


@wp.kernel
def advance(coef: F1, pt: F1, pr: F1, yt: F1, yr: F1, xt: F1, xr: F1, rt: F1, rr: F1,
            t00: F1, t01: F1, t02: F1, t11: F1, t12: F1, t22: F1, r00: F1, r01: F1, r02: F1, r11: F1, r12: F1,
            r22: F1, zt: F1, zr: F1, part: F1):
    """alpha = coef; x += alpha p; r -= alpha y; z = P' r; part = z.r."""
    i = wp.tid()
    i3 = 3 * i
    a = coef[i]
    for c in range(3):
        xt[i3 + c] = xt[i3 + c] + a * pt[i3 + c]
        xr[i3 + c] = xr[i3 + c] + a * pr[i3 + c]
    u0 = rt[i3] - a * yt[i3]
    u1 = rt[i3 + 1] - a * yt[i3 + 1]
    u2 = rt[i3 + 2] - a * yt[i3 + 2]
    w0 = rr[i3] - a * yr[i3]
    w1 = rr[i3 + 1] - a * yr[i3 + 1]
    w2 = rr[i3 + 2] - a * yr[i3 + 2]
    rt[i3] = u0
    rt[i3 + 1] = u1
    rt[i3 + 2] = u2
    rr[i3] = w0
    rr[i3 + 1] = w1
    rr[i3 + 2] = w2
    z0, z1, z2 = sym(t00[i], t01[i], t02[i], t11[i], t12[i], t22[i], u0, u1, u2)
    q0, q1, q2 = sym(r00[i], r01[i], r02[i], r11[i], r12[i], r22[i], w0, w1, w2)
    zt[i3] = z0
    zt[i3 + 1] = z1
    zt[i3 + 2] = z2
    zr[i3] = q0
    zr[i3 + 1] = q1
    zr[i3 + 2] = q2
    part[i] = (z0 * u0 + z1 * u1 + z2 * u2) + (q0 * w0 + q1 * w1 + q2 * w2)


@wp.kernel
def direction(coef: F1, zt: F1, zr: F1, pt: F1, pr: F1, t00: F1, t01: F1, t02: F1, t11: F1, t12: F1, t22: F1,
              r00: F1, r01: F1, r02: F1, r11: F1, r12: F1, r22: F1, yt: F1, yr: F1):
    """beta = coef; p = z + beta p; y = M p."""
    i = wp.tid()
    i3 = 3 * i
    b = coef[i]
    p0 = zt[i3] + b * pt[i3]
    p1 = zt[i3 + 1] + b * pt[i3 + 1]
    p2 = zt[i3 + 2] + b * pt[i3 + 2]
    o0 = zr[i3] + b * pr[i3]
    o1 = zr[i3 + 1] + b * pr[i3 + 1]
    o2 = zr[i3 + 2] + b * pr[i3 + 2]
    pt[i3] = p0
    pt[i3 + 1] = p1
    pt[i3 + 2] = p2
    pr[i3] = o0
    pr[i3 + 1] = o1
    pr[i3 + 2] = o2
    y0, y1, y2 = sym(t00[i], t01[i], t02[i], t11[i], t12[i], t22[i], p0, p1, p2)
    v0, v1, v2 = sym(r00[i], r01[i], r02[i], r11[i], r12[i], r22[i], o0, o1, o2)
    yt[i3] = y0
    yt[i3 + 1] = y1
    yt[i3 + 2] = y2
    yr[i3] = v0
    yr[i3 + 1] = v1
    yr[i3 + 2] = v2


@wp.func
def scene_sum(part: F1, nodes: int, bodies_per: int, scenes: int, c: int):
    s = float(0.0)
    for i in range(c * nodes, (c + 1) * nodes):
        s = s + part[i]
    first = scenes * nodes + c * bodies_per
    for i in range(first, first + bodies_per):
        s = s + part[i]
    return s


@wp.func
def scene_fill(coef: F1, nodes: int, bodies_per: int, scenes: int, c: int, value: float):
    for i in range(c * nodes, (c + 1) * nodes):
        coef[i] = value
    first = scenes * nodes + c * bodies_per
    for i in range(first, first + bodies_per):
        coef[i] = value


@wp.kernel
def reduce_alpha(part: F1, nodes: int, bodies_per: int, scenes: int, cg: wp.array2d(dtype=float), old: int,
                 pap: int, coef: F1):
    """Scene c's p.A p into cg[c, pap], and alpha = r.z / p.A p (0 where p.A p <= 0) to each of its bodies."""
    c = wp.tid()
    s = scene_sum(part, nodes, bodies_per, scenes, c)
    cg[c, pap] = s
    alpha = float(0.0)
    if s > 0.0:
        alpha = cg[c, old] / s
    scene_fill(coef, nodes, bodies_per, scenes, c, alpha)


@wp.kernel
def reduce_beta(part: F1, nodes: int, bodies_per: int, scenes: int, cg: wp.array2d(dtype=float), old: int,
                fresh: int, coef: F1):
    """Scene c's new r.z into cg[c, fresh], and beta = new r.z / old r.z (0 where old <= 0) to each of its bodies."""
    c = wp.tid()
    s = scene_sum(part, nodes, bodies_per, scenes, c)
    cg[c, fresh] = s
    beta = float(0.0)
    if cg[c, old] > 0.0:
        beta = s / cg[c, old]
    scene_fill(coef, nodes, bodies_per, scenes, c, beta)
