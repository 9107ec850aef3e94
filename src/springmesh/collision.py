"""Collision detection: node spheres against boxes, spheres, planes and each other.

Each function returns candidate contacts with positive penetration as arrays:
node index, other index, unit normal pointing from the other object to the node [-],
penetration depth [m], and the contact point on the other object's surface [m].
"""

from __future__ import annotations

import numpy as np

from . import rotations as rot
from .model import Shape


def node_body(x, radius, body_pos, body_quat, body_half, body_normal, body_shape):
    """(node centres, radii, body poses and shapes) -> (node, body, normal, depth, point) for every overlap."""
    out = []
    has = np.flatnonzero(radius > 0)
    if has.size == 0:
        return _empty()
    xs, rs = x[has], radius[has]
    for b in range(body_pos.shape[0]):
        c = body_pos[b]
        shape = body_shape[b]
        if shape == Shape.PLANE:
            n = body_normal[b]
            dist = (xs - c) @ n
            depth = rs - dist
            hit = depth > 0
            normal = np.broadcast_to(n, (int(hit.sum()), 3))
            point = xs[hit] - dist[hit, None] * n
        elif shape == Shape.SPHERE:
            d = xs - c
            dist = np.linalg.norm(d, axis=1)
            depth = rs + body_half[b, 0] - dist
            hit = depth > 0
            normal = d[hit] / np.maximum(dist[hit], 1e-12)[:, None]
            point = c + body_half[b, 0] * normal
        else:  # box
            q = body_quat[b][None]
            local = rot.rotate(rot.conjugate(q), xs - c)
            h = body_half[b]
            quick = np.all(np.abs(local) < h + rs[:, None], axis=1)
            idx = np.flatnonzero(quick)
            loc = local[idx]
            clamped = np.clip(loc, -h, h)
            d = loc - clamped
            dist = np.linalg.norm(d, axis=1)
            outside = dist > 1e-12
            # inside the box: push out through the nearest face
            face_gap = h - np.abs(loc)
            axis = np.argmin(face_gap, axis=1)
            sign = np.where(np.take_along_axis(loc, axis[:, None], 1)[:, 0] >= 0, 1.0, -1.0)
            n_in = np.zeros_like(loc)
            n_in[np.arange(idx.size), axis] = sign
            p_in = loc.copy()
            p_in[np.arange(idx.size), axis] = sign * h[axis]
            n_loc = np.where(outside[:, None], d / np.maximum(dist, 1e-12)[:, None], n_in)
            p_loc = np.where(outside[:, None], clamped, p_in)
            dep = np.where(outside, rs[idx] - dist, rs[idx] + np.take_along_axis(face_gap, axis[:, None], 1)[:, 0])
            keep = dep > 0
            idx = idx[keep]
            hit = np.zeros(xs.shape[0], dtype=bool)
            hit[idx] = True
            depth = np.zeros(xs.shape[0])
            depth[idx] = dep[keep]
            # rows come in the order of idx, which equals np.flatnonzero(hit)
            normal = rot.rotate(np.broadcast_to(q, (idx.size, 4)), n_loc[keep])
            point = c + rot.rotate(np.broadcast_to(q, (idx.size, 4)), p_loc[keep])
        nodes = has[hit]
        out.append((nodes, np.full(nodes.size, b), np.asarray(normal).reshape(-1, 3), depth[hit], point.reshape(-1, 3)))
    if not out:
        return _empty()
    return tuple(np.concatenate(parts) for parts in zip(*out))


def node_node(x, radius):
    """(node centres, radii) -> (node a, node b, normal b->a, depth, point on b) for overlapping node spheres."""
    from scipy.spatial import cKDTree

    has = np.flatnonzero(radius > 0)
    if has.size < 2:
        return _empty()
    tree = cKDTree(x[has])
    pairs = tree.query_pairs(2.0 * float(radius[has].max()), output_type="ndarray")
    if pairs.size == 0:
        return _empty()
    a, b = has[pairs[:, 0]], has[pairs[:, 1]]
    d = x[a] - x[b]
    dist = np.linalg.norm(d, axis=1)
    depth = radius[a] + radius[b] - dist
    hit = (depth > 0) & (dist > 1e-12)
    a, b, d, dist, depth = a[hit], b[hit], d[hit], dist[hit], depth[hit]
    n = d / dist[:, None]
    return a, b, n, depth, x[b] + radius[b][:, None] * n


def _empty():
    z = np.zeros(0, dtype=np.int64)
    return z, z, np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3))
