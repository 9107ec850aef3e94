"""The CG scheme: one backward Euler step solved by preconditioned conjugate gradients, matrix-free.

A = M (1 + h drag) + sum_e J_e^T S_e J_e over the blocks the force pass stored (store = 1), with the exact block
diagonal as preconditioner. Scalars live in `cg` on the device, one row per scene of a batch (each scene's CG
runs as if alone), so a step is capturable (PAP says which column holds what).
"""

from __future__ import annotations

from .common import DYNAMIC, KINEMATIC, SS, VS, free_masks, get_sym, get_vec, inertia_world, masked, turn
from .contacts import pair_index
from .runtime import wp

PAP = 3
"""cg[scene, PAP] holds p.A p; columns 0-2 hold r.z, turning over: at iteration k the old r.z is column k % 3, the
new one column (k + 1) % 3, and (k + 2) % 3 is zeroed for the next (rz_slots)."""


def rz_slots(k: int) -> tuple[int, int, int]:
    """(old r.z, new r.z, the column to zero for the next iteration) at CG iteration k."""
    return k % 3, (k + 1) % 3, (k + 2) % 3

wp.set_module_options({"enable_backward": False})  # no gradients: halves the compile time


@wp.kernel
def cg_setup(mass: wp.array(dtype=float), inertia: wp.array(dtype=wp.vec3), free_t: wp.array(dtype=wp.vec3),
             free_r: wp.array(dtype=wp.vec3), weight: wp.array(dtype=wp.vec3), drag: wp.array(dtype=float),
             angular_drag: wp.array(dtype=float), motion: wp.array(dtype=int), spin: wp.array(dtype=int),
             F: VS, T: VS, Dt: SS,
             Dr: SS, h: float, q: wp.array(dtype=wp.quat), v: wp.array(dtype=wp.vec3),
             w: wp.array(dtype=wp.vec3),
             Mt: wp.array(dtype=wp.mat33), Mr: wp.array(dtype=wp.mat33), Pt: wp.array(dtype=wp.mat33),
             Pr: wp.array(dtype=wp.mat33), rt: wp.array(dtype=wp.vec3), rr: wp.array(dtype=wp.vec3),
             xt: wp.array(dtype=wp.vec3), xr: wp.array(dtype=wp.vec3)):
    """Right-hand side h f, the inertia blocks, the inverse diagonal blocks, and a zero start."""
    i = wp.tid()
    eye = wp.identity(n=3, dtype=float)
    xt[i] = wp.vec3(0.0)
    xr[i] = wp.vec3(0.0)
    ft, fr = free_masks(free_t, free_r, motion, spin, i)
    m = mass[i]
    Mt[i] = m * (1.0 + h * drag[i]) * eye
    rt[i] = wp.cw_mul((get_vec(F, i) + weight[i] - m * drag[i] * v[i]) * h, ft)
    Pt[i] = wp.inverse(masked(Mt[i] + get_sym(Dt, i), ft))
    Iw = inertia_world(q[i], inertia[i])
    Mr[i] = Iw * (1.0 + h * angular_drag[i])
    wi = w[i]
    torque = get_vec(T, i) - angular_drag[i] * (Iw * wi) - wp.cross(wi, Iw * wi)
    rr[i] = wp.cw_mul(torque * h, fr)
    Pr[i] = wp.inverse(masked(Mr[i] + get_sym(Dr, i), fr))


@wp.kernel
def cg_precondition(Pt: wp.array(dtype=wp.mat33), Pr: wp.array(dtype=wp.mat33), free_t: wp.array(dtype=wp.vec3),
                    free_r: wp.array(dtype=wp.vec3), motion: wp.array(dtype=int), spin: wp.array(dtype=int),
                    rt: wp.array(dtype=wp.vec3), rr: wp.array(dtype=wp.vec3), zt: wp.array(dtype=wp.vec3),
                    zr: wp.array(dtype=wp.vec3), scene: wp.array(dtype=int), cg: wp.array2d(dtype=float), slot: int):
    """z = P^-1 r on the free DOFs, and r.z into the body's scene's cg[slot]."""
    i = wp.tid()
    ft, fr = free_masks(free_t, free_r, motion, spin, i)
    a = wp.cw_mul(Pt[i] * rt[i], ft)
    b = wp.cw_mul(Pr[i] * rr[i], fr)
    zt[i] = a
    zr[i] = b
    wp.atomic_add(cg, scene[i], slot, wp.dot(a, rt[i]) + wp.dot(b, rr[i]))


