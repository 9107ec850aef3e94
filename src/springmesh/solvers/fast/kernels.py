r"""Warp kernels of the fast solver: one source for the CPU and CUDA devices, float32.

Bodies are indexed as in the native solver: the nodes first, then the rigid bodies (loads, jaws,
planes). Each substep of length h is one block-Jacobi iteration of backward Euler started from the
current velocities:

    (m I + h C_ii + h^2 K_ii) dv_i = h f_i(x + h v, v)

for every node or body i, with C_ii and K_ii the 3x3 blocks of the damping and stiffness that act
on i alone (its diagonal blocks), for translations and rotations separately. Link damping, contact
stiffness and friction springs are therefore implicit on each body; the coupling between bodies
is explicit. At rest f(x) = 0 is solved exactly whatever h, so the static answer does not depend
on the scheme; docs/fast-solver.md derives its stability bound.

Kernels write forces with atomic adds: on the CPU device they run in order (deterministic); on
CUDA the order of the float32 sums varies from run to run by a few ulp.
"""

from __future__ import annotations

from .runtime import wp

wp.set_module_options({"enable_backward": False})  # no gradients: halves the compile time

# Subnormal float32 values (below 1.2e-38) cost x86 CPUs about a hundred cycles an operation. They
# appear in every run: the displacement of a node the cube's first wave has barely reached, a velocity
# decaying to rest. On the paper's 50x50 sheet, 50 steps after the start, they made the link pass five
# times slower (0.94 ms against 0.20 ms: python benchmarks/bench_fast.py profile --laws SJ --after 50, with
# and without --keep-subnormals). So while the fast solver steps on an x86-64 CPU it sets the
# SSE control register's flush-to-zero and denormals-are-zero bits, and then puts the caller's register
# back (FastSolver.advance): physics below 1e-38 is noise. Elsewhere (CUDA, other CPUs) these are no-ops.
_FP_ENTER = """
#if !defined(__CUDA_ARCH__) && (defined(__x86_64__) || defined(_M_X64))
    unsigned int csr = __builtin_ia32_stmxcsr();
    saved[0] = (int)csr;
    __builtin_ia32_ldmxcsr(csr | 0x8040u);
#endif
"""
_FP_LEAVE = """
#if !defined(__CUDA_ARCH__) && (defined(__x86_64__) || defined(_M_X64))
    __builtin_ia32_ldmxcsr((unsigned int)saved[0]);
#endif
"""


@wp.func_native(_FP_ENTER)
def _fp_enter(saved: wp.array(dtype=int)): ...


@wp.func_native(_FP_LEAVE)
def _fp_leave(saved: wp.array(dtype=int)): ...


@wp.kernel
def flush_subnormals(saved: wp.array(dtype=int)):
    """Keep the caller's floating-point control register in saved[0], then flush subnormals to zero."""
    _fp_enter(saved)


@wp.kernel
def restore_subnormals(saved: wp.array(dtype=int)):
    """Put back the control register flush_subnormals kept."""
    _fp_leave(saved)


DISTANCE = wp.constant(0)
ANCHOR = wp.constant(1)
CONFIGURABLE = wp.constant(2)

BOX = wp.constant(0)
SPHERE = wp.constant(1)
PLANE = wp.constant(2)

DYNAMIC = wp.constant(0)
KINEMATIC = wp.constant(1)

EPS_LENGTH = wp.constant(1.0e-9)
LIMIT_RAMP = wp.constant(0.01)  # springmesh.links.LIMIT_DAMPER_RAMP


VS = wp.array2d(dtype=float)
"""Per-node (and body) vectors, component by component: shape (3, count), A[c, i] component c of node i. The
force, torque and diagonal-block accumulators are laid out so: split.py's runs then add a run of links into
consecutive floats, which the CPU vectorizes."""
SS = wp.array2d(dtype=float)
"""Per-node symmetric 3x3 blocks, shape (6, count): rows 00, 01, 02, 11, 12, 22. Every diagonal block the
solver accumulates is symmetric (the diagonal blocks of an SPD matrix), so the lower three are not kept."""


@wp.func
def add_vec(A: wp.array2d(dtype=float), i: int, v: wp.vec3):
    wp.atomic_add(A, 0, i, v[0])
    wp.atomic_add(A, 1, i, v[1])
    wp.atomic_add(A, 2, i, v[2])


@wp.func
def sub_vec(A: wp.array2d(dtype=float), i: int, v: wp.vec3):
    wp.atomic_sub(A, 0, i, v[0])
    wp.atomic_sub(A, 1, i, v[1])
    wp.atomic_sub(A, 2, i, v[2])


@wp.func
def get_vec(A: wp.array2d(dtype=float), i: int):
    return wp.vec3(A[0, i], A[1, i], A[2, i])


@wp.func
def add_sym(A: wp.array2d(dtype=float), i: int, M: wp.mat33):
    """M's upper triangle into the symmetric block i (SS)."""
    wp.atomic_add(A, 0, i, M[0, 0])
    wp.atomic_add(A, 1, i, M[0, 1])
    wp.atomic_add(A, 2, i, M[0, 2])
    wp.atomic_add(A, 3, i, M[1, 1])
    wp.atomic_add(A, 4, i, M[1, 2])
    wp.atomic_add(A, 5, i, M[2, 2])


@wp.func
def get_sym(A: wp.array2d(dtype=float), i: int):
    """The symmetric block i (SS) as a 3x3 matrix."""
    return wp.mat33(A[0, i], A[1, i], A[2, i], A[1, i], A[3, i], A[4, i], A[2, i], A[4, i], A[5, i])


