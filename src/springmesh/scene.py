"""The TOML scene format: every field with its unit, validated, unknown keys rejected.

A scene is a plain, frozen description (`Scene`); `springmesh.build(scene)` turns it into
arrays. Load one with `load_scene(path_or_preset_name)`; the presets ship in
`springmesh/presets/*.toml` and `list_presets()` names them.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from . import links
from .errors import SceneError

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
Vec3 = tuple[float, float, float]
Bool3 = tuple[bool, bool, bool]
Combine = Literal["average", "minimum", "multiply", "maximum"]
Selector = Literal["perimeter", "interior", "top-layer", "bottom-layer", "all", "indices", "x-min", "x-max", "z-min",
                   "z-max"]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)


class SettleSpec(_Spec):
    """When a run counts as at rest: every condition must hold for `hold` seconds."""

    speed: PositiveFloat = 1e-4
    """Largest node or body speed allowed at rest [m/s]."""
    force: PositiveFloat | None = None
    """Largest residual (unbalanced static) force on any node or body at rest [N];
    default 1e-4 x the largest single load (a body's weight, one node's applied force or weight)."""
    hold: NonNegFloat = 0.5
    """How long both conditions must hold without a break [s]."""
    test: Literal["residual", "drift"] = "residual"
    """residual: every speed and the static residual under the thresholds (a solver without a residual, an engine:
    drift); drift: the load's height and D_mean, averaged over windows of `hold`, move less than speed x hold from
    one window to the next (the answer stopped moving while a few nodes still jitter: dynamic relaxation's test)."""


class SimulationSpec(_Spec):
    dt: PositiveFloat = 0.01
    """Fixed time step [s]; the original's Unity project uses 0.01."""
    duration: PositiveFloat = 30.0
    """Longest simulated time [s]; a run stops earlier once settled if `stop_when_settled`."""
    gravity: Vec3 = (0.0, -9.81, 0.0)
    """Gravitational acceleration [m/s^2], y up."""
    stop_when_settled: bool = True
    """End the run as soon as it has settled (see [simulation.settle])."""
    settle: SettleSpec = SettleSpec()
    """When the material counts as at rest."""

    @model_validator(mode="after")
    def _dt_fits(self):
        if self.dt > 0.1:
            raise ValueError(
                f"dt = {self.dt} s is larger than 0.1 s: contacts are detected once per step, so "
                "loads tunnel through the sheet; use dt <= 0.01 (the original's value)"
            )
        if self.dt > self.duration:
            raise ValueError(f"dt = {self.dt} s is longer than duration = {self.duration} s")
        return self


class NodeSpec(_Spec):
    kind: Literal["point", "rigid"] = "point"
    """point: 3 DOF; rigid: 6 DOF with solid-sphere inertia (needed by turning anchors and CJ drives)."""
    mass: PositiveFloat = 0.01
    """Mass of each node [kg]."""
    radius: NonNegFloat | None = None
    """Sphere collider radius [m]; default: the spacing (the original's 1_1 script forces it); 0 = no collider."""
    colliders: Literal["all", "top-layer"] = "all"
    """Which layers' nodes carry colliders (the original's V1 had the top layer only)."""
    gravity: bool = False
    """Whether gravity acts on the mesh (off in the original's protocol scenes)."""
    drag: NonNegFloat = 0.0
    """Linear drag [1/s]: force -m*drag*v, as Unity's Rigidbody.drag."""
    angular_drag: NonNegFloat = 0.05
    """Angular drag [1/s]: torque -I*angular_drag*w (Unity's default 0.05)."""
    friction_static: NonNegFloat = 0.3
    """Static friction coefficient of the node colliders (the original: 0.3)."""
    friction_dynamic: NonNegFloat = 0.4
    """Dynamic friction coefficient (the original: 0.4)."""
    restitution: Fraction = 0.1
    """Bounciness (0..1), combined with the other body's by `contact.restitution_combine`."""


class MeshSpec(_Spec):
    topology: Literal["grid", "beehive"] = "grid"
    """grid: square cells, 4 or 8 links per node; beehive: the original's triangular lattice, 6 links per node."""
    cells: tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]] | None = None
    """(x_cells, z_cells) of the lattice; give this or `size`."""
    size: tuple[PositiveFloat, PositiveFloat] | None = None
    """Physical extent (x, z) [m]: the cell counts are chosen to cover it at `spacing`."""
    spacing: PositiveFloat = 1.0
    """Distance between neighbouring nodes along a lattice row [m] (Unity's MeshScale)."""
    origin: Vec3 = (0.0, 0.0, 0.0)
    """Position of node 0 [m]."""
    connectivity: Literal[4, 8] = 8
    """Grid only: 4 axial links per node, or 8 with both diagonals."""
    layers: Annotated[int, Field(ge=1)] = 1
    """Stacked copies of the lattice (multi-layer pads); layer 0 is on top."""
    layer_gap: PositiveFloat | None = None
    """Vertical distance between layers [m]; default: the spacing."""
    layer_links: Literal["vertical", "x-brace"] = "vertical"
    """Layers: vertical (1 link per node, V1/V2) or x-brace (vertical + 4 to the next layer's axial neighbours, V3)."""
    nodes: NodeSpec = NodeSpec()
    """Mass, collider and material of every node."""
    remove: list[tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)],
                       Annotated[int, Field(ge=0)]]] = []
    """Single layer: cut out the nodes whose (x, z) slot lies in each box [x0, z0, x1, z1] (inclusive), e.g. the
    notch between a pair of trousers' legs; nodes that lose a neighbour join the perimeter."""
    rest_shape: str | None = None
    """A saved shape as the rest shape (a template): an .npz with `positions` (node_count, 3) [m], such as a
    run's state.npz or the viewer's Save shape; a relative path is taken from the scene file's folder."""

    @model_validator(mode="after")
    def _one_size(self):
        if self.remove and self.layers > 1:
            raise ValueError("mesh.remove cuts a single layer: use it with layers = 1")
        for box in self.remove:
            if box[0] > box[2] or box[1] > box[3]:
                raise ValueError(f"mesh.remove box {list(box)}: give [x0, z0, x1, z1] with x0 <= x1 and z0 <= z1")
        if (self.cells is None) == (self.size is None):
            raise ValueError("give exactly one of `cells` (e.g. [20, 20]) or `size` [m] (e.g. [20.0, 20.0])")
        if self.topology == "beehive" and self.cells is not None and self.cells[1] < 2:
            raise ValueError("a beehive needs at least 2 cells along z")
        return self


