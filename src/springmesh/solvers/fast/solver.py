"""The fast solver: the native solver's model on Warp kernels (CPU or CUDA), float32, batched.

    sim = springmesh.simulator(model, "fast")                     # CPU, or the scene's [fast] device
    solver = FastSolver([model_a, model_b, ...], device="cuda")   # a batch: one launch for all scenes

What it models, and how it differs from the float64 reference (springmesh.solvers.native):

* every link law (distance, anchor with its dead zone, configurable with its soft limit and angular
  drive), attachment points that turn with their node, node drag and angular drag, gravity and
  constant node forces, dynamic bodies with axis locks, kinematic bodies on their paths, planes;
* contacts: the same C1 penalty normal law, contact stiffness and damping as the reference;
  friction is a tangential spring capped at the Coulomb cone (Cundall & Strack 1979) rather than
  the reference's per-step stick/slip anchors: the same static law, a different path;
* node-node self-collision (`contact.self_collision`): the reference's law, normal penalty and smooth
  viscous-Coulomb friction, with the candidates from a Warp hash grid rebuilt every substep;
* time stepping: backward Euler linearized once per substep (the reference iterates Newton to
  convergence each step), solved by preconditioned conjugate gradients (scheme "cg", the default:
  the reference's dynamics) or by one block-Jacobi sweep (scheme "jacobi": cheaper, and the rest state
  is the same, but motions run slower where damping and stiffness outweigh a node's mass, about 10x
  on the paper's sheet and 40x on a stiff cloth: for rest states only). docs/fast-solver.md has both;
* material elements (hinges, areas, volumes) as U = c/2 (M - M0)^2 with damping on dM/dt;
* not here: restitution impulses (contacts are damped penalties); a contact that would bounce on native warns.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ... import links
from ...errors import SceneError, SimulationError
from ...links import LinkLaw
from ...model import Model, Motion, Shape, combine
from ...options import FastOptions
from ...state import State
from ..base import Solver

SAFETY = 0.5
"""Substeps are chosen so that h^2 k_ii / m_i <= SAFETY for every node (docs/fast-solver.md: the
scheme is stable below 2); 0.5 leaves room for the couplings the bound leaves out."""


def _wp():
    from . import runtime

    return runtime.init()


def pick_device(device: str | None) -> str:
    """'cpu' | 'cuda' | 'cuda:N' | None (auto: CUDA when present) -> the Warp device that will run.

    Asking for CUDA where there is none falls back to the CPU with a warning (the kernels are the same).
    """
    wp = _wp()
    cuda = wp.get_cuda_device_count() > 0
    if device in (None, "auto"):
        return "cuda:0" if cuda else "cpu"
    if device == "cpu":
        return "cpu"
    if device.startswith("cuda"):
        if not cuda:
            warnings.warn(f"device '{device}' asked for, but this machine has no CUDA GPU: running on the CPU",
                          RuntimeWarning, stacklevel=3)
            return "cpu"
        return device if ":" in device else "cuda:0"
    raise SceneError(f"fast.device = '{device}': use cpu, cuda or cuda:N")


SELF_SLOTS = 16
"""Self-contacts kept per node for the CG scheme's matrix: more than the 12 equal spheres that can touch
one without deep overlap. Further ones still push (their forces are exact) but are left out of A p."""


def _codes(which) -> list[int]:
    """Codes of the registered link laws for which `which(law)` holds."""
    return [law.code for law in links.LAWS.values() if which(law)]


def _diagonal_sums(m: Model):
    """Per node: summed stiffness and damping on its translation, and on its rotation (through the arms and
    drives), with the free translation and rotation masks: the diagonal scale of the implicit matrix."""
    n = m.node_count
    k, c = m.link_stiffness, m.link_damping
    cj = np.isin(m.link_law, _codes(lambda law: law.angular_drive))
    a, b = m.link_ends.T
    kt = np.bincount(a, k, n) + np.bincount(b, k, n)
    if m.contact.self_collision:  # a node's neighbours push on it through one contact's stiffness at least
        kt = kt + np.where(m.node_radius > 0, m.contact_stiffness, 0.0)
    ct = np.bincount(a, c, n) + np.bincount(b, c, n)
    from ...elements import measure

    for kind in ("hinge", "area", "volume"):  # material elements: c |dM/dx_j|^2 on each of their nodes
        nodes = getattr(m, f"{kind}_nodes")
        if nodes.shape[0]:
            _, grad = measure(kind, m.node_position, nodes)
            g2 = np.sum(grad**2, axis=2)
            kt += np.bincount(nodes.ravel(), (getattr(m, f"{kind}_stiffness")[:, None] * g2).ravel(), n)
            ct += np.bincount(nodes.ravel(), (getattr(m, f"{kind}_damping")[:, None] * g2).ravel(), n)
    arm2 = np.sum(m.link_rest_offset**2, axis=1) * np.isin(m.link_law, _codes(lambda law: law.anchored))
    ka = np.where(cj, m.link_angular_stiffness, 0.0)
    ca = np.where(cj, m.link_angular_damping, 0.0)
    kr = np.bincount(b, k * arm2, n) + np.bincount(a, ka, n) + np.bincount(b, ka, n)
    cr = np.bincount(b, c * arm2, n) + np.bincount(a, ca, n) + np.bincount(b, ca, n)
    free_t = ~m.node_lock[:, :3].all(axis=1)
    free_r = ~m.node_lock[:, 3:].all(axis=1) & (m.node_inertia > 0)
    return kt, ct, kr, cr, free_t, free_r


def auto_substeps(m: Model) -> int:
    """Substeps per dt that keep h^2 k_ii / m_ii <= SAFETY on every node's translation and rotation block.

    A dynamic body's contacts are not counted: counted by the nodes under its footprint, they doubled the
    substeps of the paper's 50x50 sheets, which run stably without them (the count overestimates the contacts).
    On jacobi a body's update takes its contact block in where moving explicitly would not be stable
    (integration.grade)."""
    kt, _, kr, _, free_t, free_r = _diagonal_sums(m)
    ratio = np.concatenate([kt[free_t] / m.node_mass[free_t], kr[free_r] / m.node_inertia[free_r]])
    worst = float(ratio.max()) if ratio.size else 0.0
    if worst <= 0:
        return 1
    return max(1, math.ceil(m.dt / math.sqrt(SAFETY / worst)))


def _body_contact_ratios(m: Model, h: float) -> np.ndarray:
    """Per dynamic body: h^2 k_c n / M, its block's contact stiffness over its mass, with n the nodes under its
    footprint at the start (those that can carry it). A heavy body on many stiff contacts couples them all."""
    out = []
    r = m.node_radius
    for b in np.flatnonzero(m.body_motion == Motion.DYNAMIC):
        if m.body_shape[b] == Shape.PLANE or not np.any(r > 0):
            continue
        reach = m.body_half_extents[b, [0, 2]] if m.body_shape[b] == Shape.BOX else m.body_half_extents[b, [0, 0]]
        lateral = np.abs(m.node_position[:, [0, 2]] - m.body_position[b, [0, 2]])
        n = int(np.sum(np.all(lateral <= reach + r[:, None], axis=1) & (r > 0)))
        out.append(h * h * m.contact_stiffness * n / m.body_mass[b])
    return np.asarray(out)


def auto_cg_iterations(m: Model, h: float) -> int:
    """CG iterations for substeps of h: 2 sqrt(kappa), kappa the largest (m + h c + h^2 k) / m over the nodes'
    and dynamic bodies' blocks (conjugate gradients need about sqrt(kappa) iterations per decade), between 10 and
    100. A node's own contacts sit in its preconditioner block; a body's many contacts couple the nodes under it,
    which is why the bodies count (a 0.1 kg box on nine 1 g nodes of a pad stayed unconverged at 10)."""
    kt, ct, kr, cr, free_t, free_r = _diagonal_sums(m)
    ratio = np.concatenate([(h * ct + h * h * kt)[free_t] / m.node_mass[free_t],
                            (h * cr + h * h * kr)[free_r] / m.node_inertia[free_r], _body_contact_ratios(m, h)])
    kappa = 1.0 + (float(ratio.max()) if ratio.size else 0.0)
    return int(min(CG_MAX_ITERATIONS, max(CG_ITERATIONS, math.ceil(2.0 * math.sqrt(kappa)))))


def default_substeps(models: Model | list[Model], scheme: str) -> int:
    """The substeps per dt a scheme takes when fast.substeps is not set: auto_substeps on jacobi; on cg at least
    CG_SUBSTEPS and a quarter of jacobi's."""
    jacobi = max(auto_substeps(mm) for mm in (models if isinstance(models, list) else [models]))
    return max(CG_SUBSTEPS, math.ceil(jacobi / 4)) if scheme == "cg" else jacobi


