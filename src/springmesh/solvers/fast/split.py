r"""A link pass split in three launches over plain float arrays, so that the CPU runs a law's arithmetic 8 links at once.

kernels.links computes a link's forces and diagonal blocks in one thread, reading its two nodes through the
link's ends and adding into them. LLVM vectorizes no loop that does either: it cannot bound an access through
an index ("cannot identify array bounds"), nor load Warp's vec3 and mat33 values as vectors ("instruction
return type cannot be vectorized"). A split pass therefore runs a group of links in three launches:

* `gather`: each link's inputs copied from its nodes, one float array per component;
* `law`: the law's arithmetic, link-indexed float arrays in and out, branches written as selects. With
  LLVM's limit on run-time alias checks raised (`VECTORIZE_FLAGS`, in the law's module: its 42 or 57
  arrays need more checks than the default allows, and LLVM then gives up) it runs 8 links per vector
  instruction;
* `scatter`: forces, torques and 3x3 blocks added into the nodes (and, for the CG scheme, each link's blocks
  kept for A p).

Two passes use this: radial.py (distance and anchor links: the SpringJoint) and configurable.py (the
ConfigurableJoint). Their kernels share one signature each, so `SplitPass` launches either. On the CPU the
three launches go block by block (`CPU_BLOCK` links), so that a block's inputs and results stay in cache
between them; on CUDA each is one launch over the pass's links, plain coalesced kernels.
"""

from __future__ import annotations

import numpy as np
import warp as wp

VECTORIZE_FLAGS = "-mllvm=-runtime-memory-check-threshold=2000 -mllvm=-vectorize-memory-check-threshold=2000"
"""Compiler flags of a split pass's module, beside Warp's own: LLVM's limits on the run-time alias checks it
may emit to vectorize a loop (by default 8 and 128), raised so that a law over 42 (radial.py) or 57
(configurable.py) arrays qualifies (`python benchmarks/vectorize_probe.py --law SJ|CJ` times the law built
with and without them)."""


def module_options() -> dict:
    """Options for wp.set_module_options in a split pass's kernel module."""
    return {"enable_backward": False,
            "cpu_compiler_flags": f"{wp.config.cpu_compiler_flags or '-march=native'} {VECTORIZE_FLAGS}"}


CPU_BLOCK = 4096
"""Links per launch on the CPU: the gathered inputs and the results of a block (about 150 bytes a link) stay
in the core's 2 MB L2 cache from gather to scatter. In one block radial.py's pass was 1.4x slower than
kernels.links on a 316x316 sheet; on CUDA a pass is one launch each."""


class SplitPass:
    """One group of links (solver links `offset` to `offset + count`) through a module's gather, law and scatter.

    The module names its arrays: GATHERED (per link, copied from the nodes each pass), PARAMETERS (per link,
    fixed), RESULTS (per link, the law's output) and SCATTER_FLAGS (the parameters the scatter reads too).
    `params` gives each parameter's values for the group's links."""

    def __init__(self, module, offset: int, count: int, params: dict[str, np.ndarray], device: str):
        self.module = module
        self.offset = offset
        self.count = count
        self.block = min(count, CPU_BLOCK) if wp.get_device(device).is_cpu else count
        self.gathered = [wp.zeros(self.block, dtype=float, device=device) for _ in module.GATHERED]
        self.params = {name: wp.array(np.ascontiguousarray(params[name], dtype=np.float32), dtype=float, device=device)
                       for name in module.PARAMETERS}
        self.results = [wp.zeros(self.block, dtype=float, device=device) for _ in module.RESULTS]
        # the law reads each block's parameters through views starting at the block: an index first + e
        # (32-bit) is one LLVM cannot bound, and the law would not vectorize
        self.blocks = []
        for start in range(0, count, self.block):
            end = min(start + self.block, count)
            views = {name: p[start:end] for name, p in self.params.items()}
            self.blocks.append((offset + start, end - start, [views[name] for name in module.PARAMETERS],
                                [views[name] for name in module.SCATTER_FLAGS]))

    def launch(self, a, b, x, q, v, w, h: float, moving: float, majorant: float, F, T, Dt, Dr, store: bool,
               st_u, st_s, st_arm, device: str) -> None:
        m = self.module
        for first, n, params, flags in self.blocks:
            wp.launch(m.gather, n, [a, b, x, q, v, w, first, *self.gathered], device=device)
            wp.launch(m.law, n, [*self.gathered, *params, h, moving, majorant, *self.results], device=device)
            wp.launch(m.scatter, n, [a, b, first, *flags, *self.results, F, T, Dt, Dr, int(store), st_u, st_s,
                                     st_arm], device=device)
