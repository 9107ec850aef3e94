"""Unit quaternions (w, x, y, z) as arrays of shape (n, 4); rotation vectors in world frame."""

from __future__ import annotations

import numpy as np


def identity(n: int) -> np.ndarray:
    q = np.zeros((n, 4))
    q[:, 0] = 1.0
    return q


def multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(p, q) -> p*q, the rotation q followed by p."""
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(q, v) -> R(q) v for each row."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def matrices(q: np.ndarray) -> np.ndarray:
    """(q) -> rotation matrices, shape (n, 3, 3)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def from_rotation_vector(r: np.ndarray) -> np.ndarray:
    """(rotation vector [rad]) -> quaternion; exact exponential map."""
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle -> 1/2 as angle -> 0
    s = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-300), 0.5)
    return np.concatenate([np.cos(half), s * r], axis=-1)


def to_rotation_vector(q: np.ndarray) -> np.ndarray:
    """(quaternion) -> rotation vector [rad] of the shorter rotation; exact logarithm map."""
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0)
    return scale * q[..., 1:]


def from_euler_xyz(deg: np.ndarray) -> np.ndarray:
    """(Euler angles [deg] about x, then y, then z, world axes) -> quaternion."""
    deg = np.atleast_2d(np.asarray(deg, dtype=float))
    r = np.radians(deg)
    qs = [from_rotation_vector(np.eye(3)[k] * r[:, k : k + 1]) for k in range(3)]
    return multiply(qs[2], multiply(qs[1], qs[0]))


def to_euler_xyz(q: np.ndarray) -> np.ndarray:
    """(quaternions (n, 4)) -> Euler angles [deg] about x, then y, then z (n, 3): the inverse of from_euler_xyz."""
    R = matrices(np.atleast_2d(q))  # from_euler_xyz composes R = Rz Ry Rx
    ry = np.arcsin(np.clip(-R[:, 2, 0], -1.0, 1.0))
    rx = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    rz = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return np.degrees(np.stack([rx, ry, rz], axis=1))


def skew(v: np.ndarray) -> np.ndarray:
    """(v) -> [v]x, the matrix with [v]x u = v x u, shape (n, 3, 3)."""
    z = np.zeros(v.shape[:-1])
    x, y, w = np.moveaxis(v, -1, 0)
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], axis=-2
    )
