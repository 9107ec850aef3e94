"""Each link law's force against hand-computed values, and its stiffness against finite differences."""

import numpy as np
import pytest

import springmesh as sm
from springmesh import rotations as rot
from springmesh.links import anchor_law, angular_drive_law, configurable_law, distance_law
from springmesh.solvers.native import NativeSolver

from ..conftest import build, sheet

one = lambda v: np.array([v], dtype=float)


def test_anchor_dead_zone_and_spring():
    # Unity SpringJoint, min = max = 0, tolerance 0.025: |g| = k (|Delta| - 0.025) beyond the dead zone
    g, H, _ = anchor_law(np.array([[0.0, -0.1, 0.0]]), one(10.0), one(1.0), one(0.025), one(0.0), one(0.0))
    assert np.allclose(g, [[0.0, -0.75, 0.0]])  # 10 * (0.1 - 0.025)
    g, H, _ = anchor_law(np.array([[0.02, 0.0, 0.0]]), one(10.0), one(1.0), one(0.025), one(0.0), one(0.0))
    assert np.allclose(g, 0.0) and np.allclose(H, 0.0)
    # a free range [min, max] widened by the tolerance on both sides
    g, _, _ = anchor_law(np.array([[0.0, 0.0, 0.6]]), one(10.0), one(0.0), one(0.025), one(0.2), one(0.5))
    assert np.allclose(g, [[0.0, 0.0, 10 * (0.6 - 0.525)]])
    g, _, _ = anchor_law(np.array([[0.0, 0.0, 0.1]]), one(10.0), one(0.0), one(0.025), one(0.2), one(0.5))
    assert np.allclose(g, [[0.0, 0.0, 10 * (0.1 - 0.175)]])  # pushes apart below min - tol


def test_anchor_damper_acts_along_link_inside_dead_zone():
    _, _, D = anchor_law(np.array([[0.01, 0.0, 0.0]]), one(10.0), one(2.0), one(0.025), one(0.0), one(0.0))
    assert np.allclose(D[0], np.diag([2.0, 0.0, 0.0]))


def test_configurable_drive_and_soft_spherical_limit():
    # linear drive k*Delta, plus 10k beyond the spherical limit (Scene 3: k = 10, limit 0.4)
    g, _, D = configurable_law(np.array([[0.0, -0.5, 0.0]]), one(10.0), one(1.0), one(0.4), one(100.0), one(10.0))
    assert np.allclose(g, [[0.0, -(10 * 0.5 + 100 * 0.1), 0.0]])
    assert np.allclose(D[0], np.diag([1.0, 11.0, 1.0]))
    g, _, D = configurable_law(np.array([[0.1, -0.2, 0.0]]), one(10.0), one(1.0), one(0.4), one(100.0), one(10.0))
    assert np.allclose(g, [[1.0, -2.0, 0.0]]) and np.allclose(D[0], np.eye(3))  # inside: isotropic, no dead zone


def test_soft_limit_damper_ramps_in_continuously():
    """Beyond the limit the damper grows linearly to c_lim over 1% of the limit (links.LIMIT_DAMPER_RAMP):
    no jump at the limit, the full damper past the ramp, and the springs untouched."""
    from springmesh.links import LIMIT_DAMPER_RAMP

    limit = 0.4
    ramp = LIMIT_DAMPER_RAMP * limit
    cases = [(limit - 1e-9, 0.0), (limit + 1e-9, 0.0), (limit + 0.25 * ramp, 2.5), (limit + ramp, 10.0),
             (limit + 5 * ramp, 10.0)]
    for length, c_extra in cases:
        g, H, D = configurable_law(np.array([[0.0, -length, 0.0]]), one(10.0), one(1.0), one(limit), one(100.0),
                                   one(10.0))
        assert D[0, 1, 1] == pytest.approx(1.0 + c_extra, abs=1e-5), length
        assert g[0, 1] == pytest.approx(-(10 * length + 100 * max(length - limit, 0.0)))


def test_soft_limit_damper_ramp_is_read_at_the_start_length():
    """With length0 (the native solver's length at the step's start) the damper's ramp is read there,
    not at the current length, so the damper is the same wherever the link moves within the step; the
    springs still use the current length."""
    from springmesh.links import LIMIT_DAMPER_RAMP

    limit = 0.4
    ramp = LIMIT_DAMPER_RAMP * limit
    for length in (limit - 0.1, limit + 0.5 * ramp, limit + 3 * ramp):
        g, _, D = configurable_law(np.array([[0.0, -length, 0.0]]), one(10.0), one(1.0), one(limit), one(100.0),
                                   one(10.0),
                                   length0=np.array([limit + 0.25 * ramp]))
        assert D[0, 1, 1] == pytest.approx(1.0 + 2.5, abs=1e-5), length
        assert g[0, 1] == pytest.approx(-(10 * length + 100 * max(length - limit, 0.0)))


