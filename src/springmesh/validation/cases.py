r"""Validation cases: calibrated materials against closed-form mechanics.

Each case builds ordinary scenes (the same `[material]` table a user writes), runs them on the
native solver, and returns `Check`s: the measured value, the closed-form reference, the relative
error and the tolerance with the reason for it. `springmesh validate` runs them all and writes the
report; tests/physics/test_validation.py runs them at sizes fit for CI.

Static cases are solved by the implicit integrator itself until it settles (dynamic relaxation):
their materials are light (small density), so every mode's omega dt >> 1 and backward Euler
reaches equilibrium in a few steps; a static answer does not depend on mass. Cases where mass
matters (the hanging sheet, the vibration mode) use the material's own density.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..build import build
from ..metrics import d_mean
from ..scene import Scene, scene_from_dict
from ..simulation import simulator

E_REF = 1.0e6  # [Pa]
THICKNESS = 0.01  # [m]
LIGHT = 1.0e-2  # [kg/m^3]: quasi-static density (see the module docstring)


@dataclass
class Check:
    """One comparison with a closed form."""

    case: str
    quantity: str
    measured: float
    reference: float
    tolerance: float
    """Largest relative error accepted."""
    equation: str
    why: str
    """Why the tolerance is what it is."""
    params: dict = field(default_factory=dict)

    @property
    def error(self) -> float:
        """Relative error; the absolute one where the reference is 0."""
        return (self.measured - self.reference) / self.reference if self.reference else self.measured - self.reference

    @property
    def passed(self) -> bool:
        return bool(abs(self.error) <= self.tolerance)

    def row(self) -> dict:
        return {**asdict(self), "error": self.error, "passed": self.passed}


@dataclass
class Series:
    """A quantity's relative error as the mesh is refined, for the refinement plot."""

    case: str
    spacing: list[float]
    """[m] (normalised by the side where the report says so)."""
    error: list[float]

    @property
    def decreasing(self) -> bool:
        e = np.abs(self.error)
        return bool(np.all(np.diff(e) < 0))


def _material(E=E_REF, nu=1 / 3, t=THICKNESS, rho=LIGHT, zeta=1.0, freq=None, bending=True) -> dict:
    out = {"youngs_modulus": E, "poisson_ratio": nu, "thickness": t, "density": rho, "damping_ratio": zeta,
           "bending": bending}
    if freq is not None:
        out["damping_frequency"] = freq
    return out


def sheet_scene(*, name: str, topology: str = "grid", cells: tuple[int, int], spacing: float, material: dict,
                law: str = "distance", freeze: list | None = None, forces: list | None = None,
                gravity=(0.0, 0.0, 0.0), node_gravity: bool = False, dt: float = 0.05, duration: float = 20.0,
                origin=(0.0, 0.0, 0.0), hold: float = 0.5) -> Scene:
    """A flat sheet in the xz plane built from a material, for the validation cases."""
    data = {
        "name": name,
        "simulation": {"dt": dt, "duration": duration, "gravity": list(gravity), "settle": {"hold": hold}},
        "mesh": {"topology": topology, "cells": list(cells), "spacing": spacing, "origin": list(origin),
                 "nodes": {"gravity": node_gravity, "radius": 0.0,
                           "kind": "rigid" if law == "configurable" else "point"}},
        "links": {"law": law, **({"tolerance": 0.0} if law == "anchor" else {})},
        "material": material,
        "freeze": freeze or [],
        "forces": forces or [],
    }
    return scene_from_dict(data, source=name)


def _settled(scene: Scene):
    model = build(scene)
    result = simulator(model).run()
    if not result.ok:
        raise RuntimeError(f"{scene.name}: {result.error}")
    if not result.settled:
        raise RuntimeError(
            f"{scene.name}: did not settle in {scene.simulation.duration} s "
            f"(residual {result.residual_force:.3g} N, speed {result.max_speed:.3g} m/s)"
        )
    return model, result.state


def _beehive_cells(n: int) -> tuple[int, int]:
    """A beehive about as wide as it is deep with n cells along x (slots of s cos30 by s sin30)."""
    return n, max(2, 2 * round(n * math.cos(math.radians(30.0))))


