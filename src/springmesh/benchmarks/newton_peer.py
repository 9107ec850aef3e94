"""Newton (NVIDIA's Warp-based engine) as a benchmark peer: the paper's sheet as particles and springs.

Not a springmesh solver backend: `springmesh bench --peers` times it beside the others on the same
scene and parameters, as far as Newton can express them, and says where it cannot:

* nodes are particles (mass 0 for frozen ones) with the scene's collider radius; links are Newton's
  springs with the scene's k and c. Newton's springs have a rest length (the distance law), not the
  SpringJoint's zero rest length and dead zone, so the sheet is the same lattice with a different law;
* the cube is a free rigid body (Newton has no axis locks here) with the scene's mass, released where
  springmesh places it; particle-shape contact uses the scene's contact stiffness ke, critical damping
  kd = 2 sqrt(ke m_node) on it, and kf = 0;
* no node drag: the original's SJ sheet has none. Newton's gravity acts on every particle; where the
  scene's nodes have gravity off (the paper's sheets), the model has no gravity and the cube's weight is
  an external force on it, set every substep;
* `semi-implicit`: SolverSemiImplicit with the substeps it needs (engine-notes: explicit springs at
  dt = 0.01 need about 10 on this sheet), `vbd`: SolverVBD, 10 iterations, one step per dt. Each dt is
  captured once as a Warp graph and replayed (what makes Newton fast on the CPU).

The rows are a cost comparison only. Each row carries the D_mean Newton reached after the timed steps.
Without contact damping (kd = 0) the cube never stayed on the sheet (D_mean -3 to +0.9 m at t = 2 s);
with critical damping it does, but on the 20x20 sheet after 30 s the semi-implicit run is at D_mean =
-1.8 m and still moving and VBD at -1.1 m, against the SJ sheet's -0.42 m: Newton's springs have a rest
length and no dead zone (a membrane without the anchors' zero-length pull), and its two solvers handle
the contact differently. So Newton is not at equal accuracy on this scene.
"""

from __future__ import annotations

import time

import numpy as np

VARIANTS = ("newton-semi", "newton-vbd", "newton-xpbd")
SEMI_SUBSTEPS = 10
VBD_ITERATIONS = 10
XPBD_SUBSTEPS = 10
XPBD_ITERATIONS = 2
"""SolverXPBD's own default iteration count, at the substeps its examples use for cloth (10)."""
KNOBS = {"newton-semi": "substeps", "newton-vbd": "iterations", "newton-xpbd": "substeps"}
"""The accuracy knob of each variant (benchmarks.precision sweeps it)."""
DEFAULT_KNOB = {"newton-semi": SEMI_SUBSTEPS, "newton-vbd": VBD_ITERATIONS, "newton-xpbd": XPBD_SUBSTEPS}


def installed() -> bool:
    import importlib.util

    return importlib.util.find_spec("newton") is not None


def contact_damping(model) -> float:
    """Critical damping of one node on the contact spring, 2 sqrt(ke m) [N s/m]: the cube comes to rest."""
    return float(2.0 * np.sqrt(model.contact_stiffness * float(model.node_mass.mean())))


def _build(model, variant: str, device: str, knob: int | None = None):
    import newton
    import warp as wp

    weightless_nodes = not bool(model.node_gravity.any())
    gravity = (0.0, 0.0, 0.0) if weightless_nodes else tuple(float(g) for g in model.gravity)
    b = newton.ModelBuilder(up_axis=newton.Axis.Y, gravity=gravity)
    frozen = model.node_frozen
    for i in range(model.node_count):
        mass = 0.0 if frozen[i] else float(model.node_mass[i])
        b.add_particle(tuple(model.node_position[i]), (0.0, 0.0, 0.0), mass, float(model.node_radius[i]))
    for e, (i, j) in enumerate(model.link_ends):
        b.add_spring(int(i), int(j), float(model.link_stiffness[e]), float(model.link_damping[e]), 0.0)
    load = model.load_index
    if load >= 0:
        pos = tuple(float(v) for v in model.body_position[load])
        body = b.add_body(xform=wp.transform(pos, wp.quat_identity()))
        hx, hy, hz = (float(v) for v in model.body_half_extents[load])
        cfg = newton.ModelBuilder.ShapeConfig()
        cfg.density = float(model.body_mass[load]) / (8.0 * hx * hy * hz)
        cfg.ke = float(model.contact_stiffness)
        cfg.kd = contact_damping(model)  # Newton averages the model's and the shape's kd: set both
        cfg.kf = 0.0
        cfg.mu = float(model.body_friction_dynamic[load])
        b.add_shape_box(body, hx=hx, hy=hy, hz=hz, cfg=cfg)
    if variant == "newton-vbd":
        b.color()
    nm = b.finalize(device=device)
    nm.soft_contact_ke = float(model.contact_stiffness)
    nm.soft_contact_kd = contact_damping(model)
    nm.soft_contact_kf = 0.0
    nm.soft_contact_mu = float(model.node_friction_dynamic.mean())
    nm.particle_grid = None  # no particle-particle contact (springmesh's default)
    if variant == "newton-xpbd":
        # XPBD collides particles with each other whenever their largest radius is positive; the body contacts
        # read the per-particle radii, so this turns off node-node contact alone
        nm.particle_max_radius = 0.0
    knob = DEFAULT_KNOB[variant] if knob is None else int(knob)
    if variant == "newton-vbd":
        solver = newton.solvers.SolverVBD(nm, iterations=knob)
        substeps = 1
    elif variant == "newton-xpbd":
        solver = newton.solvers.SolverXPBD(nm, iterations=XPBD_ITERATIONS)
        substeps = knob
    else:
        solver = newton.solvers.SolverSemiImplicit(nm)
        substeps = knob
    return nm, solver, substeps


