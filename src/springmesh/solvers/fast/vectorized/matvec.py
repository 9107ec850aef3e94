r"""The CG scheme's product with the links' blocks over a run of links, written so that the CPU runs it 8 links
at a time.

cg.cg_matvec_links adds J^T S J p link by link, reading both ends' p through the link's ends and adding into both
ends' y: LLVM vectorizes neither access (split.py says why), and on the paper's sheets that kernel was about
two thirds of a CG iteration. Over a run of split.layout (link k joins nodes a0 + k and b0 + k) `links_run` does
the same arithmetic on flat float views starting at a0 and b0, node b's side into y and node a's side into a
second accumulator (within one launch the views of y at a and at b would overlap, and LLVM's run-time alias
check would send the loop to scalar code); cg.cg_dot adds that second set into y. Links outside long runs, and
those of registered laws, keep cg_matvec_links over their range.

The per-link arithmetic is cg_matvec_links' to round-off; the sums come in another order (a's side last).
"""

from __future__ import annotations

from ..runtime import wp
from . import split

wp.set_module_options(split.module_options())

F1 = wp.array(dtype=float)


@wp.kernel
def links_run(pa: F1, pb: F1, wa: F1, wb: F1, u: F1, s: F1, arm: F1, ya_t: F1, ya_r: F1, yb_t: F1, yb_r: F1):
    """y += J^T S J p over a run: p's translation (pa, pb) and rotation (wa, wb) views at the run's a and b nodes,
    the links' stored u, scales and arm (cg_matvec_links) from its first link, node a's side into ya_*, b's
    into yb_*; sc[2] = 0 (no angular block) adds zero, where cg_matvec_links branches."""
    e = wp.tid()
    e3 = 3 * e
    ux = u[e3]
    uy = u[e3 + 1]
    uz = u[e3 + 2]
    ax = arm[e3]
    ay = arm[e3 + 1]
    az = arm[e3 + 2]
    s0 = s[e3]
    s1 = s[e3 + 1]
    s2 = s[e3 + 2]
    rbx = wb[e3]
    rby = wb[e3 + 1]
    rbz = wb[e3 + 2]
    dx = pa[e3] - pb[e3] + (ay * rbz - az * rby)  # p_a - p_b + arm x w_b
    dy = pa[e3 + 1] - pb[e3 + 1] + (az * rbx - ax * rbz)
    dz = pa[e3 + 2] - pb[e3 + 2] + (ax * rby - ay * rbx)
    su = s0 * (ux * dx + uy * dy + uz * dz)
    qx = su * ux + s1 * dx
    qy = su * uy + s1 * dy
    qz = su * uz + s1 * dz
    ya_t[e3] = ya_t[e3] + qx
    ya_t[e3 + 1] = ya_t[e3 + 1] + qy
    ya_t[e3 + 2] = ya_t[e3 + 2] + qz
    yb_t[e3] = yb_t[e3] - qx
    yb_t[e3 + 1] = yb_t[e3 + 1] - qy
    yb_t[e3 + 2] = yb_t[e3 + 2] - qz
    fx = s2 * (wa[e3] - rbx)
    fy = s2 * (wa[e3 + 1] - rby)
    fz = s2 * (wa[e3 + 2] - rbz)
    ya_r[e3] = ya_r[e3] + fx
    ya_r[e3 + 1] = ya_r[e3 + 1] + fy
    ya_r[e3 + 2] = ya_r[e3 + 2] + fz
    yb_r[e3] = yb_r[e3] + (qy * az - qz * ay) - fx  # q x arm
    yb_r[e3 + 1] = yb_r[e3 + 1] + (qz * ax - qx * az) - fy
    yb_r[e3 + 2] = yb_r[e3 + 2] + (qx * ay - qy * ax) - fz
