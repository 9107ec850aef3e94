r"""The ConfigurableJoint links' pass, split in three launches that the CPU vectorizes (split.py says why and how).

The law is forces.links' for the configurable law (springmesh.links.configurable_law and the angular drive),
written per component with branches as selects:

* the 3-axis linear drive g = k Delta, c Delta', isotropic, and the soft spherical limit beyond |Delta| >
  limit: a spring k_lim (|Delta| - limit) and a damper c_lim along Delta, ramped in over LIMIT_RAMP of the
  limit;
* the angular drive tau = k_ang phi + c_ang (w_a - w_b), phi the rotation vector of q_a q_b^-1.

common.log_map takes the rotation vector with an exact arctangent beyond 45 degrees, a branch that does not
vectorize. Here it is taken through the quarter angle instead: for a rotation q = (v, c) with c >= 0,
tan(angle / 4) = |v| / (|q| + c) lies in [0, 1], where Cephes' atanf is a polynomial on two ranges (below
tan(pi / 8), and pi / 4 + atan((t - 1) / (t + 1)) above), both computed and one selected, with no square
root of a small number and no division by |v|.
"""

from __future__ import annotations

from ..common import EPS_LENGTH, SS, VS, add_sym, add_vec
from ..forces import limit_damper, rotation_block, tension_across
from ..runtime import wp
from . import split
from .radial import add_link_block, add_link_pair, arm_and_delta, gather_link, rotation_sym

wp.set_module_options(split.module_options())

F1 = wp.array(dtype=float)
V3 = wp.array(dtype=wp.vec3)
TAN_PI_8 = wp.constant(0.414213562373095)
PI_4 = wp.constant(0.785398163397448)

GATHERED = ("dx", "dy", "dz", "vx", "vy", "vz", "qx", "qy", "qz", "qw", "wx", "wy", "wz",
            "px", "py", "pz", "pw", "sx", "sy", "sz")
"""Per link: x_a - x_b and v_a - v_b, the rotation and spin of node b, the rotation of node a and w_a - w_b."""
PARAMETERS = ("ox", "oy", "oz", "bx", "by", "bz", "limit", "k", "c", "k_lim", "c_lim", "k_ang", "c_ang",
              "groups", "turning", "angular", "spin_groups")
"""Per link, fixed: the rest offset on b, X0_a - X0_b, the limit's radius, the drive's k and c, the limit's,
the angular drive's, the free groups it couples (forces.links' majorant), 1 where the attachment point
turns with b, 1 where the angular drive acts (a node turns and the drive has a k or a c), and the turning
nodes it couples (at least 1)."""
RESULTS = ("fx", "fy", "fz", "tax", "tay", "taz", "tbx", "tby", "tbz", "ux", "uy", "uz", "s_u", "s_i", "s_ang",
           "r_ang", "geo", "ax", "ay", "az")
"""Per link: the force on b, the torques on a and b, the direction u (zero inside the limit), the blocks'
scalars (s_u u u^T + s_i I; the angular drive's s_ang, and r_ang I, the majorant's count of it, added to
both rotation blocks; the turning arm's geometric bound) and the arm."""
SCATTER_FLAGS = ("turning", "angular")
"""Parameters the scatter reads as well."""
A_SIDE = ("F", "T", "Dt", "Dr")
"""The accumulators link_run adds node a's side into (split.SplitPass.launch's parts): all four: the angular drive acts
on a too."""


@wp.kernel
def gather(a: wp.array(dtype=int), b: wp.array(dtype=int), x: V3, q: wp.array(dtype=wp.quat), v: V3, w: V3, first: int,
           dx: F1, dy: F1, dz: F1, vx: F1, vy: F1, vz: F1, qx: F1, qy: F1, qz: F1, qw: F1, wx: F1, wy: F1, wz: F1,
           px: F1, py: F1, pz: F1, pw: F1, sx: F1, sy: F1, sz: F1):
    """Link first + e's inputs into the block's slot e: radial.gather_link's, node a's rotation and w_a - w_b."""
    e = wp.tid()
    i = a[first + e]
    j = b[first + e]
    gather_link(e, i, j, x, q, v, w, dx, dy, dz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz)
    p = q[i]
    t = w[i] - w[j]
    px[e] = p[0]
    py[e] = p[1]
    pz[e] = p[2]
    pw[e] = p[3]
    sx[e] = t[0]
    sy[e] = t[1]
    sz[e] = t[2]


