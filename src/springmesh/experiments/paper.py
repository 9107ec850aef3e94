"""The paper's Section 4 protocol (Sellart et al. 2026), and the reruns that explain its load growth.

Protocol: a 20 m x 20 m sheet with a frozen perimeter, n x n **cells** for n in 5, 10, 20, 40, 50
(the paper writes "nodes", but cells reproduce its numbers: unity-original.md section 9), spacing
s = 20/n and collider radius s; a cube of edge 1, 2, 4 or 8 m and mass 1, 5 or 10 kg placed just
above the node spheres and released; SpringJoint (SJ) or ConfigurableJoint (CJ) links with the
original's settings (the `paper-cube-sj` and `paper-cube-cj` presets). Each case runs until the
settle criterion holds, then D_mean and K_eq = m g / |D_mean| are recorded.

Load growth: the paper's K_eq grows with the load. The set-up mixes several effects; the
`load-growth` cases rerun one grid with each switched off in turn (see `VARIANTS`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from importlib import resources
from typing import Iterable

from ..scene import Scene, load_scene
from .sweep import Case

SHEET_M = 20.0
GRIDS = (5, 10, 20, 40, 50)
LOADS_KG = (1.0, 5.0, 10.0)
CUBES_M = (1.0, 2.0, 4.0, 8.0)
JOINTS = ("SJ", "CJ")
PRESETS = {"SJ": "paper-cube-sj", "CJ": "paper-cube-cj"}
DURATION_S = {"SJ": 90.0, "CJ": 180.0}
"""Longest simulated time per case; a case stops as soon as it settles (most SJ cases within 25 s)."""
GRID_MEANING = "cells"
"""How "NxN" is read: N x N cells, (N+1)^2 nodes (recorded in every output)."""

# Quick subset: every effect the full protocol shows, small enough for CI (about two minutes on
# two cores): resolution 5 -> 10, cube size 1 -> 8 m, load 1 -> 10 kg, both joints, and one
# load-growth rerun without the dead zone.
QUICK_PROTOCOL = {
    "SJ": [(5, 10.0, 1.0), (5, 10.0, 8.0), (10, 10.0, 1.0), (10, 10.0, 8.0), (10, 1.0, 1.0), (10, 5.0, 1.0),
           (20, 10.0, 1.0)],
    "CJ": [(5, 10.0, 1.0), (5, 1.0, 1.0), (10, 10.0, 1.0)],
}
LOAD_GROWTH_GRID = {"full": 20, "quick": 10}
LOAD_GROWTH_LOADS = {"full": (0.5, 1.0, 2.0, 5.0, 10.0, 20.0), "quick": (1.0, 10.0)}


@dataclass(frozen=True)
class Variant:
    name: str
    joints: tuple[str, ...]
    meaning: str
    quick: bool = False


VARIANTS = (
    Variant("original", JOINTS, "the protocol as published: cube contact, dead zone, the original's links"),
    Variant("no-dead-zone", ("SJ",), "SpringJoint tolerance 0.025 m -> 0: the spring pulls from the first millimetre",
            quick=True),
    Variant("point-load", JOINTS, "the cube replaced by its weight on the nodes under its footprint: "
            "no contact area that grows with the dent"),
    Variant("point-load-no-dead-zone", ("SJ",), "both of the above: what is left is the lattice's own "
            "geometric nonlinearity"),
    Variant("no-limit", ("CJ",), "ConfigurableJoint soft linear limit switched off (limit spring 0)"),
    Variant("membrane", JOINTS, "textbook springs (distance law, rest length = spacing, no pre-tension) under "
            "the same point load: the cubic membrane law F ~ d^3 for contrast"),
)


DEFAULT_DT_S = 0.05
"""Native-solver step for the protocol; 0.05 s reaches rest in fewer steps. Backward Euler's rest state does not
depend on the step where the rest state is unique (20x20, 10 kg, 1 m: D_mean at dt 0.05 within 0.1% of dt 0.01
for SJ and CJ; tests/physics checks it on a small sheet). Where static friction holds nodes wherever the path
left them it does: on the 5x5 grids under the lighter loads and smaller cubes (benchmarks/native_dt_check.py,
docs/paper-results.md). `--dt 0.01` runs at the original's step."""

