"""Hinge, area and volume elements: gradients by finite differences, and the solver's forces and
stiffness against the element energy they come from."""

import numpy as np
import pytest

import springmesh as sm
from springmesh.elements import dihedral, measure, tet_volume, triangle_area
from springmesh.solvers.native import NativeSolver
from springmesh.state import State

H = 1e-6  # central differences: error ~ H^2 * third derivative, far below the 1e-7 tolerance used


def _fd(f, X):
    g = np.zeros_like(X)
    for idx in np.ndindex(*X.shape[1:]):
        d = np.zeros_like(X)
        d[(slice(None),) + idx] = H
        g[(slice(None),) + idx] = (f(X + d) - f(X - d)) / (2 * H)
    return g


@pytest.mark.parametrize("fn,k", [(dihedral, 4), (triangle_area, 3), (tet_volume, 4)])
def test_gradients_match_finite_differences(fn, k):
    rng = np.random.default_rng(3)
    base = np.array([[0, 0, 0], [1, 0, 0], [0.4, 0.1, 1], [0.6, -0.2, -1]], float)[:k]
    X = base[None] + 0.2 * rng.normal(size=(20, k, 3))
    _, grad = fn(*(X[:, j] for j in range(k)))
    num = _fd(lambda Y: fn(*(Y[:, j] for j in range(k)))[0], X)
    assert np.allclose(grad, num, atol=1e-7)


def test_dihedral_angle_of_a_known_fold():
    """Two unit right triangles folded by 30 degrees about their shared edge along x."""
    a = np.radians(30.0)
    X = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0, 1], [0.5, np.sin(a), -np.cos(a)]], float)[None]
    theta, _ = dihedral(*(X[:, j] for j in range(4)))
    assert abs(theta[0]) == pytest.approx(a, rel=1e-12)


def _material_model(nu=0.3, bending=True):
    return sm.build(sm.scene_from_dict({
        "mesh": {"cells": [4, 3], "spacing": 0.1, "nodes": {"radius": 0.0}},
        "links": {"law": "distance"},
        "material": {"youngs_modulus": 1e5, "poisson_ratio": nu, "thickness": 0.01, "density": 500, "bending": bending},
        "freeze": [{"select": "indices", "indices": [0], "lock": "position"}],
    }))


def _energy(model, X):
    """Total elastic energy of the model's links and elements at positions X, computed here from scratch."""
    a, b = model.link_ends.T
    L = np.linalg.norm(X[a] - X[b], axis=1)
    U = 0.5 * np.sum(model.link_stiffness * (L - model.link_rest_length) ** 2)
    for kind in ("hinge", "area", "volume"):
        nodes = getattr(model, f"{kind}_nodes")
        if len(nodes):
            M, _ = measure(kind, X, nodes)
            U += 0.5 * np.sum(getattr(model, f"{kind}_stiffness") * (M - getattr(model, f"{kind}_rest")) ** 2)
    return U


def test_solver_forces_are_minus_the_energy_gradient():
    model = _material_model()
    solver = NativeSolver(model)
    rng = np.random.default_rng(1)
    s = State.initial(model)
    s.positions = model.node_position + 0.01 * rng.normal(size=model.node_position.shape)
    X, Q, V, W = solver._unpack(s)
    asm, _, _ = solver.forces(X, Q, V, W, matrix=False, static=True)
    F = asm.force[: model.node_count, :3]
    num = np.zeros_like(F)
    for i in range(model.node_count):
        for c in range(3):
            d = np.zeros_like(s.positions)
            d[i, c] = H
            num[i, c] = -(_energy(model, s.positions + d) - _energy(model, s.positions - d)) / (2 * H)
    assert np.allclose(F, num, rtol=1e-6, atol=1e-6 * np.abs(num).max())


def test_linearized_stiffness_is_the_force_jacobian_at_rest():
    """At rest the Gauss-Newton terms left out vanish, so K must equal -dF/dx exactly (up to FD error).
    A rest-length spring's stiffness k n n^T must be there even at zero stretch."""
    model = _material_model(nu=0.25)
    solver = NativeSolver(model)
    s = State.initial(model)
    K, _ = solver.linearize(s)
    K = K.toarray()
    free = solver.dof[: model.node_count, :3]
    X0 = s.positions
    J = np.zeros_like(K)
    for i in range(model.node_count):
        for c in range(3):
            col = free[i, c]
            if col < 0:
                continue
            cols = []
            for sign in (1, -1):
                st = s.copy()
                st.positions = X0.copy()
                st.positions[i, c] += sign * H
                X, Q, V, W = solver._unpack(st)
                asm, _, _ = solver.forces(X, Q, V, W, matrix=False, static=True)
                cols.append(asm.force[: model.node_count, :3][free >= 0])
            J[:, col] = -(cols[0] - cols[1]) / (2 * H)
    assert np.allclose(K, J, atol=1e-6 * np.abs(J).max())
