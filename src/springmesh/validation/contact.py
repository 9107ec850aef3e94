r"""Contact validation: rigid indenters on pads calibrated from E and nu, against the closed forms of contact mechanics.

Every case builds a quarter of a square pad (`pad_scene`): cubic cells of distance links with the x-brace, point
nodes, the bottom layer bonded to a rigid base (frozen), and the two faces through the indenter's axis on rollers
(x = 0 slides in y and z, z = 0 in x and y), which is the full pad's mirror symmetry; the calibration gives the
links on those faces half the share of an interior one, as a mirror requires, so the full pad's force is four times
the quarter's. Each depth is solved for its static equilibrium on the native solver (`Simulator.equilibrium`),
frictionless, as the closed forms assume.

- **Hertz** (a sphere of radius R on an elastic half-space): F = 4/3 E* R^(1/2) d^(3/2), E* = E / (1 - nu^2).
- **Bonded layer** (a sphere on a layer of thickness h bonded to a rigid base, Dimitriadis et al. 2002,
  Biophys. J. 82, 2798, eq. 11): Hertz times 1 - (2 a0 / pi) chi + (4 a0^2 / pi^2) chi^2
  - (8 / pi^3)(a0^3 + (4 pi^2 / 15) b0) chi^3, with chi = sqrt(R d) / h,
  a0 = -(1.2876 - 1.4678 nu + 1.3442 nu^2) / (1 - nu), b0 = (0.6387 - 1.0277 nu + 1.5164 nu^2) / (1 - nu).
  The fourth-order term is left out (its sign as transcribed disagrees with eq. 12's at nu = 0.5); at nu = 0.3 it
  is 0.3% of the factor at chi = 0.35 and 3.5% at 0.71, the bonded-layer check's deepest point.
- **Boussinesq** (a flat cylindrical punch of radius a): F = 2 E* a d. The punch is the top layer's nodes within a of
  the axis, moved down by d and free to slide sideways (a rigid frictionless punch); a is the radius of the circle of
  the same area as those nodes' share of the surface.

Small strains are what the closed forms are: the depths keep the strain under the indenter (d / h on a layer, d / a
under a punch) to a few percent, except where the case says so.
"""

from __future__ import annotations

import math

import numpy as np

from ..build import build
from ..scene import Scene, scene_from_dict
from ..simulation import Simulator
from .cases import Check, Series

RADIUS = 0.01
"""The sphere's radius R [m]; the pads are sized in units of it."""
E_PAD = 1.0e5  # [Pa], a soft silicone
NU_PAD = 0.3
CONTACT_STIFFNESS = 1.0e3
"""Penalty contact stiffness per E * spacing: node overlaps of 1e-3 of the strain's displacement."""


def e_star(youngs_modulus: float, poisson_ratio: float) -> float:
    """Plane-strain modulus E* = E / (1 - nu^2) of an elastic body against a rigid one [Pa]."""
    return youngs_modulus / (1.0 - poisson_ratio**2)


def hertz_force(depth, radius: float, youngs_modulus: float, poisson_ratio: float):
    """Hertz: a rigid sphere on an elastic half-space, F = 4/3 E* R^(1/2) d^(3/2) [N]."""
    return 4.0 / 3.0 * e_star(youngs_modulus, poisson_ratio) * math.sqrt(radius) * np.asarray(depth, float) ** 1.5


def bonded_layer_factor(chi, poisson_ratio: float):
    """Dimitriadis et al. (2002), eq. 11 through chi^3: a bonded layer's force over Hertz's, chi = sqrt(R d) / h."""
    nu = poisson_ratio
    a0 = -(1.2876 - 1.4678 * nu + 1.3442 * nu**2) / (1.0 - nu)
    b0 = (0.6387 - 1.0277 * nu + 1.5164 * nu**2) / (1.0 - nu)
    x = np.asarray(chi, float)
    pi = math.pi
    return (1.0 - 2.0 * a0 / pi * x + 4.0 * a0**2 / pi**2 * x**2
            - 8.0 / pi**3 * (a0**3 + 4.0 * pi**2 / 15.0 * b0) * x**3)


def boussinesq_force(depth, radius: float, youngs_modulus: float, poisson_ratio: float):
    """Boussinesq: a rigid flat cylindrical punch of radius a on a half-space, F = 2 E* a d [N]."""
    return 2.0 * e_star(youngs_modulus, poisson_ratio) * radius * np.asarray(depth, float)