def prepare(scene, variant: str, *, warmup: int, device: str = "cpu", knob: int | None = None,
            same_law: bool = False):
    """(scene, a VARIANTS name) -> a springmesh.benchmarks.bench.Prepared run, timed as the others; `knob` replaces
    the variant's accuracy setting (KNOBS). `same_law`: refuse a scene whose links are not rest-length springs
    (the work-precision benchmark compares the same physics; the speed benchmark times Newton's springs in place
    of the SpringJoint law and says so)."""
    import warp as wp

    from ..build import build
    from .prepared import Prepared

    t0 = time.perf_counter()
    model = build(scene)
    from ..links import LinkLaw

    if same_law and np.any(model.link_law != LinkLaw.DISTANCE):
        from ..errors import SceneError

        raise SceneError("Newton's springs have a rest length: they cannot express the zero-length SpringJoint "
                         "(anchor) or ConfigurableJoint laws; use links.law = \"distance\"")
    if np.any(model.link_law == LinkLaw.CONFIGURABLE):
        from ..errors import SceneError

        raise SceneError("Newton has springs between particles only: no ConfigurableJoint (3-axis drive, angular "
                              "drive) law to compare; the CJ sheets are left out")
    dev = "cuda:0" if device == "cuda" and wp.get_cuda_device_count() > 0 else "cpu"
    nm, solver, substeps = _build(model, variant, dev, knob)
    import newton

    pipe = newton.CollisionPipeline(nm)
    contacts = pipe.contacts()
    s0, s1 = nm.state(), nm.state()
    control = nm.control()
    h = model.dt / substeps
    t_build = time.perf_counter() - t0
    states = [s0, s1]

    weight = None
    if not bool(model.node_gravity.any()) and model.load_index >= 0:
        w = np.zeros((1, 6), dtype=np.float32)
        w[0, :3] = model.body_mass[model.load_index] * model.gravity
        weight = wp.array(w, dtype=wp.spatial_vector, device=dev)

    def one_dt():
        for _ in range(substeps):
            a, b_ = states
            a.clear_forces()
            if weight is not None:
                wp.copy(a.body_f, weight)  # the load's weight; the weightless nodes feel none
            pipe.collide(a, contacts)
            solver.step(a, b_, control, contacts, h)
            states.reverse()

    # with an odd number of substeps one dt swaps the two states: capture one graph per parity and
    # alternate them, so that every graph is exactly one dt
    parities = 1 if substeps % 2 == 0 else 2
    t0 = time.perf_counter()
    for _ in range(parities):
        one_dt()  # compiles the kernels
    wp.synchronize_device(dev)
    t_first = time.perf_counter() - t0
    graphs = []
    for _ in range(parities):
        with wp.ScopedCapture(device=dev) as cap:
            one_dt()
        graphs.append(cap.graph)
    done = [0]

    def advance(k):
        """k steps of dt."""
        for _ in range(k):
            wp.capture_launch(graphs[done[0] % parities])
            done[0] += 1
        wp.synchronize_device(dev)

    advance(warmup)

    def latest():
        return s1 if done[0] % parities else s0  # graph 0 reads s0 and writes s1, graph 1 the other way

    def sample():
        """(node heights [m], the load's height [m] or NaN) now."""
        st = latest()
        load_y = float(st.body_q.numpy()[0][1]) if model.load_index >= 0 else float("nan")  # the one body
        return st.particle_q.numpy()[:, 1].astype(float), load_y

    def finish():
        y = latest().particle_q.numpy()[:, 1]
        finite = bool(np.all(np.isfinite(y)))
        return {"finite": finite,
                "d_mean_m": float(np.mean((y - model.node_position[:, 1])[~model.node_frozen]))
                if finite else float("nan")}

    row = {"scene": scene.name, "solver": variant, "device": dev, "substeps": substeps, "scheme": "",
           "nodes": model.node_count, "links": model.link_count, "dt_s": model.dt, "build_s": t_build,
           "first_step_s": t_first, "warmup": warmup}
    return Prepared(row, advance, finish, sample)


__all__ = ["VARIANTS", "installed", "prepare"]