# --------------------------------------------------------------------------- uniaxial stretch
def traction_loads(X: np.ndarray, triangles: np.ndarray, stress: np.ndarray) -> np.ndarray:
    """(positions, triangles of the sheet, uniform in-plane stress [N/m] (3x3)) -> the consistent nodal
    forces of the traction stress.n on the sheet's boundary [N], (N, 3): each boundary segment's force
    goes half to each end (exact for a linear displacement field)."""
    t = np.asarray(triangles)
    directed = np.concatenate([t[:, [0, 1, 2]], t[:, [1, 2, 0]], t[:, [2, 0, 1]]])
    n = X.shape[0]
    key = directed[:, 0] * n + directed[:, 1]
    rev = directed[:, 1] * n + directed[:, 0]
    boundary = ~np.isin(key, rev)
    a, b, c = directed[boundary].T
    e = X[b] - X[a]
    normal = np.cross(e, [0.0, 1.0, 0.0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    inward = np.einsum("ij,ij->i", X[c] - X[a], normal) > 0
    normal[inward] *= -1
    f = 0.5 * np.linalg.norm(e, axis=1)[:, None] * (normal @ stress.T)
    out = np.zeros((n, 3))
    np.add.at(out, a, f)
    np.add.at(out, b, f)
    return out



def uniaxial(topology: str = "grid", cells: int = 40, *, nu: float = 1 / 3, law: str = "distance") -> list[Check]:
    """Pull one side of a free sheet with a uniform traction, the opposite side on rollers: the strain
    field is homogeneous, so E_2D = sigma / eps_xx and nu = -eps_zz / eps_xx, exactly for the lattice."""
    c = (cells, cells) if topology == "grid" else _beehive_cells(cells)
    spacing = 1.0 / cells
    mat = _material(nu=nu, bending=False)
    probe = sheet_scene(name="probe", topology=topology, cells=c, spacing=spacing, material=mat, law=law)
    topo = build(probe).topology
    X = topo.vertices
    E2 = E_REF * THICKNESS
    strain = 1e-4  # small: geometric nonlinearity ~ strain
    sigma = strain * E2  # [N/m]
    roller = np.abs(X[:, 0] - X[:, 0].min()) < 1e-9 * spacing
    load = traction_loads(topo.vertices, topo.triangles, np.diag([sigma, 0.0, 0.0]))
    load[roller, 0] = 0.0  # the rollers carry the x-min side
    bottom_left = int(np.flatnonzero(roller)[np.argmin(X[roller, 2])])
    forces = [{"select": "indices", "indices": [int(i)], "force": [float(v) for v in load[i]]}
              for i in np.flatnonzero(np.abs(load).sum(axis=1) > 1e-12 * sigma * spacing)]
    scene = sheet_scene(
        name=f"uniaxial-{topology}", topology=topology, cells=c, spacing=spacing, material=mat, law=law,
        freeze=[{"select": "x-min", "lock": "position", "axes": "x"},
                {"select": "indices", "indices": [bottom_left], "lock": "position", "axes": "z"},
                {"select": "all", "lock": "position", "axes": "y"}],
        forces=forces, duration=5.0,
    )
    model, state = _settled(scene)
    u = state.positions - model.node_position
    extent = X[:, [0, 2]].max(axis=0) - X[:, [0, 2]].min(axis=0)
    mid = np.all(np.abs(X[:, [0, 2]] - X[:, [0, 2]].mean(axis=0)) < 0.3 * extent, axis=1)
    A = np.column_stack([X[mid, 0], X[mid, 2], np.ones(mid.sum())])
    gx = np.linalg.lstsq(A, u[mid, 0], rcond=None)[0]
    gz = np.linalg.lstsq(A, u[mid, 2], rcond=None)[0]
    eps_x, eps_z = gx[0], gz[1]
    why = ("the lattice's response to a uniform traction is exactly homogeneous (cell-shared boundary links), "
           "so only the strain's nonlinearity (1e-4) and the settle tolerance (1e-5 of the load) remain; 2% is the "
           "issue's bound")
    params = {"topology": topology, "cells": list(c), "law": law, "strain": strain}
    return [
        Check(f"uniaxial-{topology}", "E_2D [N/m]", sigma / eps_x, E2, 0.02, "E_2D = E t = sigma / eps_xx", why,
              params),
        Check(f"uniaxial-{topology}", "Poisson ratio", -eps_z / eps_x, nu, 0.02, "nu = -eps_zz / eps_xx", why, params),
    ]


# --------------------------------------------------------------------------- hanging sheet
def hanging_sheet(cells: int = 20, *, topology: str = "grid") -> list[Check]:
    """A sheet hanging from its straight x-max edge (on rollers, so it narrows freely) under its own weight,
    gravity along -x: sigma_xx grows linearly to the top, and the x-min edge drops rho_s g H^2 / (2 E t)
    (an exact plane-stress solution: the strains are linear in x)."""
    H = 1.0
    rho = 1000.0
    g = 9.81
    E = rho * g * H / 1e-4  # strain ~1e-4 at the top: linear
    c = (cells, cells) if topology == "grid" else _beehive_cells(cells)
    spacing = H / cells if topology == "grid" else H / (cells * math.cos(math.radians(30.0)))
    mat = _material(E=E, rho=rho, bending=False, zeta=1.0)
    X = build(sheet_scene(name="probe", topology=topology, cells=c, spacing=spacing, material=mat)).topology.vertices
    top = np.flatnonzero(np.abs(X[:, 0] - X[:, 0].max()) < 1e-9 * spacing)
    top_corner = int(top[np.argmin(X[top, 2])])
    scene = sheet_scene(
        name="hanging-sheet", topology=topology, cells=c, spacing=spacing, material=mat,
        gravity=(-g, 0.0, 0.0), node_gravity=True, dt=0.02, duration=10.0,
        freeze=[{"select": "x-max", "lock": "position", "axes": "x"},
                {"select": "indices", "indices": [top_corner], "lock": "position", "axes": "z"},
                {"select": "all", "lock": "position", "axes": "y"}],
    )
    model, state = _settled(scene)
    height = float(X[:, 0].max() - X[:, 0].min())
    bottom = np.abs(X[:, 0] - X[:, 0].min()) < 1e-9 * spacing
    drop = -float(np.mean(state.positions[bottom, 0] - X[bottom, 0]))
    ref = rho * THICKNESS * g * height**2 / (2 * E * THICKNESS)
    return [Check(
        f"hanging-sheet-{topology}", "bottom edge drop [m]", drop, ref, 0.01, "dH = rho_s g H^2 / (2 E t)",
        "the exact field is linear in strain; lumped node masses load it at the nodes instead of over the cells, "
        "an error that halves with the spacing (0.26% at 20 cells); 1% allows it and the settle tolerance",
        {"topology": topology, "cells": list(c), "E_Pa": E},
    )]


# --------------------------------------------------------------------------- plate bending
PLATE_COEFF = {"clamped": 0.00560, "simply-supported": 0.01160}


def plate_scene(support: str, cells: int, *, load: float = 1e-4, side: float = 1.0, nu: float = 0.3,
                topology: str = "grid", scale: float = 1.0) -> Scene:
    """A square plate of side `side` under a central point load; clamped plates get a frozen ring outside
    the plate, so that the first free triangles hinge against flat ones (zero slope at the edge)."""
    h = side / cells
    clamp = support == "clamped"
    n = cells + 2 if clamp else cells
    origin = (-h, 0.0, -h) if clamp else (0.0, 0.0, 0.0)
    centre = (n // 2) * (n + 1) + n // 2
    return sheet_scene(
        name=f"plate-{support}", topology=topology, cells=(n, n), spacing=h, origin=origin,
        material=_material(nu=nu, t=THICKNESS * scale, rho=LIGHT, freq=None),
        freeze=[{"select": "perimeter", "lock": "position", "rings": 2 if clamp else 1}],
        forces=[{"select": "indices", "indices": [centre], "force": [0.0, -load, 0.0]}],
        dt=0.05 * scale, duration=20.0 * scale, hold=0.5 * scale,
    )


def plate(support: str = "clamped", sizes: tuple[int, ...] = (8, 16, 32, 64), *, nu: float = 0.3) -> tuple[list[Check],
    Series]:
    """Central point load on a square plate: w = alpha P L^2 / D (Timoshenko & Woinowsky-Krieger, table 26
    / section 38: alpha = 0.00560 clamped, 0.01160 simply supported, independent of nu)."""
    D = E_REF * THICKNESS**3 / (12 * (1 - nu**2))
    P = 1e-4
    ref = PLATE_COEFF[support] * P / D
    errs, checks = [], []
    for n in sizes:
        model, state = _settled(plate_scene(support, n, load=P, nu=nu))
        w = -float(np.min(state.positions[:, 1] - model.node_position[:, 1]))
        errs.append((w - ref) / ref)
        last = Check(
            f"plate-{support}", "centre deflection [m]", w, ref, 0.05, f"w = {PLATE_COEFF[support]} P L^2 / D",
            "the hinge discretisation converges at about first order in the spacing (see the refinement plot); "
            "5% is the issue's bound on a fine mesh, w/t ~ 0.01 keeps membrane action out",
            {"cells": n, "support": support, "P_N": P},
        )
    checks.append(last)
    return checks, Series(f"plate-{support}", [1.0 / n for n in sizes], errs)


# --------------------------------------------------------------------------- vibration
def plate_mode(sizes: tuple[int, ...] = (8, 16, 32, 64), *, nu: float = 0.3, rho: float = 1000.0) -> tuple[list[Check],
    Series]:
    """First bending mode of a simply supported square plate, from the model's own stiffness and mass
    matrices at rest: omega_11 = (2 pi^2 / L^2) sqrt(D / rho_s) (Leissa 1969)."""
    import scipy.sparse.linalg as spla

    from ..solvers.native import NativeSolver
    from ..state import State

    D = E_REF * THICKNESS**3 / (12 * (1 - nu**2))
    ref = 2 * math.pi**2 * math.sqrt(D / (rho * THICKNESS))
    errs = []
    for n in sizes:
        scene = sheet_scene(name="plate-mode", cells=(n, n), spacing=1.0 / n, material=_material(nu=nu, rho=rho),
                            freeze=[{"select": "perimeter", "lock": "position"}])
        model = build(scene)
        K, M = NativeSolver(model).linearize(State.initial(model))
        lam = spla.eigsh(K.tocsc(), k=1, M=M.tocsc(), sigma=0, which="LM", return_eigenvectors=False)
        omega = math.sqrt(float(lam[0]))
        errs.append((omega - ref) / ref)
    check = Check(
        "plate-mode", "omega_11 [rad/s]", omega, ref, 0.02, "omega_11 = (2 pi^2 / L^2) sqrt(D / rho_s)",
        "lumped masses and hinges converge at first order in the spacing; 2% holds from 32 cells on",
        {"cells": sizes[-1], "rho": rho},
    )
    return [check], Series("plate-mode", [1.0 / n for n in sizes], errs)


# --------------------------------------------------------------------------- membrane
def membrane_q(nu: float) -> float:
    """q of Komaragiri, Begley & Simmonds (2005): F = E t q^3 delta^3 / R^2 for a clamped circle."""
    return 1.0 / (1.05 - 0.15 * nu - 0.16 * nu**2)


def membrane_scene(cells: int, load: float, *, topology: str = "grid", side: float = 1.0, scale: float = 1.0) -> Scene:
    h = side / cells
    n = cells
    centre = (n // 2) * (n + 1) + n // 2
    return sheet_scene(
        name="membrane", topology=topology, cells=(n, n), spacing=h,
        # a real density: a flat membrane has no out-of-plane stiffness until it stretches, and a light
        # node under the whole point load would leave the sheet in the first step
        material=_material(t=THICKNESS * scale, bending=False, rho=1000.0, freq=1.0 / scale),
        freeze=[{"select": "perimeter", "lock": "position"}],
        forces=[{"select": "indices", "indices": [centre], "force": [0.0, -load, 0.0]}],
        dt=0.05 * scale, duration=60.0 * scale, hold=0.5 * scale,
    )


def membrane_fit(cells: int = 20, loads=(2.0, 5.0, 10.0, 20.0, 50.0)) -> dict:
    """Point loads on a clamped square membrane without pre-tension -> the fitted law F = a E t d^3 / L^2,
    its exponent, and D_mean / d (the deflected shape is self-similar, so this ratio is constant)."""
    E2 = E_REF * THICKNESS
    d, dm = [], []
    for F in loads:
        model, state = _settled(membrane_scene(cells, F))
        d.append(-float(np.min(state.positions[:, 1] - model.node_position[:, 1])))
        dm.append(-d_mean(model, state, threshold=0.0))
    d = np.array(d)
    F = np.array(loads)
    slope, _ = np.polyfit(np.log(d), np.log(F), 1)
    a = float(np.mean(F / (E2 * d**3)))
    return {"cells": cells, "loads_N": list(F), "deflection_m": d.tolist(), "d_mean_m": dm,
            "exponent": float(slope), "coefficient": a, "shape_ratio": float(np.mean(np.array(dm) / d))}


def membrane(fit: dict, nu: float = 1 / 3) -> list[Check]:
    q3 = membrane_q(nu) ** 3
    params = {"cells": fit["cells"], "loads_N": fit["loads_N"]}
    return [
        Check("membrane", "force-deflection exponent", fit["exponent"], 3.0, 0.02,
              "F ~ d^3 (Foeppl membrane, no pre-tension)",
              "the cubic law is exact for a pre-tension-free membrane at moderate deflection (d/L <= 0.1 here); "
              "2% allows the point load's local stretch", params),
        Check("membrane", "coefficient a in F = a E t d^3 / L^2", fit["coefficient"], 3 * q3, 1 / 3,
              "2 q^3 <= a <= 4 q^3, q = 1 / (1.05 - 0.15 nu - 0.16 nu^2)",
              "the closed form brackets a square membrane's coefficient between 2 q^3 and 4 q^3 (circles of "
              "radius L/2 and L/sqrt(2)); the check is that a lies inside, i.e. within 1/3 of the middle", params),
    ]


# --------------------------------------------------------------------------- K_eq prediction
PAPER_SHEET = {"side": 20.0, "cells": 20, "E_2D": 40.0 / 3.0, "rho_s": 0.01}
"""A material sheet shaped like the paper's (20 m, 20x20 cells, 0.01 kg nodes): E t = 13.3 N/m gives its
interior axial links k = 10 N/m, the paper's value, and diagonals k/2 (isotropic)."""


def paper_membrane_scene(mass: float, *, scale: float = 1.0) -> Scene:
    """The paper's cube protocol on the material sheet; `scale` shrinks every length (same E and rho).

    With the cube's mass scaled as scale^2 (its weight as the sheet's stiffness times a length), its bounce
    on the sheet, sqrt(k / m), speeds up as 1 / sqrt(scale): time settings follow that.
    """
    ts = math.sqrt(scale)
    side = PAPER_SHEET["side"] * scale
    n = PAPER_SHEET["cells"]
    t0 = 0.01  # [m] at scale 1
    t = t0 * scale
    return scene_from_dict({
        "name": f"paper-material-membrane-{mass:g}kg",
        "simulation": {"dt": 0.05 * ts, "duration": 120.0 * ts, "settle": {"hold": 0.5 * ts}},
        "mesh": {"cells": [n, n], "spacing": side / n},
        "links": {"law": "distance"},
        "material": {"youngs_modulus": PAPER_SHEET["E_2D"] / t0, "poisson_ratio": 1 / 3, "thickness": t,
                     "density": PAPER_SHEET["rho_s"] / t0, "damping_ratio": 1.0, "damping_frequency": 0.3 / ts,
                     "bending": False},  # critical at the cube's bounce on the sheet (~0.3 Hz)
        "freeze": [{"select": "perimeter", "lock": "position"}],
        "bodies": [{"name": "cube", "shape": "box", "size": [scale, scale, scale], "mass": mass,
                    "position": [side / 2, 0.0, side / 2], "place_on_mesh": True,
                    "lock_position": [True, False, True], "lock_rotation": [True, True, True]}],
    }, source="paper-material-membrane")


def predict_k_eq(fit: dict, mass: float, *, E_2D: float, side: float, g: float = 9.81) -> float:
    """K_eq = m g / D_mean from the membrane law alone: d = (F L^2 / (a E t))^(1/3), D_mean = shape_ratio x d."""
    F = mass * g
    d = (F * side**2 / (fit["coefficient"] * E_2D)) ** (1 / 3)
    return F / (fit["shape_ratio"] * d)


def k_eq_prediction(fit: dict, masses=(0.5, 1.0, 2.0)) -> list[Check]:
    """The paper's cube protocol on a material sheet (membrane, no dead zone), K_eq predicted from E t and
    the lattice's point-load law before it is run, then measured."""
    out = []
    for mass in masses:
        pred = predict_k_eq(fit, mass, E_2D=PAPER_SHEET["E_2D"], side=PAPER_SHEET["side"])
        model, state = _settled(paper_membrane_scene(mass))
        measured = mass * 9.81 / abs(d_mean(model, state, threshold=0.0))
        out.append(Check(
            "paper-k-eq", f"K_eq at {mass:g} kg [N/m]", measured, pred, 0.10,
            "K_eq = F / (s d), d = (F L^2 / (a E t))^(1/3): K_eq ~ F^(2/3)",
            "the prediction treats the 1 m cube as a point load on a 20 m sheet; its footprint and the node "
            "spheres it rests on spread the load over a few nodes, which the point-load law does not see",
            {"mass_kg": mass, "cells": PAPER_SHEET["cells"]},
        ))
    return out


# --------------------------------------------------------------------------- scale
def scale_invariance(scales=(1.0, 0.01), *, cube: bool = True) -> list[Check]:
    """The same material and shape at 1 m and 1 cm, loads scaled to keep F / (E t L) fixed (x scale^2) and
    time with the length (the same material's natural periods shrink with its size, so dt, durations, the
    settle hold and the damping frequency follow): every non-dimensional response (deflection / side) must
    agree (the paper reports large errors at 0.1 and 0.01 scale). Responses: a plate's bending, a membrane's
    large deflection and (cube=True) a cube resting on a sheet through contact."""
    results = {}
    for s in scales:
        plate_model, plate_state = _settled(_scaled_plate(s))
        mem_model, mem_state = _settled(membrane_scene(20, 5.0 * s**2, side=s, scale=s))
        results[s] = {
            "plate": -float(np.min(plate_state.positions[:, 1] - plate_model.node_position[:, 1])) / s,
            "membrane": -float(np.min(mem_state.positions[:, 1] - mem_model.node_position[:, 1])) / s,
        }
        if cube:
            cube_model, cube_state = _settled(paper_membrane_scene(5.0 * s**2, scale=s))
            results[s]["cube"] = -d_mean(cube_model, cube_state, threshold=0.0) / (PAPER_SHEET["side"] * s)
    base, small = results[scales[0]], results[scales[-1]]
    why = ("every tolerance in the solver and the settle test is relative to the scene's own forces and sizes, "
           "so only the settle tolerance (1e-5 of the load) separates the two; 0.1% is the issue's bound")
    return [Check("scale", f"{key} deflection / side at {scales[-1]:g} m vs {scales[0]:g} m", small[key], base[key],
                  1e-3,
                  "same non-dimensional response at any scale", why, {"scales": list(scales)})
            for key in base]


def _scaled_plate(s: float) -> Scene:
    return plate_scene("simply-supported", 12, load=1e-4 * s**2, side=s, scale=s)


__all__ = [
    "Check", "Series", "hanging_sheet", "k_eq_prediction", "membrane", "membrane_fit", "plate", "plate_mode",
    "predict_k_eq", "scale_invariance", "uniaxial",
]
