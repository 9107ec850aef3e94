"""Contacts: a heavy cube rests without sinking or jitter, a 5 m drop does not tunnel, restitution,
Coulomb friction on an incline (stick below the friction angle, a = g (sin - mu cos) above)."""

import numpy as np
import pytest

import springmesh as sm

from ..conftest import build, sheet


def _cube_scene(drop=0.005, cells=10, duration=40.0):
    """The paper's sheet at a coarser 10x10 resolution (2 m spacing, r = 2 m) with its 10 kg cube."""
    s = 20.0 / cells
    return sheet(
        simulation={"dt": 0.01, "duration": duration},
        mesh={"topology": "grid", "cells": [cells, cells], "spacing": s,
              "nodes": {"kind": "rigid", "mass": 0.01, "radius": s, "gravity": False}},
        links={"law": "anchor", "stiffness": 10.0, "damping": 1.0, "diagonal_factor": 2**0.5, "tolerance": 0.025},
        freeze=[{"select": "perimeter", "lock": "position"}, {"select": "interior", "lock": "rotation"}],
        bodies=[{"name": "cube", "shape": "box", "size": [1.0, 1.0, 1.0], "mass": 10.0, "position": [10.0, 0.0, 10.0],
                 "place_on_mesh": True, "gap": drop, "lock_position": [True, False, True],
                 "lock_rotation": [True, True, True]}],
    )


@pytest.fixture(scope="module")
def resting():
    model = build(_cube_scene())
    sim = sm.simulator(model)
    result = sim.run()
    return model, sim, result


def test_cube_rests_without_sinking(resting):
    """At rest the cube's weight is carried by contacts: penetration <= 1% of the node radius,
    and the contact force equals m g to the settle threshold."""
    model, sim, result = resting
    assert result.settled and result.error is None
    r = model.node_radius.max()
    assert sm.metrics.penetration(model, result.state) <= 0.01 * r
    assert abs(sm.metrics.contact_force(model, result.state)[1] - 98.1) <= 10 * model.settle_force


def test_cube_does_not_jitter(resting):
    model, sim, result = resting
    y0 = result.state.body_positions[0, 1]
    ys = []
    for _ in range(100):
        sim.step()
        ys.append(sim._state.body_positions[0, 1])
        assert abs(sim._state.body_velocities[0, 1]) < model.settle_speed * 10
    assert np.ptp(np.array(ys + [y0])) < 1e-4


def test_drop_from_5_m_does_not_tunnel(resting):
    """Released 5 m above the node spheres (about 10 m/s at impact, 0.1 m per step); the cube must
    stay above the node under it all along and come to the same rest as when placed gently."""
    model = build(_cube_scene(drop=5.0, duration=60.0))
    sim = sm.simulator(model)
    centre = int(np.argmin(np.linalg.norm(model.node_position - [10.0, 0.0, 10.0], axis=1)))
    r = model.node_radius[centre]
    worst = np.inf
    for _ in range(600):
        sim.step()
        s = sim._state
        worst = min(worst, (s.body_positions[0, 1] - 0.5) - (s.positions[centre, 1] + r))
    assert worst > -0.05 * r
    result = sim.run()
    assert result.settled
    gentle = sm.metrics.d_mean(resting[0], resting[2].state)
    assert sm.metrics.d_mean(model, result.state) == pytest.approx(gentle, rel=0.03)  # friction keeps some history


def _bed(**over):
    """A bed of frozen node spheres (no links move), spacing 0.5, r = 0.25."""
    return sheet(
        mesh={"topology": "grid", "cells": [12, 12], "spacing": 0.5,
              "nodes": {"kind": "point", "mass": 0.01, "radius": 0.25, "friction_static": 0.5,
                        "friction_dynamic": 0.5, "restitution": 0.0}},
        freeze=[{"select": "all", "lock": "all"}], **over,
    )


@pytest.mark.parametrize("height, bounces", [(3.0, True), (0.05, False)])
def test_restitution_above_the_bounce_threshold(height, bounces):
    """A sphere with restitution 0.5 (combine: maximum with the nodes' 0) leaves at 0.5 x its impact
    speed when that exceeds the 2 m/s bounce threshold, and does not bounce below it."""
    data = _bed(bodies=[{"name": "ball", "shape": "sphere", "radius": 0.6, "mass": 1.0, "position": [3.0, 0.0, 3.0],
                         "place_on_mesh": True, "gap": height, "restitution": 0.5, "lock_position": [True, False,
                             True]}])
    data["simulation"] = {"dt": 0.01, "duration": 3.0, "stop_when_settled": False}
    model = build(data)
    sim = sm.simulator(model)
    vy = []
    for _ in range(150):
        sim.step()
        vy.append(sim._state.body_velocities[0, 1])
    vy = np.array(vy)
    impact = -vy.min()
    first_up = vy[np.argmin(vy):].max()
    if bounces:
        assert impact > 2.0
        assert first_up / impact == pytest.approx(0.5, abs=0.05)  # the impulse uses the speed one step early
    else:
        assert first_up < 0.1 * max(impact, 1e-9) + 1e-6