def test_implicit_step_factorization_solves_with_and_without_diagonal_pivots():
    """native._factor tries diagonal pivots first; a matrix they cannot factor accurately (a zero
    diagonal) falls back to threshold pivoting, and both give the solution."""
    import scipy.sparse as sp

    from springmesh.solvers.native import _factor

    rng = np.random.default_rng(1)
    B = sp.random(40, 40, density=0.1, random_state=2)
    spd = (B @ B.T + sp.eye(40) * 5.0).tocsc()
    swap = sp.csc_matrix(np.array([[0.0, 2.0, 0.0], [3.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    for A in (spd, swap):
        r = rng.standard_normal(A.shape[0])
        x = _factor(A, r).solve(r)
        np.testing.assert_allclose(A @ x, r, atol=1e-10)
    assert _factor(sp.csc_matrix((3, 3)), np.ones(3)) is None  # singular


def test_distance_rest_length():
    g, _, _ = distance_law(np.array([[1.2, 0.0, 0.0], [0.0, 0.0, 0.7]]), np.array([5.0, 5.0]), np.zeros(2), np.ones(2))
    assert np.allclose(g, [[1.0, 0.0, 0.0], [0.0, 0.0, -1.5]])


def test_angular_drive():
    g, H, D = angular_drive_law(np.array([[0.1, 0.0, -0.2]]), one(1.6), one(0.16))
    assert np.allclose(g, [[0.16, 0.0, -0.32]]) and np.allclose(H[0], 1.6 * np.eye(3))


@pytest.mark.parametrize("law", ["distance", "anchor", "configurable"])
def test_stiffness_is_the_derivative_in_tension(law):
    """H = dg/dDelta wherever the exact Hessian is positive (tension); checked by central differences."""
    rng = np.random.default_rng(3)
    d = rng.normal(size=(20, 3))
    d *= (1.5 / np.linalg.norm(d, axis=1))[:, None]  # |Delta| = 1.5: beyond rest length, tolerance and limit
    k, c = rng.uniform(1, 10, 20), rng.uniform(0, 1, 20)
    f = {
        "distance": lambda x: distance_law(x, k, c, np.full(20, 1.0)),
        "anchor": lambda x: anchor_law(x, k, c, np.full(20, 0.025), np.zeros(20), np.zeros(20)),
        "configurable": lambda x: configurable_law(x, k, c, np.full(20, 1.0), 10 * k, 10 * c),
    }[law]
    _, H, _ = f(d)
    h = 1e-6
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        num = (f(d + e)[0] - f(d - e)[0]) / (2 * h)
        assert np.allclose(H[:, :, a], num, atol=1e-6)
    assert np.all(np.linalg.eigvalsh(H) >= -1e-12), "H must stay positive semi-definite"


def _square(law="anchor", kind="rigid", **links):
    """1x1 cell, 4 links: node 0 at the origin, node 1 at (1, 0, 0); only node 1 may turn."""
    data = sheet(mesh={"topology": "grid", "cells": [1, 1], "spacing": 1.0, "connectivity": 4,
                       "nodes": {"kind": kind, "mass": 0.01, "radius": 0.5}},
                 links={"law": law, "stiffness": 10.0, "damping": 0.0, "tolerance": 0.025, **links},
                 freeze=[{"select": "all", "lock": "position"}, {"select": "indices", "indices": [0, 2, 3],
                                                                 "lock": "rotation"}])
    return build(data)


def test_anchor_point_turns_with_the_connected_body():
    # link (0, 1): A = 0, B = 1, rest offset x_A - x_B = (-1, 0, 0) fixed to B.
    model = _square()
    solver = NativeSolver(model)
    s = sm.State.initial(model)
    s.rotations[1] = rot.from_euler_xyz(np.array([0.0, 90.0, 0.0]))[0]  # B turns 90 deg about y
    X, Q, V, W = solver._unpack(s)
    asm, _, _ = solver.forces(X, Q, V, W, matrix=False, static=True)
    # the attachment point swung from (0,0,0) to (1,0,0) + R_y(90)(-1,0,0) = (1,0,1); the other links
    # of node 0 (to node 2) are unstretched, so node 0 feels this link alone
    arm = np.array([0.0, 0.0, 1.0])
    delta = X[0] - (X[1] + arm)
    L = np.linalg.norm(delta)
    g = 10.0 * (L - 0.025) * delta / L
    assert np.allclose(asm.force[0, :3], -g)
    # torque on B from this link: arm x g, plus link (1, 3) where B is the owner (no torque on an owner)
    assert np.allclose(asm.force[1, 3:], np.cross(arm, g))


def test_configurable_angular_drive_in_solver():
    model = _square(law="configurable", angular_stiffness=2.0, angular_damping=0.0)
    solver = NativeSolver(model)
    s = sm.State.initial(model)
    s.rotations[1] = rot.from_rotation_vector(np.array([0.0, 0.0, 0.05]))  # small turn about z
    X, Q, V, W = solver._unpack(s)
    asm, _, _ = solver.forces(X, Q, V, W, matrix=False, static=True)
    # node 1 is B of link (0,1) and A of link (1,3); both drives resist: torque -2 * 2.0 * phi, plus the
    # linear drive's torque from the attachment point of link (0,1) that turned with node 1
    arm = rot.rotate(Q[1][None], np.array([[-1.0, 0.0, 0.0]]))[0]
    delta = X[0] - X[1] - arm
    linear = np.cross(arm, 10.0 * delta + 100.0 * max(np.linalg.norm(delta) - 1.0, 0) * delta)
    assert np.allclose(asm.force[1, 3:], -2 * 2.0 * np.array([0.0, 0.0, 0.05]) + linear, atol=1e-12)
