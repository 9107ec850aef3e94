r"""The CG iteration's per-body passes on flat float views, written so that the CPU runs them 8 bodies at a time.

cg.cg_dot, cg_advance and cg_direction each read a body's free axes through common.free_masks (branches on its
locks, motion and spin), its blocks as Warp mat33 values, and add a dot product into its scene's scalar with an
atomic add: LLVM vectorizes none of it, and on the paper's 50x50 sheet the three cost more than the links' product.
Here:

* `setup_nodes_t`, `setup_nodes_r` (the nodes: dynamic spheres) and `setup_bodies` (general form) do cg_setup,
  the first cg_precondition, p = z and y = M p in one pass, and write each body's inverse diagonal blocks with
  the locked rows and columns zeroed, P' = D P D (D the free axes), and its inertia blocks M, as rows of floats
  (ROWS). With P' the masks drop out of the iteration: z = P' r is zero on the locked axes, so is
  p = z + beta p, and so the dot products p.A p and r.z take in no locked axis, as cg's masked ones do;
* each pass writes its body's term of a dot product into `part`, and `reduce_sum`, `reduce_alpha` or
  `reduce_beta` (one thread a scene, its nodes then its bodies, each in eight interleaved sums) sums it and
  writes the scene's alpha or beta to each of its bodies (`coef`), which the next pass reads at consecutive
  addresses;
* `dot` (y += the link runs' sums, matvec.SIDES, p.A p), `advance` (x, r, z = P' r, r.z) and `direction`
  (p = z + beta p, then y = M p for the next product) read and write flat views.

The solver uses them on the CPU (FastOptions.flat_kernels); on CUDA the atomic adds of cg.py cost nothing like
a one-thread sum over a scene. The arithmetic is cg's, to the order of a block's products and of the sums.
"""

from __future__ import annotations

from ..common import SS, VS, free_masks, get_sym, get_vec, inertia_world
from ..runtime import wp
from . import split

wp.set_module_options(split.module_options())

F1 = wp.array(dtype=float)

ROWS = 19
"""Rows per body: 0-5 P't and 6-11 P'r (upper triangles: 00, 01, 02, 11, 12, 22), 12 the translation's inertia
m (1 + h drag), 13-18 the rotation's M r = I_world (1 + h angular drag)."""


@wp.func
def sym(s00: float, s01: float, s02: float, s11: float, s12: float, s22: float, v0: float, v1: float, v2: float):
    return (s00 * v0 + s01 * v1 + s02 * v2, s01 * v0 + s11 * v1 + s12 * v2, s02 * v0 + s12 * v1 + s22 * v2)


@wp.func
def inverse_sym(a00: float, a01: float, a02: float, a11: float, a12: float, a22: float, f0: float, f1: float,
                f2: float):
    """D inverse(A') D as its upper triangle: A' the symmetric block A restricted to the free axes f (common.masked:
    locked rows and columns replaced by the identity's), inverted by the adjugate, then its locked rows and
    columns zeroed."""
    m00 = a00 * f0 * f0 + (1.0 - f0)
    m01 = a01 * f0 * f1
    m02 = a02 * f0 * f2
    m11 = a11 * f1 * f1 + (1.0 - f1)
    m12 = a12 * f1 * f2
    m22 = a22 * f2 * f2 + (1.0 - f2)
    c00 = m11 * m22 - m12 * m12
    c01 = m02 * m12 - m01 * m22
    c02 = m01 * m12 - m02 * m11
    inv = 1.0 / (m00 * c00 + m01 * c01 + m02 * c02)
    return (c00 * inv * f0 * f0, c01 * inv * f0 * f1, c02 * inv * f0 * f2, (m00 * m22 - m02 * m02) * inv * f1 * f1,
            (m01 * m02 - m00 * m12) * inv * f1 * f2, (m00 * m11 - m01 * m01) * inv * f2 * f2)