class LinkSpec(_Spec):
    law: str = "anchor"
    """distance: rest-length spring; anchor: Unity SpringJoint; configurable: Unity ConfigurableJoint; or a law
    registered with springmesh.links.register."""
    stiffness: PositiveFloat = 10.0
    """Spring constant k of in-layer axial links [N/m]."""
    damping: NonNegFloat = 1.0
    """Damper c of in-layer axial links [N s/m]."""
    diagonal_factor: PositiveFloat = 1.0
    """k and c multiplier of diagonal links; the original uses sqrt(2) = 1.41421356."""
    tolerance: NonNegFloat = 0.025
    """anchor: dead zone of the spring [m] (0.025 hard-coded in the original)."""
    min_distance: NonNegFloat = 0.0
    """anchor: lower end of the free range between the anchor points [m]."""
    max_distance: NonNegFloat = 0.0
    """anchor: upper end of the free range between the anchor points [m]."""
    limit: PositiveFloat | None = None
    """configurable: radius of the soft spherical linear limit [m]; default: the spacing (1_3)."""
    limit_stiffness_factor: NonNegFloat = 10.0
    """configurable: limit spring = this x k (10 in the original)."""
    limit_damping_factor: NonNegFloat = 10.0
    """configurable: limit damper = this x c (10 in the original)."""
    angular_stiffness: NonNegFloat | None = None
    """configurable: angular drive [N m/rad]; default k*r^2 with r the node radius, as the original."""
    angular_damping: NonNegFloat | None = None
    """configurable: angular drive damper [N m s/rad]; default c*r^2."""
    vertical_stiffness: PositiveFloat | None = None
    """Layers: k of vertical links [N/m]; default: `stiffness`."""
    vertical_damping: NonNegFloat | None = None
    """Layers: c of vertical links [N s/m]; default: `damping`."""
    vertical_stiffness_increment: NonNegFloat = 0.0
    """Layers: k added per interface below the first [N/m] (the original's springIncrementation)."""
    vertical_damping_increment: NonNegFloat = 0.0
    """Layers: c added per interface below the first [N s/m]."""
    brace_factor: PositiveFloat | Literal["length-over-gap"] = "length-over-gap"
    """Layers: multiplier of brace links' vertical k and c; the original uses length / layer gap."""

    @model_validator(mode="after")
    def _range(self):
        if self.min_distance > self.max_distance:
            raise ValueError(
                f"min_distance = {self.min_distance} m exceeds max_distance = {self.max_distance} m"
            )
        return self

    @field_validator("law")
    @classmethod
    def _registered(cls, value: str) -> str:
        if value not in links.LAWS:
            raise ValueError(f"{value!r} is not a link law; use one of {', '.join(links.law_names())}")
        return value


