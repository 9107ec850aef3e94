"""Two-jaw grippers: a scene's `[[grippers]]` sequence turned into two kinematic box jaws with paths.

The gripper frame: local x is the approach direction (the jaws' length), local y the pinch axis, local
z across the jaws. The pinch point lies midway between the jaw faces. Jaw 1 sits on +y, jaw 2 on -y, each
with its inner face `width / 2` from the pinch point. A sequence is a list of steps (wait, open, close,
move, turn), run one after another; `keyframes` samples it (turns every `TURN_STEP_DEG` at most, so the
linearly interpolated waypoints stay within 0.1% of the arc) and `jaw_bodies` writes the two jaws as
ordinary kinematic `BodySpec`s. The solvers never see a gripper, only its jaws.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import rotations as rot
from .scene import BodySpec, GripperSpec, Scene, Waypoint, jaw_names

TURN_STEP_DEG = 5.0
"""Largest rotation between two waypoints of a turn [deg]: a chord of 5 deg is 0.1% shorter than its arc."""


@dataclass(frozen=True)
class Keyframe:
    t: float
    """[s]"""
    pinch: np.ndarray
    """Pinch point [m], (3,)."""
    rotation: np.ndarray
    """Gripper frame as a quaternion (w, x, y, z)."""
    width: float
    """Gap between the jaw faces [m]."""


def _axis_angle(axis, angle_deg: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    return rot.from_rotation_vector((a / np.linalg.norm(a) * np.radians(angle_deg))[None])[0]


def keyframes(g: GripperSpec) -> list[Keyframe]:
    """(gripper) -> its poses at the start, at the end of every step and inside turns, in time order."""
    q = rot.from_euler_xyz(np.array(g.rotation, dtype=float))[0]
    p = np.array(g.position, dtype=float)
    w = g.open_width if g.width is None else g.width
    t = g.start
    frames = [Keyframe(0.0, p, q, w)] if t > 0 else []
    frames.append(Keyframe(t, p, q, w))
    for step in g.sequence:
        t0 = t
        t += step.duration
        if step.action == "wait":
            pass
        elif step.action in ("open", "close"):
            w = step.width if step.width is not None else (g.open_width if step.action == "open" else g.closed_width)
        elif step.action == "move":
            p = np.array(step.to, dtype=float)
        else:  # turn: a rigid rotation of the gripper about an axis through the pivot
            pivot = p if step.pivot is None else np.array(step.pivot, dtype=float)
            pieces = max(1, int(np.ceil(abs(step.angle) / TURN_STEP_DEG)))
            p_start, q_start = p, q
            for k in range(1, pieces + 1):
                dq = _axis_angle(step.axis, step.angle * k / pieces)
                p = pivot + rot.rotate(dq[None], (p_start - pivot)[None])[0]
                q = rot.multiply(dq[None], q_start[None])[0]
                if k < pieces:
                    frames.append(Keyframe(t0 + step.duration * k / pieces, p, q, w))
        frames.append(Keyframe(t, p, q, w))
    return frames


def jaw_bodies(g: GripperSpec) -> list[BodySpec]:
    """(gripper) -> its two kinematic box jaws, `<name>-jaw1` (+y side) and `<name>-jaw2` (-y side)."""
    frames = keyframes(g)
    quats = np.array([f.rotation for f in frames])
    euler = np.unwrap(np.radians(rot.to_euler_xyz(quats)), axis=0)
    euler = np.degrees(euler)
    thickness = g.jaw_size[1]
    out = []
    for name, side in zip(jaw_names(g.name), (1.0, -1.0)):
        path = []
        for f, e in zip(frames, euler):
            y_axis = rot.rotate(f.rotation[None], np.array([[0.0, 1.0, 0.0]]))[0]
            centre = f.pinch + side * (0.5 * f.width + 0.5 * thickness) * y_axis
            path.append(Waypoint(t=f.t, position=tuple(centre), rotation=tuple(e)))
        out.append(BodySpec(
            name=name, shape="box", motion="kinematic", size=g.jaw_size,
            position=path[0].position, rotation=path[0].rotation, path=path,
            friction_static=g.friction_static, friction_dynamic=g.friction_dynamic, restitution=0.0,
        ))
    return out


def all_bodies(scene: Scene) -> list[BodySpec]:
    """A scene's bodies, then each gripper's two jaws, in that order (the order of Scene.body_names)."""
    return [*scene.bodies, *(jaw for g in scene.grippers for jaw in jaw_bodies(g))]


__all__ = ["Keyframe", "TURN_STEP_DEG", "all_bodies", "jaw_bodies", "keyframes"]
