"""build: a validated Scene -> the Model a solver reads (topology, link constants, bodies, options).

This is the one module that reads the scene format on the way to a solver: the Model holds every value a
solver needs, and the scene itself only as provenance (name, hash, TOML).
"""

from __future__ import annotations

import numpy as np

from . import links
from . import rotations as rot
from .errors import SceneError
from .grippers import all_bodies
from .model import BodyPath, Model, Motion, Shape, check_memory
from .options import (
    ContactOptions,
    FastOptions,
    MujocoOptions,
    NativeOptions,
    PhysxOptions,
    Provenance,
    SettleOptions,
    SolverOptions,
)
from .scene import BodySpec, FastSpec, MujocoSpec, PhysxSpec, Scene
from .topology import LinkKind, Topology, beehive, beehive_cells_for_extent, grid, stack

BUILD_BYTES_PER_NODE = 1024
"""Peak memory of `build` per node [B] (about 920 measured with tracemalloc on paper sheets of 50x50 to 200x200
cells), used to refuse a mesh too large before allocating it."""


def _body_path(bs: BodySpec, index: int) -> BodyPath:
    """A body's [[bodies.path]] -> its BodyPath; a turn between two waypoints must be the shortest one."""
    path = BodyPath(times=np.array([w.t for w in bs.path]), positions=np.array([w.position for w in bs.path]),
                    euler=np.array([w.rotation for w in bs.path], dtype=float))
    q = path.rotations
    for k in range(len(q) - 1):
        angle = np.degrees(np.linalg.norm(rot.to_rotation_vector(rot.multiply(q[k + 1][None],
                                                                              rot.conjugate(q[k][None])))))
        swing = float(np.max(np.abs(path.euler[k + 1] - path.euler[k])))
        if angle >= 179.999 or swing > 180.0:
            raise SceneError(
                f"bodies.{index}.path: waypoints {k} and {k + 1} (t = {path.times[k]:g} s and {path.times[k + 1]:g} s) "
                f"turn by {max(angle, swing):.1f} degrees; between two waypoints a body takes the shortest turn, "
                "so a turn of 180 degrees or more needs a waypoint in between")
    return path


def _cells(m) -> tuple[int, int]:
    if m.cells is not None:
        return m.cells
    if m.topology == "grid":
        return (max(1, round(m.size[0] / m.spacing)), max(1, round(m.size[1] / m.spacing)))
    return beehive_cells_for_extent(m.size[0], m.size[1], m.spacing)


def estimated_node_count(scene: Scene) -> int:
    """Nodes of the scene's mesh before any is removed, without building it (within a few percent)."""
    cx, cz = _cells(scene.mesh)
    return (cx + 1) * (cz + 1) * scene.mesh.layers


def _topology(scene: Scene) -> Topology:
    m = scene.mesh
    cells = _cells(m)
    check_memory(estimated_node_count(scene), BUILD_BYTES_PER_NODE, "building the mesh")
    if m.topology == "grid":
        base = grid(*cells, m.spacing, connectivity=m.connectivity, origin=m.origin)
    else:
        base = beehive(*cells, m.spacing, origin=m.origin)
    if m.remove:
        from .topology.edit import remove_nodes

        slots = base.grid_index
        cut = np.zeros(base.node_count, dtype=bool)
        for x0, z0, x1, z1 in m.remove:
            cut |= (slots[:, 0] >= x0) & (slots[:, 0] <= x1) & (slots[:, 1] >= z0) & (slots[:, 1] <= z1)
        try:
            base = remove_nodes(base, cut)
        except ValueError as err:
            raise SceneError(f"field `mesh.remove`: {err}") from None
    gap = m.layer_gap if m.layer_gap is not None else m.spacing
    topo = stack(base, m.layers, gap, links=m.layer_links) if m.layers > 1 else base
    if m.rest_shape is not None:
        from .topology.edit import with_vertices

        path = m.rest_shape
        try:
            positions = np.load(path)["positions"]
        except (OSError, KeyError, ValueError) as err:
            raise SceneError(f"field `mesh.rest_shape` = '{path}': cannot read positions from it ({err})") from None
        try:
            topo = with_vertices(topo, positions)
        except ValueError as err:
            raise SceneError(f"field `mesh.rest_shape` = '{path}': {err}; it must come from the same lattice") from None
    return topo


def _rings(topo: Topology, rings: int) -> np.ndarray:
    """Nodes within rings - 1 links of the perimeter, (node_count,) bool."""
    sel = topo.perimeter.copy()
    a, b = topo.edges[topo.layer[topo.edges[:, 0]] == topo.layer[topo.edges[:, 1]]].T  # in-layer links
    for _ in range(rings - 1):
        grow = sel.copy()
        grow[b[sel[a]]] = True
        grow[a[sel[b]]] = True
        sel = grow
    return sel