@wp.kernel
def cg_matvec_diag(Mt: wp.array(dtype=wp.mat33), Mr: wp.array(dtype=wp.mat33), pt: wp.array(dtype=wp.vec3),
                   pr: wp.array(dtype=wp.vec3), yt: wp.array(dtype=wp.vec3), yr: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    yt[i] = Mt[i] * pt[i]
    yr[i] = Mr[i] * pr[i]


@wp.kernel
def cg_matvec_links(first: int, a: wp.array(dtype=int), b: wp.array(dtype=int), st_u: wp.array(dtype=wp.vec3),
                    st_s: wp.array(dtype=wp.vec3), st_arm: wp.array(dtype=wp.vec3), pt: wp.array(dtype=wp.vec3),
                    pr: wp.array(dtype=wp.vec3), yt: wp.array(dtype=wp.vec3), yr: wp.array(dtype=wp.vec3)):
    """y += J^T S J p per link from link `first` on, J = [I, -I, skew(arm)] on (a translation, b translation, b
    rotation); vectorized/matvec.py does the same over runs of links on the CPU."""
    e = first + wp.tid()
    i = a[e]
    j = b[e]
    u = st_u[e]
    sc = st_s[e]
    arm = st_arm[e]
    dp = pt[i] - pt[j] + wp.cross(arm, pr[j])
    qv = sc[0] * wp.dot(u, dp) * u + sc[1] * dp
    wp.atomic_add(yt, i, qv)
    wp.atomic_sub(yt, j, qv)
    wp.atomic_add(yr, j, wp.cross(qv, arm))
    if sc[2] != 0.0:
        dphi = sc[2] * (pr[i] - pr[j])
        wp.atomic_add(yr, i, dphi)
        wp.atomic_sub(yr, j, dphi)


@wp.kernel
def cg_matvec_contacts(nodes: int, bodies_per: int, scene: wp.array(dtype=int), radius: wp.array(dtype=float),
                       pair_normal: wp.array2d(dtype=wp.vec3), pair_force: wp.array2d(dtype=float),
                       pair_point: wp.array2d(dtype=wp.vec3), pair_depth: wp.array2d(dtype=float),
                       pair_S: wp.array2d(dtype=wp.mat33),
                       pt: wp.array(dtype=wp.vec3), pr: wp.array(dtype=wp.vec3), yt: wp.array(dtype=wp.vec3),
                       yr: wp.array(dtype=wp.vec3)):
    i, jl = pair_index(wp.tid(), bodies_per)
    if pair_force[i, jl] <= 0.0:
        return
    j = nodes + scene[i] * bodies_per + jl
    arm_i = -(radius[i] - pair_depth[i, jl]) * pair_normal[i, jl]
    arm_j = pair_point[i, jl]
    rel = pt[i] + wp.cross(pr[i], arm_i) - pt[j] - wp.cross(pr[j], arm_j)
    qv = pair_S[i, jl] * rel
    wp.atomic_add(yt, i, qv)
    wp.atomic_add(yr, i, wp.cross(arm_i, qv))
    wp.atomic_sub(yt, j, qv)
    wp.atomic_sub(yr, j, wp.cross(arm_j, qv))


@wp.kernel
def cg_contact_applied(nodes: int, bodies_per: int, scene: wp.array(dtype=int), radius: wp.array(dtype=float),
                       pair_normal: wp.array2d(dtype=wp.vec3), pair_force: wp.array2d(dtype=float),
                       pair_point: wp.array2d(dtype=wp.vec3), pair_depth: wp.array2d(dtype=float),
                       pair_S: wp.array2d(dtype=wp.mat33), h: float,
                       xt: wp.array(dtype=wp.vec3), xr: wp.array(dtype=wp.vec3),
                       contact: wp.array(dtype=wp.vec3), friction: wp.array(dtype=wp.vec3), report: float):
    """The contact forces the CG substep applied, not those at its prediction: the linear system is
    (M + S) dv = h f(x_p) + ..., so a pair's impulse is h f(x_p) - S J dv. With a gram-scale node on a stiff
    contact, f(x_p) alone was off by up to ten times the load (h omega of the node about 12)."""
    i, jl = pair_index(wp.tid(), bodies_per)
    if pair_force[i, jl] <= 0.0:
        return
    j = nodes + scene[i] * bodies_per + jl
    n = pair_normal[i, jl]
    arm_i = -(radius[i] - pair_depth[i, jl]) * n
    arm_j = pair_point[i, jl]
    rel = xt[i] + wp.cross(xr[i], arm_i) - xt[j] - wp.cross(xr[j], arm_j)
    df = report * (pair_S[i, jl] * rel) / h  # S = a nn + b (I - nn): its tangential part is the friction's
    dft = df - wp.dot(df, n) * n
    wp.atomic_sub(contact, i, df)
    wp.atomic_add(contact, j, df)
    wp.atomic_add(friction, j, dft)


@wp.kernel
def cg_matvec_elements(kind: int, nodes: wp.array2d(dtype=int), st_g: wp.array2d(dtype=wp.vec3),
                       st_c: wp.array(dtype=float), pt: wp.array(dtype=wp.vec3), yt: wp.array(dtype=wp.vec3)):
    el = wp.tid()
    k = 4
    if kind == 1:
        k = 3
    s = float(0.0)
    for m in range(k):
        s = s + wp.dot(st_g[el, m], pt[nodes[el, m]])
    s = s * st_c[el]
    for m in range(k):
        wp.atomic_add(yt, nodes[el, m], s * st_g[el, m])


@wp.kernel
def cg_dot(free_t: wp.array(dtype=wp.vec3), free_r: wp.array(dtype=wp.vec3), motion: wp.array(dtype=int),
           spin: wp.array(dtype=int), pt: wp.array(dtype=wp.vec3), pr: wp.array(dtype=wp.vec3),
           yt: wp.array(dtype=wp.vec3), yr: wp.array(dtype=wp.vec3), sides: wp.array2d(dtype=float), runs: int,
           scene: wp.array(dtype=int), cg: wp.array2d(dtype=float), slot: int):
    """Where runs = 1, y += the link runs' sums (vectorized/matvec.SIDES), zeroed for the next product; then p.A p
    on the free DOFs into cg[slot] (locked rows of y are left out)."""
    i = wp.tid()
    y_t = yt[i]
    y_r = yr[i]
    if runs != 0:
        y_t = y_t + (wp.vec3(sides[0, i], sides[1, i], sides[2, i]) + wp.vec3(sides[6, i], sides[7, i], sides[8, i]))
        y_r = y_r + (wp.vec3(sides[3, i], sides[4, i], sides[5, i]) + wp.vec3(sides[9, i], sides[10, i],
                                                                             sides[11, i]))
        yt[i] = y_t
        yr[i] = y_r
        for k in range(12):
            sides[k, i] = 0.0
    ft, fr = free_masks(free_t, free_r, motion, spin, i)
    wp.atomic_add(cg, scene[i], slot, wp.dot(pt[i], wp.cw_mul(y_t, ft)) + wp.dot(pr[i], wp.cw_mul(y_r, fr)))


@wp.kernel
def cg_advance(Pt: wp.array(dtype=wp.mat33), Pr: wp.array(dtype=wp.mat33), free_t: wp.array(dtype=wp.vec3),
               free_r: wp.array(dtype=wp.vec3), motion: wp.array(dtype=int), spin: wp.array(dtype=int),
               scene: wp.array(dtype=int), cg: wp.array2d(dtype=float), old: int, fresh: int,
               pt: wp.array(dtype=wp.vec3), pr: wp.array(dtype=wp.vec3), yt: wp.array(dtype=wp.vec3),
               yr: wp.array(dtype=wp.vec3), xt: wp.array(dtype=wp.vec3), xr: wp.array(dtype=wp.vec3),
               rt: wp.array(dtype=wp.vec3), rr: wp.array(dtype=wp.vec3), zt: wp.array(dtype=wp.vec3),
               zr: wp.array(dtype=wp.vec3)):
    """alpha = r.z / p.A p; x += alpha p; r -= alpha A p; then z = P^-1 r and its r.z into cg[fresh], as
    cg_precondition does (one pass over the bodies where two would each pay a launch's per-body cost)."""
    i = wp.tid()
    c = scene[i]
    alpha = float(0.0)
    if cg[c, PAP] > 0.0:
        alpha = cg[c, old] / cg[c, PAP]
    xt[i] = xt[i] + alpha * pt[i]
    xr[i] = xr[i] + alpha * pr[i]
    r_t = rt[i] - alpha * yt[i]
    r_r = rr[i] - alpha * yr[i]
    rt[i] = r_t
    rr[i] = r_r
    ft, fr = free_masks(free_t, free_r, motion, spin, i)
    a = wp.cw_mul(Pt[i] * r_t, ft)
    b = wp.cw_mul(Pr[i] * r_r, fr)
    zt[i] = a
    zr[i] = b
    wp.atomic_add(cg, c, fresh, wp.dot(a, r_t) + wp.dot(b, r_r))


@wp.kernel
def cg_direction(batch: int, scene: wp.array(dtype=int), cg: wp.array2d(dtype=float), old: int, fresh: int,
                 spare: int, Mt: wp.array(dtype=wp.mat33), Mr: wp.array(dtype=wp.mat33),
                 zt: wp.array(dtype=wp.vec3), zr: wp.array(dtype=wp.vec3), pt: wp.array(dtype=wp.vec3),
                 pr: wp.array(dtype=wp.vec3), yt: wp.array(dtype=wp.vec3), yr: wp.array(dtype=wp.vec3)):
    """beta = new r.z / old r.z; p = z + beta p; and the next product's start, y = M p (cg_matvec_diag). Body
    c < batch zeroes scene c's p.A p and cg[spare], the next iteration's fresh r.z (this pass reads neither)."""
    i = wp.tid()
    c = scene[i]
    beta = float(0.0)
    if cg[c, old] > 0.0:
        beta = cg[c, fresh] / cg[c, old]
    a = zt[i] + beta * pt[i]
    b = zr[i] + beta * pr[i]
    pt[i] = a
    pr[i] = b
    yt[i] = Mt[i] * a
    yr[i] = Mr[i] * b
    if i < batch:
        cg[i, PAP] = 0.0
        cg[i, spare] = 0.0


@wp.kernel
def cg_apply(motion: wp.array(dtype=int), spin: wp.array(dtype=int), xt: wp.array(dtype=wp.vec3),
             xr: wp.array(dtype=wp.vec3), h: float, x: wp.array(dtype=wp.vec3), q: wp.array(dtype=wp.quat),
             v: wp.array(dtype=wp.vec3), w: wp.array(dtype=wp.vec3)):
    """v += dv, w += dw, then the positions, as `update` does."""
    i = wp.tid()
    if motion[i] == KINEMATIC:
        x[i] = x[i] + v[i] * h
        q[i] = turn(q[i], w[i], h)
        return
    if motion[i] != DYNAMIC:
        return
    v[i] = v[i] + xt[i]
    x[i] = x[i] + v[i] * h
    if spin[i] != 0:
        w[i] = w[i] + xr[i]
        q[i] = turn(q[i], w[i], h)


@wp.kernel
def cg_matvec_self(pair_j: wp.array2d(dtype=int), pair_S: wp.array2d(dtype=wp.mat33),
                   pair_arm_i: wp.array2d(dtype=wp.vec3), pair_arm_j: wp.array2d(dtype=wp.vec3),
                   pair_count: wp.array(dtype=int), pt: wp.array(dtype=wp.vec3), pr: wp.array(dtype=wp.vec3),
                   yt: wp.array(dtype=wp.vec3), yr: wp.array(dtype=wp.vec3)):
    """y_i += J_i^T S J p over node i's stored self-contacts (row i only; j's own pass fills row j)."""
    i = wp.tid()
    for k in range(pair_count[i]):
        j = pair_j[i, k]
        arm_i = pair_arm_i[i, k]
        rel = pt[i] + wp.cross(pr[i], arm_i) - pt[j] - wp.cross(pr[j], pair_arm_j[i, k])
        qv = pair_S[i, k] * rel
        wp.atomic_add(yt, i, qv)
        wp.atomic_add(yr, i, wp.cross(arm_i, qv))
