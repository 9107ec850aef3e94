"""Quasi-static indentation (`springmesh indent`): a rigid indenter pressed into a sheet or pad to a list of depths,
each depth held until the material is at rest, loading and then unloading; F(d) with the contact radius.

    points = indent(scene, Indenter("sphere", 0.01), depths=[0.0005, 0.001, 0.002])

The indenter is a kinematic body added to the scene, its lowest point touching the top of the node spheres under
its axis at depth 0. Between two depths it moves at a constant speed (over `move_time`), then stops, and the run
goes on until the settle test holds; the force is the mesh's normal force on it, the contact radius the largest
distance from its axis of a node sphere that touches it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import collision, metrics
from ..build import build
from ..errors import SceneError
from ..scene import Scene
from ..simulation import Simulator
from ..validation.contact import hertz_force

SHAPES = ("sphere", "punch")
"""sphere: a rigid sphere of radius `size`; punch: a flat square punch (a box) of half-width `size`."""
BODY = "indenter"


@dataclass(frozen=True)
class Indenter:
    shape: str
    """sphere or punch."""
    size: float
    """Sphere radius, or the punch's half-width [m]."""
    centre: tuple[float, float] | None = None
    """(x, z) of its axis [m]; default the middle of the mesh."""


@dataclass(frozen=True)
class IndentPoint:
    phase: str
    """load or unload."""
    depth_m: float
    """How far the indenter has moved into the material from first touch [m]."""
    force_N: float
    """The material's normal force on the indenter, positive pushing it back out [N]."""
    contact_radius_m: float
    """Largest distance from the axis of a node sphere touching the indenter [m]; 0 without contact."""
    settled: bool
    time_s: float
    """Simulated time at the end of the hold [s]."""
    past_layers_m: tuple[float, ...] = ()
    """Per layer, top first: how far the indenter's lowest point is below that layer's lowest node centre within
    its footprint [m]; positive: it has gone past the layer's nodes there (NaN: no node of it under the indenter)."""


def _axis(scene: Scene, model, indenter: Indenter) -> tuple[float, float]:
    if indenter.centre is not None:
        return indenter.centre
    lo, hi = model.node_position.min(axis=0), model.node_position.max(axis=0)
    return float(0.5 * (lo[0] + hi[0])), float(0.5 * (lo[2] + hi[2]))


def indenter_scene(scene: Scene, indenter: Indenter) -> Scene:
    """The scene with the indenter added as a kinematic body just touching the mesh under its axis."""
    if indenter.shape not in SHAPES:
        raise SceneError(f"indenter shape {indenter.shape!r}: use one of {', '.join(SHAPES)}")
    if not (indenter.size > 0 and math.isfinite(indenter.size)):
        raise SceneError(f"indenter size {indenter.size!r}: give a positive radius or half-width [m]")
    if BODY in scene.body_names():
        raise SceneError(f"the scene has a body named {BODY!r} already; rename it to indent the scene")
    model = build(scene)
    x, z = _axis(scene, model, indenter)
    near = np.hypot(model.node_position[:, 0] - x, model.node_position[:, 2] - z)
    reach = indenter.size + float(model.node_radius.max())
    under = near <= reach
    if not under.any():
        raise SceneError(f"the indenter at x = {x:g}, z = {z:g} m is over no node; choose a centre over the mesh")
    top = float(np.max(model.node_position[under, 1] + model.node_radius[under]))
    if indenter.shape == "sphere":
        body = {"name": BODY, "shape": "sphere", "radius": indenter.size, "position": [x, top + indenter.size, z]}
    else:
        thick = indenter.size
        body = {"name": BODY, "shape": "box", "size": [2 * indenter.size, thick, 2 * indenter.size],
                "position": [x, top + 0.5 * thick, z]}
    body.update({"motion": "kinematic", "friction_static": 0.0, "friction_dynamic": 0.0})
    data = scene.model_dump(mode="json", exclude_none=True)
    data["bodies"] = [*data.get("bodies", []), body]
    data["simulation"]["stop_when_settled"] = True
    return type(scene).model_validate(data)


def contact_radius(model, state, body: int, axis: tuple[float, float]) -> float:
    """Largest distance from the axis of a node sphere touching `body` [m]."""
    node, other, _, _, _ = collision.node_body(state.positions, model.node_radius, state.body_positions,
                                               state.body_rotations, model.body_half_extents, model.body_normal,
                                               model.body_shape)
    touching = node[other == body]
    if touching.size == 0:
        return 0.0
    p = state.positions[touching]
    return float(np.max(np.hypot(p[:, 0] - axis[0], p[:, 2] - axis[1])))


