r"""The distance and anchor links' pass (the SpringJoint's), split in three launches that the CPU vectorizes.

split.py says why a pass is split and how it is launched. Here are the three kernels for the laws without a
direction of their own: distance (a rest-length spring) and anchor (the SpringJoint's zero-length spring with
its dead zone). The law is forces.links' arithmetic for these two laws, written per component with branches as
selects.

The pass costs about half of forces.links' per link on the paper's sheets, less as the node arrays outgrow
the cache (docs/performance.md; `python benchmarks/vectorize_probe.py --law SJ` measures it).
"""

from __future__ import annotations

from ..common import EPS_LENGTH, SS, VS, add_sym, add_vec, sub_vec
from ..forces import anchor_stretch, distance_stretch, rotation_block, tension_across, translation_block
from ..runtime import wp
from . import split

wp.set_module_options(split.module_options())

F1 = wp.array(dtype=float)
V3 = wp.array(dtype=wp.vec3)

GATHERED = ("dx", "dy", "dz", "vx", "vy", "vz", "qx", "qy", "qz", "qw", "wx", "wy", "wz")
"""Per link: x_a - x_b and v_a - v_b (displacements and velocities), the rotation and spin of node b."""
PARAMETERS = ("ox", "oy", "oz", "bx", "by", "bz", "upper", "lower", "rest", "k", "c", "groups", "turning", "distance")
"""Per link, fixed: the rest offset on b (zero for distance links), X0_a - X0_b, the dead zone's bounds, the
rest length, stiffness, damping, the free groups it couples (forces.links' majorant), 1 where the
attachment point turns with b, 1 for a distance link."""
RESULTS = ("fx", "fy", "fz", "tx", "ty", "tz", "ux", "uy", "uz", "s_u", "s_i", "geo", "ax", "ay", "az")
"""Per link: the force on b, its torque about b, the direction u, the blocks' scalars (s_u u u^T + s_i I and
the turning arm's geometric bound), and the arm."""
SCATTER_FLAGS = ("turning",)
"""Parameters the scatter reads as well."""
A_SIDE = ("F", "Dt")
"""The accumulators link_run adds node a's side into (split.SplitPass.launch's parts): the force and the translation
block: the SpringJoint turns only b's attachment."""


@wp.kernel
def gather(a: wp.array(dtype=int), b: wp.array(dtype=int), x: V3, q: wp.array(dtype=wp.quat), v: V3, w: V3, first: int,
           dx: F1, dy: F1, dz: F1, vx: F1, vy: F1, vz: F1, qx: F1, qy: F1, qz: F1, qw: F1, wx: F1, wy: F1, wz: F1):
    """Link first + e's inputs into the block's slot e."""
    e = wp.tid()
    gather_link(e, a[first + e], b[first + e], x, q, v, w, dx, dy, dz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz)


@wp.func
def gather_link(e: int, i: int, j: int, x: V3, q: wp.array(dtype=wp.quat), v: V3, w: V3, dx: F1, dy: F1, dz: F1,
                vx: F1, vy: F1, vz: F1, qx: F1, qy: F1, qz: F1, qw: F1, wx: F1, wy: F1, wz: F1):
    """Link (i, j)'s inputs both laws read into slot e: x_i - x_j, v_i - v_j, and node j's rotation and spin."""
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


@wp.func
def arm_and_delta(qx: float, qy: float, qz: float, qw: float, ox: float, oy: float, oz: float, tn: float, bx: float,
                  by: float, bz: float, dx: float, dy: float, dz: float, vx: float, vy: float, vz: float, wx: float,
                  wy: float, wz: float, moving: float):
    """A link's arm, the rest offset o turned by q_b (wp.quat_rotate) where it turns with b (tn = 1), then
    Delta = (X0_a - X0_b - arm) + (x_a - x_b) in forces.links' order, and its rate (v_a - v_b - w_b x arm)."""
    c2 = 2.0 * qw * qw - 1.0
    dd = 2.0 * (qx * ox + qy * oy + qz * oz)
    armx = ox + tn * (ox * c2 + qx * dd + 2.0 * qw * (qy * oz - qz * oy) - ox)
    army = oy + tn * (oy * c2 + qy * dd + 2.0 * qw * (qz * ox - qx * oz) - oy)
    armz = oz + tn * (oz * c2 + qz * dd + 2.0 * qw * (qx * oy - qy * ox) - oz)
    ex = (bx - armx) + dx
    ey = (by - army) + dy
    ez = (bz - armz) + dz
    gx = (vx - (wy * armz - wz * army)) * moving
    gy = (vy - (wz * armx - wx * armz)) * moving
    gz = (vz - (wx * army - wy * armx)) * moving
    return armx, army, armz, ex, ey, ez, gx, gy, gz