class FreezeSpec(_Spec):
    """Lock nodes, like Unity's RigidbodyConstraints (entries add up)."""

    select: Selector
    """Which nodes: perimeter, interior, top-layer, bottom-layer, all, the listed indices, or the nodes
    on one side of the mesh (x-min, x-max, z-min, z-max: smallest or largest x or z in their layer)."""
    indices: list[Annotated[int, Field(ge=0)]] = []
    """Node indices for select = "indices" (i = z*(x_cells+1) + x in a grid layer)."""
    lock: Literal["position", "rotation", "all"]
    """position: Unity FreezePosition; rotation: FreezeRotation; all: FreezeAll."""
    rings: Annotated[int, Field(ge=1)] = 1
    """perimeter: how many rings of nodes from the edge inwards (2 clamps a plate: the edge and its slope)."""
    axes: str = "xyz"
    """Which translations `position` locks: any of x, y, z ("x" makes a roller that slides along y and z)."""

    @model_validator(mode="after")
    def _axes(self):
        if not self.axes or set(self.axes) - set("xyz") or len(set(self.axes)) != len(self.axes):
            raise ValueError(f'axes = "{self.axes}": give a non-empty subset of "xyz", e.g. "y"')
        if self.rings > 1 and self.select != "perimeter":
            raise ValueError('rings applies to select = "perimeter" only')
        return self


class Waypoint(_Spec):
    t: NonNegFloat
    """Time [s]."""
    position: Vec3
    """Body centre [m]."""
    rotation: Vec3 = (0.0, 0.0, 0.0)
    """Euler angles about x, y, z [deg]."""


class BodySpec(_Spec):
    name: str
    """Unique name, used by metrics.load."""
    shape: Literal["box", "sphere", "plane"]
    """box (`size`), sphere (`radius`) or an infinite plane (`normal`, through `position`)."""
    motion: Literal["dynamic", "kinematic", "static"] = "dynamic"
    """dynamic: moved by forces; kinematic: follows `path` or `velocity`; static: never moves."""
    size: tuple[PositiveFloat, PositiveFloat, PositiveFloat] | None = None
    """box: edge lengths (x, y, z) [m]."""
    radius: PositiveFloat | None = None
    """sphere: radius [m]."""
    normal: Vec3 = (0.0, 1.0, 0.0)
    """plane: outward normal; the plane passes through `position`."""
    mass: PositiveFloat | None = None
    """dynamic: mass [kg]."""
    position: Vec3 = (0.0, 0.0, 0.0)
    """Centre [m]; with `place_on_mesh`, y is computed."""
    rotation: Vec3 = (0.0, 0.0, 0.0)
    """Euler angles about x, y, z [deg]."""
    place_on_mesh: bool = False
    """Put the body's bottom `gap` above the highest node sphere top, released from rest."""
    gap: NonNegFloat = 0.005
    """Clearance used by `place_on_mesh` [m]."""
    velocity: Vec3 = (0.0, 0.0, 0.0)
    """Initial velocity [m/s]; for a kinematic body without a path, its constant velocity."""
    gravity: bool = True
    """Whether gravity acts on the body."""
    lock_position: Bool3 = (False, False, False)
    """Freeze motion along world x, y, z (the original's cube: [true, false, true])."""
    lock_rotation: Bool3 = (False, False, False)
    """Freeze rotation about world x, y, z."""
    friction_static: NonNegFloat = 0.6
    """Static friction coefficient (Unity's default material: 0.6)."""
    friction_dynamic: NonNegFloat = 0.6
    """Dynamic friction coefficient."""
    restitution: Fraction = 0.0
    """Bounciness (0..1)."""
    drag: NonNegFloat = 0.0
    """Linear drag [1/s]."""
    angular_drag: NonNegFloat = 0.05
    """Angular drag [1/s]."""
    path: list[Waypoint] = []
    """kinematic: waypoints (held after the last). Between two waypoints the centre moves in a straight line and
    the body takes the shortest turn at a constant rate (spherical interpolation of the orientations, not of the
    Euler angles); a turn of 180 degrees or more needs a waypoint in between."""

    @model_validator(mode="after")
    def _shape_fields(self):
        if self.shape == "box" and self.size is None:
            raise ValueError(f"body '{self.name}': a box needs `size = [x, y, z]` [m]")
        if self.shape == "sphere" and self.radius is None:
            raise ValueError(f"body '{self.name}': a sphere needs `radius` [m]")
        if self.shape == "plane":
            if self.motion != "static":
                raise ValueError(f"body '{self.name}': a plane must have motion = \"static\"")
            if sum(c * c for c in self.normal) == 0:
                raise ValueError(f"body '{self.name}': plane normal must not be zero")
        if self.motion == "dynamic" and self.mass is None:
            raise ValueError(f"body '{self.name}': a dynamic body needs `mass` [kg]")
        if self.path and self.motion != "kinematic":
            raise ValueError(f"body '{self.name}': `path` is only for motion = \"kinematic\"")
        times = [w.t for w in self.path]
        if times != sorted(times) or len(set(times)) != len(times):
            raise ValueError(f"body '{self.name}': path times must increase strictly, got {times}")
        return self


