"""Material calibration: link constants against hand-derived closed forms, masses, bending, refusals.

The closed forms here are derived independently of `springmesh.materials`' numerical
homogenisation (per-node sums of k L^2 n n n n for each lattice, as in
../shared/reference/calibration-notes.md), so a wrong share, scale or window shows up as a mismatch.
"""

import math

import numpy as np
import pytest

import springmesh as sm
from springmesh.elements import dihedral
from springmesh.errors import SceneError
from springmesh.materials import Material, calibrate, lame_2d
from springmesh.topology import LinkKind, beehive, grid, stack

E, T, RHO = 2.0e6, 0.003, 900.0


def _interior(topo):
    return ~topo.perimeter[topo.edges].any(axis=1)


@pytest.mark.parametrize("nu", [1 / 3, 0.3, 0.45])
def test_grid_links_are_the_isotropic_closed_form(nu):
    topo = grid(6, 5, 0.02)
    cal = calibrate(topo, Material(E, nu, T, RHO))
    mu = E * T / (2 * (1 + nu))
    inner = _interior(topo)
    axial = topo.edge_kind == LinkKind.AXIAL
    # k_axial = 2 mu2, k_diag = mu2 (3/4 E t and 3/8 E t at nu = 1/3)
    assert np.allclose(cal.link_stiffness[inner & axial], 2 * mu, rtol=1e-12)
    assert np.allclose(cal.link_stiffness[~axial], mu, rtol=1e-12)
    # an axial link along the sheet's edge belongs to one cell only: half
    a, b = topo.edges.T
    edge_links = axial & topo.perimeter[a] & topo.perimeter[b]
    assert np.allclose(cal.link_stiffness[edge_links], mu, rtol=1e-12)
    lam, _ = lame_2d(E, nu, T)
    kappa = lam - mu  # the area term's share of lambda: E t (3 nu - 1) / (2 (1 - nu^2))
    if math.isclose(nu, 1 / 3):
        assert cal.area_nodes.shape[0] == 0
    else:
        # each triangle of the two splits carries half of kappa: c = kappa / (2 A0)
        p = topo.vertices[cal.area_nodes[0]]
        A0 = 0.5 * np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0]))
        assert cal.area_stiffness[0] * 2 * A0 == pytest.approx(kappa, rel=1e-12)


@pytest.mark.parametrize("nu", [1 / 3, 0.2, 0.4])
def test_beehive_links_are_the_closed_form(nu):
    topo = beehive(7, 12, 0.05)
    cal = calibrate(topo, Material(E, nu, T, RHO))
    k = 2 * E * T / (math.sqrt(3) * (1 + nu))  # sqrt(3)/2 E t at nu = 1/3
    assert np.allclose(cal.link_stiffness[_interior(topo)], k, rtol=1e-12)
    assert cal.predicted["nu_xz"] == pytest.approx(nu, abs=1e-9)
    assert cal.predicted["E_x"] == pytest.approx(E * T, rel=1e-9)
    assert abs(cal.predicted["anisotropy"]) < 1e-9


def test_pad_links_are_two_fifths_E_a():
    a = 0.01
    topo = stack(grid(4, 4, a), 4, a, links="x-brace")
    cal = calibrate(topo, Material(E, 0.25, None, RHO))
    lay = topo.layer[topo.edges]
    deep = ~topo.perimeter[topo.edges].any(axis=1) & (lay > 0).all(axis=1) & (lay < 3).all(axis=1)
    assert np.allclose(cal.link_stiffness[deep], 0.4 * E * a, rtol=1e-12)
    assert cal.volume_nodes.shape[0] == 0  # nu = 1/4: the springs' own Poisson ratio
    cal45 = calibrate(topo, Material(E, 0.45, None, RHO))
    assert cal45.predicted["nu_xy"] == pytest.approx(0.45, abs=1e-9)
    assert cal45.predicted["E_y"] == pytest.approx(E, rel=1e-9)


def test_masses_add_up_to_rho_t_area():
    g = grid(5, 7, 0.1)
    assert calibrate(g, Material(E, 0.3, T, RHO)).node_mass.sum() == pytest.approx(RHO * T * 0.5 * 0.7, rel=1e-12)
    b = beehive(6, 10, 0.1)
    area = sum(0.5 * abs(np.cross(*(b.vertices[t[1:]] - b.vertices[t[0]]))[1]) for t in b.triangles)
    assert calibrate(b, Material(E, 0.3, T, RHO)).node_mass.sum() == pytest.approx(RHO * T * area, rel=1e-12)
    p = stack(grid(3, 2, 0.1), 3, 0.1, links="x-brace")
    assert calibrate(p, Material(E, 0.3, None, RHO)).node_mass.sum() == pytest.approx(RHO * 0.3 * 0.2 * 0.2, rel=1e-12)


