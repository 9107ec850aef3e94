r"""A link pass split in three launches over plain float arrays, so that the CPU runs a law's arithmetic 8 links at
once.

forces.links computes a link's forces and diagonal blocks in one thread, reading its two nodes through the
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
launches go block by block (`FastOptions.cpu_block` links), so that a block's inputs and results stay in cache between
them; on CUDA each is one launch over the pass's links, plain coalesced kernels.

**Runs.** Through a link's ends, the gather and the scatter stay scalar. But a lattice's links fall into
families of one offset between their ends, and `layout` orders each family into runs where link k joins
nodes a0 + k and b0 + k, with dummy links (no stiffness, no damping) across small gaps such as a grid's row
ends. On the CPU a run's block reads flat float views of the node arrays starting at a0 and b0 and adds
into the accumulators' rows (common.VS, common.SS) at a0 and b0: all of it consecutive floats, which the
CPU vectorizes too. Within one launch the accumulators' views at a and at b would overlap (a run's nodes are
both ends of its links), and LLVM's run-time alias check would send the loop to scalar code. A run is
therefore one launch, `link_run` (the gather, the law, as a wp.func shared with `law`, node b's side into
the accumulators and node a's side into a second set of them, which the solver adds in afterwards:
flat.merge), or, for the CG scheme, which keeps each link's blocks, two with the law's results between them:
`law_run` (the gather, the law and node a's side), `scatter_run_b` (node b's side) and `store_run` (the
blocks). Links outside long runs keep the indexed gather and scatter.
"""

from __future__ import annotations

import numpy as np

from ..runtime import wp

VECTORIZE_FLAGS = "-mllvm=-runtime-memory-check-threshold=2000 -mllvm=-vectorize-memory-check-threshold=2000"
"""Compiler flags of a split pass's module, beside Warp's own: LLVM's limits on the run-time alias checks it
may emit to vectorize a loop (by default 8 and 128), raised so that a law over 42 (radial.py) or 57
(configurable.py) arrays qualifies (`python benchmarks/vectorize_probe.py --law SJ|CJ` times the law built
with and without them)."""


def view(a, count: int, width: int):
    """A flat float view of the first `count` entries of a Warp array of `width` floats each (no copy)."""
    return wp.array(ptr=a.ptr, shape=(count * width,), dtype=float, device=a.device)


def module_options() -> dict:
    """Options for wp.set_module_options in a split pass's kernel module."""
    return {"enable_backward": False,
            "cpu_compiler_flags": f"{wp.config.cpu_compiler_flags or '-march=native'} {VECTORIZE_FLAGS}"}


MAX_GAP = 4
"""A run goes on across up to this many missing links, filled with dummy links (no stiffness, no damping)."""