def pad_scene(*, spacing: float, cells: int, layers: int, nu: float = NU_PAD, sphere: float | None = None,
              punch: list[int] | None = None) -> Scene:
    """A quarter pad (see the module docstring), `cells` x `cells` x (`layers` - 1) cubes of side `spacing`, its top at
    y = 0; with a kinematic sphere of radius `sphere` touching it on the axis, or the top nodes `punch` on rollers
    that hold their height (the punch's face)."""
    top = (layers - 1) * spacing
    radius = 0.05 * spacing  # small node spheres: the surface is the top layer's node centres
    freeze = [{"select": "bottom-layer", "lock": "position"},
              {"select": "x-min", "lock": "position", "axes": "x"},
              {"select": "z-min", "lock": "position", "axes": "z"}]
    if punch:
        freeze.append({"select": "indices", "indices": punch, "lock": "position", "axes": "y"})
    data = {
        "name": "contact-pad",
        "simulation": {"dt": 0.05, "duration": 1.0, "gravity": [0.0, 0.0, 0.0]},
        "mesh": {"topology": "grid", "cells": [cells, cells], "spacing": spacing, "layers": layers,
                 "layer_links": "x-brace", "origin": [0.0, top, 0.0],
                 "nodes": {"kind": "point", "radius": radius, "gravity": False, "colliders": "top-layer",
                           "friction_static": 0.0, "friction_dynamic": 0.0}},
        "links": {"law": "distance"},
        "material": {"youngs_modulus": E_PAD, "poisson_ratio": nu, "density": 1.0e-2, "damping_ratio": 1.0},
        "freeze": freeze,
        "contact": {"stiffness": CONTACT_STIFFNESS * E_PAD * spacing},
        "bodies": [] if sphere is None else [
            {"name": "indenter", "shape": "sphere", "radius": sphere, "position": [0.0, top + radius + sphere, 0.0],
             "motion": "kinematic", "friction_static": 0.0, "friction_dynamic": 0.0}],
    }
    return scene_from_dict(data, source="contact-pad")


def sphere_forces(per_radius: float, thickness: float, width: float, depths, *, nu: float = NU_PAD) -> np.ndarray:
    """(R / spacing, pad thickness / R, half-width / R, depths / R) -> the full pad's force at each depth [N]."""
    s = RADIUS / per_radius
    scene = pad_scene(spacing=s, cells=max(2, round(width * per_radius)),
                      layers=max(2, round(thickness * per_radius)) + 1, nu=nu, sphere=RADIUS)
    model = build(scene)
    sim = Simulator(model, "native")
    x, y0, z = (float(v) for v in model.body_position[0])
    out = []
    for d in depths:
        converged, residual = sim.equilibrium(tolerance=_tolerance(s), hold={0: (x, y0 - d * RADIUS, z)})
        if not converged:
            raise RuntimeError(f"contact pad R/s = {per_radius:g}, d/R = {d}: no static equilibrium "
                               f"(residual {residual:.3g} N)")
        out.append(4.0 * float(sim.state().body_contact_force[0, 1]))
    return np.array(out)


def bonded_layer(sizes=(10, 20), *, thickness: float = 0.2, depths=(0.005, 0.01, 0.02),
                 nu: float = NU_PAD) -> tuple[list[Check], Series]:
    """A sphere on a thin bonded pad (h = 0.2 R: chi from 0.35 to 0.71) against Dimitriadis et al.'s correction;
    the refinement series is the largest error over the depths at each R / spacing."""
    depths = np.asarray(depths, float)
    d = depths * RADIUS
    chi = np.sqrt(RADIUS * d) / (thickness * RADIUS)
    ref = hertz_force(d, RADIUS, E_PAD, nu) * bonded_layer_factor(chi, nu)
    errs = []
    for n in sizes:
        f = sphere_forces(n, thickness, 1.0, depths, nu=nu)
        e = (f - ref) / ref
        errs.append(float(e[np.argmax(np.abs(e))]))
    checks = [Check("bonded-layer", f"force at d/R = {dr:g}, chi = {c:.2f} [N]", float(fi), float(r), 0.05,
                    "F = Hertz x (1 - 2 a0/pi chi + 4 a0^2/pi^2 chi^2 - 8/pi^3 (a0^3 + 4 pi^2/15 b0) chi^3)",
                    "Dimitriadis et al. 2002's series is fitted to within a few percent of the exact layer solution "
                    "for chi < 1, and its fourth-order term, left out, is up to 3.5% of it at chi = 0.71; the strain "
                    "d/h stays under 10%",
                    {"R_over_spacing": sizes[-1], "h_over_R": thickness, "nu": nu})
              for dr, c, fi, r in zip(depths, chi, f, ref)]
    return checks, Series("bonded-layer", [1.0 / n for n in sizes], errs)