@pytest.mark.parametrize("topo", [grid(16, 16, 0.05), beehive(17, 30, 0.05)], ids=["grid", "beehive"])
def test_hinges_bend_a_cylinder_with_the_plate_stiffness(topo):
    """Wrap the calibrated sheet exactly onto a cylinder of radius R (axis along z, then along x): the hinge
    energy per area must be D / (2 R^2) either way (the bending is isotropic and has the plate's D).

    Energy per area is counted over a window of whole lattice periods (each hinge where its edge's
    midpoint lies), in the middle of the sheet; h / R = 0.05 keeps the chord-vs-arc error near 0.1%.
    """
    from springmesh.topology.cells import period

    nu = 0.3
    cal = calibrate(topo, Material(E, nu, T, RHO))
    D = E * T**3 / (12 * (1 - nu**2))
    R = 20.0 * topo.spacing
    X = topo.vertices
    centre = X.mean(axis=0)
    per = period(topo)
    start = centre - 3 * per + 0.31 * per
    stop = start + 6 * per
    h = cal.hinge_nodes
    mid = 0.5 * (X[h[:, 0]] + X[h[:, 1]])
    inside = np.all((mid[:, [0, 2]] > start[[0, 2]]) & (mid[:, [0, 2]] < stop[[0, 2]]), axis=1)
    area = 36 * per[0] * per[2]
    for axis in (0, 2):
        s = X[:, axis] - centre[axis]
        Y = X.copy()
        Y[:, axis] = R * np.sin(s / R) + centre[axis]
        Y[:, 1] = R * (1 - np.cos(s / R))
        theta, _ = dihedral(*(Y[h[inside, j]] for j in range(4)))
        energy = 0.5 * np.sum(cal.hinge_stiffness[inside] * theta**2)
        assert energy / area == pytest.approx(D / (2 * R**2), rel=5e-3), axis


def test_refusals_name_the_field_and_the_fix():
    with pytest.raises(SceneError, match="poisson_ratio = 0.2.*0.25"):
        calibrate(stack(grid(2, 2, 0.1), 3, 0.1, links="x-brace"), Material(E, 0.2, None, RHO))
    with pytest.raises(SceneError, match='topology = "grid"'):
        calibrate(stack(beehive(3, 4, 0.1), 2, 0.1, links="x-brace"), Material(E, 0.3, None, RHO))
    with pytest.raises(SceneError, match="connectivity = 8"):
        calibrate(grid(3, 3, 0.1, connectivity=4), Material(E, 0.3, T, RHO))
    with pytest.raises(SceneError, match="layer_gap"):
        calibrate(stack(grid(2, 2, 0.1), 3, 0.2, links="x-brace"), Material(E, 0.3, None, RHO))
    with pytest.raises(SceneError, match="thickness"):
        calibrate(grid(2, 2, 0.1), Material(E, 0.3, None, RHO))
    with pytest.raises(SceneError, match="youngs_modulus"):
        Material(-1.0, 0.3, T, RHO)
    with pytest.raises(SceneError, match="poisson_ratio"):
        Material(E, 0.5, T, RHO)


def _material_scene(**changes):
    data = {
        "mesh": {"cells": [4, 4], "spacing": 0.1},
        "links": {"law": "distance"},
        "material": {"youngs_modulus": 1e6, "poisson_ratio": 0.3, "thickness": 0.002, "density": 1000},
        "freeze": [{"select": "perimeter", "lock": "position"}],
    }
    for key, value in changes.items():
        section, field = key.split(".")
        data.setdefault(section, {})[field] = value
    return sm.scene_from_dict(data)


def test_scene_material_table_builds_the_calibrated_model():
    model = sm.build(_material_scene())
    cal = calibrate(model.topology, Material(1e6, 0.3, 0.002, 1000, 0.05))
    assert np.array_equal(model.link_stiffness, cal.link_stiffness)
    assert np.array_equal(model.node_mass, cal.node_mass)
    assert model.hinge_nodes.shape[0] > 0 and model.area_nodes.shape[0] > 0
    assert np.allclose(model.hinge_rest, 0.0) and np.all(model.area_rest > 0)
    assert np.allclose(model.link_damping, cal.rayleigh_beta * model.link_stiffness)


@pytest.mark.parametrize("key,value,match", [
    ("links.stiffness", 5.0, "links.stiffness"),
    ("mesh.nodes", {"mass": 0.5}, "mesh.nodes.mass"),
    ("links.law", "anchor", "tolerance"),
    ("material.thickness", None, "thickness"),
])
def test_scene_material_conflicts_are_refused(key, value, match):
    with pytest.raises(SceneError, match=match):
        _material_scene(**{key: value})


def test_a_scene_without_material_keeps_its_hash():
    """Optional tables a scene does not use leave no trace in its hash (stored results stay valid)."""
    scene = sm.load_scene("paper-cube-sj")
    data = scene.model_dump(mode="json")
    assert "material" in data and data["material"] is None
    assert scene.hash() == "e461ef6fbe75f08c"


def test_beehive_hinges_are_seung_and_nelson():
    """Interior hinges of the triangular lattice: k_theta = (2 / sqrt(3)) D for U = k_theta/2 theta^2
    (Seung & Nelson 1988), arrived at here from the homogenised bending tensor, not from the formula."""
    m = Material(E, 0.3, T, RHO)
    cal = calibrate(beehive(9, 16, 0.1), m)
    assert np.median(cal.hinge_stiffness) == pytest.approx(2 / math.sqrt(3) * m.bending_stiffness, rel=1e-9)