class GripperStep(_Spec):
    """One step of a gripper's sequence; steps run one after another, each for `duration` seconds."""

    action: Literal["wait", "open", "close", "move", "turn"]
    """wait: hold still; open / close: move the jaws apart or together to `width`; move: carry the pinch point to `to`
    in a straight line; turn: rotate the whole gripper by `angle` about `axis` through `pivot`."""
    duration: PositiveFloat
    """How long the step takes [s]."""
    width: NonNegFloat | None = None
    """open / close: gap between the jaw faces at the end [m]; default the gripper's `open_width` / `closed_width`."""
    to: Vec3 | None = None
    """move: pinch point at the end [m]."""
    angle: float = 0.0
    """turn: rotation [deg], right-handed about `axis`."""
    axis: Vec3 = (1.0, 0.0, 0.0)
    """turn: world axis of the rotation."""
    pivot: Vec3 | None = None
    """turn: a point on the axis [m]; default the pinch point (turn in place). A pivot off the pinch point carries it
    along an arc."""

    @model_validator(mode="after")
    def _fields(self):
        if self.action == "move" and self.to is None:
            raise ValueError("a gripper `move` step needs `to = [x, y, z]` [m]")
        if self.action == "turn" and sum(c * c for c in self.axis) == 0:
            raise ValueError("a gripper `turn` step needs a non-zero `axis`")
        if self.width is not None and self.action not in ("open", "close"):
            raise ValueError(f"`width` belongs to open and close steps, not `{self.action}`")
        return self


def jaw_names(gripper: str) -> tuple[str, str]:
    """A gripper's two jaw bodies: (`<name>-jaw1` on its +y side, `<name>-jaw2` on -y)."""
    return f"{gripper}-jaw1", f"{gripper}-jaw2"


class GripperSpec(_Spec):
    """A two-jaw gripper: two kinematic box jaws that pinch along the gripper's local y axis, scripted by `sequence`.

    springmesh.grippers expands it into two kinematic bodies, `<name>-jaw1` (on +y) and `<name>-jaw2` (on -y),
    whose paths carry out the sequence; their contact forces are logged like any body's (`run --contact-log`).
    The defaults are the original's Scene 2 ABB jaws (unity-original.md 5.1)."""

    name: str
    """Unique name; the jaws are the bodies `<name>-jaw1` and `<name>-jaw2`."""
    position: Vec3
    """Pinch point at the start [m]: midway between the jaw faces, at the jaws' centre."""
    rotation: Vec3 = (0.0, 0.0, 0.0)
    """Euler angles about x, y, z [deg] of the gripper frame: local x is the approach (jaw length), local y the pinch
    axis, local z across the jaws."""
    jaw_size: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = (4.36, 0.69, 1.46)
    """Each jaw box's edges along local x, y (its thickness), z [m]; the original's ABB jaw colliders."""
    open_width: NonNegFloat = 1.31
    """Gap between the jaw faces when open [m]; the original's stroke 20 (jaw centres 1 m either side)."""
    closed_width: NonNegFloat = 0.3
    """Gap when closed [m]; less than the node diameter, so that the jaws squeeze the nodes between them (the grasp is
    penetration and friction, as in the original)."""
    width: NonNegFloat | None = None
    """Gap at the start [m]; default `open_width`."""
    start: NonNegFloat = 0.0
    """Time the sequence starts [s]; the gripper holds its start pose before."""
    friction_static: NonNegFloat = 0.9
    """Static friction coefficient of the jaws (the original's Gripper_Mat_1: 0.9)."""
    friction_dynamic: NonNegFloat = 0.9
    """Dynamic friction coefficient of the jaws."""
    sequence: list[GripperStep] = []
    """The steps, in order."""


