"""Closed-form mechanics: free fall, a damped oscillator, a hanging chain, a sheet's static response.

Each test names its reference equation; tolerances say where they come from.
"""

import dataclasses

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import springmesh as sm

from ..conftest import build, sheet

G = 9.81


def test_free_fall_matches_backward_euler_and_the_parabola():
    """A free, unstretched sheet falls as one body: backward Euler gives y_n = -g dt^2 n (n+1) / 2
    exactly (v_n = -g n dt, y_n = sum dt v_k); the continuous y = -g t^2/2 differs by g dt t / 2."""
    model = build(sheet(freeze=[], mesh__nodes__gravity=True))
    sim = sm.simulator(model)
    n, dt = 100, model.dt
    sim.step(n)
    y = sim.state().positions[:, 1]
    assert np.allclose(y, -G * dt**2 * n * (n + 1) / 2, rtol=1e-9, atol=1e-12)
    t = n * dt
    assert np.all(np.abs(y + G * t**2 / 2) <= G * dt * t / 2 * (1 + 1e-6))


def _oscillator(k=10.0, c=0.0447, m=0.01, dt=1e-3):
    """Node 3 of a 1x1 square, held by two zero-length anchor springs to frozen nodes 1 and 2:
    vertically a single oscillator with stiffness 2k and damper 2c."""
    data = sheet(
        simulation={"dt": dt, "duration": 1.0, "gravity": [0.0, 0.0, 0.0]},
        mesh={"topology": "grid", "cells": [1, 1], "spacing": 1.0, "connectivity": 4,
              "nodes": {"kind": "point", "mass": m, "radius": 0.0}},
        links={"law": "anchor", "stiffness": k, "damping": c, "tolerance": 0.0},
        freeze=[{"select": "indices", "indices": [0, 1, 2], "lock": "all"}],
    )
    return build(data)


def test_damped_oscillator_decay_matches_its_damping_ratio():
    """m x'' + C x' + K x = 0 with K = 2k, C = 2c: zeta = C / (2 sqrt(K m)).

    The run must equal the backward-Euler recurrence [x, v]_{n+1} = A^-1 [x, v]_n computed
    independently here (rtol 1e-9: only round-off), and its logarithmic decrement must equal the
    continuous one up to backward Euler's numerical damping, which adds about omega*dt/2 to zeta.
    """
    k, c, m, dt = 10.0, 0.0447, 0.01, 1e-3
    model = _oscillator(k, c, m, dt)
    sim = sm.simulator(model)
    s = sim.state()
    x0 = 0.1
    s.positions[3, 1] = x0
    sim.set_state(s)
    K, C = 2 * k, 2 * c
    A = np.array([[1.0, -dt], [dt * K / m, 1.0 + dt * C / m]])
    step = np.linalg.inv(A)
    state = np.array([x0, 0.0])
    xs, ref = [], []
    for _ in range(400):
        sim.step()
        state = step @ state
        xs.append(sim._state.positions[3, 1])
        ref.append(state[0])
    xs, ref = np.array(xs), np.array(ref)
    assert np.allclose(xs, ref, rtol=1e-9, atol=1e-12)
    omega = np.sqrt(K / m)
    zeta = C / (2 * np.sqrt(K * m))
    peaks = [i for i in range(1, len(xs) - 1) if xs[i] > xs[i - 1] and xs[i] > xs[i + 1]]
    decrement = np.log(xs[peaks[0]] / xs[peaks[1]])
    zeta_measured = decrement / np.sqrt(4 * np.pi**2 + decrement**2)
    assert abs(zeta_measured - zeta) <= omega * dt / 2 * 1.2  # zeta = 0.1, BE adds ~0.022


def test_hanging_chain_sag_is_the_discrete_parabola():
    """A strip whose two rows hang from their end nodes under gravity: zero-length springs k between
    neighbours give k (u_{i+1} - 2 u_i + u_{i-1}) = m g, so u_i = -(m g / 2k) i (N - i) exactly.
    Tolerance: the settle threshold on residual force (1e-7 N) over the chain's stiffness."""
    N, m, k = 10, 0.01, 10.0
    data = sheet(
        simulation={"dt": 0.01, "duration": 60.0, "settle": {"speed": 1e-7, "force": 1e-8, "hold": 0.1}},
        mesh={"topology": "grid", "cells": [N, 1], "spacing": 1.0, "connectivity": 4,
              "nodes": {"kind": "point", "mass": m, "radius": 0.0, "gravity": True}},
        links={"law": "anchor", "stiffness": k, "damping": 0.5, "tolerance": 0.0},
        freeze=[{"select": "indices", "indices": [0, N, N + 1, 2 * N + 1], "lock": "all"}],
    )
    model = build(data)
    result = sm.simulator(model).run()
    assert result.settled, result
    i = np.arange(N + 1)
    expected = -(m * G / (2 * k)) * i * (N - i)
    y = result.state.positions[:, 1]
    assert np.allclose(y[: N + 1], expected, atol=1e-7 * N**2)
    assert np.allclose(y[N + 1 :], expected, atol=1e-7 * N**2)


