"""Contacts: node spheres against bodies (penalty normal law, friction springs capped at the Coulomb cone) and
node-node self-contact, with Unity's combine rules."""

from __future__ import annotations

from .common import PLANE, SPHERE, SS, VS, add_sym, add_vec, sub_vec
from .runtime import wp

wp.set_module_options({"enable_backward": False})  # no gradients: halves the compile time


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


SETTLES_IN_A_SUBSTEP = wp.constant(4.0)
"""h^2 k / m beyond which a contact settles within a substep (the explicit bound): there a pair touching now but
not at the prediction enters the step by its linear extension (contacts.contacts). Below it the contact acts over
several substeps, the prediction is the better point, and the extension's pull would hold a leaving body back."""


@wp.func
def pair_mass(mass: wp.array(dtype=float), moves: wp.array(dtype=int), i: int, j: int):
    """The reduced mass of a node-body pair, counting only the sides that move (0 where neither does)."""
    inv = float(0.0)
    if moves[i] != 0:
        inv = inv + 1.0 / mass[i]
    if moves[j] != 0:
        inv = inv + 1.0 / mass[j]
    if inv > 0.0:
        return 1.0 / inv
    return 0.0


@wp.func
def sliding_drag(force: float, vt: wp.vec3, slip_speed: float, m: float, h: float, tang: wp.mat33):
    """The implicit part of sliding friction of size `force` at slip vt: across the slip, force / |v_t| (the
    force's own derivative, which turns it with the slip); along it, only what exceeds m / h, the drag that
    would stop the pair's slip within the substep, so that the slip never reverses (explicit, it flipped a
    gram-scale node back and forth) while a slide that friction cannot stop in one substep decelerates at
    Coulomb's mu g (with the whole drag along the slip too, a sliding box slowed 4% less)."""
    speed = wp.length(vt)
    drag = force / wp.max(speed, slip_speed)
    if speed <= 0.0:
        return drag * tang
    u = vt / speed
    uu = wp.outer(u, u)
    return drag * (tang - uu) + wp.max(drag - m / h, 0.0) * uu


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
             near: wp.array2d(dtype=float), use_near: int, mass: wp.array(dtype=float),
             moves: wp.array(dtype=int), xc: wp.array(dtype=wp.vec3),
             qc: wp.array(dtype=wp.quat), fallback: int, restitution: wp.array2d(dtype=float),
             bounce_speed: float, bounces: wp.array(dtype=int)):
    """Node sphere i against body j of its own scene: the native solver's C1 penalty and a friction spring.

    Normal: fn = k d^2 / (2 s) over the first skin s of depth, k (d - s/2) beyond; damping
    2 zeta sqrt(k m) along the normal, faded in over the skin. Friction: a tangential spring
    (Cundall & Strack 1979) of the contact stiffness, faded in the same way, holding up to
    mu_hold fn and sliding at mu_slide fn beyond, with the sliding drag in the diagonal block.

    use_near = 1: pairs near[jl, i] = 0 are out of reach (flat.near_body, with a margin) and skipped.
    `bounces` counts the pairs that begin touching faster than bounce_speed with a restitution above 0: the native
    solver's restitution impulse would bounce them; these penalties do not.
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
    was = pair_force[i, jl]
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
    shift = float(0.0)
    if depth <= 0.0 and fallback != 0 and h * h * k_contact > SETTLES_IN_A_SUBSTEP * pair_mass(mass, moves, i, j):
        # in contact now but not at the prediction: linearized at the prediction, the pair would be left out of
        # the step, and a light node pressed into a face by its links flips in and out of it every substep
        # (the solve moves it past the force's zero, the next prediction leaves the contact); the contact's
        # linear extension from the current position, f(x) + k n.(x - x_p), is in the step instead
        dc = (x0[i] - x0[j]) + (xc[i] - xc[j])
        depth_c, n_c, arm_c = closest(shape[j], wp.vec3(0.0), qc[j], half[j], plane_normal[j], dc, r)
        if depth_c > 0.0:
            depth = depth_c
            n = n_c
            arm_j = arm_c
            shift = wp.dot(n_c, d - dc)
    if depth <= 0.0:
        return
    fn, kn, fade = penalty(depth, skin * r, k_contact)
    fn_apply = fn - kn * shift
    cn = 2.0 * damping_ratio * wp.sqrt(k_contact * node_mass[i]) * fade
    # both bodies act at one point, the body's surface point: with a deep squeeze (a gripper's jaws)
    # the node's own surface point lies deeper, and comparing velocities at two different points
    # would make the node roll at (r - depth) / r of the jaws' turn rate and load the friction springs
    arm_i = -(r - depth) * n
    rel = (v[i] + wp.cross(w[i], arm_i) - v[j] - wp.cross(w[j], arm_j)) * moving
    vn = wp.dot(rel, n)
    if side != 1 and report > 0.0 and was <= 0.0 and -vn > bounce_speed and restitution[i, jl] > 0.0:
        wp.atomic_add(bounces, 0, 1)  # native would bounce this one (the solver warns; see contacts.contacts)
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
        S = S + h * sliding_drag(mu_slide[i, jl] * fn, vt, slip_speed, pair_mass(mass, moves, i, j), h, tang)
    else:
        S = S + h * h * kt * tang
    f_node = (fn_apply - cn * vn) * n + ft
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
    if side == 1 or store != 0:  # the body's diagonal blocks (on jacobi, integration.grade says how much counts)
        Aj = wp.skew(arm_j)
        add_sym(Dt, j, S)
        add_sym(Dr, j, wp.transpose(Aj) * S * Aj)
    if store != 0:  # the CG scheme: the pair's block for A p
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
