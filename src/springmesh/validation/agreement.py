"""Cross-engine agreement: small scenes for every link law, run to rest on every installed solver.

The scenes have no contact and a fixed perimeter (translations and rotations frozen, and on PhysX
kinematic: `[physx] frozen_nodes = "kinematic"`), so every engine models the same physics; each
interior node carries a point load. Besides one case per law with the interior's rotations locked,
two cases turn: anchors on rigid turning nodes (the attachment point turns with its node), and CJ links
whose angular drives act and whose soft limit the load reaches. The static D_mean must agree within 2%
wherever an engine models the case; PhysX's PGS solve needs enough iterations to converge, so it is
judged at CONVERGED_PGS, and the original's 6/1 is shown beside it for reference.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import links
from ..build import build
from ..metrics import d_mean
from ..scene import Scene, scene_from_dict
from ..simulation import simulator

LAWS = tuple(name for name, law in links.LAWS.items() if not law.engines)
"""The laws every engine expresses (springmesh.links: those whose Law.engines names no engine)."""
TOLERANCE = 0.02
CONVERGED_PGS = 100
"""PGS position iterations at which PhysX's rest state is native's on every case (the turning CJ case is 3.5% off
at 30, 0.01% at 100); rows at fewer iterations are shown for reference and not judged."""


@dataclass(frozen=True)
class Case:
    """One agreement scene: a 6x6-cell sheet of `law` links, its interior pushed down by `force` per node."""

    name: str
    law: str
    turning: bool = False
    """Interior nodes rigid with free rotations: anchor points turn with their node, angular drives act."""
    force: float = 0.5
    """[N] down on every interior node."""
    limit: float | None = None
    """configurable: the soft limit's radius [m], small enough that the load reaches it."""
    meaning: str = ""


CASES = (
    Case("distance", "distance", meaning="rest-length springs between point nodes"),
    Case("anchor", "anchor", meaning="SpringJoint anchors with the dead zone, point nodes"),
    Case("configurable", "configurable", meaning="CJ drives, rotations locked: the linear drive alone"),
    Case("anchor-turning", "anchor", turning=True,
         meaning="SpringJoint anchors on rigid turning nodes: the attachment point turns with its node"),
    Case("configurable-turning", "configurable", turning=True, force=1.0, limit=0.06,
         meaning="CJ on rigid turning nodes: angular drives act, and the load stretches links past the soft limit"),
)
BY_NAME = {c.name: c for c in CASES}


def agreement_scene(case: str | Case, *, physx_iterations: int | None = None, cells: int = 6) -> Scene:
    """A 6x6-cell sheet (k = 10 N/m, c = 1 N s/m, 0.01 kg nodes, angular drives 2.5 N m/rad) with a point load on
    every interior node; `case` is a Case or its name (a law's name is its basic case)."""
    c = BY_NAME[case] if isinstance(case, str) else case
    links = {"law": c.law, "stiffness": 10.0, "damping": 1.0}
    if c.law == "configurable":
        links.update({"angular_stiffness": 2.5, "angular_damping": 0.25})  # k r^2, c r^2 at r = 0.5 m
        if c.limit is not None:
            links["limit"] = c.limit
    rigid = c.turning or c.law == "configurable"
    data = {
        "name": f"agreement-{c.name}",
        "simulation": {"dt": 0.01, "duration": 60.0},
        "mesh": {"cells": [cells, cells], "spacing": 1.0,
                 "nodes": {"kind": "rigid" if rigid else "point", "mass": 0.01, "radius": 0.0}},
        "links": links,
        "freeze": [{"select": "perimeter", "lock": "all"}]
        + ([{"select": "interior", "lock": "rotation"}] if rigid and not c.turning else []),
        "forces": [{"select": "interior", "force": [0.0, -c.force, 0.0]}],
    }
    if physx_iterations is not None:
        data["physx"] = {"position_iterations": physx_iterations, "velocity_iterations": 1, "frozen_nodes": "kinematic"}
    return scene_from_dict(data, source=f"agreement-{c.name}")


@dataclass
class Row:
    case: str
    solver: str
    setting: str
    d_mean: float
    reference: float
    settled: bool
    judged: bool = True
    """False for a row shown for reference only (PhysX below CONVERGED_PGS iterations) or a refusal."""
    note: str = ""

    @property
    def difference(self) -> float:
        return (self.d_mean - self.reference) / self.reference

    @property
    def passed(self) -> bool | None:
        """Within TOLERANCE of native and settled; None for a row that is not judged."""
        if not self.judged:
            return None
        return bool(self.settled and abs(self.difference) <= TOLERANCE)


def _d_mean(scene: Scene, solver: str) -> tuple[float, bool]:
    model = build(scene)
    result = simulator(model, solver).run()
    if not result.ok:
        raise RuntimeError(f"{scene.name} on {solver}: {result.error}")
    return d_mean(model, result.state), result.settled


def installed_solvers() -> list[str]:
    """Engines whose optional extra is importable, besides native."""
    from ..simulation import installed_solvers as every

    return [s for s in every() if s in ("physx", "mujoco")]


def run(solvers: list[str] | None = None, physx_iterations=(6, 30, CONVERGED_PGS), cases=CASES) -> list[Row]:
    """Every case on native (the reference) and on each engine -> rows with the relative difference; an engine that
    cannot express a case gets a row saying so. PhysX is judged at its largest iteration count only."""
    from ..errors import SceneError
    from ..scene import MujocoSpec

    solvers = installed_solvers() if solvers is None else solvers
    rows = []
    for case in cases:
        ref, ok = _d_mean(agreement_scene(case), "native")
        rows.append(Row(case.name, "native", "implicit, float64", ref, ref, ok, judged=False, note="the reference"))
        for solver in solvers:
            settings = ([(f"PGS {it}/1", it) for it in physx_iterations] if solver == "physx"
                        else [(f"{MujocoSpec().integrator}, {MujocoSpec().substeps} substeps", None)])
            for setting, it in settings:
                try:
                    d, ok = _d_mean(agreement_scene(case, physx_iterations=it), solver)
                except SceneError as err:
                    rows.append(Row(case.name, solver, setting, float("nan"), ref, False, judged=False,
                                    note=f"cannot express: {str(err).split(':')[0]}"))
                    break
                below = solver == "physx" and it < max(physx_iterations)
                rows.append(Row(case.name, solver, setting, d, ref, ok, judged=not below,
                                note="unconverged PGS, for reference" if below else ""))
    return rows


def markdown(rows: list[Row]) -> str:
    lines = ["| case | solver | setting | D_mean [m] | vs native | settled | pass |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        verdict = {True: "yes", False: "**NO**", None: r.note or "-"}[r.passed]
        d = "-" if r.d_mean != r.d_mean else f"{r.d_mean:.5f}"
        diff = "-" if r.d_mean != r.d_mean or r.solver == "native" else f"{r.difference:+.2%}"
        settled = "yes" if r.settled else "no"
        lines.append(f"| {r.case} | {r.solver} | {r.setting} | {d} | {diff} | {settled} | {verdict} |")
    return "\n".join(lines) + "\n"


def failures(rows: list[Row]) -> list[Row]:
    """The judged rows outside TOLERANCE (or not settled)."""
    return [r for r in rows if r.passed is False]


__all__ = ["CASES", "CONVERGED_PGS", "LAWS", "TOLERANCE", "Case", "Row", "agreement_scene", "failures",
           "installed_solvers", "markdown", "run"]
