"""The native solver's Newton step: its matrix against finite differences of its residual, and how many
iterations and halved steps a hard contact case needs."""

import numpy as np
import pytest

import springmesh as sm
from springmesh import collision
from springmesh.experiments.paper import paper_scene


def _landed_cube_sheet(cells: int, steps: int):
    sim = sm.simulator(sm.build(paper_scene("CJ", cells, 10.0, 1.0)))
    for _ in range(steps):
        sim.step()
    return sim


def test_matrix_matches_the_residual_where_nodes_touch_the_cube():
    """The step's matrix is the residual's Jacobian on the nodes the cube presses (friction included).

    A CJ sheet after the 10 kg cube has landed: at the step's first iterate, every column of the matrix
    for a touching node's translation is compared with central differences of the residual.
    The matrix leaves out only small terms (the turning of the normal round the cube's edges, the
    normal damper's growth over the skin), so 3% is the tolerance; with the friction's coupling to the
    normal force taken out of the matrix this check finds 39%.
    """
    sim = _landed_cube_sheet(10, 40)
    sol, m = sim.solver, sim.model
    s = sim.state()
    system = sol._system(s, m.dt)
    u = system.u0
    _, asm, out = system.residual(u, True)
    A = system.matrix(asm).tocsc()
    X, Q = out[0], out[1]
    n = sol.n
    i, _, _, depth, _ = collision.node_body(X[:n], m.node_radius, X[n:], Q[n:], m.body_half_extents, m.body_normal,
                                           m.body_shape)
    touching = np.unique(i[depth > 0])
    assert touching.size >= 4
    worst = 0.0
    for node in touching:
        for d in sol.dof[node, :3]:
            e = np.zeros_like(u)
            e[d] = 1.0
            h = 1e-7
            numeric = (system.residual(u + h * e, False)[0] - system.residual(u - h * e, False)[0]) / (2 * h)
            col = A[:, [d]].toarray()[:, 0]
            worst = max(worst, np.linalg.norm(col - numeric) / np.linalg.norm(numeric))
    assert worst < 0.03, worst


@pytest.mark.slow
def test_cube_landing_on_a_cj_sheet_needs_no_halved_steps():
    """The paper's CJ 20x20 case through the 10 kg cube's landing (dt 0.05 s, the protocol's): at most 2 of
    the 40 steps are halved, and Newton takes under 20 iterations a step on average.

    Before the line search, the friction anchors at the contact point, the friction's coupling to the
    normal force and the damper ramp read at the step's start, the same 2 s halved 12 steps (1 now); on
    the 40x40 case, 17 (benchmarks/native_hard_cases.py protocol).
    """
    sim = sm.simulator(sm.build(paper_scene("CJ", 20, 10.0, 1.0)))
    halved = iterations = 0
    steps = round(2.0 / sim.model.dt)
    for _ in range(steps):
        sim.step()
        halved += sim.solver.failures > 0
        iterations += sim.solver.newton_iterations
    assert sim.state().body_positions[0, 1] < -1.0  # the cube has landed and pushed the sheet down
    assert halved <= 2
    assert iterations / steps < 20