@wp.kernel
def setup_nodes_t(mass: F1, drag: F1, f0: F1, f1: F1, f2: F1, g0: F1, g1: F1, g2: F1, F0: F1, F1_: F1, F2: F1,
                  D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1, h: float, v: F1, rt: F1, zt: F1, pt: F1, yt: F1,
                  t00: F1, t01: F1, t02: F1, t11: F1, t12: F1, t22: F1, mt: F1, part: F1):
    """cg.cg_setup and the first cg_precondition, p = z and y = M p (cg_matvec_diag) for node i's translation (every
    node is dynamic; ft the rows f0-f2): r = h f on the free axes, P't, Mt = m (1 + h drag) (isotropic), part =
    z.r. The solution starts at zero (a memset)."""
    i = wp.tid()
    i3 = 3 * i
    m = mass[i]
    dr = drag[i]
    md = m * (1.0 + h * dr)
    a0 = f0[i]
    a1 = f1[i]
    a2 = f2[i]
    r0 = (F0[i] + g0[i] - m * dr * v[i3]) * h * a0
    r1 = (F1_[i] + g1[i] - m * dr * v[i3 + 1]) * h * a1
    r2 = (F2[i] + g2[i] - m * dr * v[i3 + 2]) * h * a2
    p00, p01, p02, p11, p12, p22 = inverse_sym(md + D0[i], D1[i], D2[i], md + D3[i], D4[i], md + D5[i], a0, a1, a2)
    z0, z1, z2 = sym(p00, p01, p02, p11, p12, p22, r0, r1, r2)
    rt[i3] = r0
    rt[i3 + 1] = r1
    rt[i3 + 2] = r2
    zt[i3] = z0
    zt[i3 + 1] = z1
    zt[i3 + 2] = z2
    pt[i3] = z0
    pt[i3 + 1] = z1
    pt[i3 + 2] = z2
    yt[i3] = md * z0
    yt[i3 + 1] = md * z1
    yt[i3 + 2] = md * z2
    t00[i] = p00
    t01[i] = p01
    t02[i] = p02
    t11[i] = p11
    t12[i] = p12
    t22[i] = p22
    mt[i] = md
    part[i] = z0 * r0 + z1 * r1 + z2 * r2


@wp.kernel
def setup_nodes_r(inertia: F1, angular_drag: F1, f0: F1, f1: F1, f2: F1, spin: wp.array(dtype=int), T0: F1, T1: F1,
                  T2: F1, R0: F1, R1: F1, R2: F1, R3: F1, R4: F1, R5: F1, h: float, w: F1, rr: F1, zr: F1, pr: F1,
                  yr: F1, r00: F1, r01: F1, r02: F1, r11: F1, r12: F1, r22: F1, m00: F1, m01: F1, m02: F1, m11: F1,
                  m12: F1, m22: F1, part: F1):
    """setup_nodes_t for node i's rotation (a sphere: J isotropic, no gyroscopic torque; none where it does not
    spin), part += z.r."""
    i = wp.tid()
    i3 = 3 * i
    J = inertia[i]
    ad = angular_drag[i]
    Jd = J * (1.0 + h * ad)
    turns = wp.where(spin[i] != 0, 1.0, 0.0)
    a0 = f0[i] * turns
    a1 = f1[i] * turns
    a2 = f2[i] * turns
    r0 = (T0[i] - ad * (J * w[i3])) * h * a0
    r1 = (T1[i] - ad * (J * w[i3 + 1])) * h * a1
    r2 = (T2[i] - ad * (J * w[i3 + 2])) * h * a2
    p00, p01, p02, p11, p12, p22 = inverse_sym(Jd + R0[i], R1[i], R2[i], Jd + R3[i], R4[i], Jd + R5[i], a0, a1, a2)
    z0, z1, z2 = sym(p00, p01, p02, p11, p12, p22, r0, r1, r2)
    rr[i3] = r0
    rr[i3 + 1] = r1
    rr[i3 + 2] = r2
    zr[i3] = z0
    zr[i3 + 1] = z1
    zr[i3 + 2] = z2
    pr[i3] = z0
    pr[i3 + 1] = z1
    pr[i3 + 2] = z2
    yr[i3] = Jd * z0
    yr[i3 + 1] = Jd * z1
    yr[i3 + 2] = Jd * z2
    r00[i] = p00
    r01[i] = p01
    r02[i] = p02
    r11[i] = p11
    r12[i] = p12
    r22[i] = p22
    m00[i] = Jd
    m01[i] = 0.0
    m02[i] = 0.0
    m11[i] = Jd
    m12[i] = 0.0
    m22[i] = Jd
    part[i] = part[i] + (z0 * r0 + z1 * r1 + z2 * r2)


