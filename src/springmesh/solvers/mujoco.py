r"""MuJoCo backend: a springmesh model compiled to MJCF, nodes as bodies and links as tendons.

`to_mjcf(model)` writes a self-contained MJCF file (`springmesh export-mjcf`); `MujocoSolver` runs it.

nodes         a body per node with a sphere geom (touching each other only with contact.self_collision,
              in MuJoCo's own soft-contact law rather than the native penalty), one slide
              joint per free translation and a ball joint when the node turns; a node frozen in every
              DOF is a fixed body; `gravcomp` cancels gravity where the mesh has none
anchor        a spatial tendon from a site at a's centre to a site on b at a's rest offset (so it turns
              with b), spring k and damper c, its spring length a dead band [min - tol, max + tol]
distance      a spatial tendon between the two centres, spring length = the rest length
configurable  the linear drive as a zero-length tendon (k |Delta|^2 / 2 is the drive's energy) and the
              soft spherical limit as a second tendon, a cable of the limit's length (10 k, 10 c: pull-only,
              its damper acting beyond the limit only, as native's); angular drives have no MuJoCo
              counterpart between two bodies and are refused
bodies        boxes and spheres with slide/ball joints as their locks allow, planes as world geoms,
              kinematic bodies as mocap bodies following their paths

Every link is a tendon between two bodies, so only the `discrete` integrator (the default) treats its
spring and damper implicitly; implicitfast and implicit integrate them explicitly (MuJoCo 4.2 on).

MuJoCo resets the state silently when the accelerations blow up; this backend watches the
`mjWARN_BADQACC` counter and reports that as an instability with the step and a smaller dt.
The tendon damper acts along the tendon, so a CJ link's damping is along Delta rather than
isotropic: transients differ from the native model's, rest states do not.
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError, SimulationError
from ..links import LinkLaw
from ..model import Model, Motion, Shape, combine
from ..options import MujocoOptions
from ..state import State
from .engine import EngineSolver, refuse_unexpressed_laws

CABLE_EPSILON = 1e-9
"""An anchor's dead band starts at this fraction of its upper end rather than at 0, which would make the
tendon a cable (MuJoCo 4.1 on: pull-only, no damping when slack)."""


def _import():
    try:
        import mujoco
    except ImportError as err:  # pragma: no cover - exercised where the extra is absent
        raise SceneError("the mujoco solver needs MuJoCo: pip install 'springmesh[mujoco]' "
                         "(or pip install mujoco)") from err
    return mujoco


def _v(x) -> str:
    return " ".join(f"{float(c):.10g}" for c in np.ravel(x))


def _quat(q) -> str:
    return _v(q)  # both use (w, x, y, z)


def _joints(prefix: str, lock: np.ndarray, *, mass: float, inertia: float, drag: float,
            angular_drag: float) -> list[str]:
    out = []
    for k, axis in enumerate(("1 0 0", "0 1 0", "0 0 1")):
        if not lock[k]:
            out.append(f'<joint name="{prefix}t{k}" type="slide" axis="{axis}" damping="{mass * drag:.10g}"/>')
    if not lock[3:].any():
        out.append(f'<joint name="{prefix}r" type="ball" damping="{inertia * angular_drag:.10g}"/>')
    elif not lock[3:].all():
        raise SceneError(f"{prefix}: MuJoCo export needs a body's rotations all free or all locked, got "
                         f"{lock[3:].tolist()}")
    return out


def to_mjcf(model: Model, *, options: MujocoOptions | None = None) -> str:
    """(Model) -> MJCF text: a complete model a MuJoCo user can load or include."""
    m = model
    refuse_unexpressed_laws(m, "mujoco")
    if m.hinge_nodes.shape[0] or m.area_nodes.shape[0] or m.volume_nodes.shape[0]:
        raise SceneError(
            "MuJoCo export has no hinge, area or volume elements: a [material] scene exports only with "
            "material.bending = false and poisson_ratio = 1/3 (distance law), or use solver native"
        )
    ang = (m.link_law == LinkLaw.CONFIGURABLE) & (m.link_angular_stiffness > 0)
    turning = ~m.node_lock[:, 3:].all(axis=1)
    a_all, b_all = m.link_ends.T
    if np.any(ang & (turning[a_all] | turning[b_all])):
        raise SceneError(
            "links.law = \"configurable\" with angular drives on turning nodes: MuJoCo has no spring on the relative "
            "orientation of two bodies; set links.angular_stiffness = 0, freeze the nodes' rotation, or use solver "
            "native or physx"
        )
    cfg = options or m.options.mujoco
    substeps, integrator = cfg.substeps, cfg.integrator
    dt = m.dt / substeps
    lines = [
        f'<mujoco model="{m.provenance.name}">',
        f"  <!-- springmesh {m.provenance.name}: {m.node_count} nodes, {m.link_count} links; one simulation step of "
        f"{m.dt:g} s is {substeps} MuJoCo steps -->",
        f'  <option timestep="{dt:.10g}" gravity="{_v(m.gravity)}" integrator="{integrator}"/>',
        '  <size memory="2000M"/>' if m.node_count > 5000 else "",
        "  <worldbody>",
    ]
    node_affinity = 2 if m.contact.self_collision else 0
    # MuJoCo takes the larger of two geoms' friction: nodes and bodies both carry the pair's combined value
    # (contact.friction_combine), so the larger is that value (exactly so where the coefficients are uniform);
    # a priority would also hand the node geoms' solver parameters to any other model's geoms, such as a gripper's
    mu_node = _combined_friction(m)[0]
    for i in range(m.node_count):
        lock = m.node_lock[i]
        mass = float(m.node_mass[i])
        inertia = float(m.node_inertia[i])
        attrs = f'name="n{i}" pos="{_v(m.node_position[i])}"' + ("" if m.node_gravity[i] else ' gravcomp="1"')
        lines.append(f"    <body {attrs}>")
        if not lock.all():
            lines.append(f'      <inertial pos="0 0 0" mass="{mass:.10g}" '
                         f'diaginertia="{_v([max(inertia, 1e-12)] * 3)}"/>')
            for j in _joints(f"n{i}", lock, mass=mass, inertia=inertia, drag=float(m.node_drag[i]),
                             angular_drag=float(m.node_angular_drag[i])):
                lines.append("      " + j)
        if m.node_radius[i] > 0:
            # collision bits: bodies are contype 1 / conaffinity 2, nodes contype 2, so nodes touch bodies;
            # with self-collision the nodes' conaffinity 2 lets them touch each other too (linked pairs included,
            # as the original's enableCollision = true joints and the native solver have them)
            lines.append(f'      <geom type="sphere" size="{m.node_radius[i]:.10g}" contype="2" '
                         f'conaffinity="{node_affinity}" '
                         f'friction="{mu_node[i]:.10g} 0.005 0.0001" mass="0"/>')
        lines.append(f'      <site name="s{i}" pos="0 0 0" size="{0.1 * m.topology.spacing:.6g}"/>')
        for k in np.flatnonzero((b_all == i) & (m.link_law != LinkLaw.DISTANCE)):
            lines.append(f'      <site name="a{k}" pos="{_v(m.link_rest_offset[k])}"/>')
        lines.append("    </body>")
    for i in range(m.body_count):
        lines += _body(m, i)
    lines.append("  </worldbody>")
    lines.append("  <tendon>")
    for k in range(m.link_count):
        a, b = m.link_ends[k]
        law = LinkLaw(m.link_law[k])
        stiff, damp = float(m.link_stiffness[k]), float(m.link_damping[k])
        if law == LinkLaw.DISTANCE:
            pair, length = f'<site site="s{a}"/><site site="s{b}"/>', f"{m.link_rest_length[k]:.10g}"
        elif law == LinkLaw.ANCHOR:
            hi = float(m.link_max_distance[k] + m.link_tolerance[k])
            # a band starting at 0 is a MuJoCo cable, whose damper goes slack with its spring; the anchor's
            # damper acts inside the dead zone too, so the band starts a hair above 0
            lo = max(CABLE_EPSILON * hi, float(m.link_min_distance[k] - m.link_tolerance[k]))
            band = f"{lo:.10g} {hi:.10g}" if hi > 0 else "0"
            pair, length = f'<site site="s{a}"/><site site="a{k}"/>', band
        else:
            pair, length = f'<site site="s{a}"/><site site="a{k}"/>', "0"
        lines.append(f'    <spatial name="l{k}" stiffness="{stiff:.10g}" damping="{damp:.10g}" '
                     f'springlength="{length}">{pair}</spatial>')
        if law == LinkLaw.CONFIGURABLE and m.link_limit_stiffness[k] > 0:
            lines.append(
                f'    <spatial name="limit{k}" stiffness="{m.link_limit_stiffness[k]:.10g}" '
                f'damping="{m.link_limit_damping[k]:.10g}" springlength="0 {m.link_limit[k]:.10g}">{pair}</spatial>'
            )
    lines.append("  </tendon>")
    lines.append("</mujoco>")
    return "\n".join(line for line in lines if line) + "\n"


def _combined_friction(m: Model) -> tuple[np.ndarray, np.ndarray]:
    """(per node, per body) the dynamic friction of a node-body pair by the scene's rule, each taken against the
    other side's mean: what the node and body geoms carry so that MuJoCo's larger-of-two is the pair's value."""
    rule = m.contact.friction_combine
    if not m.body_count:
        return m.node_friction_dynamic.copy(), np.zeros(0)
    nodes = combine(m.node_friction_dynamic, float(np.mean(m.body_friction_dynamic)), rule)
    bodies = combine(float(np.mean(m.node_friction_dynamic)), m.body_friction_dynamic, rule)
    return np.asarray(nodes, dtype=float), np.asarray(bodies, dtype=float)