class ForceSpec(_Spec):
    """A constant external force on every selected node [N each]."""

    select: Selector
    """Which nodes (as in [[freeze]]; the force acts on each)."""
    indices: list[Annotated[int, Field(ge=0)]] = []
    """Node indices for select = "indices"."""
    force: Vec3
    """Force on each selected node [N]."""


class ContactSpec(_Spec):
    stiffness: PositiveFloat | None = None
    """Penalty stiffness [N/m]; default: the heaviest load's weight over 0.1% of the node radius (at least 100 x the
    stiffest link). Set it for kinematic bodies that push the mesh: about (largest push force) / (allowed
    penetration)."""
    damping_ratio: NonNegFloat = 0.5
    """Normal damping as a fraction of critical for a node against a fixed surface."""
    friction_combine: Combine = "average"
    """How two friction coefficients combine (Unity's PhysicMaterial rule; the original: average)."""
    restitution_combine: Combine = "maximum"
    """How two bouncinesses combine (the original's node material: maximum)."""
    bounce_threshold: NonNegFloat = 2.0
    """Approach speed below which contacts do not bounce [m/s] (PhysX/Unity default 2)."""
    slip_speed: PositiveFloat = 1e-3
    """Sliding speed at which friction reaches its dynamic value [m/s] (smooth Coulomb law)."""
    self_collision: bool = False
    """Node-node contact between node spheres, linked neighbours included (on PhysX, linked pairs excepted:
    docs/engines.md)."""


class MetricsSpec(_Spec):
    d_mean_threshold: NonNegFloat = 0.0
    """Leave out nodes that moved less than this [m]: 0 is the paper's definition, 0.001 its chart script's."""
    load: str | None = None
    """Body whose weight gives K_eq; default: the first dynamic body."""


class SolverSpec(_Spec):
    newton_iterations: Annotated[int, Field(ge=1, le=100)] = 25
    """Most Newton iterations per implicit step."""
    newton_tolerance: PositiveFloat | None = None
    """Stop a step's Newton loop when no DOF's unbalanced force exceeds this [N];
    default 0.1 x the settle force threshold, so that a state called at rest is solved to 10x finer."""


class PhysxSpec(_Spec):
    """Settings of the physx solver (PhysX through SAPIEN); ignored by the others."""

    position_iterations: Annotated[int, Field(ge=1, le=255)] = 6
    """PGS position iterations (the original Unity project: 6)."""
    velocity_iterations: Annotated[int, Field(ge=0, le=255)] = 1
    """PGS velocity iterations (the original: 1)."""
    sleep_threshold: NonNegFloat = 1e-6
    """Mass-normalised kinetic energy below which PhysX puts a body to sleep [m^2/s^2]."""
    frozen_nodes: Literal["unity", "kinematic"] = "unity"
    """unity: a position freeze is a lock flag and the node keeps its mass in the PGS solve, softening
    the sheet as in the original; kinematic: nodes with all translations frozen are truly fixed
    (kinematic bodies), as on the native solver (for cross-engine comparisons)."""


class MujocoSpec(_Spec):
    """Settings of the mujoco solver; ignored by the others."""

    substeps: Annotated[int, Field(ge=1, le=1000)] = 4
    """MuJoCo steps per simulation.dt: contacts are resolved once per MuJoCo step, and a heavy load on
    gram-scale nodes needs dt / 4 at the paper's settings (MuJoCo reports an instability otherwise)."""
    integrator: Literal["discrete", "implicitfast", "implicit", "Euler", "RK4"] = "discrete"
    """MuJoCo's integrator. discrete (the default) is the only one implicit in the tendons' stiffness and
    damping: every link is a tendon between two bodies, which implicitfast and implicit integrate explicitly
    (MuJoCo 4.2 on), stable only while h c (1/m_a + 1/m_b) < 2."""


