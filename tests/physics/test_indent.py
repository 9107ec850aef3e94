"""Quasi-static indentation (springmesh.experiments.indent) against an independent linear solve.

A small sphere pressed on the centre node of a frozen-perimeter sheet of zero-length springs (anchors without a
dead zone on point nodes: force exactly linear in the displacements) touches that node alone. The node moves by
u = F / k_eff, with k_eff = 1 / (L^-1)_cc from the graph Laplacian L of the free nodes' springs, built here with
NumPy; the C1 contact law adds F / k_c + s / 2 of overlap (s its skin). So F = (d - s/2) / (1/k_eff + 1/k_c).
"""

import numpy as np
import pytest

import springmesh as sm
from springmesh.errors import SceneError
from springmesh.experiments.indent import Indenter, indent, indenter_scene

from ..conftest import sheet

CENTRE = 3 * 7 + 3  # node (3, 3) of the 6x6-cell sheet
SKIN = 1e-3  # the contact law's skin as a fraction of the node radius (native solver)


def _series_stiffness(model) -> float:
    free = ~model.node_frozen
    index = -np.ones(model.node_count, dtype=int)
    index[free] = np.arange(free.sum())
    L = np.zeros((free.sum(), free.sum()))
    for (a, b), k in zip(model.link_ends, model.link_stiffness):
        for i, j in ((a, b), (b, a)):
            if free[i]:
                L[index[i], index[i]] += k
                if free[j]:
                    L[index[i], index[j]] -= k
    e = np.zeros(free.sum())
    e[index[CENTRE]] = 1.0
    k_eff = 1.0 / np.linalg.solve(L, e)[index[CENTRE]]
    return 1.0 / (1.0 / k_eff + 1.0 / model.contact_stiffness), k_eff


def test_indentation_force_is_the_linear_series_stiffness_times_the_depth():
    """Three depths, loading and unloading: each F within 1e-3 of the prediction (the settle test's force
    threshold is 1e-4 of the largest load). Unloading retraces loading: the springs are elastic and friction-free."""
    scene = sm.scene_from_dict(sheet(contact={"stiffness": 200.0}, simulation={"dt": 0.01, "duration": 20.0}))
    ind = Indenter("sphere", 0.2)
    points = indent(scene, ind, [0.05, 0.1, 0.2])
    model = sm.build(indenter_scene(scene, ind))
    k, k_eff = _series_stiffness(model)
    radius = float(model.node_radius[CENTRE])
    skin = SKIN * radius
    assert [p.phase for p in points] == ["load"] * 3 + ["unload"] * 2
    for p in points:
        assert p.settled, p
        assert p.force_N == pytest.approx(k * (p.depth_m - 0.5 * skin), rel=1e-3), p
        assert p.contact_radius_m == pytest.approx(0.0, abs=1e-6)  # the centre node alone, on the axis
        # the sphere reaches d - r below the node's first centre height, the node has moved u = F / k_eff down
        assert p.past_layers_m == pytest.approx((p.depth_m - p.force_N / k_eff - radius,), abs=1e-4)


def test_bad_indentation_input_is_refused():
    scene = sm.scene_from_dict(sheet())
    with pytest.raises(SceneError, match="increasing"):
        indent(scene, Indenter("sphere", 0.2), [0.1, 0.05])
    with pytest.raises(SceneError, match="positive"):
        indent(scene, Indenter("sphere", 0.2), [-0.1])
    with pytest.raises(SceneError, match="shape"):
        indent(scene, Indenter("cone", 0.2), [0.1])
    with pytest.raises(SceneError, match="over no node"):
        indent(scene, Indenter("sphere", 0.2, centre=(100.0, 100.0)), [0.1])