def layout(a: np.ndarray, b: np.ndarray, min_run: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """Order a group of links (ends a, b) for a split pass: (link, a, b, segments).

    A lattice's links fall into families of one offset d = b - a (a grid's: 1, the row length and the two
    diagonals'), and within a family, sorted by a, into runs where a grows by one from link to link. Over a
    run the gather reads both ends' nodes at consecutive addresses, which the CPU vectorizes (`gather_run`)
    where an access through the link's ends does not. A gap of up to MAX_GAP missing links (a grid's row end)
    is filled with dummy links, so that a family of a grid is one run.

    link: for each slot of the pass, the link it holds, or -1 for a dummy; a, b: the slots' ends; segments:
    (first slot, slots, affine) with affine True for a run of at least `min_run` slots (slot k of it joins nodes
    a[first] + k and b[first] + k), False for the links left over, in the order given. min_run = None: one
    segment of every link, in the order given (on CUDA, where an access through the ends costs no more).
    """
    count = a.size
    if min_run is None or count == 0:
        return np.arange(count), a.copy(), b.copy(), [(0, count, False)] if count else []
    order = np.lexsort((a, b - a))
    d, aa = (b - a)[order], a[order]
    step = np.diff(aa)
    breaks = np.flatnonzero((np.diff(d) != 0) | (step < 1) | (step > MAX_GAP + 1)) + 1
    bounds = np.concatenate([[0], breaks, [count]])
    links, ends_a, ends_b, segments, rest = [], [], [], [], []
    slot = 0
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        a0, a1 = int(aa[lo]), int(aa[hi - 1])
        span = a1 - a0 + 1
        if span < min_run:
            rest.append(order[lo:hi])
            continue
        held = np.full(span, -1, dtype=np.int64)
        held[aa[lo:hi] - a0] = order[lo:hi]
        nodes = np.arange(a0, a1 + 1)
        links.append(held)
        ends_a.append(nodes)
        ends_b.append(nodes + int(d[lo]))
        segments.append((slot, span, True))
        slot += span
    if rest:
        left = np.sort(np.concatenate(rest))  # the given order
        links.append(left)
        ends_a.append(a[left])
        ends_b.append(b[left])
        segments.append((slot, left.size, False))
    cat = lambda parts: np.concatenate(parts).astype(np.int64)  # noqa: E731
    return cat(links), cat(ends_a), cat(ends_b), segments


class SplitPass:
    """One group of links (solver links `offset` to `offset + count`) through a module's gather, law and scatter.

    The module names its arrays: GATHERED (per link, copied from the nodes each pass), PARAMETERS (per link,
    fixed), RESULTS (per link, the law's output) and SCATTER_FLAGS (the parameters the scatter reads too).
    `params` gives each parameter's values for the group's links, `segments` their layout (layout()): the
    affine ones are gathered by the module's `gather_run` from flat float views of the node arrays starting
    at the segment's nodes, the others by `gather` through the link's ends."""

    def __init__(self, module, offset: int, count: int, params: dict[str, np.ndarray], device: str, cpu_block: int,
                 segments: list | None = None, ends: tuple[np.ndarray, np.ndarray] | None = None):
        self.module = module
        self.offset = offset
        self.count = count
        self.block = min(count, cpu_block) if wp.get_device(device).is_cpu else count
        self.gathered = [wp.zeros(self.block, dtype=float, device=device) for _ in module.GATHERED]
        self.params = {name: wp.array(np.ascontiguousarray(params[name], dtype=np.float32), dtype=float, device=device)
                       for name in module.PARAMETERS}
        self.results = [wp.zeros(self.block, dtype=float, device=device) for _ in module.RESULTS]
        # the law reads each block's parameters through views starting at the block: an index first + e
        # (32-bit) is one LLVM cannot bound, and the law would not vectorize
        self.blocks = []
        """(first solver link, links, parameter views, scatter flag views, (a0, b0) for a run's block or None)"""
        for seg_first, seg_count, affine in (segments if segments is not None else [(0, count, False)]):
            for start in range(seg_first, seg_first + seg_count, self.block):
                end = min(start + self.block, seg_first + seg_count)
                views = {name: p[start:end] for name, p in self.params.items()}
                run = (int(ends[0][start]), int(ends[1][start])) if affine else None
                self.blocks.append((offset + start, end - start, [views[name] for name in module.PARAMETERS],
                                    [views[name] for name in module.SCATTER_FLAGS], run))
        self._views: dict = {}

    def _run_views(self, x, q, v, w, F, T, Dt, Dr, st_u, st_s, st_arm, parts, state) -> list:
        """Per block of a run: flat float views of x, q, v, w starting at its a and b nodes, row views of the
        accumulators F, T (common.VS) and Dt, Dr (common.SS) at the same nodes, flat views of the CG scheme's
        per-link arrays at its first link, and for link_run (or None): the rows of `parts` (a second set of the
        four, for node a's side) at its a nodes, and the state's rows (x, q, v, w) at its a and b nodes; made
        once for each set of arrays."""
        key = tuple(arr.ptr for arr in (x, q, v, w, F, T, Dt, Dr, st_u, st_s, st_arm, *(parts or ()), *(state or ())))
        if key not in self._views:
            flat = [view(arr, arr.shape[0], width)
                    for arr, width in ((x, 3), (q, 4), (v, 3), (w, 3), (st_u, 3), (st_s, 3), (st_arm, 3))]
            fx, fq, fv, fw, fu, fs, fa = flat
            rows = [acc[c] for acc in (F, T, Dt, Dr) for c in range(acc.shape[0])]
            part_rows = [acc[c] for acc in parts for c in range(acc.shape[0])] if parts else None
            state_rows = [[arr[c] for c in range(arr.shape[0])] for arr in state] if state else None
            per_block = []
            for first, *_, run in self.blocks:
                if run is None:
                    per_block.append(None)
                    continue
                a0, b0 = run
                per_block.append(([fx[3 * a0:], fx[3 * b0:], fq[4 * a0:], fq[4 * b0:], fv[3 * a0:], fv[3 * b0:],
                                   fw[3 * a0:], fw[3 * b0:]],
                                  [row[a0:] for row in rows], [row[b0:] for row in rows],
                                  [fu[3 * first:], fs[3 * first:], fa[3 * first:]],
                                  ([row[a0:] for row in part_rows],
                                   [row[at:] for comps in state_rows for at in (a0, b0) for row in comps])
                                  if part_rows else None))
            self._views[key] = (flat, rows, part_rows, per_block)
        return self._views[key][3]

    def launch(self, a, b, x, q, v, w, h: float, moving: float, majorant: float, F, T, Dt, Dr, store: bool,
               st_u, st_s, st_arm, device: str, parts=None, rows=None) -> None:
        """The pass's links into the accumulators F, T, Dt, Dr. parts: a second set of the four (zero on entry),
        into which a run's a side goes in the module's link_run (one launch, no per-link results; the caller
        adds the set's A_SIDE into F, T, Dt, Dr afterwards), and rows: the state x, q, v, w, component by
        component ((3|4, nodes) arrays: flat.predict_rows), which link_run reads; None, or store: law_run and
        scatter_run_b."""
        m = self.module
        views = None
        if self.has_runs:
            fused = parts is not None and not store
            views = self._run_views(x, q, v, w, F, T, Dt, Dr, st_u, st_s, st_arm, parts if fused else None,
                                    rows if fused else None)
        for k, (first, n, params, flags, run) in enumerate(self.blocks):
            if run is not None:
                nodes, at_a, at_b, stored, fused_views = views[k]
                if fused_views is not None:
                    parts_a, state = fused_views
                    wp.launch(m.link_run, n, [*state, *params, h, moving, majorant, *parts_a, *at_b], device=device)
                    continue
                # gather, law and the a side in one launch; the b side in another, since within one the
                # accumulators' views at a and at b would overlap
                wp.launch(m.law_run, n, [*nodes, *params, h, moving, majorant, *self.results, *at_a], device=device)
                wp.launch(m.scatter_run_b, n, [*flags, *self.results, *at_b], device=device)
                if store:
                    wp.launch(m.store_run, n, [*flags, *self.results, *stored], device=device)
            else:
                wp.launch(m.gather, n, [a, b, x, q, v, w, first, *self.gathered], device=device)
                wp.launch(m.law, n, [*self.gathered, *params, h, moving, majorant, *self.results], device=device)
                wp.launch(m.scatter, n, [a, b, first, *flags, *self.results, F, T, Dt, Dr, int(store), st_u, st_s,
                                         st_arm], device=device)

    @property
    def has_runs(self) -> bool:
        """Whether any of the pass's blocks is a run (split.layout's affine segments)."""
        return any(blk[4] is not None for blk in self.blocks)