class FastSpec(_Spec):
    """Settings of the fast solver (Warp kernels); ignored by the others."""

    device: Literal["cpu", "cuda", "auto"] = "cpu"
    """cpu, cuda (falls back to the CPU with a warning where there is no GPU) or auto (CUDA when present)."""
    substeps: Annotated[int, Field(ge=1, le=10000)] | None = None
    """Substeps per simulation.dt; default: jacobi, the fewest that keep h^2 k / m <= 0.5 on every node
    (springmesh.solvers.fast.auto_substeps); cg, a quarter of that and at least 3 (backward Euler is stable
    at any step, but each substep linearizes the contacts once: springmesh.solvers.fast.default_substeps)."""
    scheme: Literal["cg", "jacobi"] = "cg"
    """cg: each substep's backward Euler system solved by preconditioned conjugate gradients (the native
    solver's dynamics); jacobi: one block-Jacobi sweep of backward Euler per substep (2-3x cheaper per
    simulated second; exact rest states, but slow motions of stiff damped materials run too slowly)."""
    cg_iterations: Annotated[int, Field(ge=1, le=1000)] | None = None
    """cg: conjugate-gradient iterations per substep, fixed so that a step is one captured graph; default:
    2 sqrt(kappa) of the nodes' diagonal blocks, 10 to 100 (springmesh.solvers.fast.auto_cg_iterations)."""


class MaterialSpec(_Spec):
    """An isotropic elastic material; the links' k and c, the node masses and the area, volume and
    bending elements are computed from it (springmesh.materials; docs/materials.md)."""

    youngs_modulus: PositiveFloat
    """E [Pa] (soft silicone ~1e5-1e6, rubber ~1e6-1e7, cotton fabric ~1e8 in-plane)."""
    poisson_ratio: Annotated[float, Field(gt=-1, lt=0.5, allow_inf_nan=False)]
    """nu [-]; sheets and pads reach the values springmesh.materials says (an error names the limit)."""
    thickness: PositiveFloat | None = None
    """Sheet thickness t [m]; required for single-layer meshes, ignored by pads (their layers are their thickness)."""
    density: PositiveFloat
    """rho [kg/m^3]: node masses are rho x cell area x t (pads: rho x cell volume), shared by the cell's nodes."""
    damping_ratio: NonNegFloat = 0.05
    """zeta [-] of the stiffness-proportional damping at `damping_frequency`."""
    damping_frequency: PositiveFloat | None = None
    """[Hz] at which `damping_ratio` holds; default: the lattice's highest frequency."""
    bending: bool = True
    """Sheets: hinges with D = E t^3 / (12 (1 - nu^2)); false: a membrane with no bending stiffness."""


