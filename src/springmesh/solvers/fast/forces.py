"""Forces: the link laws of every link (forces.links, the general pass), their diagonal blocks, and the
material elements (hinges, areas, volumes)."""

from __future__ import annotations

from .common import ANCHOR, CONFIGURABLE, DISTANCE, EPS_LENGTH, LIMIT_RAMP, SS, VS, add_sym, add_vec, log_map, sub_vec
from .runtime import wp

wp.set_module_options({"enable_backward": False})  # no gradients: halves the compile time


# The built-in laws' arithmetic, each the Warp side of one function in springmesh.links, called by every launch
# shape of the link pass (links below, and vectorized/radial.py and vectorized/configurable.py): changing a law
# means changing its NumPy function there and its function here.


@wp.func
def distance_stretch(length: float, rest: float):
    """links.distance_law: the stretch L - L0 of a rest-length spring."""
    return length - rest


@wp.func
def anchor_stretch(length: float, lower: float, upper: float):
    """links.anchor_law: the stretch beyond the SpringJoint's dead zone [lower, upper], 0 inside it."""
    return wp.max(length - upper, 0.0) + wp.min(length - lower, 0.0)


@wp.func
def limit_damper(c_lim: float, ext: float, limit: float):
    """links.configurable_law: the soft limit's damper at `ext` beyond it, ramped in over LIMIT_RAMP of the limit."""
    return c_lim * wp.min(ext / (LIMIT_RAMP * limit), 1.0)


@wp.func
def tension_across(k: float, ext: float, length: float):
    """links._radial_spring: the radial spring's stiffness across its direction, k e / L, dropped in compression."""
    return wp.max(k * ext / wp.max(length, EPS_LENGTH), 0.0)


@wp.func
def translation_block(u: wp.vec3, s_u: float, s_i: float):
    """A link's block on its ends' translations, s_u u u^T + s_i I (forces.links and the split passes' scatter)."""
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


@wp.func
def add_link(i: int, j: int, turning: bool, arm: wp.vec3, u: wp.vec3, g: wp.vec3, f: wp.vec3, c_u: float,
             c_i: float, kh_u: float, kh_i: float, h: float, majorant: float, tfree: wp.array(dtype=int), F: VS,
             T: VS, Dt: SS, Dr: SS):
    """A link's force f (spring part g) and blocks (H = kh_u u u^T + kh_i I, D = c_u u u^T + c_i I) into the
    accumulators of its ends, a and the arm on b -> the block's scales (s_u, s_i), which the CG scheme stores."""
    sub_vec(F, i, f)
    add_vec(F, j, f)
    # the element's blocks count once per free group it couples (the majorant of the jacobi scheme)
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
    return s_u, s_i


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
            ext = distance_stretch(length, rest_length[e])
    elif lw == ANCHOR:
        ext = anchor_stretch(length, lower[e], upper[e])
    else:
        g = k[e] * delta
        kh_i = k[e]
        c_u = float(0.0)
        c_i = c[e]
        kr = k_lim[e]
        if length > limit[e]:
            ext = length - limit[e]
            c_u = limit_damper(c_lim[e], ext, limit[e])
    if ext != 0.0 and length > EPS_LENGTH:
        # the radial spring k e along u: k u u^T, plus the tension part k e / L across (dropped in compression)
        trans = tension_across(kr, ext, length)
        g = g + kr * ext * u
        kh_u = kh_u + kr - trans
        kh_i = kh_i + trans
    elif lw == DISTANCE and length > EPS_LENGTH:
        kh_u = kr  # a rest-length spring exactly at rest keeps its stiffness
    f = g + c_u * wp.dot(u, ddot) * u + c_i * ddot
    s_u, s_i = add_link(i, j, turning, arm, u, g, f, c_u, c_i, kh_u, kh_i, h, majorant, tfree, F, T, Dt, Dr)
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
