"""Metrics on the device: static residual norms, D_mean's sums and the largest speed."""

from __future__ import annotations

from .common import DYNAMIC, VS, get_vec
from .runtime import wp

wp.set_module_options({"enable_backward": False})  # no gradients: halves the compile time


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