def _body(m: Model, i: int) -> list[str]:
    shape = Shape(m.body_shape[i])
    motion = Motion(m.body_motion[i])
    he = m.body_half_extents[i]
    fr = f'friction="{_combined_friction(m)[1][i]:.10g} 0.005 0.0001"'
    if shape == Shape.PLANE:
        return [f'    <geom name="{m.body_name[i]}" type="plane" size="0 0 1" pos="{_v(m.body_position[i])}" '
                f'zaxis="{_v(m.body_normal[i])}" contype="1" conaffinity="2" {fr}/>']
    geom = (f'<geom name="{m.body_name[i]}" type="box" size="{_v(he)}"' if shape == Shape.BOX
            else f'<geom name="{m.body_name[i]}" type="sphere" size="{he[0]:.10g}"')
    geom += f' contype="1" conaffinity="2" {fr}/>'
    if motion == Motion.STATIC:
        return [f'    <body name="b_{m.body_name[i]}" pos="{_v(m.body_position[i])}" '
                f'quat="{_quat(m.body_rotation[i])}">',
                "      " + geom, "    </body>"]
    if motion == Motion.KINEMATIC:
        return [f'    <body name="b_{m.body_name[i]}" mocap="true" pos="{_v(m.body_position[i])}" '
                f'quat="{_quat(m.body_rotation[i])}">',
                "      " + geom, "    </body>"]
    mass = float(m.body_mass[i])
    out = [f'    <body name="b_{m.body_name[i]}" pos="{_v(m.body_position[i])}" quat="{_quat(m.body_rotation[i])}"'
           + ("" if m.body_gravity[i] else ' gravcomp="1"') + ">",
           f'      <inertial pos="0 0 0" mass="{mass:.10g}" diaginertia="{_v(m.body_inertia[i])}"/>']
    out += ["      " + j for j in _joints(f"b{i}", m.body_lock[i], mass=mass, inertia=float(np.mean(m.body_inertia[i])),
                                          drag=float(m.body_drag[i]), angular_drag=float(m.body_angular_drag[i]))]
    out += ["      " + geom, "    </body>"]
    return out


