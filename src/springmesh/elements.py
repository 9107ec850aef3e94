r"""Multi-node elements: bending hinges, triangle areas and tetrahedron volumes.

Each element measures one scalar M of its nodes' positions and stores the energy

    U = c/2 (M - M0)^2

(c [N/m per unit of M^2 ... as the element's units require], M0 its rest value). The solver needs
M and its gradient per node; the stiffness it assembles is the Gauss-Newton part c grad(M) grad(M)^T,
exact at rest (M = M0), symmetric positive semi-definite everywhere, and the term c (M - M0) grad^2 M
it leaves out vanishes as the element comes to rest.

hinge      M = dihedral angle theta [rad] between the two triangles sharing an edge (flat: 0);
           c = k_theta [N m/rad^2] (Grinspun et al. 2003, "Discrete shells"; gradient after
           Bridson, Marino & Fedkiw 2003).
area       M = area of a triangle [m^2]: the area term that sets a sheet's Poisson ratio.
volume     M = signed volume of a tetrahedron [m^3]: the same for pads.
"""

from __future__ import annotations

import numpy as np

EPS = 1e-300


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def dihedral(x0, x1, x2, x3) -> tuple[np.ndarray, np.ndarray]:
    """(edge start, edge end, apex of triangle A = (x0, x1, x2), apex of B = (x1, x0, x3)), each (H, 3)
    -> (theta (H,) [rad], d theta / d x (H, 4, 3)).

    theta is 0 for a flat pair, positive when B folds towards A's normal side, in (-pi, pi].
    """
    e = x1 - x0
    le = np.linalg.norm(e, axis=1)
    ue = e / np.maximum(le, EPS)[:, None]
    nA = np.cross(e, x2 - x0)  # |nA| = 2 area(A)
    nB = np.cross(x3 - x0, e)
    aa = _dot(nA, nA)
    bb = _dot(nB, nB)
    theta = np.arctan2(_dot(np.cross(nA, nB), ue), _dot(nA, nB))
    # the apexes move along their triangle's normal, the edge ends share the rest (gradients sum to 0)
    gA = -(le / np.maximum(aa, EPS))[:, None] * nA
    gB = -(le / np.maximum(bb, EPS))[:, None] * nB
    sA0 = _dot(x2 - x1, ue) / np.maximum(le, EPS)  # position of A's apex foot along the edge, from x1
    sB0 = _dot(x3 - x1, ue) / np.maximum(le, EPS)
    sA1 = _dot(x2 - x0, ue) / np.maximum(le, EPS)
    sB1 = _dot(x3 - x0, ue) / np.maximum(le, EPS)
    g0 = sA0[:, None] * gA + sB0[:, None] * gB
    g1 = -sA1[:, None] * gA - sB1[:, None] * gB
    grad = np.stack([g0, g1, gA, gB], axis=1)
    return theta, grad


def triangle_area(x0, x1, x2) -> tuple[np.ndarray, np.ndarray]:
    """(three corners, each (T, 3)) -> (area (T,) [m^2], d area / d x (T, 3, 3))."""
    n = np.cross(x1 - x0, x2 - x0)
    ln = np.linalg.norm(n, axis=1)
    un = n / np.maximum(ln, EPS)[:, None]
    # dA/dx0 = 1/2 (x1 - x2) x n_hat, and cyclically
    grad = 0.5 * np.stack([np.cross(x1 - x2, un), np.cross(x2 - x0, un), np.cross(x0 - x1, un)], axis=1)
    return 0.5 * ln, grad


def tet_volume(x0, x1, x2, x3) -> tuple[np.ndarray, np.ndarray]:
    """(four corners, each (V, 3)) -> (signed volume (V,) [m^3], d volume / d x (V, 4, 3))."""
    a, b, c = x1 - x0, x2 - x0, x3 - x0
    g1 = np.cross(b, c) / 6.0
    g2 = np.cross(c, a) / 6.0
    g3 = np.cross(a, b) / 6.0
    vol = _dot(a, g1)
    return vol, np.stack([-(g1 + g2 + g3), g1, g2, g3], axis=1)


MEASURES = {"hinge": dihedral, "area": triangle_area, "volume": tet_volume}


def measure(kind: str, X: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(element kind, positions (N, 3), element nodes (E, k)) -> (M (E,), grad (E, k, 3))."""
    return MEASURES[kind](*(X[nodes[:, j]] for j in range(nodes.shape[1])))


__all__ = ["dihedral", "measure", "tet_volume", "triangle_area"]