def _side(topo: Topology, select: str) -> np.ndarray:
    axis = 0 if select.startswith("x") else 2
    v = topo.vertices[:, axis]
    tol = 1e-9 * max(topo.spacing, 1e-300)
    target = v.min() if select.endswith("min") else v.max()
    return np.abs(v - target) <= tol + 1e-12 * abs(target)


def _select(topo: Topology, select: str, indices: list[int], field: str, rings: int = 1) -> np.ndarray:
    n = topo.node_count
    if select == "perimeter":
        return _rings(topo, rings)
    if select in ("x-min", "x-max", "z-min", "z-max"):
        return _side(topo, select)
    if select == "interior":
        return ~topo.perimeter
    if select == "top-layer":
        return topo.layer == 0
    if select == "bottom-layer":
        return topo.layer == topo.layer_count - 1
    if select == "all":
        return np.ones(n, dtype=bool)
    bad = [i for i in indices if i >= n]
    if bad:
        raise SceneError(f"field `{field}.indices`: node indices {bad} out of range; the mesh has {n} nodes "
                         f"(0..{n - 1})")
    mask = np.zeros(n, dtype=bool)
    mask[indices] = True
    return mask


def _selected(topo: Topology, select: str, indices: list[int], field: str, rings: int = 1) -> np.ndarray:
    """_select, refusing a selection that matches no node: an entry that acts on nothing is a mistake."""
    mask = _select(topo, select, indices, field, rings)
    if not mask.any():
        what = f"indices = {list(indices)}" if select == "indices" else f"select = '{select}'"
        raise SceneError(f"field `{field}.select`: {what} matches no node of this {topo.node_count}-node mesh; "
                         "choose a selection that does, or remove the entry")
    return mask


def _body_bottom_extent(b: BodySpec, q: np.ndarray) -> float:
    """How far the body reaches below its centre along y [m]."""
    if b.shape == "sphere":
        return float(b.radius)
    R = rot.matrices(q[None])[0]
    half = np.asarray(b.size) / 2
    return float(np.sum(np.abs(R[1]) * half))


