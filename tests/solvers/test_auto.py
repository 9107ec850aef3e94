"""`auto`, `springmesh run`'s default: the fast solver where Warp is installed and the scene runs on it, else native."""

import numpy as np
import pytest

import springmesh as sm
from springmesh import links, simulation

from ..conftest import build, square_of_nodes


def _hookean(delta, k, c, rest, axis=None, length0=None):
    """A textbook spring with a rest length, with no Warp function: the fast solver refuses it."""
    length = np.linalg.norm(delta, axis=1)
    u = delta / np.maximum(length, 1e-12)[:, None]
    uu = u[:, :, None] * u[:, None, :]
    a = u if axis is None else axis
    return (k * (length - rest))[:, None] * u, k[:, None, None] * uu, c[:, None, None] * a[:, :, None] * a[:, None, :]


@pytest.fixture
def native_only():
    law = links.register(links.Law("native-only-test", "a spring without a Warp function, registered by a test",
                                   _hookean, (links.Parameter("link_rest_length", "m", "rest length"),),
                                   anchored=False, zero_length=False))
    yield law
    links.unregister(law.name)


def test_auto_chooses_fast_where_warp_is_installed():
    pytest.importorskip("warp")
    sim = sm.Simulator(build(square_of_nodes()), "auto")
    assert sim.solver_name == "fast" and sim.solver.name == "fast"


def test_auto_runs_what_fast_refuses_on_native(native_only):
    pytest.importorskip("warp")
    model = build(square_of_nodes(links__law=native_only.name))
    with pytest.raises(sm.SceneError, match="no Warp function"):
        sm.Simulator(model, "fast")
    assert sm.Simulator(model, "auto").solver_name == "native"


def test_auto_without_warp_is_native(monkeypatch):
    monkeypatch.setattr(simulation, "installed_solvers", lambda: ["native"])
    assert sm.Simulator(build(square_of_nodes()), "auto").solver_name == "native"


def test_auto_takes_no_solver_options():
    model = build(square_of_nodes())
    with pytest.raises(ValueError, match="name it instead of 'auto'"):
        sm.Simulator(model, "auto", options=model.options.native)