@wp.func
def radial_law(dx: float, dy: float, dz: float, vx: float, vy: float, vz: float, qx: float, qy: float, qz: float,
               qw: float, wx: float, wy: float, wz: float,
        ox: float, oy: float, oz: float, bx: float, by: float, bz: float, upper: float, lower: float, rest: float,
        k: float, c: float, groups: float, turning: float, distance: float,
        h: float, moving: float, majorant: float):
    """forces.links for the distance and anchor laws, written per component (see the module docstring)."""
    armx, army, armz, ex, ey, ez, gx, gy, gz = arm_and_delta(qx, qy, qz, qw, ox, oy, oz, turning, bx, by, bz, dx, dy,
                                                             dz, vx, vy, vz, wx, wy, wz, moving)
    length = wp.sqrt(ex * ex + ey * ey + ez * ez)
    real = length > EPS_LENGTH
    inv = wp.where(real, 1.0 / wp.max(length, EPS_LENGTH), 0.0)
    nx = ex * inv
    ny = ey * inv
    nz = ez * inv
    dist = distance != 0.0
    ext = wp.where(real, wp.where(dist, distance_stretch(length, rest), anchor_stretch(length, lower, upper)), 0.0)
    kr = k
    cu = c
    stretched = ext != 0.0
    # the radial spring k e along u: k u u^T, plus the tension part k e / L across (dropped in compression)
    trans = wp.where(stretched, tension_across(kr, ext, length), 0.0)
    kh_u = wp.where(stretched, kr - trans, wp.where(dist and real, kr, 0.0))
    ke = kr * ext
    cd = cu * (nx * gx + ny * gy + nz * gz)
    f0 = ke * nx + cd * nx
    f1 = ke * ny + cd * ny
    f2 = ke * nz + cd * nz
    gm = 1.0 + majorant * (groups - 1.0)
    o_fx = f0
    o_fy = f1
    o_fz = f2
    o_tx = army * f2 - armz * f1
    o_ty = armz * f0 - armx * f2
    o_tz = armx * f1 - army * f0
    o_ux = nx
    o_uy = ny
    o_uz = nz
    o_s_u = gm * (h * cu + h * h * kh_u)
    o_s_i = gm * (h * h * trans)
    o_geo = majorant * gm * h * h * wp.abs(ke) * wp.sqrt(armx * armx + army * army + armz * armz)
    o_ax = armx
    o_ay = army
    o_az = armz
    return o_fx, o_fy, o_fz, o_tx, o_ty, o_tz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_geo, o_ax, o_ay, o_az


@wp.func
def put_results(e: int, o_fx: float, o_fy: float, o_fz: float, o_tx: float, o_ty: float, o_tz: float, o_ux: float,
                o_uy: float, o_uz: float, o_s_u: float, o_s_i: float, o_geo: float, o_ax: float, o_ay: float,
                o_az: float, fx: F1, fy: F1, fz: F1, tx: F1, ty: F1, tz: F1, ux: F1, uy: F1, uz: F1, s_u: F1,
                s_i: F1, geo: F1, ax: F1, ay: F1, az: F1):
    """The law's results into slot e of the RESULTS arrays (law and law_run keep them for the scatter)."""
    fx[e] = o_fx
    fy[e] = o_fy
    fz[e] = o_fz
    tx[e] = o_tx
    ty[e] = o_ty
    tz[e] = o_tz
    ux[e] = o_ux
    uy[e] = o_uy
    uz[e] = o_uz
    s_u[e] = o_s_u
    s_i[e] = o_s_i
    geo[e] = o_geo
    ax[e] = o_ax
    ay[e] = o_ay
    az[e] = o_az


