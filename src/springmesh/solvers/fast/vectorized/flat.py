r"""Per-node kernels on flat float views, written so that the CPU runs them 8 nodes at a time: the jacobi
scheme's update of the nodes, and every substep's prediction.

integration.update solves each node's and body's 3x3 blocks and advances its position and rotation, one thread a
node, reading Warp vec3, quat and mat33 values, which LLVM does not load as vectors ("instruction return type
cannot be vectorized"), and branching on the node's locks, its spin and the size of its turn. For the nodes
(not the bodies) this kernel does the same arithmetic on flat float views of the same arrays (node i's x is
floats 3i..3i+2), with every branch a select:

* a node's inertia is a sphere's (isotropic), so the box's world-frame inertia and gyroscopic torque drop out;
* locked axes are masked as common.masked does; a node with no free axis keeps its position, one that does
  not spin keeps its rotation and spin;
* the substep's turn is common.turn: the same Taylor series below a half-angle of 0.1 rad; beyond it the
  sine and cosine of the half-angle come from the same series at a sixteenth of it, doubled four times
  (sin 2a = 2 sin a cos a, cos 2a = cos^2 a - sin^2 a), in place of sin and cos calls. Up to a half-angle of
  8 rad a substep the first terms left out are below 3e-10, 4e-9 after the doublings: float32 round-off
  (integration.update keeps the library's sine and cosine).

`predict` is integration.predict (x + h v and the turn of q by h w, for nodes and bodies alike) written the same way.
`near_body` marks the nodes of one scene within reach of one of its bodies, so that contacts.contacts spends
almost nothing on the others (most of a sheet's nodes are far from the cube).

The solver uses both (FastOptions.flat_kernels): update_nodes for the nodes of the jacobi scheme, whose bodies
keep integration.update, and predict in both schemes.
"""

from __future__ import annotations

from ..runtime import wp
from . import split

wp.set_module_options(split.module_options())

F1 = wp.array(dtype=float)
I1 = wp.array(dtype=int)


@wp.func
def solve(a00: float, a01: float, a02: float, a10: float, a11: float, a12: float, a20: float, a21: float,
          a22: float, f0: float, f1: float, f2: float, b0: float, b1: float, b2: float):
    """x with A' x = b, A' the block A restricted to the free axes f (common.masked: the locked rows and
    columns replaced by the identity's), by the adjugate."""
    m00 = a00 * f0 * f0 + (1.0 - f0)
    m01 = a01 * f0 * f1
    m02 = a02 * f0 * f2
    m10 = a10 * f1 * f0
    m11 = a11 * f1 * f1 + (1.0 - f1)
    m12 = a12 * f1 * f2
    m20 = a20 * f2 * f0
    m21 = a21 * f2 * f1
    m22 = a22 * f2 * f2 + (1.0 - f2)
    c00 = m11 * m22 - m12 * m21
    c01 = m12 * m20 - m10 * m22
    c02 = m10 * m21 - m11 * m20
    inv = 1.0 / (m00 * c00 + m01 * c01 + m02 * c02)
    x0 = inv * (c00 * b0 + (m02 * m21 - m01 * m22) * b1 + (m01 * m12 - m02 * m11) * b2)
    x1 = inv * (c01 * b0 + (m00 * m22 - m02 * m20) * b1 + (m02 * m10 - m00 * m12) * b2)
    x2 = inv * (c02 * b0 + (m01 * m20 - m00 * m21) * b1 + (m00 * m11 - m01 * m10) * b2)
    return x0, x1, x2


@wp.func
def half_turn(t2: float):
    """(sin(t) / t, cos(t)) for t = sqrt(t2) >= 0 without sin or cos (the module docstring)."""
    # below t = 0.1: common.turn's series
    sinc_s = 1.0 - t2 * (1.0 / 6.0 - t2 * (1.0 / 120.0))
    cos_s = 1.0 - t2 * (0.5 - t2 * (1.0 / 24.0 - t2 * (1.0 / 720.0)))
    # beyond: the series at t / 16, to its t^9 term, doubled four times
    a2 = t2 * (1.0 / 256.0)
    sa = 1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 * (1.0 / 362880.0))))
    ca = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 * (1.0 / 40320.0))))
    s = sa * wp.sqrt(a2)
    c = ca
    for _k in range(4):
        s2 = 2.0 * s * c
        c = c * c - s * s
        s = s2
    small = t2 < 0.01
    sinc = wp.where(small, sinc_s, s / wp.sqrt(wp.max(t2, 0.01)))
    return sinc, wp.where(small, cos_s, c)