WEDGED_STEP_DIVISOR = 10
"""A cube narrower than the node spacing rests between node spheres, on their slopes, and static friction there sets
how deep it sits: its rest state follows the path, and the path the step (CJ 5x5 1 kg 1 m on native: 0.0420 m at
dt 0.05 s, 0.0397 m converged in the step at 0.000625 s; on fast 0.0405 m at 0.05 s, 0.0398 m at 0.005 s). The fast
solver's protocol runs those cases (the 5x5 grids' 1 and 2 m cubes, the 10x10 grids' 1 m cube: 36 and 121 nodes,
a second or few each) at DEFAULT_DT_S divided by this (`protocol_cases(wedged_divisor=...)`)."""


def wedged_divisor(solver: str) -> float:
    """The protocol step's divisor for wedged cases on `solver` at its default step: WEDGED_STEP_DIVISOR on fast,
    whose kernels run a 5x5 case at a tenth of the step in seconds; 1 elsewhere (native would take minutes a case,
    and PhysX and MuJoCo run the original's step)."""
    return WEDGED_STEP_DIVISOR if solver == "fast" else 1.0


def wedged(cells: int, cube_m: float) -> bool:
    """Whether the cube is narrower than the node spacing: it then rests on node spheres' slopes."""
    return cube_m < SHEET_M / cells


RELAX_AFTER_S = 10.0
RELAX_DRAG_PER_S = 2.0
"""Dynamic relaxation (`experiment paper --relax`): a case not at rest after RELAX_AFTER_S goes on from its state
with a linear drag of RELAX_DRAG_PER_S [1/s] on every node and the cube. The protocol asks for the rest state, and
the drag, a force -m drag v, is zero at rest; what it must not change is the path, because static friction holds the
nodes under the cube wherever the path left them. The first 10 s (the landing and the first swings, when contacts
slip) run undamped; a drag from t = 0 left the 20x20 CJ sheet under the 10 kg, 1 m cube 2.3% shallower than the
stored native answer, from 10 s on it rests within 0.05% of it, at 18 s instead of 70 s (docs/experiments.md)."""
RELAX_FAST = {"substeps": 2, "cg_iterations": 10}
"""The fast solver's settings once relaxing: towards a rest state, which leaves no residual at any CG count or
substep, the steps need not resolve the motion (at one substep the contacts chatter and settle much later). A few
nodes under a large cube's edge then jitter at a few 1e-4 m/s for good, so a relaxing case is judged at rest by
its answer (simulation.settle.test = "drift": D_mean and the cube's height stopped moving), not by every speed."""


def relaxation(scene: Scene) -> dict:
    """The Case.relax of a protocol or load-growth case under --relax (the point-load variants have no cube)."""
    updates: dict = {"mesh.nodes.drag": RELAX_DRAG_PER_S, "fast": dict(RELAX_FAST), "simulation.settle.test": "drift"}
    if any(b.name == "cube" for b in scene.bodies):
        updates["bodies.cube.drag"] = RELAX_DRAG_PER_S
    return {"after_s": RELAX_AFTER_S, "updates": updates}


def paper_scene(joint: str, cells: int, load_kg: float, cube_m: float, *, dt: float | None = DEFAULT_DT_S,
                duration: float | None = None) -> Scene:
    """One protocol case as a resolved scene (dt None: the preset's 0.01 s)."""
    if joint not in PRESETS:
        raise ValueError(f"joint must be one of {', '.join(PRESETS)}, got {joint!r}")
    s = SHEET_M / cells
    updates = {
        "name": f"paper-{joint}-{cells}x{cells}-{load_kg:g}kg-{cube_m:g}m",
        "mesh.cells": [cells, cells], "mesh.spacing": s, "mesh.nodes.radius": s,
        "bodies.cube.mass": load_kg, "bodies.cube.size": [cube_m] * 3,
        "bodies.cube.position": [SHEET_M / 2, 0.0, SHEET_M / 2],
        "simulation.duration": duration or DURATION_S[joint],
    }
    if dt is not None:
        updates["simulation.dt"] = dt
    return load_scene(PRESETS[joint]).with_updates(updates)


