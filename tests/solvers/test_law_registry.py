"""A link law registered from outside the library runs on the native and the fast solver, with no library edit.

The law here is a textbook Hookean spring with a rest length between node centres, written in this file
alone: its NumPy law for the native solver and its Warp function for the fast one. It is checked against
a closed form (two nodes hanging from their springs stretch them by m g / k) and against the built-in
distance law, which is the same physics by other code; the engines refuse it with a clear error.
"""

import importlib.util

import numpy as np
import pytest

import springmesh as sm
from springmesh import links
from springmesh.errors import SceneError

from ..conftest import build, square_of_nodes

HAS_WARP = importlib.util.find_spec("warp") is not None


def hookean(delta, k, c, rest, axis=None, length0=None):
    """(Delta, k, c, L0) -> g = k (L - L0) u, H = k u u^T + max(k (L - L0) / L, 0) (I - u u^T), D = c a a^T."""
    length = np.linalg.norm(delta, axis=1)
    u = delta / np.maximum(length, 1e-12)[:, None]
    ext = length - rest
    uu = u[:, :, None] * u[:, None, :]
    across = np.clip(k * ext / np.maximum(length, 1e-12), 0.0, None)
    H = k[:, None, None] * uu + across[:, None, None] * (np.eye(3) - uu)
    a = u if axis is None else axis
    D = c[:, None, None] * a[:, :, None] * a[:, None, :]
    return (k * ext)[:, None] * u, H, D


def hookean_warp():
    from springmesh.solvers.fast.runtime import wp

    if not hasattr(hookean_warp, "func"):
        @wp.func
        def hookean_fast(delta: wp.vec3, length: float, u: wp.vec3, k: float, c: float, p: wp.array2d(dtype=float),
                         e: int):
            ext = length - p[e, 0]
            across = wp.max(k * ext / wp.max(length, 1.0e-9), 0.0)
            return k * ext * u, k - across, across, c, 0.0

        hookean_warp.func = hookean_fast
    return hookean_warp.func


@pytest.fixture
def registered():
    law = links.register(links.Law(
        "hookean-test", "a Hookean spring with a rest length, registered by a test", hookean,
        (links.Parameter("link_rest_length", "m", "rest length"),), anchored=False, zero_length=False,
        fast=hookean_warp))
    yield law
    links.unregister("hookean-test")


# k = 1 N/m on 10 g nodes: omega = 10 rad/s; c = 0.2 N s/m is critical, so the hang settles within a second
G = 9.81
K = 1.0


def _hang(law: str) -> dict:
    """Nodes 2 and 3 of a 1x1 cell hang from frozen nodes 0 and 1 by links along z, with gravity along +z: each
    z-link carries its node's weight, and the x-link between them moves rigidly (it stays at its rest length)."""
    return square_of_nodes(frozen=(0, 1), gravity=(0.0, 0.0, G), duration=20.0, simulation__stop_when_settled=True,
                           links__law=law, links__stiffness=K, links__damping=0.2)


SOLVERS = ["native", pytest.param("fast", marks=pytest.mark.skipif(not HAS_WARP, reason="needs the fast extra"))]


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_registered_law_hangs_a_node_by_m_g_over_k(registered, solver):
    """Closed form: each hanging node moves by m g / k = 0.0981 m along z. Tolerance: native's settle
    thresholds leave under 1e-4 of it; float32 on the fast solver, 1e-4 as well (its positions round at 1e-7 m)."""
    model = build(_hang("hookean-test"))
    assert set(model.link_law) == {registered.code}
    result = sm.simulator(model, solver).run()
    assert result.settled, result.error
    moved = result.state.positions[[2, 3]] - model.node_position[[2, 3]]
    want = model.node_mass[2] * G / K
    np.testing.assert_allclose(moved[:, 2], want, rtol=1e-4)
    np.testing.assert_allclose(moved[:, :2], 0.0, atol=1e-4 * want)


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_registered_law_moves_as_the_built_in_law_of_the_same_physics(registered, solver):
    """The first second of the hang, frame by frame, against the built-in distance law on the same solver:
    the same motion from independent code (float32 on fast: 1e-5 of the stretch)."""
    paths = {}
    for law in ("hookean-test", "distance"):
        sim = sm.simulator(build(_hang(law)), solver)
        frames = []
        for _ in range(50):
            sim.step(2)
            frames.append(sim.state().positions[[2, 3]])
        paths[law] = np.array(frames)
    scale = float(np.abs(paths["distance"]).max())
    np.testing.assert_allclose(paths["hookean-test"], paths["distance"], atol=1e-5 * scale)


@pytest.mark.parametrize("engine", ["physx", "mujoco"])
def test_the_engines_refuse_a_registered_law(registered, engine):
    pytest.importorskip({"physx": "sapien", "mujoco": "mujoco"}[engine])
    with pytest.raises(SceneError, match="hookean-test"):
        sm.simulator(build(_hang("hookean-test")), engine)


def test_a_scene_names_only_registered_laws():
    with pytest.raises(SceneError, match="hookean-test"):
        build(_hang("hookean-test"))  # not registered outside the fixture
    assert "hookean-test" not in links.law_names()


@pytest.mark.skipif(not HAS_WARP, reason="needs the fast extra")
def test_each_built_in_law_names_its_warp_functions():
    """The registry's fast_functions are the Warp side of each built-in law, in solvers/fast/forces.py."""
    import warp as wp

    from springmesh.solvers.fast import forces

    for law in links.LAWS.values():
        if law.code < len(links.LinkLaw):
            assert law.fast_functions, law.name
            for name in law.fast_functions:
                assert isinstance(getattr(forces, name), wp.Function), (law.name, name)
