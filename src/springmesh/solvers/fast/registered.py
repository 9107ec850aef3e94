"""Links of laws registered outside the library (springmesh.links.register): one kernel per law, made from the
law's own Warp function.

The kernel does for one law what forces.links does for the built-in ones: Delta from the link's ends (and the
arm on b, for an anchored law), the law's force and blocks, the forces and torques on both ends, the diagonal
blocks and, for the CG scheme, the stored blocks that cg.cg_matvec_links multiplies. The law's function
has the signature springmesh.links.Law documents:

    @wp.func
    def law(delta: wp.vec3, length: float, u: wp.vec3, k: float, c: float, p: wp.array2d(dtype=float), e: int):
        return g, kh_u, kh_i, c_u, c_i     # H = kh_u u u^T + kh_i I, D = c_u u u^T + c_i I

with p[e, i] the link's i-th parameter (Law.parameters, in order).
"""

from __future__ import annotations

from .common import EPS_LENGTH, SS, VS
from .forces import add_link
from .runtime import wp

_KERNELS: dict[int, object] = {}


def kernel(law):
    """The link kernel of a registered law, made once per law."""
    if id(law) in _KERNELS:
        return _KERNELS[id(law)]
    func = law.fast()

    @wp.kernel(enable_backward=False, module="unique")
    def registered_links(a: wp.array(dtype=int), b: wp.array(dtype=int), k: wp.array(dtype=float),
                         c: wp.array(dtype=float), p: wp.array2d(dtype=float), anchored: int,
                         rest_offset: wp.array(dtype=wp.vec3), base: wp.array(dtype=wp.vec3),
                         spin: wp.array(dtype=int), tfree: wp.array(dtype=int), x: wp.array(dtype=wp.vec3),
                         q: wp.array(dtype=wp.quat), v: wp.array(dtype=wp.vec3), w: wp.array(dtype=wp.vec3), h: float,
                         moving: float, majorant: float, F: VS, T: VS, Dt: SS, Dr: SS, store: int,
                         st_u: wp.array(dtype=wp.vec3), st_s: wp.array(dtype=wp.vec3),
                         st_arm: wp.array(dtype=wp.vec3), first: int):
        t = wp.tid()
        e = t + first
        i = a[e]
        j = b[e]
        turning = anchored != 0 and spin[j] != 0
        arm = wp.vec3(0.0)
        if anchored != 0:
            arm = rest_offset[e]
            if turning:
                arm = wp.quat_rotate(q[j], rest_offset[e])
        delta = base[e] - arm + (x[i] - x[j])
        ddot = (v[i] - v[j] - wp.cross(w[j], arm)) * moving
        length = wp.length(delta)
        u = wp.vec3(0.0)
        if length > EPS_LENGTH:
            u = delta * (1.0 / length)
        g, kh_u, kh_i, c_u, c_i = func(delta, length, u, k[e], c[e], p, t)
        f = g + c_u * wp.dot(u, ddot) * u + c_i * ddot
        s_u, s_i = add_link(i, j, turning, arm, u, g, f, c_u, c_i, kh_u, kh_i, h, majorant, tfree, F, T, Dt, Dr)
        if store != 0:
            st_u[e] = u
            st_s[e] = wp.vec3(s_u, s_i, 0.0)
            if turning:
                st_arm[e] = arm
            else:
                st_arm[e] = wp.vec3(0.0)

    _KERNELS[id(law)] = registered_links
    return registered_links