def _tags(joint, cells, load_kg, cube_m, role, variant="original", relax=False) -> dict:
    title = f"{joint} {cells}x{cells} {load_kg:g} kg {cube_m:g} m" + ("" if variant == "original" else f" {variant}")
    return {
        "title": title, "role": role, "variant": variant, "joint": joint, "grid": f"{cells}x{cells}",
        "grid_meaning": GRID_MEANING,
        "cells": cells, "load_kg": load_kg, "cube_m": cube_m, "spacing_m": SHEET_M / cells,
        "relax_after_s": RELAX_AFTER_S if relax else None, "relax_drag_per_s": RELAX_DRAG_PER_S if relax else 0.0,
        "relax_fast": f"{RELAX_FAST['substeps']} substeps of {RELAX_FAST['cg_iterations']} CG iterations" if relax
        else None,
    }


def protocol_cases(joints: Iterable[str] = JOINTS, *, quick: bool = False, dt: float | None = DEFAULT_DT_S,
                   relax: bool = False, wedged_divisor: float = 1.0) -> list[Case]:
    """The Tables 2-5 cases: every grid x load x cube (or the quick subset); relax: by dynamic relaxation;
    wedged_divisor: a case whose cube is narrower than the spacing (wedged) runs at dt divided by this."""
    out = []
    for joint in joints:
        combos = QUICK_PROTOCOL[joint] if quick else [(n, m, e) for n in GRIDS for m in LOADS_KG for e in CUBES_M]
        for n, load, edge in combos:
            step = dt / wedged_divisor if dt is not None and wedged(n, edge) else dt
            scene = paper_scene(joint, n, load, edge, dt=step)
            out.append(Case(scene=scene, tags=_tags(joint, n, load, edge, "protocol", relax=relax),
                            relax=relaxation(scene) if relax else None))
    return out


def variant_scene(variant: str, joint: str, cells: int, load_kg: float, cube_m: float = 1.0, *,
                  dt: float | None = DEFAULT_DT_S) -> Scene:
    """A load-growth rerun: the protocol scene with one effect switched off."""
    base = paper_scene(joint, cells, load_kg, cube_m, dt=dt)
    if variant == "original":
        return base
    updates: dict = {"name": f"{base.name}-{variant}"}
    if variant in ("no-dead-zone", "point-load-no-dead-zone"):
        updates["links.tolerance"] = 0.0
    if variant == "no-limit":
        updates["links.limit_stiffness_factor"] = 0.0
        updates["links.limit_damping_factor"] = 0.0
    if variant == "membrane":
        updates["links.law"] = "distance"
        updates["simulation.duration"] = 3 * DURATION_S[joint]  # no pre-tension: soft and slow to settle
    scene = base.with_updates(updates)
    if variant in ("point-load", "point-load-no-dead-zone", "membrane"):
        scene = _point_load(scene, load_kg, cube_m)
    return scene