class _CGArrays:
    """Work arrays of the CG scheme: inertia and inverse diagonal blocks, residual, direction, A p (y, and the link
    runs' sums, vectorized/matvec.SIDES), solution."""

    def __init__(self, wp, count: int, device: str, scenes: int):
        for name in ("Mt", "Mr", "Pt", "Pr"):
            setattr(self, name, wp.zeros(count, dtype=wp.mat33, device=device))
        for name in ("rt", "rr", "zt", "zr", "pt", "pr", "yt", "yr", "xt", "xr"):
            setattr(self, name, wp.zeros(count, dtype=wp.vec3, device=device))
        self.s = wp.zeros((scenes, 4), dtype=float, device=device)
        self.sides = wp.zeros((12, count), dtype=float, device=device)  # matvec.SIDES
        self.flat = None
        """vectorized/cgnodes' arguments (FastSolver._cg_flat_launches) with its rows, part and coef arrays"""


CG_SUBSTEPS = 3
"""cg: substeps per dt are at least this many, and at least a quarter of the jacobi scheme's. Backward
Euler is stable at any step, but each substep linearizes once, and contacts are strongly nonlinear: at
one substep a node arriving on the paper's cube (k = 1e5 N/m on 10 g) chattered and the run never
settled (at two it settles at the native solver's time); on the calibrated rubber sheet (2e5 N/m on
0.44 g) the cube sank through at two substeps and rests right at eight (a quarter of jacobi's 30).
Three, not two: backward Euler's error falls as its step, and at two the paper's SJ sheet moved 2.1% off
the converged motion (`springmesh bench --precision`), outside the 2% a default is held to."""
CG_ITERATIONS = 10
"""cg: the fewest iterations per substep. The paper presets settle the same at 10, 20 and 30 (SJ at 21.7 s,
K_eq 232.1 N/m; CJ at 66.2 s, 87.06 N/m); a stiff cloth (k = 1000, c = 100 on 10 g) fell 33% short of the
native solver's drop at 10 and within 15% at 20, hence auto_cg_iterations."""
CG_MAX_ITERATIONS = 100

NEAR_MARGIN = 1.01
"""flat.near_body marks a node within sqrt(1.01) times the reach of closest()'s own first test, so that float32
round-off in either never drops a contact closest() would find."""

SCHEMES = ("cg", "jacobi")
"""cg (the default): backward Euler solved by preconditioned conjugate gradients each substep, the native
solver's dynamics; jacobi: one block-Jacobi sweep per substep, cheaper, exact rest states, slowed dynamics."""