class Scene(_Spec):
    name: str = "scene"
    """Names the output folder and the results."""
    description: str = ""
    """Free text; its first line is what `springmesh scenes` shows."""
    simulation: SimulationSpec = SimulationSpec()
    """Time step, duration, gravity, settle criterion."""
    mesh: MeshSpec
    """The lattice and its nodes."""
    links: LinkSpec = LinkSpec()
    """The link law and its constants."""
    material: MaterialSpec | None = None
    """Optional: compute k, c and the node masses from material properties instead of links.stiffness etc."""
    freeze: list[FreezeSpec] = []
    """Node locks; entries add up."""
    bodies: list[BodySpec] = []
    """Rigid bodies: loads, planes, jaws."""
    grippers: list[GripperSpec] = []
    """Two-jaw grippers with scripted sequences; each adds two kinematic jaw bodies."""
    forces: list[ForceSpec] = []
    """Constant forces on nodes."""
    contact: ContactSpec = ContactSpec()
    """Penalty contact and friction settings."""
    metrics: MetricsSpec = MetricsSpec()
    """How D_mean and K_eq are measured."""
    solver: SolverSpec = SolverSpec()
    """Native solver settings."""
    physx: PhysxSpec | None = None
    """Optional: PhysX solver settings (defaults: PGS 6/1, as the original)."""
    mujoco: MujocoSpec | None = None
    """Optional: MuJoCo solver settings."""
    fast: FastSpec | None = None
    """Optional: fast solver settings (device, substeps)."""

    @model_validator(mode="after")
    def _cross(self):
        names = self.body_names()
        if len(set(names)) != len(names):
            raise ValueError(f"body names must be unique, got {names}")
        if self.metrics.load is not None and self.metrics.load not in names:
            raise ValueError(f"metrics.load = '{self.metrics.load}' names no body; bodies: {names}")
        if links.law(self.links.law).rigid_nodes and self.mesh.nodes.kind != "rigid":
            raise ValueError(
                f'links.law = "{self.links.law}" turns nodes (angular drives, turning anchors): '
                'set mesh.nodes.kind = "rigid"'
            )
        if self.material is not None:
            self._material_fits()
        return self

    def _material_fits(self):
        raw = LinkSpec()
        replaced = [f"links.{f}" for f in ("stiffness", "damping", "diagonal_factor", "vertical_stiffness",
                                           "vertical_damping", "vertical_stiffness_increment",
                                           "vertical_damping_increment", "brace_factor")
                    if getattr(self.links, f) != getattr(raw, f)]
        if self.mesh.nodes.mass != NodeSpec().mass:
            replaced.append("mesh.nodes.mass")
        if replaced:
            raise ValueError(f"[material] computes {', '.join(replaced)}: remove them, or remove [material]")
        if self.mesh.layers == 1 and self.material.thickness is None:
            raise ValueError("material.thickness [m] is required for a single-layer sheet")
        if self.links.law == "anchor" and self.links.tolerance > 0:
            raise ValueError(
                f"links.tolerance = {self.links.tolerance} m: a dead zone has no small-strain stiffness to "
                "calibrate; set links.tolerance = 0 with [material], or use links.law = \"distance\""
            )

    def body_names(self) -> list[str]:
        """The model's bodies by name: `bodies`, then each gripper's two jaws (springmesh.grippers.all_bodies)."""
        return [*(b.name for b in self.bodies), *(jaw for g in self.grippers for jaw in jaw_names(g.name))]

    def hash(self) -> str:
        """Content hash of the fully resolved scene (every default filled in).

        Optional features a scene does not use (no [material], no grippers, single-ring freezes on every axis)
        leave no trace, so adding such a feature to the format keeps earlier scenes' hashes.
        """
        data = self.model_dump(mode="json")
        for optional in ("material", "physx", "mujoco", "fast"):
            if data.get(optional) is None:
                data.pop(optional, None)
        if data.get("grippers") == []:
            data.pop("grippers")
        mesh = data.get("mesh", {})
        if mesh.get("remove") == []:
            mesh.pop("remove")
        if mesh.get("rest_shape") is None:
            mesh.pop("rest_shape", None)
        settle = data.get("simulation", {}).get("settle", {})
        if settle.get("test") == "residual":
            settle.pop("test")
        for f in data.get("freeze", []):
            if f.get("rings") == 1:
                f.pop("rings")
            if f.get("axes") == "xyz":
                f.pop("axes")
        blob = json.dumps(data, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def with_updates(self, updates: dict) -> "Scene":
        """A copy with dotted-key updates, validated again.

        Keys are dotted paths: {"mesh.cells": [10, 10], "bodies.cube.mass": 5.0}; a list entry is
        named by its index ("bodies.0.mass") or, for bodies, by its name.
        """
        data = self.model_dump(mode="json")
        for key, value in updates.items():
            node = data
            parts = key.split(".")
            for p in parts[:-1]:
                node = _child(node, p, key)
            last = parts[-1]
            if isinstance(node, list):
                node[_list_index(node, last, key)] = value
            else:
                node[last] = value
        return scene_from_dict(data, source=f"{self.name} with {sorted(updates)}")

    def get(self, key: str):
        """The value at a dotted key, as with_updates names it ("links.stiffness", "bodies.cube.mass")."""
        node = self.model_dump(mode="json")
        for part in key.split("."):
            if isinstance(node, list):
                node = node[_list_index(node, part, key)]
            elif isinstance(node, dict) and part in node:
                node = node[part]
            else:
                raise SceneError(f"`{key}`: the scene has no field '{part}' there (see docs/scene-format.md)")
        return node


def _list_index(items: list, part: str, key: str) -> int:
    if part.isdigit() and int(part) < len(items):
        return int(part)
    for i, item in enumerate(items):
        if isinstance(item, dict) and item.get("name") == part:
            return i
    names = [item.get("name") for item in items if isinstance(item, dict) and "name" in item]
    raise SceneError(
        f"`{key}`: no list entry '{part}' (entries: {list(range(len(items)))}" + (f", names {names})" if names else ")")
    )


def _child(node, part: str, key: str):
    if isinstance(node, list):
        return node[_list_index(node, part, key)]
    if not isinstance(node, dict):
        raise SceneError(f"`{key}`: '{part}' is inside a value, not a table")
    return node.setdefault(part, {})


def _format_validation_error(err: ValidationError, source: str) -> str:
    lines = [f"{source}: invalid scene"]
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"] if not str(p).startswith("function-after"))
        loc = loc or "(top level)"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key (check the spelling; see docs/scene-format.md for the allowed keys)"
        value = e.get("input")
        shown = "" if isinstance(value, dict) or e["type"] == "missing" else f" (got {value!r})"
        lines.append(f"  field `{loc}`{shown}: {msg}")
    return "\n".join(lines)


def _type_name(ann) -> str:
    import types
    import typing

    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if origin is Annotated:
        return _type_name(args[0])
    if origin in (typing.Union, types.UnionType):
        names = " or ".join(_type_name(a) for a in args if a is not type(None))
        return names + (" or none" if type(None) in args else "")
    if origin is Literal:
        return " / ".join(f'"{a}"' if isinstance(a, str) else str(a) for a in args)
    if origin is tuple:
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if origin is list:
        return "list of " + _type_name(args[0])
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return "table"
    return getattr(ann, "__name__", str(ann))


def reference_markdown() -> str:
    """The scene format's reference, one table per section, from the field docstrings (docs/scene-format.md)."""
    sections = [
        ("(top level)", Scene), ("[simulation]", SimulationSpec), ("[simulation.settle]", SettleSpec),
        ("[mesh]", MeshSpec), ("[mesh.nodes]", NodeSpec), ("[links]", LinkSpec), ("[material]", MaterialSpec),
        ("[[freeze]]", FreezeSpec),
        ("[[bodies]]", BodySpec), ("[[bodies]].path (list of tables)", Waypoint), ("[[forces]]", ForceSpec),
        ("[[grippers]]", GripperSpec), ("[[grippers]].sequence (list of tables)", GripperStep),
        ("[contact]", ContactSpec), ("[metrics]", MetricsSpec), ("[solver]", SolverSpec), ("[physx]", PhysxSpec),
        ("[mujoco]", MujocoSpec), ("[fast]", FastSpec),
    ]
    out = [
        "# Scene file reference",
        "",
        "Generated by `python docs/make_scene_reference.py` from the field docstrings in `src/springmesh/scene.py`;",
        "a test keeps it current. SI units throughout; unknown keys are rejected. Presets: `springmesh scenes`,",
        "and `springmesh scenes NAME` prints one to start from.",
        "",
    ]
    for title, model in sections:
        out += [f"## {title}", ""]
        if model.__doc__ and model is not Scene:
            out += [" ".join(model.__doc__.split()), ""]
        out += ["| key | type | default | meaning |", "|---|---|---|---|"]
        for name, f in model.model_fields.items():
            ann = _type_name(f.annotation)
            default = "required" if f.is_required() else repr(f.get_default(call_default_factory=True))
            if isinstance(f.get_default(call_default_factory=True), BaseModel):
                default = "(its section)"
            doc = " ".join((f.description or "").split())
            out.append(f"| `{name}` | {ann} | `{default}` | {doc} |".replace("`required`", "**required**"))
        out.append("")
    return "\n".join(out)


def scene_from_dict(data: dict, *, source: str = "scene") -> Scene:
    """(plain dict, as parsed from TOML) -> validated Scene, or SceneError naming each bad field."""
    try:
        return Scene.model_validate(data)
    except ValidationError as err:
        raise SceneError(_format_validation_error(err, source)) from None


def list_presets() -> dict[str, str]:
    """Preset name -> one-line description, for every scene shipped in the package."""
    out = {}
    for item in sorted(resources.files("springmesh.presets").iterdir(), key=lambda p: p.name):
        if item.name.endswith(".toml"):
            data = tomllib.loads(item.read_text())
            out[item.name[:-5]] = data.get("description", "").strip().splitlines()[0] if data.get("description") else ""
    return out


def preset_text(name: str) -> str:
    item = resources.files("springmesh.presets") / f"{name}.toml"
    if not item.is_file():
        raise SceneError(f"no preset named '{name}'; presets: {', '.join(list_presets())}")
    return item.read_text()


def load_scene(path_or_preset: str | Path) -> Scene:
    """(a TOML file path, or a preset name from `list_presets()`) -> validated Scene."""
    p = Path(path_or_preset)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise SceneError(f"{p}: no such scene file")
        text, source = p.read_text(), str(p)
    else:
        text, source = preset_text(str(path_or_preset)), f"preset '{path_or_preset}'"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{source}: not valid TOML: {err}") from None
    shape = data.get("mesh", {}).get("rest_shape") if isinstance(data.get("mesh"), dict) else None
    if isinstance(shape, str) and not Path(shape).is_absolute() and (p.suffix == ".toml" or p.exists()):
        data["mesh"]["rest_shape"] = str((p.parent / shape).resolve())  # relative to the scene file
    return scene_from_dict(data, source=source)