def footprint_nodes(scene: Scene, cube_m: float) -> list[int]:
    """Grid nodes under a cube of edge `cube_m` centred on the sheet (the centre node at least)."""
    n = scene.mesh.cells[0]
    s = scene.mesh.spacing
    half = cube_m / 2 + 1e-9
    centre = SHEET_M / 2
    idx = [z * (n + 1) + x for z in range(n + 1) for x in range(n + 1)
           if abs(x * s - centre) <= half and abs(z * s - centre) <= half]
    return idx or [(n // 2) * (n + 1) + n // 2]


def _point_load(scene: Scene, load_kg: float, cube_m: float) -> Scene:
    data = scene.model_dump(mode="json")
    nodes = footprint_nodes(scene, cube_m)
    weight = load_kg * abs(scene.simulation.gravity[1])
    data["bodies"] = []
    data["metrics"]["load"] = None
    data["forces"] = [{"select": "indices", "indices": nodes, "force": [0.0, -weight / len(nodes), 0.0]}]
    from ..scene import scene_from_dict

    return scene_from_dict(data, source=scene.name)


def load_growth_cases(joints: Iterable[str] = JOINTS, *, quick: bool = False,
                      dt: float | None = DEFAULT_DT_S, relax: bool = False) -> list[Case]:
    """Reruns of one grid with the 1 m cube over a range of loads, one effect switched off per variant."""
    size = "quick" if quick else "full"
    cells = LOAD_GROWTH_GRID[size]
    out = []
    for v in VARIANTS:
        if quick and not (v.quick or v.name == "original"):
            continue
        for joint in joints:
            if joint not in v.joints or (quick and v.name == "original"):
                continue  # quick: the protocol subset already holds the original's 10x10 load series
            for load in LOAD_GROWTH_LOADS[size]:
                scene = variant_scene(v.name, joint, cells, load, 1.0, dt=dt)
                out.append(Case(scene=scene, tags=_tags(joint, cells, load, 1.0, "load-growth", v.name, relax),
                                relax=relaxation(scene) if relax else None))
    return out


@dataclass(frozen=True)
class Published:
    table: str
    joint: str
    grid: str
    load_kg: float
    cube_m: float
    d_mean_m: float
    k_eq: float


def published_cases() -> list[Published]:
    """Tables 2 and 4 as published (positive D_mean, 10 kg)."""
    text = (resources.files("springmesh.experiments") / "data" / "paper-tables.csv").read_text()
    rows = csv.reader(line for line in text.splitlines() if line and not line.startswith("#"))
    return [Published(t, j, g, float(m), float(e), float(d), float(k)) for t, j, g, m, e, d, k in rows]


def published_load_summary() -> list[dict]:
    """Tables 3 and 5: means over grids 10x10..50x50 and the four cubes, per load."""
    text = (resources.files("springmesh.experiments") / "data" / "paper-load-summary.csv").read_text()
    rows = csv.reader(line for line in text.splitlines() if line and not line.startswith("#"))
    return [
        {"table": t, "joint": j, "load_kg": float(m), "force_N": float(f), "d_mean_m": float(d),
         "k_mean": float(k), "delta_percent": float(p)}
        for t, j, m, f, d, k, p in rows
    ]


REFERENCE_FILE = "paper-native.csv"
"""The native solver's answers of every protocol and load-growth case at its protocol step, DEFAULT_DT_S (package
data): what another solver's run, or a later native one, is checked against. Written by a native run's report as
native-reference.csv. Newton-converged at that step; where friction makes the rest state depend on the path, not
converged in dt (benchmarks/native_dt_check.py measures by how much)."""
STEP_REFERENCE_FILE = "paper-native-step.csv"
"""Native answers converged in the step (package data), for the protocol cases whose rest state moves with it: each
at the step where two halvings in a row each moved it by less than 0.1%, or, where the answer scatters from step to
step, by at most 0.25% (its halving_change says which; benchmarks/native_dt_check.py --converge writes it). Where it
holds a case, its answer is the one a run is checked against."""
REFERENCE_TOLERANCE = 0.005
"""A case whose |D_mean| is within this of the stored native answer agrees with it."""


@dataclass(frozen=True)
class Reference:
    """One case's stored native answer: D_mean as a magnitude [m], and whether that run passed its settle test."""

    joint: str
    variant: str
    cells: int
    load_kg: float
    cube_m: float
    d_mean_m: float
    settled: bool
    dt_s: float | None = None
    """[s] the native step of this answer; None: the protocol's (REFERENCE_FILE, DEFAULT_DT_S unless its source
    line says otherwise)."""
    halving_change: float = math.nan
    """A step-converged answer's relative change at the larger of its last two halvings of the step (NaN: not
    converged in the step)."""


def reference_key(joint, variant, cells, load_kg, cube_m) -> tuple:
    """How a case is matched with its stored answer."""
    return (str(joint), str(variant), int(cells), float(load_kg), float(cube_m))


def native_reference(text: str | None = None, step_text: str | None = None) -> tuple[dict[tuple, Reference], list[str]]:
    """(the CSV's text, default the packaged file) -> ({reference_key: Reference}, its "# source:" lines: the command,
    commit and machine that measured it). step_text: step-converged answers (STEP_REFERENCE_FILE's form) that replace
    the protocol step's where they hold a case; default the packaged ones when `text` is the packaged file too, none
    otherwise ("" for none). An absent or empty file gives no answers."""
    if step_text is None and text is None:
        step_text = _package_text(STEP_REFERENCE_FILE)
    if text is None:
        text = _package_text(REFERENCE_FILE)
    notes = [line[2:].strip() for line in text.splitlines() if line.startswith("# source:")]
    out = {}
    for joint, variant, cells, load, cube, d, settled in _rows(text):
        ref = Reference(joint, variant, int(cells), float(load), float(cube), float(d), settled == "1")
        out[reference_key(joint, variant, cells, load, cube)] = ref
    converged, step_notes = step_reference(step_text or "")
    if converged:
        out.update(converged)
        n = len(converged)
        where = "; ".join(x.removeprefix("source:").strip().rstrip(".") for x in step_notes)
        notes.append(f"Of them, {n} {'is' if n == 1 else 'are'} converged in the step" + (f" ({where})." if where
                                                                                        else "."))
    return out, notes


def step_reference(text: str) -> tuple[dict[tuple, Reference], list[str]]:
    """(step-converged answers' CSV text, STEP_REFERENCE_FILE's form) -> ({reference_key: Reference}, its "# source:"
    lines)."""
    notes = [line[2:].strip() for line in text.splitlines() if line.startswith("# source:")]
    out = {}
    for joint, variant, cells, load, cube, d, settled, dt, change in _rows(text):
        out[reference_key(joint, variant, cells, load, cube)] = Reference(
            joint, variant, int(cells), float(load), float(cube), float(d), settled == "1", float(dt), float(change))
    return out, notes


def _package_text(name: str) -> str:
    path = resources.files("springmesh.experiments") / "data" / name
    return path.read_text() if path.is_file() else ""


def _rows(text: str):
    return csv.reader(line for line in text.splitlines() if line.strip() and not line.startswith("#"))


def typos(tolerance: float = 0.02) -> list[str]:
    """Published rows whose K_eq disagrees with their own D_mean (K_eq = 98.1 N / D_mean)."""
    out = []
    for p in published_cases():
        implied = p.load_kg * 9.81 / p.d_mean_m
        if abs(implied - p.k_eq) > tolerance * implied:
            out.append(
                f"{p.table} {p.joint} {p.grid}, {p.cube_m:g} m cube: published K_eq {p.k_eq:.3f} N/m, but its "
                f"D_mean {p.d_mean_m:.3f} m gives {implied:.1f} N/m"
            )
    return out


def power_fit(force: list[float], deflection: list[float]) -> dict:
    """Fits to a force-deflection series (F [N], d [m] > 0).

    power: F = a d^p by least squares in log-log (p = 1 linear spring, p = 3 membrane without
    pre-tension, where K_eq = F/d grows like F^(2/3)). affine: F = K (d - d0), the law of a linear
    spring behind a dead zone of width d0 (K_eq = F/d rises towards K as the load grows).
    """
    import numpy as np

    F = np.asarray(force, float)
    d = np.asarray(deflection, float)
    ok = np.isfinite(F) & np.isfinite(d) & (d > 0) & (F > 0)
    F, d = F[ok], d[ok]
    if F.size < 2:
        return {"points": int(F.size)}
    p, loga = np.polyfit(np.log(d), np.log(F), 1)
    K, c0 = np.polyfit(d, F, 1)
    pred = np.exp(loga) * d**p
    return {
        "points": int(F.size), "exponent_p": float(p), "coefficient_a": float(math.exp(loga)),
        "power_rms_rel": float(np.sqrt(np.mean((pred / F - 1) ** 2))),
        "affine_K_N_per_m": float(K), "affine_d0_m": float(-c0 / K) if K else float("nan"),
        "affine_rms_rel": float(np.sqrt(np.mean(((K * d + c0) / F - 1) ** 2))),
    }