@wp.func
def configurable_law(dx: float, dy: float, dz: float, vx: float, vy: float, vz: float, qx: float, qy: float, qz: float,
                     qw: float, wx: float, wy: float, wz: float, px: float, py: float, pz: float, pw: float, sx: float,
                     sy: float, sz: float,
        ox: float, oy: float, oz: float, bx: float, by: float, bz: float, limit: float, k: float, c: float,
        k_lim: float, c_lim: float, k_ang: float, c_ang: float, groups: float, turning: float, angular: float,
        spin_groups: float,
        h: float, moving: float, majorant: float):
    """forces.links for the configurable law, written per component (see the module docstring)."""
    tn = turning
    armx, army, armz, ex, ey, ez, gx, gy, gz = arm_and_delta(qx, qy, qz, qw, ox, oy, oz, tn, bx, by, bz, dx, dy, dz,
                                                             vx, vy, vz, wx, wy, wz, moving)
    # the soft limit: a direction only beyond it (inside, the drive is isotropic)
    len2 = ex * ex + ey * ey + ez * ez
    lim = limit
    length = wp.sqrt(len2)
    beyond = length > lim
    real = beyond and length > EPS_LENGTH
    inv = wp.where(real, 1.0 / wp.max(length, EPS_LENGTH), 0.0)
    nx = ex * inv
    ny = ey * inv
    nz = ez * inv
    ext = wp.where(beyond, length - lim, 0.0)
    cu = wp.where(beyond, limit_damper(c_lim, ext, lim), 0.0)
    kl = k_lim
    radial = real and ext != 0.0
    trans = wp.where(radial, tension_across(kl, ext, length), 0.0)
    kh_u = wp.where(radial, kl - trans, 0.0)
    kd = k
    cd = c
    kh_i = kd + trans
    ke = wp.where(radial, kl * ext, 0.0)
    g0 = kd * ex + ke * nx
    g1 = kd * ey + ke * ny
    g2 = kd * ez + ke * nz
    cn = cu * (nx * gx + ny * gy + nz * gz)
    f0 = g0 + cn * nx + cd * gx
    f1 = g1 + cn * ny + cd * gy
    f2 = g2 + cn * nz + cd * gz
    gm = 1.0 + majorant * (groups - 1.0)
    su = gm * (h * cu + h * h * kh_u)
    si = gm * (h * cd + h * h * kh_i)
    # the angular drive on q_a q_b^-1 = (m, mw), its rotation vector through the quarter angle
    mx = qw * px - pw * qx + (qy * pz - qz * py)
    my = qw * py - pw * qy + (qz * px - qx * pz)
    mz = qw * pz - pw * qz + (qx * py - qy * px)
    mw = pw * qw + (px * qx + py * qy + pz * qz)
    sg = wp.where(mw < 0.0, -1.0, 1.0)  # the shorter rotation
    mx = mx * sg
    my = my * sg
    mz = mz * sg
    mw = mw * sg
    n2 = mx * mx + my * my + mz * mz
    norm = wp.sqrt(n2 + mw * mw)
    den = norm + mw
    t = wp.sqrt(n2) / den  # tan(angle / 4), in [0, 1]
    z = t * t
    low = 1.0 + z * (((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z - 3.33329491539e-1)
    y = (t - 1.0) / (t + 1.0)
    zy = y * y
    high = (PI_4 + y * (1.0 + zy * (((8.05374449538e-2 * zy - 1.38776856032e-1) * zy + 1.99777106478e-1) * zy
                                    - 3.33329491539e-1))) / wp.max(t, TAN_PI_8)
    scale = 4.0 * wp.where(t > TAN_PI_8, high, low) / den  # phi = m 4 atan(t) / (t den)
    on = angular
    ka = k_ang * on
    ca = c_ang * on * moving
    taux = ka * mx * scale + ca * sx
    tauy = ka * my * scale + ca * sy
    tauz = ka * mz * scale + ca * sz
    sa = on * (h * c_ang + h * h * k_ang)
    o_fx = f0
    o_fy = f1
    o_fz = f2
    o_tax = -taux
    o_tay = -tauy
    o_taz = -tauz
    o_tbx = tn * (army * f2 - armz * f1) + taux
    o_tby = tn * (armz * f0 - armx * f2) + tauy
    o_tbz = tn * (armx * f1 - army * f0) + tauz
    o_ux = nx
    o_uy = ny
    o_uz = nz
    o_s_u = su
    o_s_i = si
    o_s_ang = sa
    o_r_ang = (1.0 + majorant * (spin_groups - 1.0)) * sa
    o_geo = majorant * gm * h * h * wp.sqrt((g0 * g0 + g1 * g1 + g2 * g2) * (armx * armx + army * army + armz * armz))
    o_ax = armx
    o_ay = army
    o_az = armz
    return (o_fx, o_fy, o_fz, o_tax, o_tay, o_taz, o_tbx, o_tby, o_tbz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_s_ang,
            o_r_ang, o_geo, o_ax, o_ay, o_az)


@wp.func
def put_results(e: int, o_fx: float, o_fy: float, o_fz: float, o_tax: float, o_tay: float, o_taz: float,
                o_tbx: float, o_tby: float, o_tbz: float, o_ux: float, o_uy: float, o_uz: float, o_s_u: float,
                o_s_i: float, o_s_ang: float, o_r_ang: float, o_geo: float, o_ax: float, o_ay: float, o_az: float,
                fx: F1, fy: F1, fz: F1, tax: F1, tay: F1, taz: F1, tbx: F1, tby: F1, tbz: F1, ux: F1, uy: F1,
                uz: F1, s_u: F1, s_i: F1, s_ang: F1, r_ang: F1, geo: F1, ax: F1, ay: F1, az: F1):
    """The law's results into slot e of the RESULTS arrays (law and law_run keep them for the scatter)."""
    fx[e] = o_fx
    fy[e] = o_fy
    fz[e] = o_fz
    tax[e] = o_tax
    tay[e] = o_tay
    taz[e] = o_taz
    tbx[e] = o_tbx
    tby[e] = o_tby
    tbz[e] = o_tbz
    ux[e] = o_ux
    uy[e] = o_uy
    uz[e] = o_uz
    s_u[e] = o_s_u
    s_i[e] = o_s_i
    s_ang[e] = o_s_ang
    r_ang[e] = o_r_ang
    geo[e] = o_geo
    ax[e] = o_ax
    ay[e] = o_ay
    az[e] = o_az


@wp.kernel
def law(dx: F1, dy: F1, dz: F1, vx: F1, vy: F1, vz: F1, qx: F1, qy: F1, qz: F1, qw: F1, wx: F1, wy: F1, wz: F1,
        px: F1, py: F1, pz: F1, pw: F1, sx: F1, sy: F1, sz: F1,
        ox: F1, oy: F1, oz: F1, bx: F1, by: F1, bz: F1, limit: F1, k: F1, c: F1, k_lim: F1, c_lim: F1,
        k_ang: F1, c_ang: F1, groups: F1, turning: F1, angular: F1, spin_groups: F1,
        h: float, moving: float, majorant: float,
        fx: F1, fy: F1, fz: F1, tax: F1, tay: F1, taz: F1, tbx: F1, tby: F1, tbz: F1, ux: F1, uy: F1, uz: F1,
        s_u: F1, s_i: F1, s_ang: F1, r_ang: F1, geo: F1, ax: F1, ay: F1, az: F1):
    """forces.links for the configurable law, written per component (see the module docstring)."""
    e = wp.tid()  # the block's slot (the parameters are the block's views)
    (o_fx, o_fy, o_fz, o_tax, o_tay, o_taz, o_tbx, o_tby, o_tbz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_s_ang, o_r_ang,
     o_geo, o_ax, o_ay, o_az) = configurable_law(
        dx[e], dy[e], dz[e], vx[e], vy[e], vz[e], qx[e], qy[e], qz[e], qw[e], wx[e], wy[e], wz[e], px[e], py[e], pz[e],
        pw[e], sx[e], sy[e], sz[e], ox[e], oy[e], oz[e], bx[e], by[e], bz[e], limit[e], k[e], c[e], k_lim[e], c_lim[e],
        k_ang[e], c_ang[e], groups[e], turning[e], angular[e], spin_groups[e], h, moving, majorant)
    put_results(e, o_fx, o_fy, o_fz, o_tax, o_tay, o_taz, o_tbx, o_tby, o_tbz, o_ux, o_uy, o_uz, o_s_u, o_s_i,
                o_s_ang, o_r_ang, o_geo, o_ax, o_ay, o_az, fx, fy, fz, tax, tay, taz, tbx, tby, tbz, ux, uy, uz,
                s_u, s_i, s_ang, r_ang, geo, ax, ay, az)


@wp.kernel
def law_run(xa: F1, xb: F1, qa: F1, qb: F1, va: F1, vb: F1, wa: F1, wb: F1,
            ox: F1, oy: F1, oz: F1, bx: F1, by: F1, bz: F1, limit: F1, k: F1, c: F1, k_lim: F1, c_lim: F1, k_ang: F1,
            c_ang: F1, groups: F1, turning: F1, angular: F1, spin_groups: F1,
            h: float, moving: float, majorant: float,
            fx: F1, fy: F1, fz: F1, tax: F1, tay: F1, taz: F1, tbx: F1, tby: F1, tbz: F1, ux: F1, uy: F1, uz: F1,
            s_u: F1, s_i: F1, s_ang: F1, r_ang: F1, geo: F1, ax: F1, ay: F1, az: F1,
            F0: F1, F1_: F1, F2: F1, T0: F1, T1: F1, T2: F1,
            D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1, R0: F1, R1: F1, R2: F1, R3: F1, R4: F1, R5: F1):
    """`gather`, `law` and `scatter`'s a side in one launch over a run of links (split.layout): link e joins node e
    of the flat views xa, qa, va, wa (node a's first) and of xb, qb, vb, wb (node b's first), and adds into node e
    of the accumulators' rows from node a (F, T, Dt, Dr: common.VS, common.SS). The b side is scatter_run_b's."""
    e = wp.tid()
    e3 = 3 * e
    e4 = 4 * e
    (o_fx, o_fy, o_fz, o_tax, o_tay, o_taz, o_tbx, o_tby, o_tbz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_s_ang, o_r_ang,
     o_geo, o_ax, o_ay, o_az) = configurable_law(
        xa[e3] - xb[e3], xa[e3 + 1] - xb[e3 + 1], xa[e3 + 2] - xb[e3 + 2], va[e3] - vb[e3], va[e3 + 1] - vb[e3 + 1],
        va[e3 + 2] - vb[e3 + 2], qb[e4], qb[e4 + 1], qb[e4 + 2], qb[e4 + 3], wb[e3], wb[e3 + 1], wb[e3 + 2], qa[e4],
        qa[e4 + 1], qa[e4 + 2], qa[e4 + 3], wa[e3] - wb[e3], wa[e3 + 1] - wb[e3 + 1], wa[e3 + 2] - wb[e3 + 2],
        ox[e], oy[e], oz[e], bx[e], by[e], bz[e], limit[e], k[e], c[e], k_lim[e], c_lim[e], k_ang[e], c_ang[e],
        groups[e], turning[e], angular[e], spin_groups[e], h, moving, majorant)
    put_results(e, o_fx, o_fy, o_fz, o_tax, o_tay, o_taz, o_tbx, o_tby, o_tbz, o_ux, o_uy, o_uz, o_s_u, o_s_i,
                o_s_ang, o_r_ang, o_geo, o_ax, o_ay, o_az, fx, fy, fz, tax, tay, taz, tbx, tby, tbz, ux, uy, uz,
                s_u, s_i, s_ang, r_ang, geo, ax, ay, az)
    add_link_block(e, -1.0, o_fx, o_fy, o_fz, o_ux, o_uy, o_uz, o_s_u, o_s_i, F0, F1_, F2, D0, D1, D2, D3, D4, D5)
    add_drive_a(e, o_tax, o_tay, o_taz, o_r_ang, T0, T1, T2, R0, R3, R5)


@wp.kernel
def scatter(a: wp.array(dtype=int), b: wp.array(dtype=int), first: int, turning: F1, angular: F1,
            fx: F1, fy: F1, fz: F1, tax: F1, tay: F1, taz: F1, tbx: F1, tby: F1, tbz: F1, ux: F1, uy: F1, uz: F1,
            s_u: F1, s_i: F1, s_ang: F1, r_ang: F1, geo: F1, ax: F1, ay: F1, az: F1,
            F: VS, T: VS, Dt: SS, Dr: SS,
            store: int, st_u: V3, st_s: V3, st_arm: V3):
    e = wp.tid()  # the block's slot, link first + e
    p = first + e
    i = a[p]
    j = b[p]
    u = wp.vec3(ux[e], uy[e], uz[e])
    su = s_u[e]
    si = s_i[e]
    add_link_pair(i, j, wp.vec3(fx[e], fy[e], fz[e]), u, su, si, F, Dt)
    turns = turning[e] != 0.0
    drives = angular[e] != 0.0
    arm = wp.vec3(0.0)
    if turns or drives:
        add_vec(T, j, wp.vec3(tbx[e], tby[e], tbz[e]))
        R = r_ang[e] * wp.identity(n=3, dtype=float)
        if turns:
            arm = wp.vec3(ax[e], ay[e], az[e])
            R = R + rotation_block(u, arm, su, si, geo[e])
        add_sym(Dr, j, R)
    if drives:
        add_vec(T, i, wp.vec3(tax[e], tay[e], taz[e]))
        add_sym(Dr, i, r_ang[e] * wp.identity(n=3, dtype=float))
    if store != 0:
        st_u[p] = u
        st_s[p] = wp.vec3(su, si, s_ang[e])
        st_arm[p] = arm


@wp.func
def add_drive_a(e: int, tx: float, ty: float, tz: float, r_ang: float, T0: F1, T1: F1, T2: F1, R0: F1, R3: F1, R5: F1):
    """Into node e of the row views: node a's side of the angular drive, its torque and r_ang I."""
    T0[e] = T0[e] + tx
    T1[e] = T1[e] + ty
    T2[e] = T2[e] + tz
    R0[e] = R0[e] + r_ang
    R3[e] = R3[e] + r_ang
    R5[e] = R5[e] + r_ang


@wp.func
def add_rotation_b(e: int, tn: float, tx: float, ty: float, tz: float, ux: float, uy: float, uz: float, su: float,
                   si: float, geo: float, ax: float, ay: float, az: float, r_ang: float, T0: F1, T1: F1, T2: F1, R0: F1,
                   R1: F1, R2: F1, R3: F1, R4: F1, R5: F1):
    """Into node e of the row views: node b's torque, and its rotation block, r_ang I and, where b's attachment
    turns (tn = 1), rotation_sym of the arm a."""
    T0[e] = T0[e] + tx
    T1[e] = T1[e] + ty
    T2[e] = T2[e] + tz
    r0, r1, r2, r3, r4, r5 = rotation_sym(ux, uy, uz, ax * tn, ay * tn, az * tn, su, si, geo)
    R0[e] = R0[e] + (r0 * tn + r_ang)
    R1[e] = R1[e] + r1 * tn
    R2[e] = R2[e] + r2 * tn
    R3[e] = R3[e] + (r3 * tn + r_ang)
    R4[e] = R4[e] + r4 * tn
    R5[e] = R5[e] + (r5 * tn + r_ang)


@wp.kernel
def scatter_run_b(turning: F1, angular: F1, fx: F1, fy: F1, fz: F1, tax: F1, tay: F1, taz: F1, tbx: F1, tby: F1,
                  tbz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1, s_ang: F1, r_ang: F1, geo: F1, ax: F1, ay: F1,
                  az: F1, F0: F1, F1_: F1, F2: F1, T0: F1, T1: F1, T2: F1,
                  D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1, R0: F1, R1: F1, R2: F1, R3: F1, R4: F1, R5: F1):
    """`scatter`'s b side over a run of links: link e into node e of the row views (node b's first)."""
    e = wp.tid()
    a = ux[e]
    b = uy[e]
    c = uz[e]
    su = s_u[e]
    si = s_i[e]
    add_link_block(e, 1.0, fx[e], fy[e], fz[e], a, b, c, su, si, F0, F1_, F2, D0, D1, D2, D3, D4, D5)
    add_rotation_b(e, turning[e], tbx[e], tby[e], tbz[e], a, b, c, su, si, geo[e], ax[e], ay[e], az[e], r_ang[e],
                   T0, T1, T2, R0, R1, R2, R3, R4, R5)


@wp.kernel
def store_run(turning: F1, angular: F1, fx: F1, fy: F1, fz: F1, tax: F1, tay: F1, taz: F1, tbx: F1, tby: F1,
              tbz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1, s_ang: F1, r_ang: F1, geo: F1, ax: F1, ay: F1,
              az: F1, st_u: F1, st_s: F1, st_arm: F1):
    """The CG scheme's per-link blocks of a run (`scatter`'s store), into flat views from the run's first link."""
    e = wp.tid()
    e3 = 3 * e
    tn = turning[e]
    st_u[e3] = ux[e]
    st_u[e3 + 1] = uy[e]
    st_u[e3 + 2] = uz[e]
    st_s[e3] = s_u[e]
    st_s[e3 + 1] = s_i[e]
    st_s[e3 + 2] = s_ang[e]
    st_arm[e3] = ax[e] * tn
    st_arm[e3 + 1] = ay[e] * tn
    st_arm[e3 + 2] = az[e] * tn


@wp.kernel
def link_run(xa0: F1, xa1: F1, xa2: F1, xb0: F1, xb1: F1, xb2: F1, qa0: F1, qa1: F1, qa2: F1, qa3: F1, qb0: F1, qb1: F1,
             qb2: F1, qb3: F1, va0: F1, va1: F1, va2: F1, vb0: F1, vb1: F1, vb2: F1, wa0: F1, wa1: F1, wa2: F1, wb0: F1,
             wb1: F1, wb2: F1,
             ox: F1, oy: F1, oz: F1, bx: F1, by: F1, bz: F1, limit: F1, k: F1, c: F1, k_lim: F1, c_lim: F1, k_ang: F1,
             c_ang: F1, groups: F1, turning: F1, angular: F1, spin_groups: F1,
             h: float, moving: float, majorant: float,
             A0: F1, A1: F1, A2: F1, AT0: F1, AT1: F1, AT2: F1,
             AD0: F1, AD1: F1, AD2: F1, AD3: F1, AD4: F1, AD5: F1, AR0: F1, AR1: F1, AR2: F1, AR3: F1, AR4: F1, AR5: F1,
             F0: F1, F1_: F1, F2: F1, T0: F1, T1: F1, T2: F1,
             D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1, R0: F1, R1: F1, R2: F1, R3: F1, R4: F1, R5: F1):
    """law_run and scatter_run_b in one launch, with no per-link results, the nodes' state from rows
    (radial.link_run says how)."""
    e = wp.tid()
    (o_fx, o_fy, o_fz, o_tax, o_tay, o_taz, o_tbx, o_tby, o_tbz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_s_ang, o_r_ang,
     o_geo, o_ax, o_ay, o_az) = configurable_law(
        xa0[e] - xb0[e], xa1[e] - xb1[e], xa2[e] - xb2[e], va0[e] - vb0[e], va1[e] - vb1[e], va2[e] - vb2[e], qb0[e],
        qb1[e], qb2[e], qb3[e], wb0[e], wb1[e], wb2[e], qa0[e], qa1[e], qa2[e], qa3[e], wa0[e] - wb0[e],
        wa1[e] - wb1[e], wa2[e] - wb2[e],
        ox[e], oy[e], oz[e], bx[e], by[e], bz[e], limit[e], k[e], c[e], k_lim[e], c_lim[e], k_ang[e], c_ang[e],
        groups[e], turning[e], angular[e], spin_groups[e], h, moving, majorant)
    add_link_block(e, -1.0, o_fx, o_fy, o_fz, o_ux, o_uy, o_uz, o_s_u, o_s_i, A0, A1, A2, AD0, AD1, AD2, AD3, AD4, AD5)
    add_drive_a(e, o_tax, o_tay, o_taz, o_r_ang, AT0, AT1, AT2, AR0, AR3, AR5)
    add_link_block(e, 1.0, o_fx, o_fy, o_fz, o_ux, o_uy, o_uz, o_s_u, o_s_i, F0, F1_, F2, D0, D1, D2, D3, D4, D5)
    add_rotation_b(e, turning[e], o_tbx, o_tby, o_tbz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_geo, o_ax, o_ay, o_az, o_r_ang,
                   T0, T1, T2, R0, R1, R2, R3, R4, R5)
