"""Calibrated materials against closed-form mechanics, on the native solver.

Each case lives in `springmesh.validation.cases` (the same code `springmesh validate` runs); its
Check carries the reference equation and the reason for its tolerance, printed on failure. Sizes
are chosen for a 2-core machine: the whole module takes about a minute.
"""

import pytest

from springmesh.validation import cases


def _assert(checks):
    for c in checks:
        assert c.passed, (
            f"{c.case}: {c.quantity} = {c.measured:.6g}, closed form {c.reference:.6g} ({c.equation}), "
            f"error {c.error:+.3%} > {c.tolerance:.3g}; tolerance: {c.why}"
        )


@pytest.mark.parametrize("topology,nu,law", [
    ("grid", 1 / 3, "distance"),
    ("beehive", 1 / 3, "distance"),
    ("grid", 0.45, "distance"),    # positive area term
    ("beehive", 0.2, "distance"),  # negative area term, accepted after the stability check
    ("grid", 0.3, "anchor"),       # zero-length links: the area term gives all of lambda
    ("grid", 0.3, "configurable"), # zero-length links on turning (rigid) nodes, angular drives off
])
def test_uniaxial_stretch_of_a_40x40_sheet_gives_E_and_nu(topology, nu, law):
    _assert(cases.uniaxial(topology, 40, nu=nu, law=law))


@pytest.mark.parametrize("topology", ["grid", "beehive"])
def test_hanging_sheet_elongation(topology):
    _assert(cases.hanging_sheet(20, topology=topology))


@pytest.mark.parametrize("support", ["clamped", "simply-supported"])
def test_plate_point_load_converges_to_the_closed_form(support):
    checks, series = cases.plate(support, (8, 16, 32, 64))
    assert series.decreasing, series.error
    _assert(checks)  # within 5% at 64 cells


def test_first_bending_mode_of_a_simply_supported_plate():
    checks, series = cases.plate_mode((8, 16, 32))
    assert series.decreasing, series.error
    _assert(checks)  # within 2% at 32 cells


@pytest.fixture(scope="module")
def membrane_fit():
    return cases.membrane_fit(20, (2.0, 10.0, 50.0))


def test_membrane_is_cubic_with_its_coefficient_in_the_bracket(membrane_fit):
    _assert(cases.membrane(membrane_fit))


def test_paper_k_eq_is_predicted_from_the_material(membrane_fit):
    """The membrane law measured on point loads predicts the cube protocol's K_eq before it is run."""
    _assert(cases.k_eq_prediction(membrane_fit, masses=(1.0,)))


def test_one_metre_and_one_centimetre_agree():
    _assert(cases.scale_invariance())