@wp.kernel
def update_nodes(mass: F1, inertia: F1, ft0: F1, ft1: F1, ft2: F1, fr0: F1, fr1: F1, fr2: F1, g0: F1, g1: F1, g2: F1,
                 drag: F1, angular_drag: F1, spin: I1,
                 Fx: F1, Fy: F1, Fz: F1, Tx: F1, Ty: F1, Tz: F1, D0: F1, D1: F1, D2: F1, D3: F1, D4: F1, D5: F1,
                 R0: F1, R1: F1, R2: F1, R3: F1, R4: F1, R5: F1, h: float, x: F1, q: F1, v: F1, w: F1):
    """integration.update for node i (every node is dynamic), on flat float views of the state's vec3 arrays (3 floats
    a node) and quat arrays (4), and rows: the accumulators' (common.VS, common.SS: F, T, Dt, Dr) and the fixed
    parameters' (the sphere's moment of inertia, the free axes ft and fr, the weight g), which the CPU loads 8
    nodes at a time where the interleaved arrays need a shuffle."""
    i = wp.tid()
    i3 = 3 * i
    i4 = 4 * i
    m = mass[i]
    dr = drag[i]
    f0 = ft0[i]
    f1 = ft1[i]
    f2 = ft2[i]
    v0 = v[i3]
    v1 = v[i3 + 1]
    v2 = v[i3 + 2]
    # the block-Jacobi velocity update, m (1 + h drag) I + Dt on the free axes
    md = m * (1.0 + h * dr)
    dv0, dv1, dv2 = solve(md + D0[i], D1[i], D2[i], D1[i], md + D3[i], D4[i], D2[i], D4[i], md + D5[i], f0, f1, f2,
                          (Fx[i] + g0[i] - m * dr * v0) * h * f0,
                          (Fy[i] + g1[i] - m * dr * v1) * h * f1,
                          (Fz[i] + g2[i] - m * dr * v2) * h * f2)
    moves = f0 + f1 + f2 > 0.0
    n0 = v0 + dv0
    n1 = v1 + dv1
    n2 = v2 + dv2
    v[i3] = wp.where(moves, n0, v0)
    v[i3 + 1] = wp.where(moves, n1, v1)
    v[i3 + 2] = wp.where(moves, n2, v2)
    x[i3] = wp.where(moves, x[i3] + n0 * h, x[i3])
    x[i3 + 1] = wp.where(moves, x[i3 + 1] + n1 * h, x[i3 + 1])
    x[i3 + 2] = wp.where(moves, x[i3 + 2] + n2 * h, x[i3 + 2])
    # the spin: J (1 + h angular drag) I + Dr on the free axes (a sphere: no gyroscopic torque)
    J = inertia[i]
    ad = angular_drag[i]
    r0 = fr0[i]
    r1 = fr1[i]
    r2 = fr2[i]
    w0 = w[i3]
    w1 = w[i3 + 1]
    w2 = w[i3 + 2]
    jd = J * (1.0 + h * ad)
    dw0, dw1, dw2 = solve(jd + R0[i], R1[i], R2[i], R1[i], jd + R3[i], R4[i], R2[i], R4[i], jd + R5[i], r0, r1, r2,
                          (Tx[i] - ad * J * w0) * h * r0,
                          (Ty[i] - ad * J * w1) * h * r1,
                          (Tz[i] - ad * J * w2) * h * r2)
    spins = spin[i] != 0
    u0 = w0 + dw0
    u1 = w1 + dw1
    u2 = w2 + dw2
    w[i3] = wp.where(spins, u0, w0)
    w[i3 + 1] = wp.where(spins, u1, w1)
    w[i3 + 2] = wp.where(spins, u2, w2)
    # q advanced by the rotation h w (common.turn), renormalised
    turn(q, i4, u0, u1, u2, h, spins, q)


@wp.func
def turn(q: F1, i4: int, w0: float, w1: float, w2: float, h: float, on: bool, out: F1):
    """common.turn of the quaternion at q[i4:i4 + 4] by h w, written to out[i4:i4 + 4] (unchanged where not on)."""
    e0 = w0 * (0.5 * h)
    e1 = w1 * (0.5 * h)
    e2 = w2 * (0.5 * h)
    t2 = e0 * e0 + e1 * e1 + e2 * e2
    sinc, cs = half_turn(t2)
    d0 = e0 * sinc
    d1 = e1 * sinc
    d2 = e2 * sinc
    qx = q[i4]
    qy = q[i4 + 1]
    qz = q[i4 + 2]
    qw = q[i4 + 3]
    px = cs * qx + qw * d0 + (d1 * qz - d2 * qy)
    py = cs * qy + qw * d1 + (d2 * qx - d0 * qz)
    pz = cs * qz + qw * d2 + (d0 * qy - d1 * qx)
    pw = cs * qw - (d0 * qx + d1 * qy + d2 * qz)
    inv = 1.0 / wp.sqrt(px * px + py * py + pz * pz + pw * pw)
    turns = on and t2 >= 1.0e-24
    out[i4] = wp.where(turns, px * inv, qx)
    out[i4 + 1] = wp.where(turns, py * inv, qy)
    out[i4 + 2] = wp.where(turns, pz * inv, qz)
    out[i4 + 3] = wp.where(turns, pw * inv, qw)


