r"""The CG scheme's product with the links' blocks over a run of links, written so that the CPU runs it 8 links
at a time.

cg.cg_matvec_links adds J^T S J p link by link, reading both ends' p through the link's ends and adding into both
ends' y: LLVM vectorizes neither access (split.py says why), and on the paper's sheets that kernel was about
half of a CG iteration (docs/fast-solver.md, "The cg substep"). Over a run of split.layout (link k joins nodes
a0 + k and b0 + k) `links_run` does the same arithmetic reading p through flat float views starting at a0 and
b0, and adds node a's side and node b's side into two sets of rows (SIDES: component by component, where the
interleaved vec3 rows of y cost about twice as much to add into; two sets, since in one the views at a and at b
would overlap and LLVM's run-time alias check would send the loop to scalar code); the dot pass adds both into y
and zeroes them. Links outside long runs, and those of registered laws, keep cg_matvec_links over their range.

The per-link arithmetic is cg_matvec_links' to round-off; the sums come in another order (each side apart).
"""

from __future__ import annotations

from ..runtime import wp
from . import split

wp.set_module_options(split.module_options())

F1 = wp.array(dtype=float)

SIDES = 12
"""Rows of the runs' sums, (SIDES, bodies): 0-2 node a's side's translation, 3-5 its rotation, 6-11 node b's."""


@wp.kernel
def links_run(pa: F1, pb: F1, wa: F1, wb: F1, u: F1, s: F1, arm: F1, at0: F1, at1: F1, at2: F1, ar0: F1, ar1: F1,
              ar2: F1, bt0: F1, bt1: F1, bt2: F1, br0: F1, br1: F1, br2: F1):
    """y += J^T S J p over a run: p's translation (pa, pb) and rotation (wa, wb) as flat views at the run's a and
    b nodes, the links' stored u, scales and arm (cg_matvec_links) as flat views from its first link; node a's
    side into the rows at* (translation) and ar* (rotation) from its a node, b's into bt* and br*. sc[2] = 0 (no
    angular block) adds zero, where cg_matvec_links branches."""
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
    at0[e] = at0[e] + qx
    at1[e] = at1[e] + qy
    at2[e] = at2[e] + qz
    bt0[e] = bt0[e] - qx
    bt1[e] = bt1[e] - qy
    bt2[e] = bt2[e] - qz
    fx = s2 * (wa[e3] - rbx)
    fy = s2 * (wa[e3 + 1] - rby)
    fz = s2 * (wa[e3 + 2] - rbz)
    ar0[e] = ar0[e] + fx
    ar1[e] = ar1[e] + fy
    ar2[e] = ar2[e] + fz
    br0[e] = br0[e] + (qy * az - qz * ay) - fx  # q x arm
    br1[e] = br1[e] + (qz * ax - qx * az) - fy
    br2[e] = br2[e] + (qx * ay - qy * ax) - fz