def build(scene: Scene) -> Model:
    """(validated Scene) -> Model of frozen arrays."""
    topo = _topology(scene)
    n = topo.node_count
    ns = scene.mesh.nodes
    spacing = topo.spacing

    radius = np.full(n, ns.radius if ns.radius is not None else spacing)
    if ns.colliders == "top-layer":
        radius[topo.layer != 0] = 0.0
    calib = _calibrate(scene, topo)
    mass = np.full(n, ns.mass) if calib is None else calib.node_mass
    # Unity's automatic inertia from the sphere collider; nodes without one use the half spacing.
    r_inertia = np.where(radius > 0, radius, spacing / 2)
    inertia = 0.4 * mass * r_inertia**2

    lock = np.zeros((n, 6), dtype=bool)
    for k, f in enumerate(scene.freeze):
        sel = _selected(topo, f.select, f.indices, f"freeze.{k}", f.rings)
        if f.lock in ("position", "all"):
            for axis in f.axes:
                lock[sel, "xyz".index(axis)] = True
        if f.lock in ("rotation", "all"):
            lock[sel, 3:] = True
    if ns.kind == "point":
        lock[:, 3:] = True

    force = np.zeros((n, 3))
    for k, f in enumerate(scene.forces):
        force[_selected(topo, f.select, f.indices, f"forces.{k}")] += f.force

    # --- links ---
    ls = scene.links
    e = topo.edge_count
    kind = topo.edge_kind
    a, b = topo.edges.T
    offset = topo.vertices[a] - topo.vertices[b]
    length = np.linalg.norm(offset, axis=1)
    k_v = ls.vertical_stiffness if ls.vertical_stiffness is not None else ls.stiffness
    c_v = ls.vertical_damping if ls.vertical_damping is not None else ls.damping
    interface = topo.layer[a]  # 0 for links from the top layer down
    stiff = np.full(e, ls.stiffness)
    damp = np.full(e, ls.damping)
    diag = kind == LinkKind.DIAGONAL
    stiff[diag] *= ls.diagonal_factor
    damp[diag] *= ls.diagonal_factor
    inter = (kind == LinkKind.VERTICAL) | (kind == LinkKind.BRACE)
    stiff[inter] = k_v + interface[inter] * ls.vertical_stiffness_increment
    damp[inter] = c_v + interface[inter] * ls.vertical_damping_increment
    brace = kind == LinkKind.BRACE
    if np.any(brace):
        h = length[brace] / topo.layer_gap if ls.brace_factor == "length-over-gap" else ls.brace_factor
        stiff[brace] *= h
        damp[brace] *= h
    law = np.full(e, links.law(ls.law).code, dtype=np.int8)
    r_link = np.where(radius[a] > 0, radius[a], spacing)
    ang_k = stiff * r_link**2 if ls.angular_stiffness is None else np.full(e, ls.angular_stiffness)
    ang_c = damp * r_link**2 if ls.angular_damping is None else np.full(e, ls.angular_damping)
    elements = {}
    if calib is not None:
        stiff, damp = calib.link_stiffness, calib.link_damping
        # the material's bending lives in hinges; CJ angular drives only where asked for
        ang_k = np.full(e, ls.angular_stiffness or 0.0)
        ang_c = np.full(e, ls.angular_damping or 0.0)
        elements = _element_fields(topo.vertices, calib)
    limit = np.full(e, ls.limit if ls.limit is not None else spacing)

    # --- bodies ---
    bodies = all_bodies(scene)
    nb = len(bodies)
    shape = np.array([Shape[b_.shape.upper()] for b_ in bodies], dtype=np.int8)
    motion = np.array([Motion[b_.motion.upper()] for b_ in bodies], dtype=np.int8)
    half = np.zeros((nb, 3))
    normal = np.tile([0.0, 1.0, 0.0], (nb, 1))
    bmass = np.full(nb, np.inf)
    binertia = np.full((nb, 3), np.inf)
    bpos = np.zeros((nb, 3))
    bquat = rot.identity(nb)
    block = np.zeros((nb, 6), dtype=bool)
    paths: list[BodyPath | None] = []
    top_of_mesh = float(np.max(topo.vertices[:, 1] + radius))
    for i, bs in enumerate(bodies):
        bquat[i] = rot.from_euler_xyz(np.array(bs.rotation))[0]
        bpos[i] = bs.position
        if bs.shape == "box":
            half[i] = np.asarray(bs.size) / 2
        elif bs.shape == "sphere":
            half[i] = bs.radius
        else:
            nrm = np.asarray(bs.normal, dtype=float)
            normal[i] = nrm / np.linalg.norm(nrm)
        if bs.place_on_mesh:
            bpos[i, 1] = top_of_mesh + bs.gap + _body_bottom_extent(bs, bquat[i])
        if bs.motion == "dynamic":
            m_ = float(bs.mass)
            bmass[i] = m_
            if bs.shape == "box":
                sx, sy, sz = bs.size
                binertia[i] = m_ / 12 * np.array([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
            else:
                binertia[i] = 0.4 * m_ * bs.radius**2
            block[i, :3] = bs.lock_position
            block[i, 3:] = bs.lock_rotation
        else:
            block[i] = True
        if bs.path:
            paths.append(_body_path(bs, i))
            bpos[i], bquat[i] = paths[-1].pose(0.0)
        else:
            paths.append(None)

    g = np.asarray(scene.simulation.gravity, dtype=float)
    gmag = float(np.linalg.norm(g))
    weights = [bmass[i] * gmag for i, bs in enumerate(bodies) if bs.motion == "dynamic" and bs.gravity]
    applied = float(np.linalg.norm(force, axis=1).sum())
    mesh_weight = float(mass.sum() * gmag) if ns.gravity else 0.0
    reference = sum(weights) + applied + mesh_weight
    if reference == 0.0:
        reference = float(stiff.max() * spacing) if e else 1.0
    r_min = float(radius[radius > 0].min()) if np.any(radius > 0) else spacing
    biggest = max(weights + [applied, mesh_weight / max(n, 1), 1e-300])
    if scene.contact.stiffness is not None:
        k_contact = float(scene.contact.stiffness)
    else:
        # 0.1% of the node radius under the whole heaviest load on one node; never softer than 100
        # links (a kinematic body pushing the mesh needs contact.stiffness set for its force)
        k_contact = max(biggest / (1e-3 * r_min), 100.0 * float(stiff.max() if e else 1.0))

    if scene.metrics.load is not None:
        load_index = [b_.name for b_ in bodies].index(scene.metrics.load)
    else:
        dyn = [i for i, b_ in enumerate(bodies) if b_.motion == "dynamic"]
        load_index = dyn[0] if dyn else -1

    if lock.all() and not np.any(motion != Motion.STATIC):
        raise SceneError("field `freeze`: every node is locked in every direction and no body moves, so nothing can "
                         "move; lock fewer nodes (for example select = 'perimeter') or add a body")

    settle = scene.simulation.settle
    return Model(
        topology=topo,
        provenance=_provenance(scene),
        node_position=topo.vertices.copy(),
        node_mass=mass,
        node_inertia=inertia,
        node_radius=radius,
        node_lock=lock,
        node_gravity=np.full(n, ns.gravity),
        node_drag=np.full(n, ns.drag),
        node_angular_drag=np.full(n, ns.angular_drag),
        node_friction_static=np.full(n, ns.friction_static),
        node_friction_dynamic=np.full(n, ns.friction_dynamic),
        node_restitution=np.full(n, ns.restitution),
        node_force=force,
        link_ends=topo.edges.copy(),
        link_kind=kind.copy(),
        link_law=law,
        link_stiffness=stiff,
        link_damping=damp,
        link_rest_offset=offset,
        link_rest_length=length,
        link_tolerance=np.full(e, ls.tolerance),
        link_min_distance=np.full(e, ls.min_distance),
        link_max_distance=np.full(e, ls.max_distance),
        link_limit=limit,
        link_limit_stiffness=stiff * ls.limit_stiffness_factor,
        link_limit_damping=damp * ls.limit_damping_factor,
        link_angular_stiffness=ang_k,
        link_angular_damping=ang_c,
        body_name=tuple(b_.name for b_ in bodies),
        body_shape=shape,
        body_motion=motion,
        body_half_extents=half,
        body_normal=normal,
        body_mass=bmass,
        body_inertia=binertia,
        body_position=bpos,
        body_rotation=bquat,
        body_velocity=np.array([b_.velocity for b_ in bodies], dtype=float).reshape(nb, 3),
        body_lock=block,
        body_gravity=np.array([b_.gravity for b_ in bodies], dtype=bool),
        body_friction_static=np.array([b_.friction_static for b_ in bodies], dtype=float),
        body_friction_dynamic=np.array([b_.friction_dynamic for b_ in bodies], dtype=float),
        body_restitution=np.array([b_.restitution for b_ in bodies], dtype=float),
        body_drag=np.array([b_.drag for b_ in bodies], dtype=float),
        body_angular_drag=np.array([b_.angular_drag for b_ in bodies], dtype=float),
        body_path=tuple(paths),
        dt=float(scene.simulation.dt),
        duration=float(scene.simulation.duration),
        gravity=g,
        contact_stiffness=k_contact,
        reference_force=float(reference),
        settle_speed=float(settle.speed),
        settle_force=float(settle.force) if settle.force is not None else 1e-4 * _largest_single_load(weights, force,
            mass, gmag if ns.gravity else 0.0, reference),
        load_index=int(load_index),
        d_mean_threshold=float(scene.metrics.d_mean_threshold),
        contact=ContactOptions(**scene.contact.model_dump(exclude={"stiffness"})),
        settle=SettleOptions(stop_when_settled=scene.simulation.stop_when_settled, hold=float(settle.hold),
                             test=settle.test),
        options=SolverOptions(native=NativeOptions(**scene.solver.model_dump()),
                              physx=PhysxOptions(**(scene.physx or PhysxSpec()).model_dump()),
                              mujoco=MujocoOptions(**(scene.mujoco or MujocoSpec()).model_dump()),
                              fast=FastOptions(**(scene.fast or FastSpec()).model_dump())),
        calibration=calib,
        **elements,
    )


def _provenance(scene: Scene) -> Provenance:
    import tomli_w

    data = scene.model_dump(mode="json", exclude_none=True)
    return Provenance(name=scene.name, scene_hash=scene.hash(), scene_toml=tomli_w.dumps(data))


def _largest_single_load(weights, node_force, node_mass, node_g, reference) -> float:
    """The largest force on one node or body [N]: a body's weight, a node's applied force or its weight.

    The residual test compares the unbalanced force on each node with this, so a load spread over
    many nodes (a sheet's own weight) is held to the same relative accuracy as one on a single body.
    """
    per_node = float(np.linalg.norm(node_force, axis=1).max()) if node_force.size else 0.0
    own = float(node_mass.max() * node_g) if node_mass.size else 0.0
    single = max(weights + [per_node, own])
    return single if single > 0 else float(reference)


def _calibrate(scene: Scene, topo: Topology):
    if scene.material is None:
        return None
    from .materials import Material, calibrate

    ms = scene.material
    material = Material(
        youngs_modulus=ms.youngs_modulus, poisson_ratio=ms.poisson_ratio, thickness=ms.thickness,
        density=ms.density, damping_ratio=ms.damping_ratio, damping_frequency=ms.damping_frequency,
        bending=ms.bending,
    )
    return calibrate(topo, material, law=scene.links.law)


def _element_fields(X: np.ndarray, calib) -> dict:
    """Calibration elements -> the Model's element arrays, rest measures taken at the initial positions."""
    from .elements import measure

    out = {}
    beta = calib.rayleigh_beta
    for kind, nodes, c in (("hinge", calib.hinge_nodes, calib.hinge_stiffness),
                           ("area", calib.area_nodes, calib.area_stiffness),
                           ("volume", calib.volume_nodes, calib.volume_stiffness)):
        rest = measure(kind, X, nodes)[0] if len(nodes) else np.zeros(0)
        out[f"{kind}_nodes"] = nodes
        out[f"{kind}_stiffness"] = c
        out[f"{kind}_damping"] = beta * c
        out[f"{kind}_rest"] = rest
    return out


