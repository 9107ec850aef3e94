"""Cross-engine agreement: one small scene per link law, run to rest on every installed solver.

The scenes have no contact and a fully fixed perimeter (translations and rotations frozen, and on
PhysX kinematic: `[physx] frozen_nodes = "kinematic"`), so every engine models the same physics;
each interior node carries a point load. The static D_mean must agree within 2% wherever an engine
models the law; PhysX's PGS solve needs enough iterations to converge, so the table also shows the
original's 6/1 and the iteration count at which the engines agree.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import build, simulator
from ..metrics import d_mean
from ..scene import Scene, scene_from_dict

LAWS = ("distance", "anchor", "configurable")
TOLERANCE = 0.02


def agreement_scene(law: str, *, physx_iterations: int | None = None, cells: int = 6) -> Scene:
    """A 6x6-cell sheet (k = 10 N/m, c = 1 N s/m, 0.01 kg nodes) with 0.5 N down on every interior node."""
    data = {
        "name": f"agreement-{law}",
        "simulation": {"dt": 0.01, "duration": 60.0},
        "mesh": {"cells": [cells, cells], "spacing": 1.0,
                 "nodes": {"kind": "rigid" if law == "configurable" else "point", "mass": 0.01, "radius": 0.0}},
        "links": {"law": law, "stiffness": 10.0, "damping": 1.0},
        "freeze": [{"select": "perimeter", "lock": "all"}]
        + ([{"select": "interior", "lock": "rotation"}] if law == "configurable" else []),
        "forces": [{"select": "interior", "force": [0.0, -0.5, 0.0]}],
    }
    if physx_iterations is not None:
        data["physx"] = {"position_iterations": physx_iterations, "velocity_iterations": 1, "frozen_nodes": "kinematic"}
    return scene_from_dict(data, source=f"agreement-{law}")


@dataclass
class Row:
    law: str
    solver: str
    setting: str
    d_mean: float
    reference: float
    settled: bool

    @property
    def difference(self) -> float:
        return (self.d_mean - self.reference) / self.reference


def _d_mean(scene: Scene, solver: str) -> tuple[float, bool]:
    model = build(scene)
    result = simulator(model, solver).run()
    if not result.ok:
        raise RuntimeError(f"{scene.name} on {solver}: {result.error}")
    return d_mean(model, result.state), result.settled


def installed_solvers() -> list[str]:
    """Engines whose optional extra is importable, besides native."""
    import importlib.util

    out = []
    if importlib.util.find_spec("sapien") is not None:
        out.append("physx")
    if importlib.util.find_spec("mujoco") is not None:
        out.append("mujoco")
    return out


def run(solvers: list[str] | None = None, physx_iterations=(6, 30)) -> list[Row]:
    """Every law on native (the reference) and on each engine -> rows with the relative difference."""
    solvers = installed_solvers() if solvers is None else solvers
    rows = []
    for law in LAWS:
        ref, ok = _d_mean(agreement_scene(law), "native")
        rows.append(Row(law, "native", "implicit, float64", ref, ref, ok))
        for solver in solvers:
            if solver == "physx":
                for it in physx_iterations:
                    d, ok = _d_mean(agreement_scene(law, physx_iterations=it), "physx")
                    rows.append(Row(law, "physx", f"PGS {it}/1", d, ref, ok))
            else:
                from ..scene import MujocoSpec

                d, ok = _d_mean(agreement_scene(law), solver)
                spec = MujocoSpec()
                rows.append(Row(law, solver, f"{spec.integrator}, {spec.substeps} substeps", d, ref, ok))
    return rows


def markdown(rows: list[Row]) -> str:
    lines = ["| law | solver | setting | D_mean [m] | vs native | settled |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.law} | {r.solver} | {r.setting} | {r.d_mean:.5f} | {r.difference:+.2%} | {'yes' if r.settled else 'no'} |")
    return "\n".join(lines) + "\n"


__all__ = ["LAWS", "TOLERANCE", "Row", "agreement_scene", "installed_solvers", "markdown", "run"]