@wp.kernel
def setup_bodies(first: int, mass: wp.array(dtype=float), inertia: wp.array(dtype=wp.vec3),
                 free_t: wp.array(dtype=wp.vec3), free_r: wp.array(dtype=wp.vec3), weight: wp.array(dtype=wp.vec3),
                 drag: wp.array(dtype=float), angular_drag: wp.array(dtype=float), motion: wp.array(dtype=int),
                 spin: wp.array(dtype=int), F: VS, T: VS, Dt: SS, Dr: SS, h: float, q: wp.array(dtype=wp.quat),
                 v: wp.array(dtype=wp.vec3), w: wp.array(dtype=wp.vec3), rt: wp.array(dtype=wp.vec3),
                 rr: wp.array(dtype=wp.vec3), zt: wp.array(dtype=wp.vec3), zr: wp.array(dtype=wp.vec3),
                 pt: wp.array(dtype=wp.vec3), pr: wp.array(dtype=wp.vec3), yt: wp.array(dtype=wp.vec3),
                 yr: wp.array(dtype=wp.vec3), out: wp.array2d(dtype=float), part: wp.array(dtype=float)):
    """setup_nodes_t and _r for body first + tid, in cg.cg_setup's general form (its world-frame inertia, its
    gyroscopic torque, its motion), its rows written as the nodes' are."""
    i = first + wp.tid()
    ft, fr = free_masks(free_t, free_r, motion, spin, i)
    m = mass[i]
    md = m * (1.0 + h * drag[i])
    r_t = wp.cw_mul((get_vec(F, i) + weight[i] - m * drag[i] * v[i]) * h, ft)
    D = get_sym(Dt, i)
    p00, p01, p02, p11, p12, p22 = inverse_sym(md + D[0, 0], D[0, 1], D[0, 2], md + D[1, 1], D[1, 2], md + D[2, 2],
                                               ft[0], ft[1], ft[2])
    z0, z1, z2 = sym(p00, p01, p02, p11, p12, p22, r_t[0], r_t[1], r_t[2])
    z_t = wp.vec3(z0, z1, z2)
    Iw = inertia_world(q[i], inertia[i])
    Mr = Iw * (1.0 + h * angular_drag[i])
    wi = w[i]
    torque = get_vec(T, i) - angular_drag[i] * (Iw * wi) - wp.cross(wi, Iw * wi)
    r_r = wp.cw_mul(torque * h, fr)
    A = Mr + get_sym(Dr, i)
    q00, q01, q02, q11, q12, q22 = inverse_sym(A[0, 0], A[0, 1], A[0, 2], A[1, 1], A[1, 2], A[2, 2], fr[0], fr[1],
                                               fr[2])
    o0, o1, o2 = sym(q00, q01, q02, q11, q12, q22, r_r[0], r_r[1], r_r[2])
    z_r = wp.vec3(o0, o1, o2)
    rt[i] = r_t
    rr[i] = r_r
    zt[i] = z_t
    zr[i] = z_r
    pt[i] = z_t
    pr[i] = z_r
    yt[i] = md * z_t
    yr[i] = Mr * z_r
    out[0, i] = p00
    out[1, i] = p01
    out[2, i] = p02
    out[3, i] = p11
    out[4, i] = p12
    out[5, i] = p22
    out[6, i] = q00
    out[7, i] = q01
    out[8, i] = q02
    out[9, i] = q11
    out[10, i] = q12
    out[11, i] = q22
    out[12, i] = md
    out[13, i] = Mr[0, 0]
    out[14, i] = Mr[0, 1]
    out[15, i] = Mr[0, 2]
    out[16, i] = Mr[1, 1]
    out[17, i] = Mr[1, 2]
    out[18, i] = Mr[2, 2]
    part[i] = wp.dot(z_t, r_t) + wp.dot(z_r, r_r)