@wp.kernel
def law(dx: F1, dy: F1, dz: F1, vx: F1, vy: F1, vz: F1, qx: F1, qy: F1, qz: F1, qw: F1, wx: F1, wy: F1, wz: F1,
        ox: F1, oy: F1, oz: F1, bx: F1, by: F1, bz: F1, upper: F1, lower: F1, rest: F1, k: F1, c: F1, groups: F1,
        turning: F1, distance: F1, h: float, moving: float, majorant: float,
        fx: F1, fy: F1, fz: F1, tx: F1, ty: F1, tz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1, geo: F1,
        ax: F1, ay: F1, az: F1):
    """forces.links for the distance and anchor laws, written per component (see the module docstring)."""
    e = wp.tid()  # the block's slot (the parameters are the block's views)
    o_fx, o_fy, o_fz, o_tx, o_ty, o_tz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_geo, o_ax, o_ay, o_az = radial_law(
        dx[e], dy[e], dz[e], vx[e], vy[e], vz[e], qx[e], qy[e], qz[e], qw[e], wx[e], wy[e], wz[e], ox[e], oy[e], oz[e],
        bx[e], by[e], bz[e], upper[e], lower[e], rest[e], k[e], c[e], groups[e], turning[e], distance[e], h, moving,
        majorant)
    put_results(e, o_fx, o_fy, o_fz, o_tx, o_ty, o_tz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_geo, o_ax, o_ay, o_az, fx,
                fy, fz, tx, ty, tz, ux, uy, uz, s_u, s_i, geo, ax, ay, az)


@wp.kernel
def law_run(xa: F1, xb: F1, qa: F1, qb: F1, va: F1, vb: F1, wa: F1, wb: F1,
            ox: F1, oy: F1, oz: F1, bx: F1, by: F1, bz: F1, upper: F1, lower: F1, rest: F1, k: F1, c: F1, groups: F1,
            turning: F1, distance: F1,
            h: float, moving: float, majorant: float,
            fx: F1, fy: F1, fz: F1, tx: F1, ty: F1, tz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1, geo: F1, ax: F1,
            ay: F1, az: F1,
            F0: F1, F1_: F1, F2: F1, T0: F1, T1: F1, T2: F1,
            D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1, R0: F1, R1: F1, R2: F1, R3: F1, R4: F1, R5: F1):
    """`gather`, `law` and `scatter`'s a side in one launch over a run of links (split.layout): link e joins node e
    of the flat views xa, qa, va, wa (node a's first) and of xb, qb, vb, wb (node b's first), and adds into node e
    of the accumulators' rows from node a (F, T, Dt, Dr: common.VS, common.SS). The b side is scatter_run_b's."""
    e = wp.tid()
    e3 = 3 * e
    e4 = 4 * e
    o_fx, o_fy, o_fz, o_tx, o_ty, o_tz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_geo, o_ax, o_ay, o_az = radial_law(
        xa[e3] - xb[e3], xa[e3 + 1] - xb[e3 + 1], xa[e3 + 2] - xb[e3 + 2], va[e3] - vb[e3], va[e3 + 1] - vb[e3 + 1],
        va[e3 + 2] - vb[e3 + 2], qb[e4], qb[e4 + 1], qb[e4 + 2], qb[e4 + 3], wb[e3], wb[e3 + 1], wb[e3 + 2],
        ox[e], oy[e], oz[e], bx[e], by[e], bz[e], upper[e], lower[e], rest[e], k[e], c[e], groups[e], turning[e],
        distance[e], h, moving, majorant)
    put_results(e, o_fx, o_fy, o_fz, o_tx, o_ty, o_tz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_geo, o_ax, o_ay, o_az, fx,
                fy, fz, tx, ty, tz, ux, uy, uz, s_u, s_i, geo, ax, ay, az)
    add_link_block(e, -1.0, o_fx, o_fy, o_fz, o_ux, o_uy, o_uz, o_s_u, o_s_i, F0, F1_, F2, D0, D1, D2, D3, D4, D5)


@wp.func
def add_link_pair(i: int, j: int, f: wp.vec3, u: wp.vec3, su: float, si: float, F: VS, Dt: SS):
    """A link's force f into its nodes (-f on a = i, +f on b = j) and its translation block s_u u u^T + s_i I
    into both their diagonal blocks: the indexed scatter's part common to both laws."""
    sub_vec(F, i, f)
    add_vec(F, j, f)
    S = translation_block(u, su, si)
    add_sym(Dt, i, S)
    add_sym(Dt, j, S)


