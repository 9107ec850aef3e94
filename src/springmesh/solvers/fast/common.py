"""What every stage of the fast solver's kernels shares: constants, the accumulators' layout and their helpers,
rotations, the floating-point mode, the free-axis masks.

Kernels write forces with atomic adds: on the CPU device they run in order (deterministic); on CUDA the
order of the float32 sums varies from run to run by a few ulp.
"""

from __future__ import annotations

from ...links import LIMIT_DAMPER_RAMP
from .runtime import wp

wp.set_module_options({"enable_backward": False})  # no gradients: halves the compile time


# Subnormal float32 values (below 1.2e-38) cost x86 CPUs about a hundred cycles an operation. They
# appear in every run: the displacement of a node the cube's first wave has barely reached, a velocity
# decaying to rest; they made the link pass several times slower (docs/performance.md; `python
# benchmarks/bench_fast.py profile --keep-subnormals` measures it). So while the fast solver steps on an
# x86-64 CPU it sets the SSE control register's flush-to-zero and denormals-are-zero bits, and then puts the
# caller's register back (FastSolver.advance): physics below 1e-38 is noise. Elsewhere (CUDA, other CPUs)
# these are no-ops.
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


LIMIT_RAMP = wp.constant(LIMIT_DAMPER_RAMP)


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
    # (float32 round-off), which needs no arctangent, square root or second division, the angular drives'
    # costliest part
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