@wp.kernel
def dot(pt: F1, pr: F1, yt: F1, yr: F1, at0: F1, at1: F1, at2: F1, ar0: F1, ar1: F1, ar2: F1, bt0: F1, bt1: F1,
        bt2: F1, br0: F1, br1: F1, br2: F1, part: F1):
    """y += the link runs' sums (vectorized/matvec.SIDES rows: a's side, b's side), zeroed for the next product;
    part = p.y."""
    i = wp.tid()
    i3 = 3 * i
    t0 = yt[i3] + (at0[i] + bt0[i])
    t1 = yt[i3 + 1] + (at1[i] + bt1[i])
    t2 = yt[i3 + 2] + (at2[i] + bt2[i])
    r0 = yr[i3] + (ar0[i] + br0[i])
    r1 = yr[i3 + 1] + (ar1[i] + br1[i])
    r2 = yr[i3 + 2] + (ar2[i] + br2[i])
    yt[i3] = t0
    yt[i3 + 1] = t1
    yt[i3 + 2] = t2
    yr[i3] = r0
    yr[i3 + 1] = r1
    yr[i3 + 2] = r2
    at0[i] = 0.0
    at1[i] = 0.0
    at2[i] = 0.0
    ar0[i] = 0.0
    ar1[i] = 0.0
    ar2[i] = 0.0
    bt0[i] = 0.0
    bt1[i] = 0.0
    bt2[i] = 0.0
    br0[i] = 0.0
    br1[i] = 0.0
    br2[i] = 0.0
    part[i] = (pt[i3] * t0 + pt[i3 + 1] * t1 + pt[i3 + 2] * t2) + (pr[i3] * r0 + pr[i3 + 1] * r1 + pr[i3 + 2] * r2)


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
def direction(coef: F1, zt: F1, zr: F1, pt: F1, pr: F1, mt: F1, r00: F1, r01: F1, r02: F1, r11: F1, r12: F1,
              r22: F1, yt: F1, yr: F1):
    """beta = coef; p = z + beta p; y = M p (Mt isotropic)."""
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
    md = mt[i]
    y0 = md * p0
    y1 = md * p1
    y2 = md * p2
    v0, v1, v2 = sym(r00[i], r01[i], r02[i], r11[i], r12[i], r22[i], o0, o1, o2)
    yt[i3] = y0
    yt[i3 + 1] = y1
    yt[i3 + 2] = y2
    yr[i3] = v0
    yr[i3 + 1] = v1
    yr[i3 + 2] = v2


@wp.func
def range_sum(part: F1, lo: int, hi: int):
    """part[lo:hi] summed in eight interleaved sums (eight chains of adds, not one: a float add's latency is what a
    one-chain sum costs), added pairwise."""
    s0 = float(0.0)
    s1 = float(0.0)
    s2 = float(0.0)
    s3 = float(0.0)
    s4 = float(0.0)
    s5 = float(0.0)
    s6 = float(0.0)
    s7 = float(0.0)
    k = lo
    while k + 8 <= hi:
        s0 = s0 + part[k]
        s1 = s1 + part[k + 1]
        s2 = s2 + part[k + 2]
        s3 = s3 + part[k + 3]
        s4 = s4 + part[k + 4]
        s5 = s5 + part[k + 5]
        s6 = s6 + part[k + 6]
        s7 = s7 + part[k + 7]
        k = k + 8
    while k < hi:
        s0 = s0 + part[k]
        k = k + 1
    return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


@wp.func
def scene_sum(part: F1, nodes: int, bodies_per: int, scenes: int, c: int):
    first = scenes * nodes + c * bodies_per
    return range_sum(part, c * nodes, (c + 1) * nodes) + range_sum(part, first, first + bodies_per)


@wp.func
def range_fill(coef: F1, lo: int, hi: int, value: float):
    k = lo
    while k + 8 <= hi:  # eight stores a pass, which the CPU makes one
        coef[k] = value
        coef[k + 1] = value
        coef[k + 2] = value
        coef[k + 3] = value
        coef[k + 4] = value
        coef[k + 5] = value
        coef[k + 6] = value
        coef[k + 7] = value
        k = k + 8
    while k < hi:
        coef[k] = value
        k = k + 1


@wp.func
def scene_fill(coef: F1, nodes: int, bodies_per: int, scenes: int, c: int, value: float):
    range_fill(coef, c * nodes, (c + 1) * nodes, value)
    first = scenes * nodes + c * bodies_per
    range_fill(coef, first, first + bodies_per, value)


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


@wp.kernel
def reduce_sum(part: F1, nodes: int, bodies_per: int, scenes: int, cg: wp.array2d(dtype=float), slot: int):
    """Scene c's sum of part into cg[c, slot] (the first r.z)."""
    c = wp.tid()
    cg[c, slot] = scene_sum(part, nodes, bodies_per, scenes, c)