@wp.kernel
def scatter(a: wp.array(dtype=int), b: wp.array(dtype=int), first: int, turning: F1,
            fx: F1, fy: F1, fz: F1, tx: F1, ty: F1, tz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1, geo: F1,
            ax: F1, ay: F1, az: F1, F: VS, T: VS, Dt: SS, Dr: SS,
            store: int, st_u: V3, st_s: V3, st_arm: V3):
    e = wp.tid()  # the block's slot, link first + e
    p = first + e
    i = a[p]
    j = b[p]
    u = wp.vec3(ux[e], uy[e], uz[e])
    su = s_u[e]
    si = s_i[e]
    add_link_pair(i, j, wp.vec3(fx[e], fy[e], fz[e]), u, su, si, F, Dt)
    arm = wp.vec3(0.0)
    if turning[e] != 0.0:
        arm = wp.vec3(ax[e], ay[e], az[e])
        add_vec(T, j, wp.vec3(tx[e], ty[e], tz[e]))
        add_sym(Dr, j, rotation_block(u, arm, su, si, geo[e]))
    if store != 0:
        st_u[p] = u
        st_s[p] = wp.vec3(su, si, 0.0)
        st_arm[p] = arm


@wp.func
def add_link_block(e: int, s: float, f0: float, f1: float, f2: float, a: float, b: float, c: float, su: float,
                   si: float, F0: F1, F1_: F1, F2: F1, D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1):
    """Into node e of the row views: s times the link's force f (s = -1 on node a, +1 on node b) and its
    translation block s_u u u^T + s_i I (forces.translation_block's six upper entries)."""
    F0[e] = F0[e] + s * f0
    F1_[e] = F1_[e] + s * f1
    F2[e] = F2[e] + s * f2
    D0[e] = D0[e] + (su * a * a + si)
    D1[e] = D1[e] + su * a * b
    D2[e] = D2[e] + su * a * c
    D3[e] = D3[e] + (su * b * b + si)
    D4[e] = D4[e] + su * b * c
    D5[e] = D5[e] + (su * c * c + si)


@wp.func
def rotation_sym(ux: float, uy: float, uz: float, ax: float, ay: float, az: float, su: float, si: float, geo: float):
    """forces.rotation_block's six upper entries, s_u (u x arm)(u x arm)^T + s_i (|arm|^2 I - arm arm^T) + geo I."""
    c0 = uy * az - uz * ay
    c1 = uz * ax - ux * az
    c2 = ux * ay - uy * ax
    aa = ax * ax + ay * ay + az * az
    return (si * (aa - ax * ax) + geo + su * c0 * c0, -si * ax * ay + su * c0 * c1, -si * ax * az + su * c0 * c2,
            si * (aa - ay * ay) + geo + su * c1 * c1, -si * ay * az + su * c1 * c2,
            si * (aa - az * az) + geo + su * c2 * c2)


@wp.func
def add_turning_block(e: int, tn: float, tx: float, ty: float, tz: float, ux: float, uy: float, uz: float, su: float,
                      si: float, geo: float, ax: float, ay: float, az: float, T0: F1, T1: F1, T2: F1, R0: F1, R1: F1,
                      R2: F1, R3: F1, R4: F1, R5: F1):
    """Into node e of the row views, where b's attachment turns (tn = 1; 0 adds nothing): the link's torque about b
    and its rotation block (rotation_sym of the arm a)."""
    T0[e] = T0[e] + tx * tn
    T1[e] = T1[e] + ty * tn
    T2[e] = T2[e] + tz * tn
    r0, r1, r2, r3, r4, r5 = rotation_sym(ux, uy, uz, ax * tn, ay * tn, az * tn, su, si, geo)
    R0[e] = R0[e] + r0 * tn
    R1[e] = R1[e] + r1 * tn
    R2[e] = R2[e] + r2 * tn
    R3[e] = R3[e] + r3 * tn
    R4[e] = R4[e] + r4 * tn
    R5[e] = R5[e] + r5 * tn


@wp.kernel
def scatter_run_b(turning: F1, fx: F1, fy: F1, fz: F1, tx: F1, ty: F1, tz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1,
                  geo: F1, ax: F1, ay: F1, az: F1, F0: F1, F1_: F1, F2: F1, T0: F1, T1: F1, T2: F1,
                  D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1, R0: F1, R1: F1, R2: F1, R3: F1, R4: F1, R5: F1):
    """`scatter`'s b side over a run of links: link e into node e of the row views (node b's first)."""
    e = wp.tid()
    a = ux[e]
    b = uy[e]
    c = uz[e]
    su = s_u[e]
    si = s_i[e]
    add_link_block(e, 1.0, fx[e], fy[e], fz[e], a, b, c, su, si, F0, F1_, F2, D0, D1, D2, D3, D4, D5)
    add_turning_block(e, turning[e], tx[e], ty[e], tz[e], a, b, c, su, si, geo[e], ax[e], ay[e], az[e], T0, T1, T2,
                      R0, R1, R2, R3, R4, R5)


