r"""Integration: the node and body update of a substep, and the prediction of poses.

Bodies are indexed as in the native solver: the nodes first, then the rigid bodies (loads, jaws,
planes). On the jacobi scheme each substep of length h is one block-Jacobi iteration of backward Euler
started from the current velocities:

    (m I + h C_ii + h^2 K_ii) dv_i = h f_i(x + h v, v)

for every node or body i, with C_ii and K_ii the 3x3 blocks of the damping and stiffness that act
on i alone (its diagonal blocks), for translations and rotations separately. Link damping, contact
stiffness and friction springs are therefore implicit on each body; the coupling between bodies
is explicit. At rest f(x) = 0 is solved exactly whatever h, so the static answer does not depend
on the scheme; docs/fast-solver.md derives its stability bound.
"""

from __future__ import annotations

from .common import DYNAMIC, KINEMATIC, SS, VS, get_sym, get_vec, masked, turn
from .runtime import wp

wp.set_module_options({"enable_backward": False})  # no gradients: halves the compile time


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


EXPLICIT_LIMIT = 3.0
"""A body's contact block counts in its update only beyond this many times its mass (see grade)."""


@wp.func
def grade(D: wp.mat33, m: float):
    """The share of a body's contact block D (h C + h^2 K) in its update: 0 while trace(D) <= 3 m, where the
    explicit step is stable with margin (its bound is h^2 k / m < 4) and keeps the body's own dynamics, and
    1 - 3 m / trace(D) beyond, which keeps trace(D) over the update's mass m + share D at 3 or less. A 0.1 kg
    box on a pad of 1 g nodes (h omega about 4) jittered explicitly; fully implicit (share 1), the paper's SJ
    cube settled 25% later than explicit."""
    t = wp.trace(D)
    if t <= EXPLICIT_LIMIT * m:
        return 0.0
    return 1.0 - EXPLICIT_LIMIT * m / t


@wp.kernel
def update(mass: wp.array(dtype=float), inertia: wp.array(dtype=wp.vec3), free_t: wp.array(dtype=wp.vec3),
           free_r: wp.array(dtype=wp.vec3), weight: wp.array(dtype=wp.vec3), drag: wp.array(dtype=float),
           angular_drag: wp.array(dtype=float), motion: wp.array(dtype=int), spin: wp.array(dtype=int),
           F: VS, T: VS,
           Dt: SS, Dr: SS, h: float, offset: int, graded: int,
           x: wp.array(dtype=wp.vec3), q: wp.array(dtype=wp.quat), v: wp.array(dtype=wp.vec3),
           w: wp.array(dtype=wp.vec3)):
    """The block-Jacobi velocity update and the position update of the nodes (offset 0) or the bodies.

    graded = 1 (the bodies): the diagonal blocks (a body's contacts) count by `grade`, so that a body moves
    explicitly against its contacts where that is stable and no slower than it must."""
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
        Mt = m * (1.0 + h * drag[i]) * eye
        Kt = get_sym(Dt, i)
        if graded != 0:
            Kt = grade(Kt, m) * Kt
        A = masked(Mt + Kt, ft)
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
        Kr = get_sym(Dr, i)
        if graded != 0:
            Kr = grade(Kr, wp.min(J[0], wp.min(J[1], J[2]))) * Kr
        B = masked(Iw * (1.0 + h * angular_drag[i]) + Kr, fr)
        dw = wp.inverse(B) * wp.cw_mul(torque * h, fr)
        w[i] = wi + dw
        q[i] = turn(q[i], w[i], h)