class FastSolver(Solver):
    """Warp solver for one model or a batch of models of the same shape; see the module docstring.

    Its device arrays are named by what they index: a_ per body (the batch's nodes, then its rigid bodies),
    l_ per link (in the solver's link order, link_order), c_ per node for its contacts with bodies, p_ per
    node-body pair, s_ for node-node self-contact, k_ per kinematic body; cg_ are the links' blocks that the
    CG scheme's matrix-vector products read (direction, scales, turning arm); F, T, Dt, Dr the force, torque and
    diagonal-block accumulators (common.VS, common.SS).
    """

    name = "fast"
    has_residual = True

    def __init__(self, models: Model | list[Model], *, options: FastOptions | None = None, device: str | None = None,
                 substeps: int | None = None, scheme: str | None = None, cg_iterations: int | None = None):
        """`options` (default: the first model's) with `device`, `substeps`, `scheme` and `cg_iterations`
        replacing its fields where given."""
        models = [models] if isinstance(models, Model) else list(models)
        if not models:
            raise ValueError("FastSolver needs at least one model")
        m = self.model = models[0]
        for other in models[1:]:
            if (other.node_count, other.link_count, other.body_count) != (m.node_count, m.link_count, m.body_count) \
                    or not np.array_equal(other.body_shape, m.body_shape) or other.dt != m.dt:
                raise SceneError("a batch needs scenes of one shape: the same node, link and body counts, body shapes "
                                 "and dt")
        given = {"device": device, "substeps": substeps, "scheme": scheme, "cg_iterations": cg_iterations}
        o = dataclasses.replace(options or m.options.fast, **{k: v for k, v in given.items() if v is not None})
        self.wp = _wp()
        self.device = pick_device(o.device)
        self.scheme = o.scheme
        if self.scheme not in SCHEMES:
            raise SceneError(f"fast.scheme = {self.scheme!r}: use one of {', '.join(SCHEMES)}")
        self.substeps = int(o.substeps) if o.substeps else default_substeps(models, self.scheme)
        self.options = o = dataclasses.replace(o, device=self.device, substeps=self.substeps)
        self.models = models
        self.batch = len(models)
        self.n = n = m.node_count
        self.nb = nb = m.body_count
        B = self.batch
        self.N = B * n
        self.total = B * (n + nb)
        self.h = m.dt / self.substeps
        self.cg_iterations = int(o.cg_iterations or max(auto_cg_iterations(mm, self.h) for mm in models))
        self.speed_floor = self._floor(1.0)
        """[m/s] a node moving one float32 step of its displacement per substep: the settle test's speed
        threshold is never below this (5e-5 m/s for displacements under 1 m at h = 5 ms); updated every step."""
        self.force_floor = 0.0
        """[N] four float32 steps of the largest displacement across the stiffest contact: the settle test's force
        threshold is never below this (0.023 N on the paper's 10x10 sheet, whose cube falls 2.9 m onto a
        4.9e4 N/m contact); updated with speed_floor."""
        self._build_arrays(models)
        self._fp_saved = self.wp.zeros(1, dtype=int, device=self.device)
        self._graph = None
        self._host_state: State | None = None
        self.time = 0.0
        self.steps = 0

    # ------------------------------------------------------------------ set-up
    def _registered_setup(self, models, cat, arr):
        """Each registered law's kernel and parameters; refuses a law the fast solver cannot run."""
        from . import registered

        out = []
        for law, first, count, members in self.registered:
            if law.fast is None:
                raise SceneError(f"links.law = {law.name!r} has no Warp function (Law.fast): it runs on the native "
                                 "solver only; use --solver native, or register the law with one")
            if law.angular_drive:
                raise SceneError(f"links.law = {law.name!r} has an angular drive, which the fast solver runs for "
                                 "the built-in configurable law only; use --solver native")
            columns = [cat(lambda mm, f=p_.field: getattr(mm, f))[members] for p_ in law.parameters]
            values = np.stack(columns, axis=1) if columns else np.zeros((count, 1))
            p = self.wp.array(np.ascontiguousarray(values, dtype=np.float32), dtype=float, device=self.device)
            out.append((law, first, count, p, registered.kernel(law)))
        self.registered = out

    def _build_arrays(self, models):
        wp = self.wp
        B, n, nb = self.batch, self.n, self.nb
        dev = self.device

        def cat(get):
            return np.concatenate([get(mm) for mm in models])

        def arr(values, dtype):
            scalar = np.int32 if dtype is wp.int32 else np.float32
            return wp.array(np.ascontiguousarray(values, dtype=scalar), dtype=dtype, device=dev)

        f32 = wp.float32
        dyn = [mm.body_motion == Motion.DYNAMIC for mm in models]
        # per body, nodes of every scene first and then the bodies of every scene
        node_part = lambda get: cat(get)  # noqa: E731
        mass = np.concatenate([node_part(lambda mm: mm.node_mass),
                               cat(lambda mm: np.where(mm.body_motion == Motion.DYNAMIC, mm.body_mass, 1.0))])
        inertia = np.concatenate([np.repeat(cat(lambda mm: mm.node_inertia)[:, None], 3, 1),
                                  cat(lambda mm: np.where((mm.body_motion == Motion.DYNAMIC)[:, None], mm.body_inertia,
                                                          1.0))])
        lock = np.concatenate([cat(lambda mm: mm.node_lock),
                               cat(lambda mm: mm.body_lock | (mm.body_motion != Motion.DYNAMIC)[:, None])])
        free_t = (~lock[:, :3]).astype(f32)
        free_r = (~lock[:, 3:]).astype(f32)
        spin = (free_r.sum(axis=1) > 0).astype(np.int32)
        motion = np.concatenate([np.full(B * n, int(Motion.DYNAMIC)), cat(lambda mm: mm.body_motion)]).astype(np.int32)
        grav = []
        for mm in models:
            w = np.where(mm.node_gravity[:, None], mm.node_mass[:, None] * mm.gravity, 0.0) + mm.node_force
            grav.append(w)
        for mm, d in zip(models, dyn):
            grav.append(np.where((mm.body_gravity & d)[:, None], np.where(d, mm.body_mass, 0.0)[:, None] * mm.gravity,
                                 0.0))
        weight = np.concatenate(grav)
        drag = np.concatenate([cat(lambda mm: mm.node_drag), cat(lambda mm: mm.body_drag)])
        ang_drag = np.concatenate([cat(lambda mm: mm.node_angular_drag), cat(lambda mm: mm.body_angular_drag)])
        lever = np.concatenate([cat(lambda mm: np.where(mm.node_radius > 0, mm.node_radius, mm.topology.spacing)),
                                cat(lambda mm: np.maximum(np.max(mm.body_half_extents, axis=1), 1e-12))])
        self._spin = spin
        self._free_t = free_t
        self._motion = motion
        self.a_mass, self.a_inertia = arr(mass, f32), arr(inertia, wp.vec3)
        self.a_free_t, self.a_free_r = arr(free_t, wp.vec3), arr(free_r, wp.vec3)
        self.a_spin, self.a_motion = arr(spin, wp.int32), arr(motion, wp.int32)
        tfree = ((free_t.sum(axis=1) > 0) & (motion == int(Motion.DYNAMIC))).astype(np.int32)
        self.a_translates = arr(tfree, wp.int32)
        self.a_weight = arr(weight, wp.vec3)
        self.a_drag, self.a_ang_drag = arr(drag, f32), arr(ang_drag, f32)
        self.a_lever = arr(lever, f32)

        # links, node indices offset scene by scene, grouped by split pass: distance and anchor links
        # (radial.py), then ConfigurableJoints (configurable.py), each group laid out in runs (split.layout)
        # and last the links of laws registered outside the library, law by law (registered.py)
        law = cat(lambda mm: mm.link_law).astype(np.int32)
        all_ends = np.concatenate([mm.link_ends + r * n for r, mm in enumerate(models)]).astype(np.int64)
        cj = law == int(LinkLaw.CONFIGURABLE)
        builtin = law < len(LinkLaw)
        if self.options.split_passes:
            from .vectorized.split import layout

            on_cpu = wp.get_device(dev).is_cpu
            groups_ = []
            for members in (np.flatnonzero(~cj & builtin), np.flatnonzero(cj)):
                slot_link, sa, sb, segments = layout(all_ends[members, 0], all_ends[members, 1],
                                                     self.options.min_run if on_cpu else None)
                groups_.append((np.where(slot_link >= 0, members[np.maximum(slot_link, 0)], -1), sa, sb, segments))
            order = np.concatenate([g[0] for g in groups_])
            ends = np.stack([np.concatenate([g[1] for g in groups_]), np.concatenate([g[2] for g in groups_])], axis=1)
        else:
            order = np.flatnonzero(builtin)
            ends = all_ends[order]
        self.L_builtin = order.size
        """links from 0 to L_builtin are of the built-in laws; the rest, of registered laws (self.registered)"""
        self.registered = []
        """(law, first link, link count, its parameters (count, P) on the device) per registered law"""
        for code in np.unique(law[~builtin]):
            members = np.flatnonzero(law == code)
            self.registered.append((links.law(int(code)), order.size, members.size, members))
            order = np.concatenate([order, members])
            ends = np.concatenate([ends, all_ends[members]])
        ends = ends.astype(np.int32)
        dummy = order < 0
        self.link_order = order
        """The solver's link e is the batch's link link_order[e] (the scenes' links one after another), or a dummy
        link (-1: no stiffness, no damping) that keeps a run of split.layout going across a gap."""
        real = np.maximum(order, 0)
        per_link = lambda get: cat(get)[real]  # noqa: E731
        law = law[real]
        upper = per_link(lambda mm: mm.link_max_distance + mm.link_tolerance)
        lower = per_link(lambda mm: mm.link_min_distance - mm.link_tolerance)
        X0_nodes = cat(lambda mm: mm.node_position)
        base = X0_nodes[ends[:, 0]] - X0_nodes[ends[:, 1]]
        zero = lambda values: np.where(dummy, 0.0, values)  # noqa: E731
        k, c = zero(per_link(lambda mm: mm.link_stiffness)), zero(per_link(lambda mm: mm.link_damping))
        rest, offset = per_link(lambda mm: mm.link_rest_length), per_link(lambda mm: mm.link_rest_offset)
        limit = per_link(lambda mm: mm.link_limit)
        k_lim = zero(per_link(lambda mm: mm.link_limit_stiffness))
        c_lim = zero(per_link(lambda mm: mm.link_limit_damping))
        k_ang = zero(per_link(lambda mm: mm.link_angular_stiffness))
        c_ang = zero(per_link(lambda mm: mm.link_angular_damping))
        self.L = ends.shape[0]
        self.l_a, self.l_b = arr(ends[:, 0], wp.int32), arr(ends[:, 1], wp.int32)
        self.l_law = arr(law, wp.int32)
        self.l_k, self.l_c = arr(k, f32), arr(c, f32)
        self.l_rest = arr(rest, f32)
        self.l_off = arr(offset, wp.vec3)
        self.l_base = arr(base, wp.vec3)
        self.l_lower, self.l_upper = arr(lower, f32), arr(upper, f32)
        self.l_limit = arr(limit, f32)
        self.l_limit_k, self.l_limit_c = arr(k_lim, f32), arr(c_lim, f32)
        self.l_angular_k, self.l_angular_c = arr(k_ang, f32), arr(c_ang, f32)
        self.passes = []
        """split.SplitPass per group of links (radial.py's, configurable.py's), or none: all in forces.links"""
        if self.options.split_passes and self.L:
            from .vectorized import configurable, radial
            from .vectorized.split import SplitPass

            a_, b_ = ends[:, 0], ends[:, 1]
            distance = law == int(LinkLaw.DISTANCE)
            turning = ~distance & (spin[b_] != 0) & ~dummy
            groups = np.maximum(tfree[a_] + tfree[b_] + turning, 1).astype(np.float32)
            arm0 = np.where(distance[:, None], 0.0, offset)  # forces.links: a distance link has no arm
            every_pass = {"ox": arm0[:, 0], "oy": arm0[:, 1], "oz": arm0[:, 2], "bx": base[:, 0], "by": base[:, 1],
                      "bz": base[:, 2], "k": k, "c": c, "groups": groups, "turning": turning}
            angular = (spin[a_] + spin[b_] > 0) & ((k_ang > 0) | (c_ang > 0))
            extra = {"upper": upper, "lower": lower, "rest": rest, "distance": distance, "limit": limit,
                     "k_lim": k_lim, "c_lim": c_lim, "k_ang": k_ang, "c_ang": c_ang, "angular": angular,
                     "spin_groups": np.maximum(spin[a_] + spin[b_], 1)}
            params = {**every_pass, **extra}
            start = 0
            for module, (_, sa, sb, segments) in zip((radial, configurable), groups_):
                end = start + sa.size
                if end > start:
                    self.passes.append(SplitPass(module, start, end - start,
                                                 {name: params[name][start:end] for name in module.PARAMETERS}, dev,
                                                 self.options.cpu_block, segments=segments, ends=(sa, sb)))
                start = end
        self.L_split = sum(p_.count for p_ in self.passes)
        """links from 0 to L_split go through the split passes, those up to L_builtin through forces.links"""
        self._registered_setup(models, cat, arr)

        # contacts: every node against every body of its own scene
        m0 = models[0]
        self.collide = nb > 0 and any(np.any(mm.node_radius > 0) for mm in models)
        fc = m0.contact.friction_combine
        mu_s = np.concatenate([combine(mm.node_friction_static[:, None], mm.body_friction_static[None, :],
                                       fc) for mm in models]) if nb else np.zeros((B * n, 0))
        mu_d = np.concatenate([combine(mm.node_friction_dynamic[:, None], mm.body_friction_dynamic[None, :],
                                       fc) for mm in models]) if nb else np.zeros((B * n, 0))
        nbw = max(nb, 1)
        pad = lambda a_: a_ if nb else np.zeros((B * n, 1))  # noqa: E731
        self.c_radius = arr(cat(lambda mm: mm.node_radius), f32)
        self.c_node_mass = arr(cat(lambda mm: mm.node_mass), f32)
        self.c_mu_hold = arr(pad(np.maximum(mu_s, mu_d)), f32)
        self.c_mu_slide = arr(pad(mu_d), f32)
        e = np.concatenate([combine(mm.node_restitution[:, None], mm.body_restitution[None, :],
                                    m0.contact.restitution_combine) for mm in models]) if nb else np.zeros((B * n, 0))
        self.c_restitution = arr(pad(e), f32)
        # contacts that begin faster than this with a restitution above 0 bounce on native, not here: counted
        self.bounce_speed = float(m0.contact.bounce_threshold) if np.any(e > 0) else 3.0e38
        self.c_bounces = wp.zeros(1, dtype=wp.int32, device=dev)
        shape = np.concatenate([np.zeros(B * n, np.int32), cat(lambda mm: mm.body_shape).astype(np.int32)])
        half = np.concatenate([np.zeros((B * n, 3)), cat(lambda mm: mm.body_half_extents)])
        normal = np.concatenate([np.zeros((B * n, 3)), cat(lambda mm: mm.body_normal)])
        self.c_shape, self.c_half, self.c_normal = arr(shape, wp.int32), arr(half, wp.vec3), arr(normal, wp.vec3)
        # flat.near_body's reach of each (body, node) pair of a scene, squared, with a margin over closest()'s
        # own tests (a box's bounding sphere, a sphere's surface); planes reach everywhere
        radius_n = cat(lambda mm: mm.node_radius)
        reach2 = np.full((max(nb, 1), B * n), np.inf)
        for r, mm in enumerate(models):
            rs = radius_n[r * n:(r + 1) * n]
            for jl in range(nb):
                hb = mm.body_half_extents[jl]
                if mm.body_shape[jl] == 0:  # a box
                    reach2[jl, r * n:(r + 1) * n] = NEAR_MARGIN * 2.0 * (float(hb @ hb) + rs * rs)
                elif mm.body_shape[jl] == 1:  # a sphere
                    reach2[jl, r * n:(r + 1) * n] = NEAR_MARGIN * (rs + hb[0]) ** 2
        self.c_reach2 = wp.array(np.minimum(reach2, 3.0e38).astype(np.float32), dtype=float, device=dev)
        self.c_near = wp.ones((max(nb, 1), B * n), dtype=float, device=dev)
        self._near_views: dict = {}
        self.k_contact = arr([mm.contact_stiffness for mm in models], f32)  # per scene: its default follows its load
        self._stiffest = float(max(max(mm.contact_stiffness for mm in models),
                                   max(float(mm.link_stiffness.max(initial=0.0)) for mm in models)))
        """[N/m] the stiffest contact or link of the batch (the settle test's force floor), kept on the host:
        read from the device it was a copy and a wait each step on a GPU"""
        if any(mm.contact != m0.contact for mm in models[1:]):
            raise SceneError("a batch needs one [contact] table (damping ratio, slip speed, combine rules) in all its "
                             "scenes")
        self.damping_ratio = float(m0.contact.damping_ratio)
        self.slip_speed = float(m0.contact.slip_speed)
        self.skin = 1e-3  # the native solver's contact onset, a fraction of the node radius
        zeros2 = lambda dtype: wp.zeros((B * n, nbw), dtype=dtype, device=dev)  # noqa: E731
        self.p_spring, self.p_normal, self.p_point = zeros2(wp.vec3), zeros2(wp.vec3), zeros2(wp.vec3)
        self.p_force, self.p_depth = zeros2(float), zeros2(float)
        self.p_S = zeros2(wp.mat33)
        self.cg_direction = wp.zeros(self.L, dtype=wp.vec3, device=dev)
        self.cg_scales = wp.zeros(self.L, dtype=wp.vec3, device=dev)
        self.cg_arm = wp.zeros(self.L, dtype=wp.vec3, device=dev)
        # the scene of the batch each node or body belongs to
        self.a_scene = arr(np.concatenate([np.repeat(np.arange(B), n), np.repeat(np.arange(B), nb)]), wp.int32)
        self.cg = _CGArrays(wp, B * (n + nb), dev, B) if self.scheme == "cg" else None
        self._cg_links = None
        self._build_self_contacts(models)

        # state and scratch
        tot = self.total
        for name, dtype in (("x", wp.vec3), ("q", wp.quat), ("v", wp.vec3), ("w", wp.vec3), ("xp", wp.vec3),
                            ("qp", wp.quat), ("contact", wp.vec3), ("friction", wp.vec3)):
            setattr(self, name, wp.zeros(tot, dtype=dtype, device=dev))
        # the accumulators, component by component (common.VS, common.SS): forces and torques, and the
        # diagonal blocks' six upper entries
        self.F, self.T = (wp.zeros((3, tot), dtype=float, device=dev) for _ in range(2))
        self.Dt, self.Dr = (wp.zeros((6, tot), dtype=float, device=dev) for _ in range(2))
        self.fused_a_side = self.rows = None
        """a second set of the four for split.py's runs, or None: link_run adds node a's side here, and _links
        adds the set into F, T, Dt, Dr (flat.merge, which clears it again)"""
        self._merges = []
        """(flat view of an accumulator, flat view of its part) for each accumulator a run's link_run writes"""
        o = self.options
        if o.fused_runs and self.N <= o.fused_max_nodes and any(p_.has_runs for p_ in self.passes):
            from .vectorized.split import view

            accs = {"F": self.F, "T": self.T, "Dt": self.Dt, "Dr": self.Dr}
            parts = {name: wp.zeros(acc.shape, dtype=float, device=dev) for name, acc in accs.items()}
            self.fused_a_side = tuple(parts.values())
            written = {name for p_ in self.passes if p_.has_runs for name in p_.module.A_SIDE}
            self._merges = [(view(accs[name], *accs[name].shape), view(parts[name], *accs[name].shape))
                            for name in accs if name in written]
            self.rows = tuple(wp.zeros((width, tot), dtype=float, device=dev) for width in (3, 4, 3, 3))
            """the state link_run reads, component by component: x, q, v, w as (3|4, total) arrays"""
            self._row_views = [arr[c] for arr in self.rows for c in range(arr.shape[0])]
            self._state_views: dict = {}
        self.norms = wp.zeros((B, 2), dtype=float, device=dev)
        self.speed = wp.zeros(1, dtype=float, device=dev)
        self._node_update = None
        self._predict = None
        if self.options.flat_kernels:
            from .vectorized.split import view

            N = self.N  # the nodes come first in every per-body array; their inertia is a sphere's
            self._predict = [view(self.x, tot, 3), view(self.q, tot, 4), view(self.v, tot, 3), view(self.w, tot, 3),
                             self.h, view(self.xp, tot, 3), view(self.qp, tot, 4)]
            """flat.predict's arguments: flat float views of the state and the predicted state"""
            if N:
                rows = [inertia[:N, 0], *free_t[:N].T, *free_r[:N].T, *weight[:N].T]
                self._node_rows = [arr(np.ascontiguousarray(row), f32) for row in rows]
                """the nodes' fixed parameters as rows: the sphere's moment of inertia, the free axes, the weight"""
            if self.scheme == "jacobi" and N:
                self._node_update = [self.a_mass, *self._node_rows, self.a_drag, self.a_ang_drag, self.a_spin,
                                     *(acc[c] for acc in (self.F, self.T, self.Dt,
                                                          self.Dr) for c in range(acc.shape[0])),
                                     self.h, view(self.x, N, 3), view(self.q, N, 4), view(self.v, N, 3), view(self.w, N,
                                         3)]
                """flat.update_nodes' arguments: rows of the nodes' fixed parameters (inertia, free axes, weight) and
                of the accumulators, and flat float views of the nodes' part of the state"""
        measured = cat(lambda mm: ~mm.node_frozen).astype(np.int32)
        self.a_measured = arr(measured, wp.int32)
        self._X0 = np.concatenate([cat(lambda mm: mm.node_position), cat(lambda mm: mm.body_position)])
        self.x0 = arr(self._X0, wp.vec3)  # the state's x are displacements from these (float32 round-off)
        self.metric_out = wp.zeros((B, 3), dtype=float, device=dev)
        moves = np.concatenate([(free_t[: B * n].sum(axis=1) > 0),
                                motion[B * n:] == int(Motion.DYNAMIC)]).astype(np.int32)
        moves[B * n:] &= (free_t[B * n:].sum(axis=1) > 0)
        self.a_moves = arr(moves, wp.int32)
        # material elements (hinges, areas, volumes), node indices offset scene by scene
        self.elements = []
        for kind_id, kind in enumerate(("hinge", "area", "volume")):
            nodes = [getattr(mm, f"{kind}_nodes") for mm in models]
            if nodes[0].shape[0] == 0:
                continue
            if any(x.shape != nodes[0].shape for x in nodes):
                raise SceneError(f"a batch needs the same {kind} elements in every scene")
            idx = np.concatenate([x + r * n for r, x in enumerate(nodes)]).astype(np.int32)
            self.elements.append((kind_id, wp.array(idx, dtype=wp.int32, device=dev),
                                  arr(cat(lambda mm: getattr(mm, f"{kind}_stiffness")), f32),
                                  arr(cat(lambda mm: getattr(mm, f"{kind}_damping")), f32),
                                  arr(cat(lambda mm: getattr(mm, f"{kind}_rest")), f32),
                                  wp.zeros((idx.shape[0], 4), dtype=wp.vec3, device=dev),
                                  wp.zeros(idx.shape[0], dtype=float, device=dev)))
        self._kinematic = [(r, j) for r,
                           mm in enumerate(models) for j in np.flatnonzero(mm.body_motion == Motion.KINEMATIC)]
        if self._kinematic:  # their poses, computed on the host each step, go up in these (a few values, not the state)
            k = len(self._kinematic)
            self.k_index = arr([B * n + r * nb + j for r, j in self._kinematic], wp.int32)
            self.k_x, self.k_v, self.k_w = (wp.zeros(k, dtype=wp.vec3, device=dev) for _ in range(3))
            self.k_q = wp.zeros(k, dtype=wp.quat, device=dev)
        self.load(State.initial(models[0]) if B == 1 else None)

    def _build_self_contacts(self, models):
        """Node-node contact: a hash grid of the node spheres (grouped by scene) and the pair store for CG."""
        wp = self.wp
        from . import contacts

        m0 = models[0]
        radius = np.concatenate([mm.node_radius for mm in models])
        self.self_collide = bool(m0.contact.self_collision) and bool(np.any(radius > 0))
        self.self_overflow_warned = False
        self.bounce_warned = False
        if not self.self_collide:
            return
        dev, N = self.device, self.N
        self.s_reach = float(2.0 * radius.max())
        self.s_grid = wp.HashGrid(128, 128, 128, device=dev)
        self.s_grid.reserve(N, with_groups=True)
        self.s_points = wp.zeros(N, dtype=wp.vec3, device=dev)
        self.s_groups = wp.array(np.repeat(np.arange(self.batch), self.n).astype(np.int32), dtype=wp.int32, device=dev)
        f32 = lambda get: wp.array(np.concatenate([get(mm) for mm in models]).astype(np.float32), dtype=float,
                                   device=dev)  # noqa: E731
        self.s_mu_static = f32(lambda mm: mm.node_friction_static)
        self.s_mu_dynamic = f32(lambda mm: mm.node_friction_dynamic)
        self.s_rule = contacts.COMBINE_RULES.index(m0.contact.friction_combine)
        slots = SELF_SLOTS if self.scheme == "cg" else 1
        self.s_pair_j = wp.zeros((N, slots), dtype=wp.int32, device=dev)
        self.s_pair_S = wp.zeros((N, slots), dtype=wp.mat33, device=dev)
        self.s_arm_i = wp.zeros((N, slots), dtype=wp.vec3, device=dev)
        self.s_arm_j = wp.zeros((N, slots), dtype=wp.vec3, device=dev)
        self.s_count = wp.zeros(N, dtype=wp.int32, device=dev)
        self.s_overflow = wp.zeros(1, dtype=wp.int32, device=dev)

    # ------------------------------------------------------------------ state in and out
    def load(self, s: State | list[State] | None) -> None:
        """Put a state (or one per scene of a batch; None: the initial states) on the device."""
        states = [State.initial(mm) for mm in self.models] if s is None else ([s] if isinstance(s, State) else list(s))
        X = np.concatenate([st.positions for st in states] + [st.body_positions for st in states])
        Q = np.concatenate([st.rotations for st in states] + [st.body_rotations for st in states])
        V = np.concatenate([st.velocities for st in states] + [st.body_velocities for st in states])
        W = np.concatenate([st.angular_velocities for st in states] + [st.body_angular_velocities for st in states])
        self.x.assign((X - self._X0).astype(np.float32))
        self.q.assign(Q[:, [1, 2, 3, 0]].astype(np.float32))  # Warp quaternions are (x, y, z, w)
        self.v.assign(V.astype(np.float32))
        self.w.assign(W.astype(np.float32))
        self.time = states[0].time
        self.steps = states[0].step
        self._host_state = None

    def positions(self) -> np.ndarray:
        """[m] every node's and body's position, (batch x nodes then batch x bodies, 3), copied to the host: the
        cheapest read of the state (states() also copies velocities, rotations and forces)."""
        return self._X0 + self.x.numpy().astype(float)

    def states(self) -> list[State]:
        """One State per scene of the batch, copied to the host (float64 arrays)."""
        n, nb, B = self.n, self.nb, self.batch
        X, Q = self.positions(), self.q.numpy().astype(float)[:, [3, 0, 1, 2]]
        V, W = self.v.numpy().astype(float), self.w.numpy().astype(float)
        C, Fr = self.contact.numpy().astype(float), self.friction.numpy().astype(float)
        reach = float(np.abs(X - self._X0).max(initial=0.0))
        count = int(self.c_bounces.numpy()[0]) if self.collide and not self.bounce_warned else 0
        if count > 0:
            self.bounce_warned = True
            warnings.warn(f"{count} contact{'s' if count != 1 else ''} began faster than contact.bounce_threshold "
                          f"({self.bounce_speed:g} m/s) with a restitution above 0: the native solver bounces them, "
                          "the fast solver, whose contacts are damped penalties, does not; run --solver native for "
                          "the bounce", RuntimeWarning, stacklevel=2)
        if self.self_collide and not self.self_overflow_warned and int(self.s_overflow.numpy()[0]) > 0:
            self.self_overflow_warned = True
            warnings.warn(f"some nodes touched more than {SELF_SLOTS} others: the CG scheme's matrix left those "
                          "self-contacts out (their forces still act); node spheres overlap deeply, so check "
                          "mesh.nodes.radius against the spacing or raise contact.stiffness", RuntimeWarning,
                          stacklevel=2)
        self.speed_floor = self._floor(reach)
        self.force_floor = self._force_floor(reach)
        out = []
        for r in range(B):
            ns, bs = slice(r * n, (r + 1) * n), slice(B * n + r * nb, B * n + (r + 1) * nb)
            out.append(State(time=self.time, step=self.steps, positions=X[ns], velocities=V[ns], rotations=Q[ns],
                             angular_velocities=W[ns], body_positions=X[bs], body_rotations=Q[bs],
                             body_velocities=V[bs], body_angular_velocities=W[bs], body_contact_force=C[bs],
                             node_contact_force=C[ns], body_friction_force=Fr[bs]))
        return out

    # ------------------------------------------------------------------ kernels
    def _links(self, x, q, moving: float, store: bool = False, rows_made: bool = False):
        """Clear the accumulators, then links and material elements; store = True: the CG scheme's pass
        (exact diagonal blocks, each element's blocks kept for A p). rows_made: self.rows hold x, q, v, w
        already (flat.predict_rows made them for x = xp, q = qp)."""
        wp = self.wp
        from . import forces

        majorant = 0.0 if store else 1.0
        for acc in (self.F, self.T, self.Dt, self.Dr):
            acc.zero_()  # a memset, in the captured graph as well
        parts = None if store else self.fused_a_side
        if parts is not None and not rows_made:
            from .vectorized.flat import rows
            from .vectorized.split import view

            key = (x.ptr, q.ptr)
            if key not in self._state_views:  # flat views of the state the pass reads, made once
                tot = self.total
                self._state_views[key] = [view(x, tot, 3), view(q, tot, 4), view(self.v, tot, 3), view(self.w, tot, 3)]
            wp.launch(rows, self.total, [*self._state_views[key], *self._row_views], device=self.device)
        for split_pass in self.passes:
            split_pass.launch(self.l_a, self.l_b, x, q, self.v, self.w, self.h, moving, majorant, self.F, self.T,
                              self.Dt, self.Dr, store, self.cg_direction, self.cg_scales, self.cg_arm, self.device,
                              parts=parts, rows=self.rows)
        if parts is not None:
            from .vectorized.flat import merge

            for total, part in self._merges:
                wp.launch(merge, total.shape[0], [total, part], device=self.device)
        for law, first, count, p, kernel in self.registered:
            wp.launch(kernel, count, [self.l_a, self.l_b, self.l_k, self.l_c, p, int(law.anchored), self.l_off,
                                      self.l_base, self.a_spin, self.a_translates, x, q, self.v, self.w, self.h, moving,
                                      majorant, self.F, self.T, self.Dt, self.Dr, int(store), self.cg_direction,
                                      self.cg_scales, self.cg_arm, first], device=self.device)
        if self.L_builtin > self.L_split:
            wp.launch(forces.links, self.L_builtin - self.L_split,
                           [self.l_a, self.l_b, self.l_law, self.l_k, self.l_c, self.l_rest, self.l_off, self.l_base,
                            self.l_lower, self.l_upper, self.l_limit, self.l_limit_k, self.l_limit_c,
                            self.l_angular_k, self.l_angular_c, self.a_spin, self.a_translates, x, q, self.v, self.w,
                            self.h, moving, majorant, self.F, self.T, self.Dt, self.Dr, int(store),
                            self.cg_direction, self.cg_scales, self.cg_arm, self.L_split], device=self.device)
        for kind_id, nodes, c, d, rest, st_g, st_c in self.elements:
            wp.launch(forces.elements, nodes.shape[0], [kind_id, nodes, c, d, rest, self.a_translates, self.x0, x,
                                                        self.v, self.h, moving, majorant, self.F, self.Dt, int(store),
                                                        st_g, st_c],
                           device=self.device)

    def _contacts(self, xn, xb, qb, moving: float, side: int, store: bool = False, report: float | None = None,
                  current: tuple | None = None):
        """Node-body contacts (side: see contacts.contacts), and node-node ones where side is not 1; `report` of their
        forces goes into the step's reported contact forces (default: 1 / substeps)."""
        from . import contacts

        report = 1.0 / self.substeps if report is None else report
        if self.self_collide and side != 1:
            self._self_contacts(xn, moving, store, report)
        if not self.collide:
            return
        use_near = int(self.options.flat_kernels and self.wp.get_device(self.device).is_cpu)
        if use_near:
            self._mark_near(xn, xb)
        self.wp.launch(contacts.contacts, self.N * self.nb,
                              [self.N, self.nb, self.a_scene, self.c_radius, self.c_node_mass, self.a_spin,
                               self.c_shape, self.c_half, self.c_normal, self.c_mu_hold, self.c_mu_slide,
                               self.k_contact, self.damping_ratio, self.skin, self.slip_speed, self.x0, xn, xb, qb,
                               self.v, self.w, self.h, moving, side, 0.0 if store else 1.0, int(store), self.p_S,
                               self.p_spring, self.p_normal, self.p_force, self.p_point, self.p_depth, self.F, self.T,
                               self.Dt, self.Dr, self.contact, self.friction, report, self.c_near, use_near,
                               self.a_mass, self.a_moves, *(current or (xb, qb)),
                               int(current is not None), self.c_restitution, self.bounce_speed, self.c_bounces],
                       device=self.device)

    def _mark_near(self, xn, xb):
        """flat.near_body for every body of every scene: which nodes contacts.contacts needs to look at."""
        from .vectorized.flat import near_body
        from .vectorized.split import view

        key = (xn.ptr, xb.ptr)
        if key not in self._near_views:
            n, nb = self.n, self.nb
            fx0, fxn, fxb = (view(a, a.shape[0], 3) for a in (self.x0, xn, xb))
            launches = []
            for r in range(self.batch):
                for jl in range(nb):
                    launches.append([fx0[3 * r * n:], fxn[3 * r * n:], fx0, fxb, self.N + r * nb + jl,
                                     self.c_reach2[jl][r * n:], self.c_near[jl][r * n:]])
            self._near_views[key] = (fx0, fxn, fxb, launches)
        for args in self._near_views[key][3]:
            self.wp.launch(near_body, self.n, args, device=self.device)

    def _self_contacts(self, xn, moving: float, store: bool, report: float):
        from . import contacts

        wp, dev, N = self.wp, self.device, self.N
        wp.launch(contacts.absolute, N, [self.x0, xn, self.s_points], device=dev)
        self.s_grid.build(self.s_points, self.s_reach, groups=self.s_groups)
        wp.launch(contacts.self_contacts, N,
                         [self.s_grid.id, self.s_points, self.s_groups, self.s_reach, self.n, self.c_radius,
                          self.c_node_mass, self.a_spin, self.a_translates, self.s_mu_static, self.s_mu_dynamic,
                          self.s_rule, self.k_contact, self.damping_ratio, self.skin, self.slip_speed, self.x0, xn,
                          self.v, self.w, self.h, moving, 0.0 if store else 1.0, int(store), self.s_pair_j,
                          self.s_pair_S, self.s_arm_i, self.s_arm_j, self.s_count, self.s_overflow, self.F, self.T,
                          self.Dt, self.Dr, self.contact, report],
                         device=dev)

    def _cg_substep(self):
        """One backward Euler step by preconditioned CG (cg.py), then the friction springs."""
        wp = self.wp
        from . import cg

        dev, tot = self.device, self.total
        c = self.cg
        self._predict_all()
        self._links(self.xp, self.qp, 1.0, store=True)
        self._contacts(self.xp, self.xp, self.qp, 1.0, 2, store=True, current=(self.x, self.q))
        masks = [self.a_free_t, self.a_free_r, self.a_motion, self.a_spin]
        flat = self._cg_flat_launches()
        if flat is not None:
            from .vectorized import cgnodes

            nodes_t, nodes_r, bodies, first, flat = flat[0], flat[1], flat[2], flat[3], flat[4:]
            c.xt.zero_()
            c.xr.zero_()
            if self.N:
                wp.launch(cgnodes.setup_nodes_t, self.N, nodes_t, device=dev)
                wp.launch(cgnodes.setup_nodes_r, self.N, nodes_r, device=dev)
            if tot > self.N:
                wp.launch(cgnodes.setup_bodies, tot - self.N, bodies, device=dev)
            wp.launch(cgnodes.reduce_sum, self.batch, [*first, 0], device=dev)
        else:
            wp.launch(cg.cg_setup, tot, [self.a_mass, self.a_inertia, self.a_free_t, self.a_free_r, self.a_weight,
                                         self.a_drag, self.a_ang_drag, self.a_motion, self.a_spin, self.F, self.T,
                                         self.Dt, self.Dr, self.h, self.qp, self.v, self.w, c.Mt, c.Mr, c.Pt, c.Pr,
                                         c.rt, c.rr, c.xt, c.xr], device=dev)
            c.s.zero_()
            wp.launch(cg.cg_precondition, tot, [c.Pt, c.Pr, *masks, c.rt, c.rr, c.zt, c.zr, self.a_scene, c.s, 0],
                      device=dev)
            wp.copy(c.pt, c.zt)
            wp.copy(c.pr, c.zr)
            wp.launch(cg.cg_matvec_diag, tot, [c.Mt, c.Mr, c.pt, c.pr, c.yt, c.yr], device=dev)
        runs = int(any(kernel is not cg.cg_matvec_links for kernel, _, _ in self._cg_link_launches()))
        for k in range(self.cg_iterations):  # y = M p on entry: cg_direction leaves it
            old, fresh, spare = cg.rz_slots(k)
            for kernel, dim, args in self._cg_link_launches():
                wp.launch(kernel, dim, args, device=dev)
            if self.collide:
                wp.launch(cg.cg_matvec_contacts, self.N * self.nb,
                           [self.N, self.nb, self.a_scene, self.c_radius, self.p_normal, self.p_force, self.p_point,
                            self.p_depth, self.p_S,
                            c.pt, c.pr, c.yt, c.yr], device=dev)
            if self.self_collide:
                wp.launch(cg.cg_matvec_self, self.N, [self.s_pair_j, self.s_pair_S, self.s_arm_i, self.s_arm_j,
                                                      self.s_count, c.pt, c.pr, c.yt, c.yr], device=dev)
            for kind_id, nodes, _, _, _, st_g, st_c in self.elements:
                wp.launch(cg.cg_matvec_elements, nodes.shape[0], [kind_id, nodes, st_g, st_c, c.pt, c.yt], device=dev)
            if flat is not None:
                dot, alpha, advance, beta, direction = flat
                wp.launch(cgnodes.dot, tot, dot, device=dev)
                wp.launch(cgnodes.reduce_alpha, self.batch, [*alpha, old, cg.PAP, c.coef], device=dev)
                wp.launch(cgnodes.advance, tot, advance, device=dev)
                wp.launch(cgnodes.reduce_beta, self.batch, [*beta, old, fresh, c.coef], device=dev)
                if k + 1 < self.cg_iterations:
                    wp.launch(cgnodes.direction, tot, direction, device=dev)
                continue
            wp.launch(cg.cg_dot, tot, [*masks, c.pt, c.pr, c.yt, c.yr, c.sides, runs, self.a_scene, c.s, cg.PAP],
                      device=dev)
            wp.launch(cg.cg_advance, tot, [c.Pt, c.Pr, *masks, self.a_scene, c.s, old, fresh, c.pt, c.pr, c.yt, c.yr,
                                           c.xt, c.xr, c.rt, c.rr, c.zt, c.zr], device=dev)
            if k + 1 < self.cg_iterations:  # the last iteration's direction would go unused
                wp.launch(cg.cg_direction, tot, [self.batch, self.a_scene, c.s, old, fresh, spare, c.Mt, c.Mr, c.zt,
                                                 c.zr, c.pt, c.pr, c.yt, c.yr], device=dev)
        if self.collide:
            wp.launch(cg.cg_contact_applied, self.N * self.nb,
                       [self.N, self.nb, self.a_scene, self.c_radius, self.p_normal, self.p_force, self.p_point,
                        self.p_depth, self.p_S, self.h, c.xt, c.xr, self.contact, self.friction,
                        1.0 / self.substeps], device=dev)
        wp.launch(cg.cg_apply, tot, [self.a_motion, self.a_spin, c.xt, c.xr, self.h, self.x, self.q, self.v, self.w],
                   device=dev)
        self._friction_update()

    def _cg_flat_launches(self):
        """The arguments of vectorized/cgnodes' setup_nodes_t, setup_nodes_r, setup_bodies, reduce_sum, dot,
        reduce_alpha, advance, reduce_beta and direction (less the iteration's slots), on the CPU with
        FastOptions.flat_kernels; None: cg.py's kernels. Made once."""
        c = self.cg
        if not (self.options.flat_kernels and self.wp.get_device(self.device).is_cpu):
            return None
        if c.flat is None:
            from .vectorized.cgnodes import ROWS
            from .vectorized.split import view

            wp, tot = self.wp, self.total
            c.rows = wp.zeros((ROWS, tot), dtype=float, device=self.device)
            c.part = wp.zeros(tot, dtype=float, device=self.device)
            c.coef = wp.zeros(tot, dtype=float, device=self.device)
            f = {name: view(getattr(c, name), tot, 3) for name in ("pt", "pr", "yt", "yr", "xt", "xr", "rt", "rr",
                                                                     "zt", "zr")}
            R = [c.rows[k] for k in range(ROWS)]
            rows = lambda acc: [acc[k] for k in range(acc.shape[0])]  # noqa: E731
            J, ft0, ft1, ft2, fr0, fr1, fr2, g0, g1, g2 = self._node_rows if self.N else [None] * 10
            v, w = view(self.v, tot, 3), view(self.w, tot, 3)
            nodes_t = [self.a_mass, self.a_drag, ft0, ft1, ft2, g0, g1, g2, *rows(self.F), *rows(self.Dt), self.h, v,
                       f["rt"], f["zt"], f["pt"], f["yt"], *R[0:6], R[12], c.part]
            nodes_r = [J, self.a_ang_drag, fr0, fr1, fr2, self.a_spin, *rows(self.T), *rows(self.Dr), self.h, w,
                       f["rr"], f["zr"], f["pr"], f["yr"], *R[6:12], *R[13:19], c.part]
            bodies = [self.N, self.a_mass, self.a_inertia, self.a_free_t, self.a_free_r, self.a_weight, self.a_drag,
                      self.a_ang_drag, self.a_motion, self.a_spin, self.F, self.T, self.Dt, self.Dr, self.h, self.qp,
                      self.v, self.w, c.rt, c.rr, c.zt, c.zr, c.pt, c.pr, c.yt, c.yr, c.rows, c.part]
            scenes = [c.part, self.n, self.nb, self.batch, c.s]
            c.flat = (nodes_t, nodes_r, bodies, scenes,
                      [f["pt"], f["pr"], f["yt"], f["yr"], *rows(c.sides), c.part], scenes,
                      [c.coef, f["pt"], f["pr"], f["yt"], f["yr"], f["xt"], f["xr"], f["rt"], f["rr"], *R[0:12],
                       f["zt"], f["zr"], c.part], scenes,
                      [c.coef, f["zt"], f["zr"], f["pt"], f["pr"], R[12], *R[13:19], f["yt"], f["yr"]])
        return c.flat

    def _cg_link_launches(self) -> list:
        """(kernel, threads, arguments) that add the links' J^T S J p into the CG's y: a split pass's run blocks
        through vectorized/matvec.links_run (into the rows cg.sides, which the dot pass adds in), every other range
        of links through cg.cg_matvec_links; made once."""
        if self._cg_links is None:
            from . import cg

            c = self.cg

            def general(first: int, n: int):
                return cg.cg_matvec_links, n, [first, self.l_a, self.l_b, self.cg_direction, self.cg_scales,
                                               self.cg_arm, c.pt, c.pr, c.yt, c.yr]

            plan = []
            if any(p_.has_runs for p_ in self.passes):
                from .vectorized.matvec import links_run
                from .vectorized.split import view

                fp, fw = (view(arr, arr.shape[0], 3) for arr in (c.pt, c.pr))
                sides = [c.sides[k] for k in range(c.sides.shape[0])]
                fu, fs, fa = (view(arr, self.L, 3) for arr in (self.cg_direction, self.cg_scales, self.cg_arm))
                for p_ in self.passes:
                    for first, n, _, _, run in p_.blocks:
                        if run is None:
                            plan.append(general(first, n))
                            continue
                        a0, b0 = run
                        plan.append((links_run, n, [fp[3 * a0:], fp[3 * b0:], fw[3 * a0:], fw[3 * b0:], fu[3 * first:],
                                                    fs[3 * first:], fa[3 * first:], *(row[a0:] for row in sides[:6]),
                                                    *(row[b0:] for row in sides[6:])]))
                rest = self.L_split
            else:
                rest = 0
            if self.L > rest:
                plan.append(general(rest, self.L - rest))
            self._cg_links = plan
        return self._cg_links

    def _friction_update(self):
        from . import contacts

        if self.collide:
            self.wp.launch(contacts.friction_update, self.N * self.nb,
                                  [self.N, self.nb, self.a_scene, self.c_radius, self.c_mu_hold, self.c_mu_slide,
                                   self.k_contact,
                                   self.skin, self.v, self.w, self.h, self.p_normal, self.p_force, self.p_point,
                                   self.p_depth, self.p_spring],
                                  device=self.device)

    def _update(self, start: int, count: int):
        from . import integration

        if count:
            self.wp.launch(integration.update, count,
                           [self.a_mass, self.a_inertia, self.a_free_t, self.a_free_r, self.a_weight, self.a_drag,
                            self.a_ang_drag, self.a_motion, self.a_spin, self.F, self.T, self.Dt, self.Dr, self.h,
                            start, int(start > 0), self.x, self.q, self.v, self.w], device=self.device)

    def _predict_all(self, rows: bool = False) -> bool:
        """xp, qp: where every node and body would be after h at its current velocity; rows = True: and the
        predicted state into self.rows where link_run reads them (flat.predict_rows). -> whether it did."""
        from . import integration

        if rows and self.rows is not None and self._predict is not None:
            from .vectorized.flat import predict_rows

            self.wp.launch(predict_rows, self.total, [*self._predict, *self._row_views], device=self.device)
            return True
        if self._predict is not None:
            from .vectorized.flat import predict

            self.wp.launch(predict, self.total, self._predict, device=self.device)
        else:
            self.wp.launch(integration.predict, self.total, [self.x, self.q, self.v, self.w, self.h, self.xp, self.qp],
                                     device=self.device)
        return False

    def _substep(self):
        """Nodes, then bodies (contacts.contacts explains the order), then the friction springs."""
        wp = self.wp
        dev = self.device
        made = self._predict_all(rows=True)
        self._links(self.xp, self.qp, 1.0, rows_made=made)
        self._contacts(self.xp, self.xp, self.qp, 1.0, 0)
        if self._node_update is not None:
            from .vectorized.flat import update_nodes

            wp.launch(update_nodes, self.N, self._node_update, device=dev)
        else:
            self._update(0, self.N)
        self._contacts(self.x, self.xp, self.qp, 1.0, 1)
        self._update(self.N, self.total - self.N)
        self._friction_update()

    def _one_step(self):
        """The step's substeps; its contact forces are their mean (a step's impulse over dt, as the other solvers):
        each substep's contact pass adds 1 / substeps of its forces."""
        sub = self._cg_substep if self.scheme == "cg" else self._substep
        self.contact.zero_()
        self.friction.zero_()
        for _ in range(self.substeps):
            sub()

    def _set_kinematic(self):
        """Kinematic bodies: pose at the step's start and the velocities that reach the next pose."""
        if not self._kinematic:
            return
        from ... import rotations as rot
        from . import integration

        t0, dt = self.time, self.model.dt
        X, Q, V, W = [], [], [], []
        for r, j in self._kinematic:
            mm = self.models[r]
            path = mm.body_path[j]
            if path is not None:
                x0, q0 = path.pose(t0)
                x1, q1 = path.pose(t0 + dt)
            else:
                x0 = mm.body_position[j] + t0 * mm.body_velocity[j]
                x1 = x0 + dt * mm.body_velocity[j]
                q0 = q1 = mm.body_rotation[j]
            X.append(x0 - self._X0[self.N + r * self.nb + j])
            Q.append(q0[[1, 2, 3, 0]])  # Warp quaternions are (x, y, z, w)
            V.append((x1 - x0) / dt)
            W.append(rot.to_rotation_vector(rot.multiply(q1[None], rot.conjugate(q0[None])))[0] / dt)
        for device_array, values in ((self.k_x, X), (self.k_q, Q), (self.k_v, V), (self.k_w, W)):
            device_array.assign(np.asarray(values, dtype=np.float32))
        self.wp.launch(integration.set_poses, len(self._kinematic),
                       [self.k_index, self.k_x, self.k_q, self.k_v, self.k_w, self.x, self.q, self.v, self.w],
                       device=self.device)

    def advance(self, steps: int = 1) -> None:
        """Run `steps` steps of dt on the device without copying the state back (benchmarks, batches).

        On the CPU, subnormal floats are flushed to zero while the steps run, and the caller's
        floating-point mode is put back afterwards, whatever happens (common.flush_subnormals).
        """
        wp = self.wp
        from . import common

        cpu = self.device == "cpu" and self.options.flush_subnormals
        if cpu:
            wp.launch(common.flush_subnormals, 1, [self._fp_saved], device=self.device)
        try:
            for _ in range(steps):
                self._set_kinematic()
                if self._graph is None and self._can_capture():
                    self._capture()
                if self._graph is not None:
                    wp.capture_launch(self._graph)
                else:
                    self._one_step()
                self._finish_step()
        finally:
            if cpu:
                wp.launch(common.restore_subnormals, 1, [self._fp_saved], device=self.device)
            self._host_state = None

    def _capture(self):
        """Record one step's launches as a graph; the state is restored afterwards (CPU capture runs them)."""
        from . import cg, common, contacts, forces, integration, metrics

        wp = self.wp
        for stage in (common, integration, forces, contacts, cg, metrics):
            wp.load_module(stage, device=self.device)  # compile before capture
        keep = [(a, wp.clone(a)) for a in (self.x, self.q, self.v, self.w, self.p_spring, self.p_force)]
        with wp.ScopedCapture(device=self.device) as cap:
            self._one_step()
        self._graph = cap.graph
        for a, saved in keep:
            wp.copy(a, saved)

    def _can_capture(self) -> bool:
        """CUDA graphs, and CPU capture where this Warp version has it; kinematic bodies re-upload each step."""
        return hasattr(self.wp, "ScopedCapture") and (self.device != "cpu" or hasattr(self.wp, "capture_launch"))

    def _finish_step(self):
        self.time += self.model.dt
        self.steps += 1

    # ------------------------------------------------------------------ the Solver interface
    def step(self, s: State) -> State:
        """(state at t) -> state at t + dt (single scene); raises SimulationError when the state turns non-finite."""
        if self.batch != 1:
            raise ValueError("step(State) is for a single scene; a batch uses advance() and states()")
        if s is not self._host_state:
            self.load(s)
        self.advance(1)
        ns = self.states()[0]
        if not ns.is_finite():
            raise SimulationError(
                f"the fast solver's state became non-finite at step {self.steps} (t = {self.time:.4g} s) with "
                f"{self.substeps} substeps of {self.h:.3g} s; set fast.substeps higher (try {2 * self.substeps}) "
                "or reduce simulation.dt", step=self.steps, time=self.time)
        self._host_state = ns
        return ns

    def _floor(self, reach: float) -> float:
        return 2.0 * float(np.spacing(np.float32(max(reach, 1.0)))) / self.h

    def _force_floor(self, reach: float) -> float:
        """Four float32 steps of a displacement of `reach` [m] across the stiffest contact or link [N]: a body
        resting on several contacts rounds its position once for all of them (the residual was seen to hop
        between 0.2 and 2 steps' worth on the paper's 10x10 sheet)."""
        return 4.0 * self._stiffest * float(np.spacing(np.float32(max(reach, 1.0))))

    def static_residual(self, s: State) -> tuple[float, float]:
        """(state) -> (largest unbalanced force on a free translation [N], largest torque / lever [N])."""
        if s is not self._host_state:
            self.load(s)
        per_scene = self.scene_residuals()
        return float(per_scene[:, 0].max()), float(per_scene[:, 1].max())

    def scene_residuals(self) -> np.ndarray:
        """Per scene of the batch, at the state on the device: the static residual force and torque / lever [N],
        (batch, 2). The last step's reported contact forces are kept (this pass adds nothing to them)."""
        from . import metrics

        self._links(self.x, self.q, 0.0)
        self._contacts(self.x, self.x, self.q, 0.0, 2, report=0.0)
        self.norms.zero_()
        self.wp.launch(metrics.static_norms, self.total, [self.a_free_t, self.a_free_r, self.a_weight, self.a_motion,
                                                          self.a_lever, self.F, self.T, self.a_scene, self.norms],
                             device=self.device)
        return self.norms.numpy().astype(float)

    def max_speed(self, s: State) -> float:
        """Largest speed of a free node or dynamic body [m/s] (translations, as the native solver)."""
        free_t = np.concatenate([~self.model.node_lock[:, :3].all(axis=1),
                                 (self.model.body_motion == Motion.DYNAMIC) & ~self.model.body_lock[:, :3].all(axis=1)])
        v = np.concatenate([s.velocities, s.body_velocities])
        return float(np.where(free_t, np.linalg.norm(v, axis=1), 0.0).max(initial=0.0))

    def metrics(self, threshold: float | None = None) -> np.ndarray:
        """On the device, per scene of the batch: (D_mean [m], D_max |dy| [m]) as an array (batch, 2)."""
        from . import metrics

        thr = self.model.d_mean_threshold if threshold is None else threshold
        self.metric_out.zero_()
        self.wp.launch(metrics.node_metrics, self.N, [self.x, self.a_measured, self.n, float(thr), self.metric_out],
                             device=self.device)
        o = self.metric_out.numpy()
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.stack([o[:, 0] / o[:, 1], o[:, 2]], axis=1)

    def device_max_speed(self) -> float:
        """Largest speed of anything that moves, reduced on the device [m/s]."""
        from . import metrics

        self.speed.zero_()
        self.wp.launch(metrics.speeds, self.total, [self.v, self.a_moves, self.speed], device=self.device)
        return float(self.speed.numpy()[0])


__all__ = ["SCHEMES", "FastSolver", "auto_cg_iterations", "auto_substeps", "default_substeps", "pick_device"]