@wp.kernel
def store_run(turning: F1, fx: F1, fy: F1, fz: F1, tx: F1, ty: F1, tz: F1, ux: F1, uy: F1, uz: F1, s_u: F1, s_i: F1,
              geo: F1, ax: F1, ay: F1, az: F1, st_u: F1, st_s: F1, st_arm: F1):
    """The CG scheme's per-link blocks of a run (`scatter`'s store), into flat views from the run's first link."""
    e = wp.tid()
    e3 = 3 * e
    tn = turning[e]
    st_u[e3] = ux[e]
    st_u[e3 + 1] = uy[e]
    st_u[e3 + 2] = uz[e]
    st_s[e3] = s_u[e]
    st_s[e3 + 1] = s_i[e]
    st_s[e3 + 2] = 0.0
    st_arm[e3] = ax[e] * tn
    st_arm[e3 + 1] = ay[e] * tn
    st_arm[e3 + 2] = az[e] * tn


@wp.kernel
def link_run(xa0: F1, xa1: F1, xa2: F1, xb0: F1, xb1: F1, xb2: F1, qa0: F1, qa1: F1, qa2: F1, qa3: F1, qb0: F1, qb1: F1,
             qb2: F1, qb3: F1, va0: F1, va1: F1, va2: F1, vb0: F1, vb1: F1, vb2: F1, wa0: F1, wa1: F1, wa2: F1, wb0: F1,
             wb1: F1, wb2: F1,
             ox: F1, oy: F1, oz: F1, bx: F1, by: F1, bz: F1, upper: F1, lower: F1, rest: F1, k: F1, c: F1, groups: F1,
             turning: F1, distance: F1,
             h: float, moving: float, majorant: float,
             A0: F1, A1: F1, A2: F1, AT0: F1, AT1: F1, AT2: F1,
             AD0: F1, AD1: F1, AD2: F1, AD3: F1, AD4: F1, AD5: F1, AR0: F1, AR1: F1, AR2: F1, AR3: F1, AR4: F1, AR5: F1,
             F0: F1, F1_: F1, F2: F1, T0: F1, T1: F1, T2: F1,
             D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1, R0: F1, R1: F1, R2: F1, R3: F1, R4: F1, R5: F1):
    """law_run and scatter_run_b in one launch, with no per-link results: the nodes' state from rows (x, q, v, w
    component by component: split.SplitPass.launch's rows) at the run's a and b nodes, node a's side into the
    rows A.. of a second set of accumulators (split.py: the two sides in one set would overlap), node b's into
    F, T, Dt, Dr."""
    e = wp.tid()
    o_fx, o_fy, o_fz, o_tx, o_ty, o_tz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_geo, o_ax, o_ay, o_az = radial_law(
        xa0[e] - xb0[e], xa1[e] - xb1[e], xa2[e] - xb2[e], va0[e] - vb0[e], va1[e] - vb1[e], va2[e] - vb2[e], qb0[e],
        qb1[e], qb2[e], qb3[e], wb0[e], wb1[e], wb2[e],
        ox[e], oy[e], oz[e], bx[e], by[e], bz[e], upper[e], lower[e], rest[e], k[e], c[e], groups[e], turning[e],
        distance[e], h, moving, majorant)
    add_link_block(e, -1.0, o_fx, o_fy, o_fz, o_ux, o_uy, o_uz, o_s_u, o_s_i, A0, A1, A2, AD0, AD1, AD2, AD3, AD4, AD5)
    add_link_block(e, 1.0, o_fx, o_fy, o_fz, o_ux, o_uy, o_uz, o_s_u, o_s_i, F0, F1_, F2, D0, D1, D2, D3, D4, D5)
    add_turning_block(e, turning[e], o_tx, o_ty, o_tz, o_ux, o_uy, o_uz, o_s_u, o_s_i, o_geo, o_ax, o_ay, o_az, T0, T1,
                      T2, R0, R1, R2, R3, R4, R5)