@wp.kernel
def predict(x: F1, q: F1, v: F1, w: F1, h: float, xp: F1, qp: F1):
    """integration.predict on flat float views: where each node or body would be after h at its current velocity."""
    i = wp.tid()
    i3 = 3 * i
    xp[i3] = x[i3] + v[i3] * h
    xp[i3 + 1] = x[i3 + 1] + v[i3 + 1] * h
    xp[i3 + 2] = x[i3 + 2] + v[i3 + 2] * h
    turn(q, 4 * i, w[i3], w[i3 + 1], w[i3 + 2], h, True, qp)


@wp.kernel
def near_body(x0: F1, xn: F1, x0_all: F1, xb_all: F1, j: int, reach2: F1, near: F1):
    """near[i] = 1 where node i of a scene (flat views from the scene's first node) is within reach of body j:
    |d|^2 <= reach2[i], d the node's centre relative to the body's as contacts.contacts takes it."""
    i = wp.tid()
    i3 = 3 * i
    j3 = 3 * j
    d0 = (x0[i3] - x0_all[j3]) + (xn[i3] - xb_all[j3])
    d1 = (x0[i3 + 1] - x0_all[j3 + 1]) + (xn[i3 + 1] - xb_all[j3 + 1])
    d2 = (x0[i3 + 2] - x0_all[j3 + 2]) + (xn[i3 + 2] - xb_all[j3 + 2])
    near[i] = wp.where(d0 * d0 + d1 * d1 + d2 * d2 <= reach2[i], 1.0, 0.0)


@wp.kernel
def merge(total: F1, part: F1):
    """total += part, and part cleared: a second set of accumulator rows (split.SplitPass.launch's parts) added
    into the first."""
    i = wp.tid()
    total[i] = total[i] + part[i]
    part[i] = 0.0


@wp.func
def to_rows(i: int, x0: float, x1: float, x2: float, q: F1, v: F1, w: F1, X0: F1, X1: F1, X2: F1, Q0: F1, Q1: F1,
            Q2: F1, Q3: F1, V0: F1, V1: F1, V2: F1, W0: F1, W1: F1, W2: F1):
    """Node i's x (given), q, v and w (flat views) into the rows X, Q, V, W."""
    i3 = 3 * i
    i4 = 4 * i
    X0[i] = x0
    X1[i] = x1
    X2[i] = x2
    Q0[i] = q[i4]
    Q1[i] = q[i4 + 1]
    Q2[i] = q[i4 + 2]
    Q3[i] = q[i4 + 3]
    V0[i] = v[i3]
    V1[i] = v[i3 + 1]
    V2[i] = v[i3 + 2]
    W0[i] = w[i3]
    W1[i] = w[i3 + 1]
    W2[i] = w[i3 + 2]


@wp.kernel
def predict_rows(x: F1, q: F1, v: F1, w: F1, h: float, xp: F1, qp: F1, X0: F1, X1: F1, X2: F1, Q0: F1, Q1: F1,
                 Q2: F1, Q3: F1, V0: F1, V1: F1, V2: F1, W0: F1, W1: F1, W2: F1):
    """predict, and the predicted state (xp, qp, v, w) into rows, component by component, as split.py's link_run
    reads it: a run reads each node at consecutive addresses, which the CPU loads 8 at a time where the
    interleaved arrays need shuffles (about 10 us of 72 a substep on the 50x50 SJ sheet)."""
    i = wp.tid()
    i3 = 3 * i
    p0 = x[i3] + v[i3] * h
    p1 = x[i3 + 1] + v[i3 + 1] * h
    p2 = x[i3 + 2] + v[i3 + 2] * h
    xp[i3] = p0
    xp[i3 + 1] = p1
    xp[i3 + 2] = p2
    turn(q, 4 * i, w[i3], w[i3 + 1], w[i3 + 2], h, True, qp)
    to_rows(i, p0, p1, p2, qp, v, w, X0, X1, X2, Q0, Q1, Q2, Q3, V0, V1, V2, W0, W1, W2)


@wp.kernel
def rows(x: F1, q: F1, v: F1, w: F1, X0: F1, X1: F1, X2: F1, Q0: F1, Q1: F1, Q2: F1, Q3: F1, V0: F1, V1: F1, V2: F1,
         W0: F1, W1: F1, W2: F1):
    """A state (x, q, v, w) into rows, for a link pass on a state that predict_rows did not make."""
    i = wp.tid()
    i3 = 3 * i
    to_rows(i, x[i3], x[i3 + 1], x[i3 + 2], q, v, w, X0, X1, X2, Q0, Q1, Q2, Q3, V0, V1, V2, W0, W1, W2)
