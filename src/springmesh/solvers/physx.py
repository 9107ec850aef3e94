r"""PhysX backend through SAPIEN 3 (CPU): the original's method, rigid bodies and joints, exactly.

Every node is a PhysX rigid body with a sphere collider; links are PhysX joints set up as the Unity
original sets up its SpringJoints and ConfigurableJoints (../docs/engines.md, unity-original.md
sections 2 and 9):

anchor        a distance joint from a's centre to the point fixed to b at their initial offset,
              spring k, damper c, active beyond max_distance + tolerance (SAPIEN exposes no joint
              tolerance; a max-distance limit of 0.025 m with the spring gives the same static law)
distance      a distance joint between the centres with min = max = the rest length
configurable  a D6 joint with linear drives (k, c) to the initial offset and twist/swing drives
              (k_r, c_r); the soft *spherical* linear limit is a second distance joint (max = limit,
              spring 10 k, damper 10 c), since SAPIEN's D6 limits are per axis (a box)

Unity's freeze semantics: FreezeRotation is infinite inertia (Unity zeroes the inertia tensor; lock
flags alone let the cube fall through), FreezePosition is a lock flag, so a frozen perimeter node
keeps its mass in the PGS solve. Nodes do not collide with each other. The solver is PGS with the
original project's 6 position and 1 velocity iterations at the scene's dt, unless the scene's
[physx] table says otherwise. PhysX works in float32; its PGS solve is not converged at 6/1
iterations, so this backend has no static residual: a run settles on speeds alone.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import SceneError
from ..links import LinkLaw
from ..model import Model, Motion, Shape
from ..options import PhysxOptions
from ..state import State
from .engine import EngineSolver, refuse_unexpressed_laws


def _import():
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # SAPIEN warns when it falls back to its own Vulkan loader
            import sapien
            import sapien.physx as physx
    except ImportError as err:  # pragma: no cover - exercised where the extra is absent
        raise SceneError(
            "the physx solver needs SAPIEN: pip install 'springmesh[physx]' (or pip install sapien)"
        ) from err
    return sapien, physx


def _f32(v) -> np.ndarray:
    return np.asarray(v, dtype=np.float32)


def _plane_pose(sapien, point, normal):
    """PhysX planes face +x; turn +x onto the normal."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    x = np.array([1.0, 0.0, 0.0])
    axis = np.cross(x, n)
    s, c = np.linalg.norm(axis), float(np.dot(x, n))
    if s < 1e-12:
        q = np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 0.0, 1.0, 0.0])
    else:
        angle = np.arctan2(s, c)
        q = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis / s])
    return sapien.Pose(_f32(point), _f32(q))