class MujocoSolver(EngineSolver):
    """Runs a Model on MuJoCo; `step(state)` advances MuJoCo's own data and returns a copy."""

    name = "mujoco"

    def __init__(self, model: Model, options: MujocoOptions | None = None):
        mujoco = _import()
        self._mj = mujoco
        self.model = m = model
        self.options = options or m.options.mujoco
        self.substeps = self.options.substeps
        self.xml = to_mjcf(m, options=self.options)
        try:
            self.mjm = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as err:
            raise SceneError(f"MuJoCo refused the compiled model: {err}") from None
        self.data = mujoco.MjData(self.mjm)
        mujoco.mj_forward(self.mjm, self.data)
        self._node_ids = np.array([self.mjm.body(f"n{i}").id for i in range(m.node_count)], dtype=int)
        self._body_ids = np.array([self.mjm.body(f"b_{name}").id if Shape(m.body_shape[i]) != Shape.PLANE else -1
                                   for i, name in enumerate(m.body_name)], dtype=int)
        self._geom_body = {self.mjm.geom(name).id: i for i, name in enumerate(m.body_name)}
        node_of_body = {int(bid): i for i, bid in enumerate(self._node_ids)}
        self._geom_node = {g: node_of_body[int(bid)] for g, bid in enumerate(self.mjm.geom_bodyid)
                           if int(bid) in node_of_body}
        self._mocap = {i: int(self.mjm.body_mocapid[self._body_ids[i]]) for i in range(m.body_count)
                       if self._body_ids[i] >= 0 and self.mjm.body_mocapid[self._body_ids[i]] >= 0}
        self._pushed = np.flatnonzero(np.any(m.node_force != 0, axis=1))
        self._bad = 0
        self._last = self._positions()
        self._dofs = self._joint_table()
        # slide joints run along the world axes (as `load` writes them); a ball joint's qvel is the angular velocity
        # in the turning body's own axes
        self._slides = [(kind, i, k, da) for kind, i, k, qa, da in self._dofs if k >= 0]
        self._spins = [(kind, i, da) for kind, i, k, qa, da in self._dofs if k < 0]
        self._returned: State | None = None

    def _joint_table(self):
        """(node or body, its index, kind, axis or -1, qpos address, dof address) for every joint of the model."""
        mj, mjm, m = self._mj, self.mjm, self.model
        out = []
        for kind, prefix, count in (("node", "n", m.node_count), ("body", "b", m.body_count)):
            for i in range(count):
                for k in range(3):
                    jid = mj.mj_name2id(mjm, mj.mjtObj.mjOBJ_JOINT, f"{prefix}{i}t{k}")
                    if jid >= 0:
                        out.append((kind, i, k, int(mjm.jnt_qposadr[jid]), int(mjm.jnt_dofadr[jid])))
                jid = mj.mj_name2id(mjm, mj.mjtObj.mjOBJ_JOINT, f"{prefix}{i}r")
                if jid >= 0:
                    out.append((kind, i, -1, int(mjm.jnt_qposadr[jid]), int(mjm.jnt_dofadr[jid])))
        return out

    def load(self, s: State) -> None:
        """Put a State into MuJoCo's data: joint positions and velocities relative to the compiled model's
        rest pose, mocap poses for kinematic bodies (Simulator.set_state, the viewer's push and kick)."""
        from .. import rotations as rot

        m, d = self.model, self.data
        for kind, i, k, qa, da in self._dofs:
            if kind == "node":
                x, x0, v, q, q0, w = (s.positions[i], m.node_position[i], s.velocities[i], s.rotations[i],
                                      np.array([1.0, 0.0, 0.0, 0.0]), s.angular_velocities[i])
            else:
                x, x0, v, q, q0, w = (s.body_positions[i], m.body_position[i], s.body_velocities[i],
                                      s.body_rotations[i], m.body_rotation[i], s.body_angular_velocities[i])
            if k >= 0:
                d.qpos[qa] = x[k] - x0[k]
                d.qvel[da] = v[k]
            else:  # a ball joint: the rotation relative to the body's compiled one; angular velocity in body axes
                d.qpos[qa:qa + 4] = rot.multiply(rot.conjugate(q0[None]), q[None])[0]
                d.qvel[da:da + 3] = rot.rotate(rot.conjugate(q[None]), w[None])[0]
        for i, mid in self._mocap.items():
            d.mocap_pos[mid] = s.body_positions[i]
            d.mocap_quat[mid] = s.body_rotations[i]
        d.time = s.time
        self._mj.mj_forward(self.mjm, d)
        # velocities are read as (x(t + dt) - x(t)) / dt: the loaded positions are x(t)
        self._last = self._positions()

    def _positions(self):
        return self.data.xpos[self._node_ids].copy(), self.data.xpos[np.maximum(self._body_ids, 0)].copy()

    def step(self, s: State) -> State:
        """(state at t) -> state at t + dt. MuJoCo keeps its own data; a state other than the one this solver
        returned last (the initial one, or one given to Simulator.set_state) is loaded into it first."""
        mj, m, d = self._mj, self.model, self.data
        if s is not self._returned:
            self.load(s)
        t1 = s.time + m.dt
        for i, path in enumerate(m.body_path):
            if path is not None and i in self._mocap:
                p, q = path.pose(t1)
                d.mocap_pos[self._mocap[i]] = p
                d.mocap_quat[self._mocap[i]] = q
        d.xfrc_applied[:] = 0.0
        if self._pushed.size:
            d.xfrc_applied[self._node_ids[self._pushed], :3] = m.node_force[self._pushed]
        # contacts come and go between substeps: the step's contact forces are their average over its substeps
        forces = [np.zeros((m.body_count, 3)), np.zeros((m.body_count, 3)), np.zeros((m.node_count, 3))]
        for _ in range(self.substeps):
            mj.mj_step(self.mjm, d)
            for total, f in zip(forces, self._contact_forces()):
                total += f
        self._forces = [f / self.substeps for f in forces]
        # mj_step leaves xpos / xquat at the last substep's start (its kinematics run before it integrates):
        # bring them to the new qpos, or every position read lags one substep behind
        mj.mj_kinematics(self.mjm, d)
        bad = int(d.warning[mj.mjtWarning.mjWARN_BADQACC].number)
        if bad > self._bad or not np.all(np.isfinite(d.qpos)):
            raise SimulationError(
                f"MuJoCo's accelerations became invalid at step {s.step + 1} (t = {t1:.4g} s) and it reset the state: "
                f"the model is unstable at a MuJoCo step of {m.dt / self.substeps:g} s; raise [mujoco] substeps "
                f"(now {self.substeps}) to {4 * self.substeps}, or lower simulation.dt",
                step=s.step + 1, time=t1,
            )
        self._returned = self._read(s, t1)
        return self._returned

    def _read(self, s: State, t1: float) -> State:
        m, d = self.model, self.data
        X, B = self._positions()
        X0, B0 = self._last
        self._last = (X, B)
        Q = d.xquat[self._node_ids].copy()
        BQ = d.xquat[np.maximum(self._body_ids, 0)].copy()
        no_body = self._body_ids < 0
        B[no_body] = m.body_position[no_body]
        BQ[no_body] = m.body_rotation[no_body]
        body_f, friction_f, node_f = self._forces
        W, BW = self._angular_velocities(Q, BQ)
        V, BV = self._velocities(B, B0)
        return State(
            time=t1, step=s.step + 1, positions=X, velocities=V, rotations=Q,
            angular_velocities=W, body_positions=B, body_rotations=BQ,
            body_velocities=BV, body_angular_velocities=BW,
            body_contact_force=body_f, node_contact_force=node_f, body_friction_force=friction_f,
        )

    def _velocities(self, B, B0):
        """Node and body velocities at the end of the step [m/s]: the slide joints' qvel (a locked axis has none, and
        its zero is exact); a kinematic (mocap) body's from its displacement over the step."""
        m, d = self.model, self.data
        V = np.zeros((m.node_count, 3))
        BV = np.zeros((m.body_count, 3))
        for kind, i, k, da in self._slides:
            (V if kind == "node" else BV)[i, k] = d.qvel[da]
        for i in self._mocap:
            BV[i] = (B[i] - B0[i]) / m.dt
        return V, BV

    def _angular_velocities(self, Q, BQ):
        """World-frame angular velocities of nodes and bodies [rad/s] from the ball joints' qvel; a node or body
        without a ball joint has its rotation locked, so its zero is exact."""
        from .. import rotations as rot

        m, d = self.model, self.data
        W = np.zeros((m.node_count, 3))
        BW = np.zeros((m.body_count, 3))
        for kind, i, da in self._spins:
            out, q = (W, Q[i]) if kind == "node" else (BW, BQ[i])
            out[i] = rot.rotate(q[None], d.qvel[da:da + 3][None])[0]
        return W, BW

    def _contact_forces(self):
        """(force the nodes exert on each body, its friction part, contact force on each node) [N] from the last
        substep's contacts, each split in MuJoCo's contact frame: row 0 the normal, rows 1-2 the tangent plane."""
        m, d = self.model, self.data
        body_f = np.zeros((m.body_count, 3))
        friction_f = np.zeros((m.body_count, 3))
        node_f = np.zeros((m.node_count, 3))
        f6 = np.zeros(6)
        for c in range(d.ncon):
            con = d.contact[c]
            g1, g2 = int(con.geom1), int(con.geom2)
            self._mj.mj_contactForce(self.mjm, d, c, f6)
            frame = con.frame.reshape(3, 3)
            f_world = frame.T @ f6[:3]  # the force geom1 exerts on geom2, in world axes
            f_tangent = frame[1:].T @ f6[1:3]
            for g, other, sign in ((g2, g1, 1.0), (g1, g2, -1.0)):
                if g in self._geom_node:
                    node_f[self._geom_node[g]] += sign * f_world
                elif g in self._geom_body and other in self._geom_node:  # what the mesh exerts, not the ground
                    body_f[self._geom_body[g]] += sign * f_world
                    friction_f[self._geom_body[g]] += sign * f_tangent
        return body_f, friction_f, node_f


__all__ = ["MujocoSolver", "to_mjcf"]