def hertz(depths=(0.02, 0.05, 0.1), sizes=(2.0, 3.0), *, thickness: float = 10.0,
          nu: float = NU_PAD) -> tuple[list[Check], Series]:
    """A sphere on a thick pad at each depth d: the pad `thickness` Hertz contact radii a = sqrt(R d) thick and as
    wide, with a / spacing from `sizes`; so every depth's pad is the same lattice in units of a, and only R / a
    changes. Against Hertz with the bonded base's factor (chi = 1 / thickness adds 9% at nu = 0.3); the checks are
    at the finest size, the refinement series at the deepest depth."""
    checks, errs = [], []
    chi = 1.0 / thickness
    for dr in depths:
        a = math.sqrt(dr)  # contact radius / R
        d = dr * RADIUS
        plain = float(hertz_force(d, RADIUS, E_PAD, nu))
        ref = plain * float(bonded_layer_factor(chi, nu))
        errs = []
        for per_contact in sizes:
            (f,) = sphere_forces(per_contact / a, thickness * a, thickness * a, [dr], nu=nu)
            errs.append((f - ref) / ref)
        checks.append(Check(
            "hertz", f"force at d/R = {dr:g} [N]", float(f), ref, 0.10, "F = 4/3 E* R^1/2 d^3/2 x bonded-base factor",
            f"the issue's bound for d from 2% to 10% of R; the contact radius spans {sizes[-1]:g} spacings, and the "
            "strain under the sphere (about a/R, 0.14 to 0.32) is where small-strain theory and the lattice's finite "
            "strains part",
            {"a_over_spacing": sizes[-1], "h_over_a": thickness, "nu": nu, "hertz_alone_N": plain, "chi": chi}))
    return checks, Series(f"hertz d/R = {depths[-1]:g}", [1.0 / n for n in sizes], errs)


def punch(sizes=(2, 3), *, thickness: float = 10.0, depth: float = 0.01,
          nu: float = NU_PAD) -> tuple[list[Check], Series]:
    """A flat cylindrical punch of radius a: the pad `thickness` radii thick and as wide, pressed `depth` radii deep,
    against Boussinesq, at each a / spacing in `sizes`; the check is the finest."""
    errs = []
    for per_radius in sizes:
        force, ref, a = _punch_force(per_radius, thickness, depth, nu)
        errs.append((force - ref) / ref)
    check = Check("punch", "force [N]", force, ref, 0.10, "F = 2 E* a d",
                  "a punch a few spacings wide has a stepped edge, where the pressure is singular; the bonded base "
                  "10 radii down stiffens it by a few percent",
                  {"a_over_spacing": sizes[-1], "a_m": a, "h_over_a": thickness, "nu": nu})
    return [check], Series("punch", [1.0 / n for n in sizes], errs)


def _punch_force(per_radius: int, thickness: float, depth: float, nu: float) -> tuple[float, float, float]:
    """(a / spacing, ...) -> (the full pad's force [N], Boussinesq's [N], the punch's radius a [m])."""
    a_nominal = RADIUS
    s = a_nominal / per_radius
    cells = round(thickness * per_radius)
    n1 = cells + 1
    ix, iz = np.meshgrid(np.arange(n1), np.arange(n1), indexing="xy")
    inside = np.hypot(ix, iz) * s <= a_nominal + 1e-12
    top = (iz * n1 + ix)[inside]
    # each node's share of the quarter surface: a half on the mirror faces, a quarter on the axis
    share = np.where(ix == 0, 0.5, 1.0) * np.where(iz == 0, 0.5, 1.0)
    a = math.sqrt(4.0 * float(share[inside].sum()) * s * s / math.pi)
    scene = pad_scene(spacing=s, cells=cells, layers=cells + 1, nu=nu, punch=[int(i) for i in top])
    sim = Simulator(build(scene), "native")
    state = sim.state()
    d = depth * a
    state.positions[top, 1] -= d
    sim.set_state(state)
    converged, residual = sim.equilibrium(tolerance=_tolerance(s))
    if not converged:
        raise RuntimeError(f"punch a/s = {per_radius}: no static equilibrium (residual {residual:.3g} N)")
    return 4.0 * _reaction_y(sim, top), float(boussinesq_force(d, a, E_PAD, nu)), a


def _tolerance(spacing: float) -> float:
    """Static tolerance [N]: 1e-6 of the force on a node at unit strain, E s^2."""
    return 1e-6 * E_PAD * spacing**2


def _reaction_y(sim: Simulator, nodes) -> float:
    """The upward force the pad puts on the held nodes, which the punch bears [N]."""
    return float(np.sum(sim.solver.unbalanced(sim.state())[nodes, 1]))


__all__ = ["bonded_layer", "bonded_layer_factor", "boussinesq_force", "e_star", "hertz", "hertz_force", "pad_scene",
           "punch", "sphere_forces"]