class PhysxSolver(EngineSolver):
    """Runs a Model on PhysX; `step(state)` advances the engine's own state and returns a copy."""

    name = "physx"

    def __init__(self, model: Model, options: PhysxOptions | None = None):
        refuse_unexpressed_laws(model, "physx")
        sapien, physx = _import()
        self._sapien = sapien
        self.model = m = model
        cfg = self.options = options or m.options.physx
        self.position_iterations = cfg.position_iterations
        self.velocity_iterations = cfg.velocity_iterations
        sleep = cfg.sleep_threshold
        self.frozen_kinematic = cfg.frozen_nodes == "kinematic"
        self._check(m)
        physx.set_scene_config(gravity=_f32(m.gravity), enable_tgs=False,
                               bounce_threshold=float(m.contact.bounce_threshold))
        physx.set_body_config(solver_position_iterations=self.position_iterations,
                              solver_velocity_iterations=self.velocity_iterations, sleep_threshold=sleep)
        self.scene = sapien.Scene([physx.PhysxCpuSystem()])
        self.scene.set_timestep(m.dt)
        self.nodes = [self._node(physx, i) for i in range(m.node_count)]
        self.bodies = [self._body(physx, i) for i in range(m.body_count)]
        # component -> ("n" node | "b" body, index), to attribute contact impulses
        self._owner = {id(b): ("n", i) for i, b in enumerate(self.nodes)}
        self._owner.update({id(b): ("b", i) for i, b in enumerate(self.bodies)})
        for k in range(m.link_count):
            self._link(physx, k)
        self._time = 0.0
        self._pushed = np.flatnonzero(np.any(m.node_force != 0, axis=1))
        self._returned: State | None = None

    # ------------------------------------------------------------------ build
    @staticmethod
    def _check(m: Model):
        if m.hinge_nodes.shape[0] or m.area_nodes.shape[0] or m.volume_nodes.shape[0]:
            raise SceneError(
                "the physx solver has no hinge, area or volume elements: a [material] scene runs there only with "
                "material.bending = false and poisson_ratio = 1/3 (distance law; pads 1/4), or use solver native"
            )

    def _node(self, physx, i):
        m = self.model
        b = physx.PhysxRigidDynamicComponent()
        if m.node_radius[i] > 0:
            mat = physx.PhysxMaterial(float(m.node_friction_static[i]), float(m.node_friction_dynamic[i]),
                                      float(m.node_restitution[i]))
            shape = physx.PhysxCollisionShapeSphere(float(m.node_radius[i]), mat)
            # SAPIEN's groups: a and b touch where (a0 & b1) or (b0 & a1). Bodies are [2, 1]; nodes [1, 2] touch
            # them but not each other, nodes [1, 3] (self-collision) each other too
            shape.set_collision_groups([1, 3 if m.contact.self_collision else 2, 0, 0])
            b.attach(shape)
        lock = m.node_lock[i]
        if self.frozen_kinematic and lock[:3].all():
            b.set_kinematic(True)
            e = self._sapien.Entity()
            e.add_component(b)
            e.set_pose(self._sapien.Pose(_f32(m.node_position[i])))
            self.scene.add_entity(e)
            return b
        b.set_mass(float(m.node_mass[i]))
        # FreezeRotation = infinite inertia, as Unity does it
        b.set_inertia([0.0, 0.0, 0.0] if lock[3:].all() else [float(m.node_inertia[i])] * 3)
        turns = [False] * 3 if lock[3:].all() else [bool(v) for v in lock[3:]]  # all locked: the inertia does it
        b.set_locked_motion_axes([bool(v) for v in lock[:3]] + turns)
        b.set_linear_damping(float(m.node_drag[i]))
        b.set_angular_damping(float(m.node_angular_drag[i]))
        b.set_disable_gravity(not bool(m.node_gravity[i]))
        e = self._sapien.Entity()
        e.add_component(b)
        e.set_pose(self._sapien.Pose(_f32(m.node_position[i])))
        self.scene.add_entity(e)
        return b

    def _body(self, physx, i):
        m = self.model
        mat = physx.PhysxMaterial(float(m.body_friction_static[i]), float(m.body_friction_dynamic[i]),
                                  float(m.body_restitution[i]))
        shape_kind = Shape(m.body_shape[i])
        if shape_kind == Shape.BOX:
            shape = physx.PhysxCollisionShapeBox(_f32(m.body_half_extents[i]), mat)
        elif shape_kind == Shape.SPHERE:
            shape = physx.PhysxCollisionShapeSphere(float(m.body_half_extents[i, 0]), mat)
        else:
            shape = physx.PhysxCollisionShapePlane(mat)
        shape.set_collision_groups([2, 1, 0, 0])
        motion = Motion(m.body_motion[i])
        e = self._sapien.Entity()
        if motion == Motion.STATIC or shape_kind == Shape.PLANE:
            b = physx.PhysxRigidStaticComponent()
            b.attach(shape)
            e.add_component(b)
            pose = (_plane_pose(self._sapien, m.body_position[i], m.body_normal[i]) if shape_kind == Shape.PLANE
                    else self._sapien.Pose(_f32(m.body_position[i]), _f32(m.body_rotation[i])))
            e.set_pose(pose)
            self.scene.add_entity(e)
            return b
        b = physx.PhysxRigidDynamicComponent()
        b.attach(shape)
        if motion == Motion.KINEMATIC:
            b.set_kinematic(True)
        else:
            b.set_mass(float(m.body_mass[i]))
            lock = m.body_lock[i]
            inertia = np.where(lock[3:], 0.0, m.body_inertia[i])  # FreezeRotation: infinite inertia
            b.set_inertia(_f32(inertia))
            b.set_locked_motion_axes([bool(v) for v in lock])
            b.set_linear_damping(float(m.body_drag[i]))
            b.set_angular_damping(float(m.body_angular_drag[i]))
            b.set_disable_gravity(not bool(m.body_gravity[i]))
        e.add_component(b)
        e.set_pose(self._sapien.Pose(_f32(m.body_position[i]), _f32(m.body_rotation[i])))
        self.scene.add_entity(e)
        if motion == Motion.DYNAMIC:
            b.set_linear_velocity(_f32(m.body_velocity[i]))
        return b

    def _joint(self, physx, cls, k, *, at_offset: bool):
        m = self.model
        a, b = m.link_ends[k]
        j = cls(self.nodes[a])
        j.set_parent(self.nodes[b])
        j.set_pose_in_child(self._sapien.Pose())
        j.set_pose_in_parent(self._sapien.Pose(_f32(m.link_rest_offset[k]) if at_offset else _f32([0, 0, 0])))
        self.nodes[a].entity.add_component(j)
        return j

    def _link(self, physx, k):
        m = self.model
        law = LinkLaw(m.link_law[k])
        stiff, damp = float(m.link_stiffness[k]), float(m.link_damping[k])
        if law == LinkLaw.ANCHOR:
            j = self._joint(physx, physx.PhysxDistanceJointComponent, k, at_offset=True)
            upper = float(m.link_max_distance[k] + m.link_tolerance[k])
            lower = max(0.0, float(m.link_min_distance[k] - m.link_tolerance[k]))
            j.set_limit(lower, upper, stiff, damp)
        elif law == LinkLaw.DISTANCE:
            j = self._joint(physx, physx.PhysxDistanceJointComponent, k, at_offset=False)
            L0 = float(m.link_rest_length[k])
            j.set_limit(L0, L0, stiff, damp)
        else:
            j = self._joint(physx, physx.PhysxDriveComponent, k, at_offset=True)
            for axis in "xyz":
                getattr(j, f"set_drive_property_{axis}")(stiff, damp)
            kr, cr = float(m.link_angular_stiffness[k]), float(m.link_angular_damping[k])
            j.set_drive_property_twist(kr, cr)
            j.set_drive_property_swing(kr, cr)
            j.set_drive_target(self._sapien.Pose())
            lim = self._joint(physx, physx.PhysxDistanceJointComponent, k, at_offset=True)
            lim.set_limit(0.0, float(m.link_limit[k]), float(m.link_limit_stiffness[k]), float(m.link_limit_damping[k]))

    # ------------------------------------------------------------------ stepping
    def step(self, s: State) -> State:
        """(state at t) -> state at t + dt. The engine keeps its own state; a state other than the one this
        solver returned last (the initial one, or one given to Simulator.set_state) is loaded into it first."""
        m = self.model
        if s is not self._returned:
            self.load(s)
        for i in self._pushed:
            self.nodes[i].add_force_torque(_f32(m.node_force[i]), _f32([0, 0, 0]))
        t1 = s.time + m.dt
        for i, path in enumerate(m.body_path):
            if path is not None and m.body_motion[i] == Motion.KINEMATIC:
                p, q = path.pose(t1)
                self.bodies[i].set_kinematic_target(self._sapien.Pose(_f32(p), _f32(q)))
        self.scene.step()
        out = self._read(t1, s.step + 1)
        self._friction_from_momentum(s, out)
        if not (np.all(np.isfinite(out.positions)) and np.all(np.isfinite(out.body_positions))):
            from ..errors import SimulationError

            raise SimulationError(
                f"PhysX produced non-finite positions at step {s.step + 1} (t = {t1:.4g} s); reduce simulation.dt "
                f"or raise [physx] position_iterations (now {self.position_iterations})", step=s.step + 1, time=t1)
        self._returned = out
        return out

    def friction_measured(self) -> np.ndarray:
        """Dynamic bodies' free axes: friction there is their momentum change less every other force."""
        m = self.model
        return (m.body_motion == Motion.DYNAMIC)[:, None] & ~m.body_lock[:, :3]

    def _friction_from_momentum(self, s0: State, s1: State) -> None:
        """SAPIEN reports each contact point's normal impulse only, so a dynamic body's friction is what its momentum
        change leaves over: m (v1 - v0) / dt - weight + drag - normal force, in its free axes. Where that cannot be
        told (a locked axis, a kinematic or static body) friction stays NaN and the contact force is the normal
        force alone (docs/solvers.md)."""
        m = self.model
        friction = np.full((m.body_count, 3), np.nan)
        measured = self.friction_measured()
        for i in np.flatnonzero(measured.any(axis=1)):
            free = measured[i]
            weight = m.body_mass[i] * m.gravity if m.body_gravity[i] else np.zeros(3)
            # PhysX damps velocity by v / (1 + c dt) each step
            drag = m.body_mass[i] * m.body_drag[i] * s1.body_velocities[i]
            total = m.body_mass[i] * (s1.body_velocities[i] - s0.body_velocities[i]) / m.dt - weight + drag
            f = total - s1.body_contact_force[i]
            friction[i, free] = f[free]
            s1.body_contact_force[i, free] = total[free]
        s1.body_friction_force[...] = friction

    def load(self, s: State) -> None:
        """Put a State into the engine: pose and velocities of every node and dynamic body, in one packed write."""
        rows, body_rows = self._index()
        system = self.scene.physx_system
        packed = np.frombuffer(system.pack(), dtype=np.float32).reshape(-1, 13).copy()
        packed[rows] = np.concatenate([s.rotations, s.positions, s.velocities, s.angular_velocities], axis=1)
        moving = body_rows >= 0
        if np.any(moving):
            packed[body_rows[moving]] = np.concatenate(
                [s.body_rotations, s.body_positions, s.body_velocities, s.body_angular_velocities], axis=1)[moving]
        system.unpack(packed.astype(np.float32).tobytes())

    def _index(self):
        """Rows of each node and body in the system's packed state (dynamic components in creation order)."""
        if getattr(self, "_rows", None) is None:
            order = {id(c): k for k, c in enumerate(self.scene.physx_system.get_rigid_dynamic_components())}
            self._rows = np.array([order[id(b)] for b in self.nodes], dtype=int)
            self._body_rows = np.array([order.get(id(b), -1) for b in self.bodies], dtype=int)
        return self._rows, self._body_rows

    def _read(self, t: float, step: int) -> State:
        """The engine's state as a State, from one packed copy: per dynamic body q (w, x, y, z), p, v, w."""
        m = self.model
        rows, body_rows = self._index()
        packed = np.frombuffer(self.scene.physx_system.pack(), dtype=np.float32).reshape(-1, 13).astype(float)
        nodes = packed[rows]
        bodies = packed[np.maximum(body_rows, 0)] if m.body_count else np.zeros((0, 13))
        static = body_rows < 0
        BP, BQ = bodies[:, 4:7].copy(), bodies[:, 0:4].copy()
        BV, BW = bodies[:, 7:10].copy(), bodies[:, 10:13].copy()
        BP[static], BQ[static] = m.body_position[static], m.body_rotation[static]
        BV[static], BW[static] = 0.0, 0.0
        body_f, friction_f, node_f = self._contact_forces()
        return State(time=t, step=step, positions=nodes[:, 4:7], velocities=nodes[:, 7:10], rotations=nodes[:, 0:4],
                     angular_velocities=nodes[:, 10:13], body_positions=BP, body_rotations=BQ, body_velocities=BV,
                     body_angular_velocities=BW, body_contact_force=body_f, node_contact_force=node_f,
                     body_friction_force=friction_f)

    def _contact_forces(self):
        """(force the nodes exert on each body, its friction part, contact force on each node) [N], from the last
        step's contact impulses; each point's impulse splits along its normal (normal force) and across it
        (friction)."""
        m = self.model
        body_f = np.zeros((m.body_count, 3))
        friction_f = np.zeros((m.body_count, 3))
        node_f = np.zeros((m.node_count, 3))
        if not m.body_count and not m.contact.self_collision:
            return body_f, friction_f, node_f
        index = self._owner
        for c in self.scene.get_contacts():
            a, b = (index.get(id(x)) for x in c.bodies)
            if a is None or b is None or not c.points:
                continue
            impulse = np.array([p.impulse for p in c.points], dtype=float)
            normal = np.array([p.normal for p in c.points], dtype=float)
            along = np.sum(impulse * normal, axis=1)[:, None] * normal
            f = impulse.sum(axis=0) / m.dt  # PhysX reports the impulse on the first body of the pair
            f_tangent = (impulse - along).sum(axis=0) / m.dt
            for (kind, i), (other, _), sign in ((a, b, 1.0), (b, a, -1.0)):
                if kind == "n":
                    node_f[i] += sign * f
                elif other == "n":  # what the mesh exerts on a body
                    body_f[i] += sign * f
                    friction_f[i] += sign * f_tangent
        return body_f, friction_f, node_f


__all__ = ["PhysxSolver"]