def test_static_point_loads_on_an_anchor_sheet_match_a_sparse_solve():
    """With zero-length springs (tolerance 0, nodes that do not turn) the rest state solves the
    weighted graph Laplacian L u = f, component by component. Per-link stiffness is randomised;
    the reference is scipy's direct solve; tolerance from the settle threshold on residual force."""
    rng = np.random.default_rng(7)
    data = sheet(
        simulation={"dt": 0.01, "duration": 60.0, "gravity": [0.0, 0.0, 0.0],
                    "settle": {"speed": 1e-7, "force": 1e-8, "hold": 0.1}},
        mesh={"topology": "grid", "cells": [8, 8], "spacing": 1.0, "nodes": {"kind": "point", "mass": 0.01,
                                                                             "radius": 0.0}},
        forces=[{"select": "indices", "indices": [40], "force": [0.3, -1.0, 0.2]},
                {"select": "indices", "indices": [20, 57], "force": [0.0, -0.5, 0.0]}],
    )
    model = build(data)
    model = dataclasses.replace(model, link_stiffness=rng.uniform(5.0, 20.0, model.link_count))
    result = sm.simulator(model).run()
    assert result.settled
    n = model.node_count
    a, b = model.link_ends.T
    k = model.link_stiffness
    L = sp.coo_matrix((np.concatenate([k, k, -k, -k]), (np.concatenate([a, b, a, b]), np.concatenate([a, b, b, a]))),
                      shape=(n, n)).tocsr()
    free = ~model.node_frozen
    u = np.zeros((n, 3))
    u[free] = spla.spsolve(L[free][:, free].tocsc(), model.node_force[free])
    got = result.state.positions - model.node_position
    assert np.allclose(got, u, atol=1e-8 / k.min() * 100)


def test_energy_stays_bounded_without_damping():
    """No damping, linear springs: backward Euler never adds energy, E_{n+1} <= E_n (it damps)."""
    model = build(sheet(links__damping=0.0, simulation__gravity=[0.0, 0.0, 0.0], simulation__dt=0.001))
    sim = sm.simulator(model)
    rng = np.random.default_rng(1)
    s = sim.state()
    s.velocities[~model.node_frozen] = rng.normal(0, 0.5, (int((~model.node_frozen).sum()), 3))
    sim.set_state(s)
    a, b = model.link_ends.T

    def energy(st):
        d = st.positions[a] - st.positions[b] - model.link_rest_offset
        kinetic = 0.5 * np.sum(model.node_mass[:, None] * st.velocities**2)
        return kinetic + 0.5 * np.sum(model.link_stiffness * np.sum(d * d, axis=1))

    e = [energy(sim.state())]
    for _ in range(300):
        sim.step()
        e.append(energy(sim._state))
    e = np.array(e)
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] > 0.05 * e[0], "energy should decay gradually, not vanish"


def test_stiffest_original_settings_are_stable():
    """k = 1000 N/m on 0.01 kg nodes at dt = 0.01 (Scene 2's cloth): omega*dt = sqrt(8000/0.01)*0.01
    ~ 9 for the stiffest mode, far past explicit Euler's limit of 2; the implicit step stays bounded."""
    model = build(sheet(links__stiffness=1000.0, links__damping=0.0, links__diagonal_factor=1.4142,
                        simulation__gravity=[0.0, 0.0, 0.0]))
    sim = sm.simulator(model)
    s = sim.state()
    rng = np.random.default_rng(2)
    s.positions[~model.node_frozen] += rng.normal(0, 0.05, (int((~model.node_frozen).sum()), 3))
    sim.set_state(s)
    d0 = np.abs(s.positions - model.node_position).max()
    sim.step(200)
    assert np.abs(sim._state.positions - model.node_position).max() <= d0