@pytest.mark.parametrize("height, warned", [(3.0, True), (0.05, False)])
def test_the_fast_solver_says_when_a_contact_would_have_bounced(height, warned):
    """The fast solver has no restitution impulse: the same drop warns, naming the threshold, where native bounces
    the ball (above), and says nothing below the threshold, where native does not bounce it either."""
    import warnings

    pytest.importorskip("warp")
    data = _bed(bodies=[{"name": "ball", "shape": "sphere", "radius": 0.6, "mass": 1.0, "position": [3.0, 0.0, 3.0],
                         "place_on_mesh": True, "gap": height, "restitution": 0.5, "lock_position": [True, False,
                             True]}])
    data["simulation"] = {"dt": 0.01, "duration": 3.0, "stop_when_settled": False}
    sim = sm.simulator(build(data), "fast")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim.step(150)
    said = [w for w in caught if "bounce_threshold" in str(w.message)]
    assert bool(said) == warned, [str(w.message) for w in caught]
    if warned:
        assert "--solver native" in str(said[0].message)


def _incline(angle_deg):
    t = np.radians(angle_deg)
    data = _bed(bodies=[{"name": "box", "shape": "box", "size": [1.5, 0.5, 1.5], "mass": 2.0, "position": [3.0, 0.0,
        3.0],
                         "place_on_mesh": True, "gap": 0.0, "lock_rotation": [True, True, True],
                         "lock_position": [False, False, True], "friction_static": 0.5, "friction_dynamic": 0.5}])
    data["simulation"] = {"dt": 0.01, "duration": 2.0, "stop_when_settled": False,
                          "gravity": [9.81 * np.sin(t), -9.81 * np.cos(t), 0.0]}
    return build(data)


def test_box_sticks_below_the_friction_angle():
    """tan(theta) = 0.3 < mu_s = 0.5: static friction holds the box (creep < 1 mm in 2 s)."""
    model = _incline(np.degrees(np.arctan(0.3)))
    sim = sm.simulator(model)
    sim.step(50)
    x0 = sim._state.body_positions[0, 0]
    sim.step(150)
    assert abs(sim._state.body_positions[0, 0] - x0) < 1e-3


def _cloth_on_incline(angle_deg):
    """A free 4x4 cloth of point nodes lying on a static plane, under gravity tilted by angle."""
    t = np.radians(angle_deg)
    data = sheet(
        simulation={"dt": 0.01, "duration": 2.0, "stop_when_settled": False,
                    "gravity": [9.81 * np.sin(t), -9.81 * np.cos(t), 0.0]},
        mesh={"topology": "grid", "cells": [4, 4], "spacing": 0.5,
              "nodes": {"kind": "point", "mass": 0.01, "radius": 0.25, "gravity": True,
                        "friction_static": 0.5, "friction_dynamic": 0.3}},
        links={"law": "anchor", "stiffness": 100.0, "damping": 1.0, "tolerance": 0.0},
        freeze=[],
        bodies=[{"name": "table", "shape": "plane", "motion": "static", "position": [0.0, -0.25, 0.0],
                 "friction_static": 0.5, "friction_dynamic": 0.3}],
    )
    return build(data)


def test_cloth_slides_above_the_friction_angle():
    """tan(theta) = 1 > mu_s = 0.5: every node slides with a = g (sin(theta) - mu_d cos(theta)),
    mu_d = 0.3 (combine: average of equal values); within 1% (the sliding force uses the previous
    step's normal force, which is constant here)."""
    theta = np.radians(45.0)
    model = _cloth_on_incline(45.0)
    sim = sm.simulator(model)
    sim.step(50)
    v0 = sim._state.velocities[:, 0].mean()
    sim.step(100)
    a = (sim._state.velocities[:, 0].mean() - v0) / 1.0
    assert a == pytest.approx(9.81 * (np.sin(theta) - 0.3 * np.cos(theta)), rel=0.01)


def test_cloth_sticks_below_the_friction_angle():
    """tan(theta) = 0.4 < mu_s = 0.5 (but > mu_d = 0.3): static friction must hold the cloth."""
    model = _cloth_on_incline(np.degrees(np.arctan(0.4)))
    sim = sm.simulator(model)
    sim.step(50)
    x0 = sim._state.positions[:, 0].copy()
    sim.step(150)
    assert np.abs(sim._state.positions[:, 0] - x0).max() < 1e-3