def layers_past(model, state, body: int, footprint: float) -> tuple[float, ...]:
    """IndentPoint.past_layers_m for `body` on `state`, with nodes within `footprint` of its axis counted."""
    x, y, z = state.body_positions[body]
    bottom = float(y - (model.body_half_extents[body, 1] if model.body_shape[body] == 0 else
                        model.body_half_extents[body, 0]))
    p = state.positions
    under = np.hypot(p[:, 0] - x, p[:, 2] - z) <= footprint
    topo = model.topology
    return tuple(float(p[under & (topo.layer == k), 1].min() - bottom) if np.any(under & (topo.layer == k))
                 else float("nan") for k in range(topo.layer_count))


def indent(scene: Scene, indenter: Indenter, depths: list[float], *, solver: str = "native", unload: bool = True,
           move_time: float | None = None, hold: float | None = None, static: bool = False,
           progress=None) -> list[IndentPoint]:
    """(scene, indenter, increasing depths [m]) -> F(d) at each depth, loading, then unloading back to the first.

    `hold` is the longest simulated time a depth is held for its settle test (default: the scene's duration); a
    depth that does not settle in it is kept, marked settled = False. `static`: each depth is solved for its static
    equilibrium instead (native solver; frictionless contact; settled = the solve converged).
    """
    depths = [float(d) for d in depths]
    if not depths or any(not (d > 0 and math.isfinite(d)) for d in depths):
        raise SceneError(f"indentation depths {depths}: give positive depths [m]")
    if any(b <= a for a, b in zip(depths, depths[1:])):
        raise SceneError(f"indentation depths {depths}: give them in increasing order (unloading is automatic)")
    base = indenter_scene(scene, indenter)
    index = base.body_names().index(BODY)
    x, y0, z = base.bodies[index].position
    dt = base.simulation.dt
    move_time = move_time if move_time is not None else max(0.1, 20 * dt)
    hold = hold if hold is not None else base.simulation.duration
    path = [("load", d) for d in depths] + ([("unload", d) for d in reversed(depths[:-1])] if unload else [])
    if static:
        return _indent_static(base, indenter, path, solver, progress)
    out: list[IndentPoint] = []
    state, y_prev = None, y0
    for k, (phase, depth) in enumerate(path):
        # each depth is a new path for the kinematic indenter: from where it is to the depth, then held there
        t_now = 0.0 if state is None else state.time
        y_new = y0 - depth
        moves = [{"t": t_now, "position": [x, y_prev, z]}, {"t": t_now + move_time, "position": [x, y_new, z]}]
        model = build(base.with_updates({f"bodies.{index}.path": moves}))
        sim = Simulator(model, solver)
        if state is not None:
            sim.set_state(state)
        result = sim.run(move_time + hold)
        if result.error:
            raise SceneError(f"indentation to {depth:g} m ({phase}): {result.error}")
        state, y_prev = result.state, y_new
        body = model.body_index(BODY)
        out.append(IndentPoint(phase, depth, float(metrics.normal_force(state, body)[1]),
                               contact_radius(model, state, body, (x, z)), result.settled, state.time,
                               layers_past(model, state, body, indenter.size)))
        if progress is not None:
            progress(k + 1, len(path))
    return out


def _indent_static(base: Scene, indenter: Indenter, path, solver: str, progress) -> list[IndentPoint]:
    model = build(base)
    sim = Simulator(model, solver)
    body = model.body_index(BODY)
    x, y0, z = (float(v) for v in model.body_position[body])
    out: list[IndentPoint] = []
    for k, (phase, depth) in enumerate(path):
        converged, _ = sim.equilibrium(hold={body: (x, y0 - depth, z)})
        state = sim.state()
        out.append(IndentPoint(phase, depth, float(metrics.normal_force(state, body)[1]),
                               contact_radius(model, state, body, (x, z)), converged, state.time,
                               layers_past(model, state, body, indenter.size)))
        if progress is not None:
            progress(k + 1, len(path))
    return out


def write_csv(points: list[IndentPoint], path: Path) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["phase", "depth_m", "force_N", "contact_radius_m", "settled", "time_s"])
        for p in points:
            w.writerow([p.phase, f"{p.depth_m:.10g}", f"{p.force_N:.10g}", f"{p.contact_radius_m:.10g}",
                        int(p.settled), f"{p.time_s:.10g}"])
    return path


def plot(points: list[IndentPoint], path: Path, *, title: str = "", reference=None) -> Path:
    """F(d), loading and unloading, with an optional (label, depths, forces) closed form beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    for phase, style in (("load", "o-"), ("unload", "s--")):
        pts = [p for p in points if p.phase == phase]
        if pts:
            ax.plot([1e3 * p.depth_m for p in pts], [p.force_N for p in pts], style, label=phase, ms=4)
    if reference is not None:
        label, d, f = reference
        ax.plot(1e3 * np.asarray(d), f, "k:", label=label)
    ax.set_xlabel("depth [mm]")
    ax.set_ylabel("force [N]")
    ax.set_title(title, fontsize=9)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


__all__ = ["BODY", "SHAPES", "IndentPoint", "Indenter", "contact_radius", "hertz_force", "indent", "indenter_scene",
           "layers_past", "plot", "write_csv"]