@wp.func
def turn(q: wp.quat, w: wp.vec3, h: float):
    """q advanced by the rotation h * w (world frame), renormalised.

    The turn's quaternion is (sin(a/2) w/|w|, cos(a/2)) with a = h |w|. Below a/2 = 0.1 rad (nearly
    every substep) it is taken from the Taylor series of sin(t)/t and cos(t) in t^2, whose first left-out
    terms are under 3e-10, far below float32's 6e-8: no sine, cosine, square root or division, which
    made up most of this function's cost on the CPU.
    """
    half = w * (0.5 * h)
    t2 = wp.dot(half, half)
    if t2 < 1.0e-24:
        return q
    if t2 < 0.01:
        sinc = 1.0 - t2 * (1.0 / 6.0 - t2 * (1.0 / 120.0))
        cosine = 1.0 - t2 * (0.5 - t2 * (1.0 / 24.0 - t2 * (1.0 / 720.0)))
        dq = wp.quat(half[0] * sinc, half[1] * sinc, half[2] * sinc, cosine)
        p = dq * q
        return p * (1.0 / wp.sqrt(wp.dot(p, p)))
    dq = wp.quat_from_axis_angle(w / wp.length(w), wp.length(w) * h)
    return wp.normalize(dq * q)


@wp.func
def log_map(q: wp.quat):
    """Rotation vector [rad] of the shorter rotation q (components x, y, z, w)."""
    s = wp.sign(q[3])
    if q[3] == 0.0:
        s = 1.0
    v = wp.vec3(q[0], q[1], q[2]) * s
    c = q[3] * s
    n2 = wp.dot(v, v)
    # the rotation vector is v 2 atan(t) / (t c), t = |v| / c = tan(angle / 2). Below t = tan(pi / 8)
    # (turns under 45 degrees: every link of the paper's CJ sheet 200 steps in, where the largest turn
    # between neighbours is 44 degrees) atan(t) / t is Cephes' atanf polynomial in t^2
    # (float32 round-off), which needs no arctangent, square root or second division: the angular
    # drives' pass took half as long on the paper's CJ sheet (the whole link pass 0.43 ms against 0.55 ms)
    if n2 < 0.171572875 * c * c:
        iw = 1.0 / c
        z = n2 * iw * iw
        p = 1.0 + z * (((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z - 3.33329491539e-1)
        return v * (2.0 * iw * p)
    n = wp.sqrt(n2)
    return v * (2.0 * wp.atan2(n, c) / n)


@wp.func
def masked(A: wp.mat33, free: wp.vec3):
    """A restricted to the free axes (locked rows and columns replaced by the identity)."""
    if free[0] + free[1] + free[2] == 3.0:  # most nodes: nothing to mask
        return A
    return wp.cw_mul(A, wp.outer(free, free)) + wp.identity(n=3, dtype=float) - wp.diag(free)


@wp.kernel
def predict(x: wp.array(dtype=wp.vec3), q: wp.array(dtype=wp.quat), v: wp.array(dtype=wp.vec3),
            w: wp.array(dtype=wp.vec3), h: float,
            xp: wp.array(dtype=wp.vec3), qp: wp.array(dtype=wp.quat)):
    """Where each body would be after h at its current velocity: the point the forces are taken at."""
    i = wp.tid()
    xp[i] = x[i] + v[i] * h
    qp[i] = turn(q[i], w[i], h)


@wp.kernel
def set_poses(index: wp.array(dtype=int), x_new: wp.array(dtype=wp.vec3), q_new: wp.array(dtype=wp.quat),
              v_new: wp.array(dtype=wp.vec3), w_new: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3),
              q: wp.array(dtype=wp.quat), v: wp.array(dtype=wp.vec3), w: wp.array(dtype=wp.vec3)):
    """Kinematic bodies: their pose and velocities at the step's start, written where they are kept."""
    t = wp.tid()
    i = index[t]
    x[i] = x_new[t]
    q[i] = q_new[t]
    v[i] = v_new[t]
    w[i] = w_new[t]


@wp.func
def translation_block(u: wp.vec3, s_u: float, s_i: float):
    """A link's block on its ends' translations, s_u u u^T + s_i I (kernels.links and the split passes' scatter)."""
    S = s_i * wp.identity(n=3, dtype=float)
    if s_u != 0.0:
        S = S + s_u * wp.outer(u, u)
    return S


@wp.func
def rotation_block(u: wp.vec3, arm: wp.vec3, s_u: float, s_i: float, geo: float):
    """The same block seen through a turning arm, A^T S A with A = skew(arm): s_u (u x arm)(u x arm)^T +
    s_i (|arm|^2 I - arm arm^T), plus geo I, the bound on the arm's geometric stiffness."""
    eye = wp.identity(n=3, dtype=float)
    R = s_i * (wp.dot(arm, arm) * eye - wp.outer(arm, arm)) + geo * eye
    if s_u != 0.0:
        ua = wp.cross(u, arm)
        R = R + s_u * wp.outer(ua, ua)
    return R


@wp.kernel
def links(a: wp.array(dtype=int), b: wp.array(dtype=int), law: wp.array(dtype=int),
          k: wp.array(dtype=float), c: wp.array(dtype=float), rest_length: wp.array(dtype=float),
          rest_offset: wp.array(dtype=wp.vec3), base: wp.array(dtype=wp.vec3), lower: wp.array(dtype=float),
          upper: wp.array(dtype=float),
          limit: wp.array(dtype=float), k_lim: wp.array(dtype=float), c_lim: wp.array(dtype=float),
          k_ang: wp.array(dtype=float), c_ang: wp.array(dtype=float), spin: wp.array(dtype=int),
          tfree: wp.array(dtype=int), x: wp.array(dtype=wp.vec3), q: wp.array(dtype=wp.quat),
          v: wp.array(dtype=wp.vec3), w: wp.array(dtype=wp.vec3), h: float, moving: float, majorant: float,
          F: VS, T: VS,
          Dt: SS, Dr: SS, store: int,
          st_u: wp.array(dtype=wp.vec3), st_s: wp.array(dtype=wp.vec3), st_arm: wp.array(dtype=wp.vec3), first: int):
    """Every link law (springmesh.links), with Delta = x_a - x_b - R_b r0 (distance: x_a - x_b); x are displacements.

    moving = 0 leaves out the velocity terms: the static residual. majorant = 1 counts the blocks once per
    group (the Jacobi scheme), 0 once (the exact diagonal, for the CG scheme). store = 1 keeps each link's
    blocks (direction, (s_u, s_i, s_angular), turning arm) for the CG scheme's matrix-vector products.
    Launched over the links from `first` on, those split.py's passes leave: every link with FastOptions.split_passes off
    (solver.py), none with it on. It is the reference the split passes are tested against.
    """
    e = wp.tid() + first
    i = a[e]
    j = b[e]
    lw = law[e]
    turning = lw != DISTANCE and spin[j] != 0
    arm = wp.vec3(0.0)
    if lw != DISTANCE:
        arm = rest_offset[e]
        if turning:
            arm = wp.quat_rotate(q[j], rest_offset[e])
    # positions are displacements from the initial ones; base = X0_a - X0_b is exact per link, so
    # Delta carries the round-off of the displacements only (1e-7 m near 1 m, not of 10 m coordinates)
    delta = base[e] - arm + (x[i] - x[j])
    ddot = (v[i] - v[j] - wp.cross(w[j], arm)) * moving
    # a ConfigurableJoint inside its soft limit is isotropic (k I, c I) and needs no direction: skipping
    # the square root and the division took a seventh off the link pass on the paper's CJ sheet
    len2 = wp.dot(delta, delta)
    length = float(0.0)
    u = wp.vec3(0.0)
    if lw != CONFIGURABLE or len2 > limit[e] * limit[e]:
        length = wp.sqrt(len2)
        if length > EPS_LENGTH:
            u = delta * (1.0 / length)
    # every law's stiffness and damping are of the form a u u^T + b I: keep the four scalars
    # (H = kh_u u u^T + kh_i I, D = c_u u u^T + c_i I) rather than 3x3 matrices
    g = wp.vec3(0.0)
    kh_u = float(0.0)
    kh_i = float(0.0)
    c_u = c[e]
    c_i = float(0.0)
    ext = float(0.0)
    kr = k[e]  # the radial spring's stiffness
    if lw == DISTANCE:
        if length > EPS_LENGTH:
            ext = length - rest_length[e]
    elif lw == ANCHOR:
        if length > upper[e]:
            ext = length - upper[e]
        elif length < lower[e]:
            ext = length - lower[e]
    else:
        g = k[e] * delta
        kh_i = k[e]
        c_u = float(0.0)
        c_i = c[e]
        kr = k_lim[e]
        if length > limit[e]:
            ext = length - limit[e]
            # ramped in over 1% of the limit beyond it (springmesh.links.LIMIT_DAMPER_RAMP)
            c_u = c_lim[e] * wp.min(ext / (LIMIT_RAMP * limit[e]), 1.0)
    if ext != 0.0 and length > EPS_LENGTH:
        # the radial spring k e along u: k u u^T, plus the tension part k e / L across (dropped in compression)
        trans = wp.max(kr * ext / length, 0.0)
        g = g + kr * ext * u
        kh_u = kh_u + kr - trans
        kh_i = kh_i + trans
    elif lw == DISTANCE and length > EPS_LENGTH:
        kh_u = kr  # a rest-length spring exactly at rest keeps its stiffness
    f = g + c_u * wp.dot(u, ddot) * u + c_i * ddot
    sub_vec(F, i, f)
    add_vec(F, j, f)
    # the element's blocks count once per free group it couples (the majorant of kernels' docstring)
    groups = tfree[i] + tfree[j]
    if turning:
        groups = groups + 1
    gm = 1.0 + majorant * (float(wp.max(groups, 1)) - 1.0)
    s_u = gm * (h * c_u + h * h * kh_u)
    s_i = gm * (h * c_i + h * h * kh_i)
    S = translation_block(u, s_u, s_i)
    add_sym(Dt, i, S)
    add_sym(Dt, j, S)
    if turning:
        add_vec(T, j, wp.cross(arm, f))
        # the arm turning under the spring force adds (g.arm) I - arm g^T to the rotational stiffness
        # (the native solver's geometric term); it is not definite, so its bound |g| |arm| I goes in
        geo = majorant * gm * h * h * wp.sqrt(wp.dot(g, g) * wp.dot(arm, arm))
        add_sym(Dr, j, rotation_block(u, arm, s_u, s_i, geo))
    s_ang = float(0.0)
    if lw == CONFIGURABLE and (spin[i] != 0 or spin[j] != 0) and (k_ang[e] > 0.0 or c_ang[e] > 0.0):
        phi = log_map(q[i] * wp.quat_inverse(q[j]))
        tau = k_ang[e] * phi + c_ang[e] * (w[i] - w[j]) * moving
        sub_vec(T, i, tau)
        add_vec(T, j, tau)
        s_ang = h * c_ang[e] + h * h * k_ang[e]
        ga = 1.0 + majorant * (float(wp.max(spin[i] + spin[j], 1)) - 1.0)
        S2 = ga * s_ang * wp.identity(n=3, dtype=float)
        add_sym(Dr, i, S2)
        add_sym(Dr, j, S2)
    if store != 0:
        st_u[e] = u
        st_s[e] = wp.vec3(s_u, s_i, s_ang)
        if turning:
            st_arm[e] = arm
        else:
            st_arm[e] = wp.vec3(0.0)


@wp.func
def closest(shape: int, c: wp.vec3, qb: wp.quat, half: wp.vec3, normal: wp.vec3, p: wp.vec3, r: float):
    """Sphere (p, r) against a body -> (depth, normal from body to node, contact point on the body)."""
    depth = float(-1.0)
    n = wp.vec3(0.0, 1.0, 0.0)
    point = p
    if shape == PLANE:
        dist = wp.dot(p - c, normal)
        depth = r - dist
        n = normal
        point = p - dist * normal
    elif shape == SPHERE:
        d = p - c
        dist = wp.length(d)
        depth = r + half[0] - dist
        if dist > 1.0e-12:
            n = d / dist
        point = c + half[0] * n
    elif wp.dot(p - c, p - c) <= 2.0 * (wp.dot(half, half) + r * r):
        # a box, and the node inside its bounding sphere ((|half| + r)^2 <= 2 (|half|^2 + r^2) needs no
        # square root): the nodes far from it are spared the rotation into the box frame
        loc = wp.quat_rotate_inv(qb, p - c)
        if wp.abs(loc[0]) < half[0] + r and wp.abs(loc[1]) < half[1] + r and wp.abs(loc[2]) < half[2] + r:
            cl = wp.vec3(wp.clamp(loc[0], -half[0], half[0]), wp.clamp(loc[1], -half[1], half[1]),
                         wp.clamp(loc[2], -half[2], half[2]))
            d = loc - cl
            dist = wp.length(d)
            nl = wp.vec3(0.0)
            pl = cl
            if dist > 1.0e-12:
                nl = d / dist
                depth = r - dist
            else:
                # inside: out through the nearest face
                gx = half[0] - wp.abs(loc[0])
                gy = half[1] - wp.abs(loc[1])
                gz = half[2] - wp.abs(loc[2])
                if gx <= gy and gx <= gz:
                    s = wp.sign(loc[0])
                    nl = wp.vec3(s, 0.0, 0.0)
                    pl = wp.vec3(s * half[0], loc[1], loc[2])
                    depth = r + gx
                elif gy <= gz:
                    s = wp.sign(loc[1])
                    nl = wp.vec3(0.0, s, 0.0)
                    pl = wp.vec3(loc[0], s * half[1], loc[2])
                    depth = r + gy
                else:
                    s = wp.sign(loc[2])
                    nl = wp.vec3(0.0, 0.0, s)
                    pl = wp.vec3(loc[0], loc[1], s * half[2])
                    depth = r + gz
            n = wp.quat_rotate(qb, nl)
            point = c + wp.quat_rotate(qb, pl)
    return depth, n, point


@wp.func
def pair_index(t: int, bodies_per: int):
    """Launch index t over (node, body of its scene) pairs -> (node, the body's number in its scene). A
    one-dimensional launch: with one body per scene (most scenes) no integer division at all, where
    Warp's two-dimensional index costs a 64-bit division per pair (a tenth of the contact pass)."""
    if bodies_per == 1:
        return t, 0
    i = t // bodies_per
    return i, t - i * bodies_per


@wp.func
def penalty(depth: float, s: float, k: float):
    """The C1 contact law (springmesh.solvers.native._normal) -> (normal force [N], its stiffness [N/m],
    the fade-in over the skin s of dampers and friction springs [-]): k d^2 / (2 s) below s, k (d - s/2) beyond."""
    if depth < s:
        return 0.5 * k * depth * depth / s, k * depth / s, depth / s
    return k * (depth - 0.5 * s), k, 1.0


@wp.kernel
def contacts(nodes: int, bodies_per: int, scene: wp.array(dtype=int), radius: wp.array(dtype=float),
             node_mass: wp.array(dtype=float), spin: wp.array(dtype=int),
             shape: wp.array(dtype=int), half: wp.array(dtype=wp.vec3),
             plane_normal: wp.array(dtype=wp.vec3), mu_hold: wp.array2d(dtype=float),
             mu_slide: wp.array2d(dtype=float), k_scene: wp.array(dtype=float), damping_ratio: float,
             skin: float, slip_speed: float, x0: wp.array(dtype=wp.vec3), xn: wp.array(dtype=wp.vec3),
             xb: wp.array(dtype=wp.vec3), qb: wp.array(dtype=wp.quat), v: wp.array(dtype=wp.vec3),
             w: wp.array(dtype=wp.vec3), h: float, moving: float, side: int, majorant: float, store: int,
             pair_S: wp.array2d(dtype=wp.mat33), spring: wp.array2d(dtype=wp.vec3),
             pair_normal: wp.array2d(dtype=wp.vec3), pair_force: wp.array2d(dtype=float),
             pair_point: wp.array2d(dtype=wp.vec3), pair_depth: wp.array2d(dtype=float),
             F: VS, T: VS,
             Dt: SS, Dr: SS,
             contact: wp.array(dtype=wp.vec3), friction: wp.array(dtype=wp.vec3), report: float,
             near: wp.array2d(dtype=float), use_near: int):
    """Node sphere i against body j of its own scene: the native solver's C1 penalty and a friction spring.

    Normal: fn = k d^2 / (2 s) over the first skin s of depth, k (d - s/2) beyond; damping
    2 zeta sqrt(k m) along the normal, faded in over the skin. Friction: a tangential spring
    (Cundall & Strack 1979) of the contact stiffness, faded in the same way, holding up to
    mu_hold fn and sliding at mu_slide fn beyond, with the sliding drag in the diagonal block.

    use_near = 1: pairs near[jl, i] = 0 are out of reach (flat.near_body, with a margin) and skipped.
    `contact` and `friction` are the step's reported forces: each substep adds `report` (1 / substeps) of its own;
    the static residual's pass adds nothing (report 0).

    side 0: the force on the node, with the contact's stiffness in the node's diagonal block
    (the body counts as moving at its current velocity); side 1: the force on the body, taken
    after the nodes have moved (a Gauss-Seidel sweep, nodes first: a light node pressed by a
    heavy body follows it, and the body feels what the material transmits); side 2: both, for
    the static residual.
    """
    i, jl = pair_index(wp.tid(), bodies_per)
    r = radius[i]
    if side != 1:
        pair_force[i, jl] = 0.0
    if r <= 0.0:
        return
    if use_near != 0:  # flat.near_body's mark: out of reach, closest() would find no contact
        if near[jl, i] == 0.0:
            return
    # the scene's number from an array: i // nodes_per was an integer division a node, a tenth of this pass
    j = nodes + scene[i] * bodies_per + jl
    k_contact = k_scene[scene[i]]
    # the node's centre relative to the body's: initial offset plus the displacements (see links)
    d = (x0[i] - x0[j]) + (xn[i] - xb[j])
    depth, n, arm_j = closest(shape[j], wp.vec3(0.0), qb[j], half[j], plane_normal[j], d, r)
    if depth <= 0.0:
        return
    fn, kn, fade = penalty(depth, skin * r, k_contact)
    cn = 2.0 * damping_ratio * wp.sqrt(k_contact * node_mass[i]) * fade
    # both bodies act at one point, the body's surface point: with a deep squeeze (a gripper's jaws)
    # the node's own surface point lies deeper, and comparing velocities at two different points
    # would make the node roll at (r - depth) / r of the jaws' turn rate and load the friction springs
    arm_i = -(r - depth) * n
    rel = (v[i] + wp.cross(w[i], arm_i) - v[j] - wp.cross(w[j], arm_j)) * moving
    vn = wp.dot(rel, n)
    vt = rel - vn * n
    eye = wp.identity(n=3, dtype=float)
    nn = wp.outer(n, n)
    tang = eye - nn
    # the friction spring, carried from the last substep onto the current tangent plane
    st = tang * spring[i, jl] + vt * h
    kt = k_contact * fade
    ft = -kt * st
    held = wp.length(ft)
    limit = mu_hold[i, jl] * fn
    S = (h * cn + h * h * kn) * nn
    if held > limit:
        if held > 0.0:
            ft = ft * (mu_slide[i, jl] * fn / held)
        # sliding friction is implicit too: its drag mu fn / |v_t| can stop the slip within the
        # substep but never reverse it (explicit, it would flip a gram-scale node back and forth)
        S = S + h * (mu_slide[i, jl] * fn / wp.max(wp.length(vt), slip_speed)) * tang
    else:
        S = S + h * h * kt * tang
    f_node = (fn - cn * vn) * n + ft
    if side != 1:
        add_vec(F, i, f_node)
        add_vec(T, i, wp.cross(arm_i, f_node))
        groups = 1.0 + majorant * float(spin[i])
        add_sym(Dt, i, groups * S)
        Ai = wp.skew(arm_i)
        add_sym(Dr, i, groups * wp.transpose(Ai) * S * Ai)
        wp.atomic_add(contact, i, report * f_node)
        pair_normal[i, jl] = n
        pair_force[i, jl] = fn
        pair_point[i, jl] = arm_j
        pair_depth[i, jl] = depth
    if side != 0:
        sub_vec(F, j, f_node)
        sub_vec(T, j, wp.cross(arm_j, f_node))
        wp.atomic_sub(contact, j, report * f_node)
        wp.atomic_sub(friction, j, report * ft)
    if store != 0:  # the CG scheme: the body's diagonal blocks too, and the pair's block for A p
        Aj = wp.skew(arm_j)
        add_sym(Dt, j, S)
        add_sym(Dr, j, wp.transpose(Aj) * S * Aj)
        pair_S[i, jl] = S


@wp.kernel
def friction_update(nodes: int, bodies_per: int, scene: wp.array(dtype=int), radius: wp.array(dtype=float),
                    mu_hold: wp.array2d(dtype=float), mu_slide: wp.array2d(dtype=float), k_scene: wp.array(dtype=float),
                    skin: float, v: wp.array(dtype=wp.vec3), w: wp.array(dtype=wp.vec3), h: float,
                    pair_normal: wp.array2d(dtype=wp.vec3), pair_force: wp.array2d(dtype=float),
                    pair_point: wp.array2d(dtype=wp.vec3), pair_depth: wp.array2d(dtype=float),
                    spring: wp.array2d(dtype=wp.vec3)):
    """After the velocity update: stretch each friction spring by the substep's slip, capped at the cone."""
    i, jl = pair_index(wp.tid(), bodies_per)
    fn = pair_force[i, jl]
    if fn <= 0.0:
        spring[i, jl] = wp.vec3(0.0)
        return
    j = nodes + scene[i] * bodies_per + jl
    k_contact = k_scene[scene[i]]
    n = pair_normal[i, jl]
    r = radius[i]
    depth = pair_depth[i, jl]
    rel = v[i] + wp.cross(w[i], -(r - depth) * n) - v[j] - wp.cross(w[j], pair_point[i, jl])
    tang = wp.identity(n=3, dtype=float) - wp.outer(n, n)
    st = tang * spring[i, jl] + tang * rel * h
    kt = k_contact * wp.min(depth / (skin * r), 1.0)
    held = kt * wp.length(st)
    if held > mu_hold[i, jl] * fn and held > 0.0:
        st = st * (mu_slide[i, jl] * fn / held)
    spring[i, jl] = st


AVERAGE = wp.constant(0)
MINIMUM = wp.constant(1)
MULTIPLY = wp.constant(2)
MAXIMUM = wp.constant(3)
COMBINE_RULES = ("average", "minimum", "multiply", "maximum")
"""Unity's friction combine rules in the order of the constants above (springmesh.model.combine)."""


@wp.func
def combine(a: float, b: float, rule: int):
    if rule == AVERAGE:
        return 0.5 * (a + b)
    if rule == MINIMUM:
        return wp.min(a, b)
    if rule == MULTIPLY:
        return a * b
    return wp.max(a, b)


@wp.kernel
def absolute(x0: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    """Positions from displacements, for the self-collision grid (float32 coordinates are exact enough to bucket)."""
    i = wp.tid()
    out[i] = x0[i] + x[i]


@wp.kernel
def self_contacts(grid: wp.uint64, points: wp.array(dtype=wp.vec3), groups: wp.array(dtype=int), reach: float,
                  nodes_per: int, radius: wp.array(dtype=float), node_mass: wp.array(dtype=float),
                  spin: wp.array(dtype=int), tfree: wp.array(dtype=int), mu_static: wp.array(dtype=float),
                  mu_dynamic: wp.array(dtype=float), rule: int, k_scene: wp.array(dtype=float),
                  damping_ratio: float, skin: float, slip_speed: float,
                  x0: wp.array(dtype=wp.vec3), xn: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                  w: wp.array(dtype=wp.vec3), h: float, moving: float, majorant: float, store: int,
                  pair_j: wp.array2d(dtype=int), pair_S: wp.array2d(dtype=wp.mat33),
                  pair_arm_i: wp.array2d(dtype=wp.vec3), pair_arm_j: wp.array2d(dtype=wp.vec3),
                  pair_count: wp.array(dtype=int), overflow: wp.array(dtype=int),
                  F: VS, T: VS,
                  Dt: SS, Dr: SS, contact: wp.array(dtype=wp.vec3), report: float):
    """Node sphere i against every overlapping node sphere j of its scene (the native solver's node-node law).

    The same C1 penalty normal force and depth-faded normal damper as against bodies, with the skin and
    the damper's mass of the pair's lower-numbered node, as the native solver takes them; friction is the
    native solver's smooth viscous-Coulomb law without anchors: a drag mu fn / sqrt(|v_t|^2 + v_s^2)
    on the tangential slip, mu sliding from mu_static to mu_dynamic as the slip grows past v_s.
    Both spheres act at their own surface points (-r_i n on i, r_j n on j, n from j to i).

    Each thread writes node i's side only; j's thread computes the same pair with n reversed, so the
    forces balance and the CG scheme's matrix stays symmetric without atomics between the two. The
    candidates come from a hash grid of cell `reach` (twice the largest radius) built from xn.
    store = 1 keeps each pair's block and arms for the CG scheme's A p (at most pair_j.shape[1] per
    node; more are counted in overflow[0] and left out of A p, though not out of the forces).
    """
    i = wp.tid()
    ri = radius[i]
    count = int(0)
    slots = pair_j.shape[1]
    if ri > 0.0:
        k_contact = k_scene[i // nodes_per]
        eye = wp.identity(n=3, dtype=float)
        query = wp.hash_grid_query(grid, points[i], reach, groups[i])
        j = int(0)
        while wp.hash_grid_query_next(query, j):
            rj = radius[j]
            if j != i and rj > 0.0:
                d = (x0[i] - x0[j]) + (xn[i] - xn[j])
                dist = wp.length(d)
                depth = ri + rj - dist
                if depth > 0.0 and dist > 1.0e-12:
                    n = d / dist
                    lo = wp.min(i, j)
                    fn, kn, fade = penalty(depth, skin * radius[lo], k_contact)
                    cn = 2.0 * damping_ratio * wp.sqrt(k_contact * node_mass[lo]) * fade
                    arm_i = -ri * n
                    arm_j = rj * n
                    rel = (v[i] + wp.cross(w[i], arm_i) - v[j] - wp.cross(w[j], arm_j)) * moving
                    vn = wp.dot(rel, n)
                    vt = rel - vn * n
                    slip = wp.length(vt)
                    mu_s = combine(mu_static[i], mu_static[j], rule)
                    mu_d = combine(mu_dynamic[i], mu_dynamic[j], rule)
                    mu = mu_d + (mu_s - mu_d) * wp.exp(-slip / slip_speed)
                    ct = mu * fn / wp.sqrt(slip * slip + slip_speed * slip_speed)
                    f = (fn - cn * vn) * n - ct * vt
                    add_vec(F, i, f)
                    add_vec(T, i, wp.cross(arm_i, f))
                    wp.atomic_add(contact, i, report * f)
                    nn = wp.outer(n, n)
                    S = (h * cn + h * h * kn) * nn + (h * ct) * (eye - nn)
                    # counted once per free group the pair couples (the Jacobi majorant, as for links)
                    groups_ = tfree[i] + tfree[j] + spin[i] + spin[j]
                    gm = 1.0 + majorant * (float(wp.max(groups_, 1)) - 1.0)
                    add_sym(Dt, i, gm * S)
                    Ai = wp.skew(arm_i)
                    add_sym(Dr, i, gm * (wp.transpose(Ai) * S * Ai))
                    if store != 0:
                        if count < slots:
                            pair_j[i, count] = j
                            pair_S[i, count] = S
                            pair_arm_i[i, count] = arm_i
                            pair_arm_j[i, count] = arm_j
                            count = count + 1
                        else:
                            wp.atomic_add(overflow, 0, 1)
    if store != 0:
        pair_count[i] = count


@wp.kernel
def update(mass: wp.array(dtype=float), inertia: wp.array(dtype=wp.vec3), free_t: wp.array(dtype=wp.vec3),
           free_r: wp.array(dtype=wp.vec3), weight: wp.array(dtype=wp.vec3), drag: wp.array(dtype=float),
           angular_drag: wp.array(dtype=float), motion: wp.array(dtype=int), spin: wp.array(dtype=int),
           F: VS, T: VS,
           Dt: SS, Dr: SS, h: float, offset: int,
           x: wp.array(dtype=wp.vec3), q: wp.array(dtype=wp.quat), v: wp.array(dtype=wp.vec3),
           w: wp.array(dtype=wp.vec3)):
    """The block-Jacobi velocity update and the position update of the nodes (offset 0) or the bodies."""
    i = wp.tid() + offset
    if motion[i] == KINEMATIC:
        x[i] = x[i] + v[i] * h
        q[i] = turn(q[i], w[i], h)
        return
    if motion[i] != DYNAMIC:
        return
    eye = wp.identity(n=3, dtype=float)
    ft = free_t[i]
    if ft[0] + ft[1] + ft[2] > 0.0:
        m = mass[i]
        force = get_vec(F, i) + weight[i] - m * drag[i] * v[i]
        A = masked(m * (1.0 + h * drag[i]) * eye + get_sym(Dt, i), ft)
        dv = wp.inverse(A) * wp.cw_mul(force * h, ft)
        v[i] = v[i] + dv
        x[i] = x[i] + v[i] * h
    if spin[i] != 0:
        fr = free_r[i]
        J = inertia[i]
        Iw = J[0] * eye
        wi = w[i]
        torque = get_vec(T, i) - angular_drag[i] * (Iw * wi)
        if J[0] != J[1] or J[1] != J[2]:  # a box: world-frame inertia and the gyroscopic torque
            R = wp.quat_to_matrix(q[i])
            Iw = R * wp.diag(J) * wp.transpose(R)
            torque = get_vec(T, i) - angular_drag[i] * (Iw * wi) - wp.cross(wi, Iw * wi)
        B = masked(Iw * (1.0 + h * angular_drag[i]) + get_sym(Dr, i), fr)
        dw = wp.inverse(B) * wp.cw_mul(torque * h, fr)
        w[i] = wi + dw
        q[i] = turn(q[i], w[i], h)


@wp.kernel
def static_norms(free_t: wp.array(dtype=wp.vec3), free_r: wp.array(dtype=wp.vec3), weight: wp.array(dtype=wp.vec3),
                 motion: wp.array(dtype=int), lever: wp.array(dtype=float), F: VS,
                 T: VS, scene: wp.array(dtype=int), out: wp.array2d(dtype=float)):
    """Per scene of a batch: largest unbalanced force on a free translation [N] and torque / lever [N]."""
    i = wp.tid()
    if motion[i] != DYNAMIC:
        return
    f = wp.cw_mul(get_vec(F, i) + weight[i], free_t[i])
    t = wp.cw_mul(get_vec(T, i), free_r[i])
    wp.atomic_max(out, scene[i], 0, wp.length(f))
    wp.atomic_max(out, scene[i], 1, wp.length(t) / lever[i])


@wp.kernel
def node_metrics(x: wp.array(dtype=wp.vec3), measured: wp.array(dtype=int),
                 nodes_per: int, threshold: float, out: wp.array2d(dtype=float)):
    """Per scene of a batch: sum and count of vertical displacements (D_mean) and the largest |dy| (D_max)."""
    i = wp.tid()
    if measured[i] == 0:
        return
    dy = x[i][1]  # displacements
    s = i // nodes_per
    if wp.abs(dy) >= threshold:
        wp.atomic_add(out, s, 0, dy)
        wp.atomic_add(out, s, 1, 1.0)
    wp.atomic_max(out, s, 2, wp.abs(dy))


@wp.kernel
def speeds(v: wp.array(dtype=wp.vec3), moves: wp.array(dtype=int), out: wp.array(dtype=float)):
    i = wp.tid()
    if moves[i] != 0:
        wp.atomic_max(out, 0, wp.length(v[i]))


@wp.func
def hinge_measure(r1: wp.vec3, r2: wp.vec3, r3: wp.vec3):
    """Dihedral angle of the triangles (0, r1, r2) and (r1, 0, r3) sharing the edge 0-r1, and its gradient
    (springmesh.elements.dihedral with x0 at the origin)."""
    e = r1
    le = wp.length(e)
    ue = e / wp.max(le, 1.0e-30)
    nA = wp.cross(e, r2)
    nB = wp.cross(r3, e)
    aa = wp.dot(nA, nA)
    bb = wp.dot(nB, nB)
    theta = wp.atan2(wp.dot(wp.cross(nA, nB), ue), wp.dot(nA, nB))
    gA = -(le / wp.max(aa, 1.0e-30)) * nA
    gB = -(le / wp.max(bb, 1.0e-30)) * nB
    inv = 1.0 / wp.max(le, 1.0e-30)
    sA0 = wp.dot(r2 - r1, ue) * inv
    sB0 = wp.dot(r3 - r1, ue) * inv
    sA1 = wp.dot(r2, ue) * inv
    sB1 = wp.dot(r3, ue) * inv
    g0 = sA0 * gA + sB0 * gB
    g1 = -sA1 * gA - sB1 * gB
    return theta, g0, g1, gA, gB


@wp.kernel
def elements(kind: int, nodes: wp.array2d(dtype=int), stiffness: wp.array(dtype=float),
             damping: wp.array(dtype=float), rest: wp.array(dtype=float), tfree: wp.array(dtype=int),
             x0: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
             h: float, moving: float, majorant: float, F: VS, Dt: SS,
             store: int, st_g: wp.array2d(dtype=wp.vec3), st_c: wp.array(dtype=float)):
    """Hinge (kind 0), area (1) or volume (2) elements U = c/2 (M - M0)^2 with damping d on dM/dt
    (springmesh.elements); positions relative to the element's first node, from exact initial offsets."""
    el = wp.tid()
    n0 = nodes[el, 0]
    n1 = nodes[el, 1]
    n2 = nodes[el, 2]
    r1 = (x0[n1] - x0[n0]) + (x[n1] - x[n0])
    r2 = (x0[n2] - x0[n0]) + (x[n2] - x[n0])
    n3 = n0
    r3 = wp.vec3(0.0)
    if kind != 1:
        n3 = nodes[el, 3]
        r3 = (x0[n3] - x0[n0]) + (x[n3] - x[n0])
    M = float(0.0)
    g0 = wp.vec3(0.0)
    g1 = wp.vec3(0.0)
    g2 = wp.vec3(0.0)
    g3 = wp.vec3(0.0)
    if kind == 0:
        M, g0, g1, g2, g3 = hinge_measure(r1, r2, r3)
    elif kind == 1:
        nrm = wp.cross(r1, r2)
        ln = wp.length(nrm)
        un = nrm / wp.max(ln, 1.0e-30)
        M = 0.5 * ln
        g0 = 0.5 * wp.cross(r1 - r2, un)
        g1 = 0.5 * wp.cross(r2, un)
        g2 = 0.5 * wp.cross(-r1, un)
    else:
        g1 = wp.cross(r2, r3) / 6.0
        g2 = wp.cross(r3, r1) / 6.0
        g3 = wp.cross(r1, r2) / 6.0
        M = wp.dot(r1, g1)
        g0 = -(g1 + g2 + g3)
    e = M - rest[el]
    if kind == 0:  # the shorter way round
        e = e - 6.283185307179586 * wp.floor((e + 3.141592653589793) / 6.283185307179586)
    mdot = (wp.dot(g0, v[n0]) + wp.dot(g1, v[n1]) + wp.dot(g2, v[n2])) * moving
    groups = tfree[n0] + tfree[n1] + tfree[n2]
    if kind != 1:
        mdot = mdot + wp.dot(g3, v[n3]) * moving
        groups = groups + tfree[n3]
    s = stiffness[el] * e + damping[el] * mdot
    exact = h * damping[el] + h * h * stiffness[el]
    coef = (1.0 + majorant * (float(wp.max(groups, 1)) - 1.0)) * exact
    if store != 0:
        st_g[el, 0] = g0
        st_g[el, 1] = g1
        st_g[el, 2] = g2
        st_g[el, 3] = g3
        st_c[el] = exact
    sub_vec(F, n0, s * g0)
    sub_vec(F, n1, s * g1)
    sub_vec(F, n2, s * g2)
    add_sym(Dt, n0, coef * wp.outer(g0, g0))
    add_sym(Dt, n1, coef * wp.outer(g1, g1))
    add_sym(Dt, n2, coef * wp.outer(g2, g2))
    if kind != 1:
        sub_vec(F, n3, s * g3)
        add_sym(Dt, n3, coef * wp.outer(g3, g3))


# ---------------------------------------------------------------------------------------------------
# The CG scheme: one backward Euler step solved by preconditioned conjugate gradients, matrix-free.
# A = M (1 + h drag) + sum_e J_e^T S_e J_e over the blocks the force pass stored (store = 1), with the
# exact block diagonal as preconditioner. Scalars live in `cg` on the device, one row per scene of a
# batch (each scene's CG runs as if alone), so a step is capturable. cg[scene]: 0 r.z, 1 p.A p, 2 new r.z


@wp.func
def inertia_world(q: wp.quat, J: wp.vec3):
    if J[0] == J[1] and J[1] == J[2]:
        return J[0] * wp.identity(n=3, dtype=float)
    R = wp.quat_to_matrix(q)
    return R * wp.diag(J) * wp.transpose(R)


@wp.func
def free_masks(free_t: wp.array(dtype=wp.vec3), free_r: wp.array(dtype=wp.vec3), motion: wp.array(dtype=int),
               spin: wp.array(dtype=int), i: int):
    """The translation and rotation axes body i can move along in the CG solve (zeros when it cannot)."""
    ft = free_t[i]
    fr = free_r[i]
    if motion[i] != DYNAMIC:
        ft = wp.vec3(0.0)
        fr = wp.vec3(0.0)
    if spin[i] == 0:
        fr = wp.vec3(0.0)
    return ft, fr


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
def cg_matvec_links(a: wp.array(dtype=int), b: wp.array(dtype=int), st_u: wp.array(dtype=wp.vec3),
                    st_s: wp.array(dtype=wp.vec3), st_arm: wp.array(dtype=wp.vec3), pt: wp.array(dtype=wp.vec3),
                    pr: wp.array(dtype=wp.vec3), yt: wp.array(dtype=wp.vec3), yr: wp.array(dtype=wp.vec3)):
    """y += J^T S J p per link, J = [I, -I, skew(arm)] on (a translation, b translation, b rotation)."""
    e = wp.tid()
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
           yt: wp.array(dtype=wp.vec3), yr: wp.array(dtype=wp.vec3), scene: wp.array(dtype=int),
           cg: wp.array2d(dtype=float), slot: int):
    """p.A p on the free DOFs into cg[slot] (locked rows of y are left out)."""
    i = wp.tid()
    ft, fr = free_masks(free_t, free_r, motion, spin, i)
    wp.atomic_add(cg, scene[i], slot, wp.dot(pt[i], wp.cw_mul(yt[i], ft)) + wp.dot(pr[i], wp.cw_mul(yr[i], fr)))


@wp.kernel
def cg_advance(scene: wp.array(dtype=int), cg: wp.array2d(dtype=float), pt: wp.array(dtype=wp.vec3),
               pr: wp.array(dtype=wp.vec3),
               yt: wp.array(dtype=wp.vec3), yr: wp.array(dtype=wp.vec3), xt: wp.array(dtype=wp.vec3),
               xr: wp.array(dtype=wp.vec3), rt: wp.array(dtype=wp.vec3), rr: wp.array(dtype=wp.vec3)):
    """alpha = r.z / p.A p; x += alpha p; r -= alpha A p."""
    i = wp.tid()
    c = scene[i]
    alpha = float(0.0)
    if cg[c, 1] > 0.0:
        alpha = cg[c, 0] / cg[c, 1]
    xt[i] = xt[i] + alpha * pt[i]
    xr[i] = xr[i] + alpha * pr[i]
    rt[i] = rt[i] - alpha * yt[i]
    rr[i] = rr[i] - alpha * yr[i]


@wp.kernel
def cg_direction(scene: wp.array(dtype=int), cg: wp.array2d(dtype=float), zt: wp.array(dtype=wp.vec3),
                 zr: wp.array(dtype=wp.vec3),
                 pt: wp.array(dtype=wp.vec3), pr: wp.array(dtype=wp.vec3)):
    """beta = new r.z / r.z; p = z + beta p."""
    i = wp.tid()
    c = scene[i]
    beta = float(0.0)
    if cg[c, 0] > 0.0:
        beta = cg[c, 2] / cg[c, 0]
    pt[i] = zt[i] + beta * pt[i]
    pr[i] = zr[i] + beta * pr[i]


@wp.kernel
def cg_roll(cg: wp.array2d(dtype=float)):
    """Next iteration, per scene: r.z <- new r.z, the sums zeroed."""
    c = wp.tid()
    cg[c, 0] = cg[c, 2]
    cg[c, 1] = 0.0
    cg[c, 2] = 0.0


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
