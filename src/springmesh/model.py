"""Model: the frozen arrays and options a solver reads, and nothing else (build.py makes one from a Scene).

Nodes and links are structure-of-arrays; nothing here changes during a run. What changes
(positions, velocities, rotations) lives in a `State` (see `state.py`).
"""

from __future__ import annotations

import enum
import functools
from dataclasses import dataclass, field

import numpy as np

from . import rotations as rot
from .errors import SceneError
from .options import ContactOptions, Provenance, SettleOptions, SolverOptions
from .topology import Topology


class Shape(enum.IntEnum):
    BOX = 0
    SPHERE = 1
    PLANE = 2


class Motion(enum.IntEnum):
    DYNAMIC = 0
    KINEMATIC = 1
    STATIC = 2


@dataclass(frozen=True)
class BodyPath:
    """Scripted pose of a kinematic body: waypoints, held before the first and after the last. Between two
    waypoints the centre moves along the straight line and the body turns at a constant rate about one
    axis, the shortest turn from one orientation to the next (spherical linear interpolation)."""

    times: np.ndarray
    """Waypoint times [s], shape (P,)."""
    positions: np.ndarray
    """Centre positions [m], shape (P, 3)."""
    euler: np.ndarray
    """Euler angles about x, y, z [deg], shape (P, 3)."""

    @functools.cached_property
    def rotations(self) -> np.ndarray:
        """Waypoint orientations as quaternions (w, x, y, z), shape (P, 4)."""
        return rot.from_euler_xyz(np.asarray(self.euler, dtype=float))

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(time [s]) -> (position [m] (3,), quaternion (4,)).

        Interpolating the Euler angles one by one would not turn about one axis, and near a pitch of
        90 degrees (gimbal lock) two nearby orientations can differ by tens of degrees in the other two
        angles: a gripper turning through that pose swung far off its path between waypoints.
        """
        p = np.array([np.interp(t, self.times, self.positions[:, k]) for k in range(3)])
        q = self.rotations
        if t <= self.times[0] or len(self.times) == 1:
            return p, q[0].copy()
        if t >= self.times[-1]:
            return p, q[-1].copy()
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        span = float(self.times[k + 1] - self.times[k])
        if span <= 0.0:
            return p, q[k + 1].copy()
        q0, q1 = q[k], q[k + 1]
        if np.dot(q0, q1) < 0.0:
            q1 = -q1  # the same orientation: the shorter way round
        turn = rot.to_rotation_vector(rot.multiply(q1[None], rot.conjugate(q0[None])))
        step = rot.from_rotation_vector(turn * ((t - self.times[k]) / span))
        return p, rot.multiply(step, q0[None])[0]


@dataclass(frozen=True)
class Model:
    """Everything constant about a simulation, as arrays. Units SI; shapes given per field."""

    topology: Topology
    """The lattice: node positions, links and their kinds, layers, perimeter."""
    provenance: Provenance
    """The scene's name, hash and TOML: metadata for results, read by no solver."""
    # --- nodes ---
    node_position: np.ndarray
    """Initial node positions [m], (node_count, 3)."""
    node_mass: np.ndarray
    """[kg], (node_count,)."""
    node_inertia: np.ndarray
    """Moment of inertia of the node's solid sphere, 2/5 m r^2 [kg m^2], (node_count,)."""
    node_radius: np.ndarray
    """Sphere collider radius [m], 0 = no collider, (node_count,)."""
    node_lock: np.ndarray
    """Locked DOFs: translation x, y, z then rotation x, y, z, (node_count, 6) bool."""
    node_gravity: np.ndarray
    """Whether gravity acts on the node, (node_count,) bool."""
    node_drag: np.ndarray
    """Linear drag [1/s], (node_count,)."""
    node_angular_drag: np.ndarray
    """Angular drag [1/s], (node_count,)."""
    node_friction_static: np.ndarray
    """Static friction coefficient of the node sphere [-], (node_count,)."""
    node_friction_dynamic: np.ndarray
    """Dynamic friction coefficient [-], (node_count,)."""
    node_restitution: np.ndarray
    """Bounciness, 0 to 1 [-], (node_count,)."""
    node_force: np.ndarray
    """Constant external force [N], (node_count, 3)."""
    # --- links ---
    link_ends: np.ndarray
    """(a, b) node indices, (link_count, 2); a owns the joint, b is its connected body."""
    link_kind: np.ndarray
    """`LinkKind`, (link_count,)."""
    link_law: np.ndarray
    """The law's code in the registry (springmesh.links.law(code)); the built-in ones are `LinkLaw`'s,
    (link_count,)."""
    link_stiffness: np.ndarray
    """Spring constant k, per-kind factors applied [N/m], (link_count,)."""
    link_damping: np.ndarray
    """Damper c [N s/m], (link_count,)."""
    link_rest_offset: np.ndarray
    """x_a - x_b at creation, in b's body frame [m], (link_count, 3)."""
    link_rest_length: np.ndarray
    """|x_a - x_b| at creation [m], (link_count,)."""
    link_tolerance: np.ndarray
    """anchor: dead zone [m], (link_count,)."""
    link_min_distance: np.ndarray
    """anchor: lower end of the dead zone [m], (link_count,)."""
    link_max_distance: np.ndarray
    """anchor: upper end of the dead zone [m], (link_count,)."""
    link_limit: np.ndarray
    """configurable: soft spherical limit radius [m], (link_count,)."""
    link_limit_stiffness: np.ndarray
    """[N/m], (link_count,)."""
    link_limit_damping: np.ndarray
    """[N s/m], (link_count,)."""
    link_angular_stiffness: np.ndarray
    """configurable: angular drive [N m/rad], (link_count,)."""
    link_angular_damping: np.ndarray
    """[N m s/rad], (link_count,)."""
    # --- rigid bodies (loads, planes, jaws) ---
    body_name: tuple[str, ...]
    """Unique names: the scene's bodies, then each gripper's two jaws, (body_count,)."""
    body_shape: np.ndarray
    """`Shape`, (body_count,)."""
    body_motion: np.ndarray
    """`Motion`, (body_count,)."""
    body_half_extents: np.ndarray
    """box: half edges; sphere: radius in column 0 [m], (body_count, 3)."""
    body_normal: np.ndarray
    """plane: unit normal, (body_count, 3)."""
    body_mass: np.ndarray
    """[kg], inf for kinematic and static bodies, (body_count,)."""
    body_inertia: np.ndarray
    """Principal moments in the body frame [kg m^2], (body_count, 3)."""
    body_position: np.ndarray
    """Initial centre [m], (body_count, 3)."""
    body_rotation: np.ndarray
    """Initial orientation quaternion (w, x, y, z), (body_count, 4)."""
    body_velocity: np.ndarray
    """Initial (dynamic) or constant (kinematic, no path) velocity [m/s], (body_count, 3)."""
    body_lock: np.ndarray
    """Locked DOFs as for nodes, (body_count, 6) bool."""
    body_gravity: np.ndarray
    """Whether gravity acts on the body, (body_count,) bool."""
    body_friction_static: np.ndarray
    """[-], (body_count,)."""
    body_friction_dynamic: np.ndarray
    """[-], (body_count,)."""
    body_restitution: np.ndarray
    """Bounciness [-], (body_count,)."""
    body_drag: np.ndarray
    """Linear drag [1/s], (body_count,)."""
    body_angular_drag: np.ndarray
    """Angular drag [1/s], (body_count,)."""
    body_path: tuple[BodyPath | None, ...]
    """Scripted pose of each kinematic body, None for the others, (body_count,)."""
    # --- settings ---
    dt: float
    """Time step [s]."""
    duration: float
    """Longest simulated time [s]."""
    gravity: np.ndarray
    """[m/s^2], (3,)."""
    contact_stiffness: float
    """Penalty stiffness [N/m]."""
    reference_force: float
    """Scale of the forces in the scene [N]: load weights and applied forces."""
    settle_speed: float
    """[m/s]"""
    settle_force: float
    """[N]"""
    load_index: int
    """Body whose weight defines K_eq, -1 if none."""
    d_mean_threshold: float
    """[m] D_mean leaves out nodes that moved less than this (0: the paper's definition)."""
    contact: ContactOptions
    """Contact rules: damping, combine rules, bounce threshold, slip speed, self-collision."""
    settle: SettleOptions
    """When a run stops as settled (the thresholds are settle_speed and settle_force)."""
    options: SolverOptions
    """Each solver's settings; `simulator(model, name, options=...)` replaces a solver's own."""
    # --- multi-node elements from a [material] (springmesh.elements): U = c/2 (M - M0)^2 ---
    hinge_nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), dtype=np.int64))
    """(edge start, edge end, apex A, apex B), (hinge_count, 4)."""
    hinge_stiffness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """k_theta [N m/rad^2], (hinge_count,)."""
    hinge_damping: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """[N m s/rad^2], (hinge_count,)."""
    hinge_rest: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Rest dihedral angle [rad], (hinge_count,)."""
    area_nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    """Triangles of the area term, (area_count, 3)."""
    area_stiffness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """[N/m^3], (area_count,)."""
    area_damping: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """[N s/m^3], (area_count,)."""
    area_rest: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Rest area [m^2], (area_count,)."""
    volume_nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), dtype=np.int64))
    """Tetrahedra of the volume term, (volume_count, 4)."""
    volume_stiffness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """[N/m^5], (volume_count,)."""
    volume_damping: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """[N s/m^5], (volume_count,)."""
    volume_rest: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Signed rest volume [m^3], (volume_count,)."""
    calibration: object = None
    """The `materials.Calibration` the constants came from, None without a [material]."""

    @property
    def node_count(self) -> int:
        return int(self.node_position.shape[0])

    @property
    def link_count(self) -> int:
        return int(self.link_ends.shape[0])

    @property
    def body_count(self) -> int:
        return len(self.body_name)

    @property
    def node_frozen(self) -> np.ndarray:
        """Nodes whose position is fully locked (the paper's frozen perimeter), (node_count,) bool."""
        return self.node_lock[:, :3].all(axis=1)

    def body_index(self, name: str) -> int:
        return self.body_name.index(name)


def available_memory() -> float:
    """Memory this process can still take [B]: MemAvailable on Linux; infinite where it cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return float("inf")


def check_memory(node_count: int, bytes_per_node: float, what: str, field: str = "mesh.cells") -> None:
    """Refuse, before allocating, work whose estimate exceeds the memory available, naming the field to change."""
    need = node_count * bytes_per_node
    have = available_memory()
    if need > have:
        raise SceneError(
            f"field `{field}`: {what} needs about {need / 2**30:.3g} GiB for {node_count:,} nodes "
            f"({bytes_per_node:g} B a node), and {have / 2**30:.3g} GiB are available; use fewer or larger cells")


def combine(a: np.ndarray, b: np.ndarray, mode: str) -> np.ndarray:
    """Unity's PhysicMaterial combine rules for friction and bounciness."""
    if mode == "average":
        return 0.5 * (a + b)
    if mode == "minimum":
        return np.minimum(a, b)
    if mode == "multiply":
        return a * b
    if mode == "maximum":
        return np.maximum(a, b)
    raise ValueError(mode)


__all__ = ["BodyPath", "Model", "Motion", "Shape", "check_memory", "combine"]
