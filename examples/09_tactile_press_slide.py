"""Press a sphere into a soft pad, slide it sideways, and read the pad's top layer like a tactile sensor.

The pad is the original's Scene 5 (three layers, colliders on every layer, a rigid base) at 10x10 cells. A rigid
sphere (radius 1.5 m, kinematic) is pressed 0.4 m into the top, held, slid 3 m along x at 1 m/s, and held again.
Every 5 steps the top layer's per-node contact forces are recorded (springmesh.viewer.tactile): the normal force
as an image, the shear as arrows. At the end of each hold the tactile image's total normal and shear forces are
checked against the sphere's reaction from the solver (the mesh's force on the body): what the "sensor" reads
is all the force there is, since only top-layer nodes touch a sphere this shallow.

    python examples/09_tactile_press_slide.py [--quick] [--solver fast] [--out results/tactile-example]
"""

import argparse
from pathlib import Path

import numpy as np

import springmesh as sm
from springmesh.scene import load_scene
from springmesh.viewer.tactile import TactileLog, animation, picture


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 6x6 pad and a shorter slide")
    ap.add_argument("--solver", default="fast", help="native or fast (both measure per-node contact forces)")
    ap.add_argument("--out", type=Path, default=Path("results/tactile-example"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    cells, slide = (6, 1.0) if args.quick else (10, 3.0)
    radius, depth = 1.5, 0.4
    pad = load_scene("unity-scene5-pad-v2").with_updates({
        "name": "tactile-press-slide", "mesh.cells": [cells, cells], "metrics.load": None, "bodies": [],
        "simulation.stop_when_settled": False})
    model0 = sm.build(pad)
    centre = 0.5 * (model0.node_position.min(axis=0) + model0.node_position.max(axis=0))
    x0, z0 = float(centre[0] - slide / 2), float(centre[2])
    top = float(model0.node_position[:, 1].max() + model0.node_radius.max()) + radius  # sphere just touching
    y1 = top - depth
    t_press, t_hold = 0.5, 2.0
    t_slide = t_press + t_hold + slide / 1.0
    path = [{"t": 0.0, "position": [x0, top, z0]}, {"t": t_press, "position": [x0, y1, z0]},
            {"t": t_press + t_hold, "position": [x0, y1, z0]}, {"t": t_slide, "position": [x0 + slide, y1, z0]}]
    scene = pad.with_updates({"bodies": [{
        "name": "finger", "shape": "sphere", "radius": radius, "motion": "kinematic", "position": [x0, top, z0],
        "friction_static": 0.5, "friction_dynamic": 0.5, "path": path}],
        "simulation.duration": t_slide + t_hold})
    model = sm.build(scene)
    log = TactileLog(model)
    checks = []
    check_at = {int(round((t_press + t_hold) / model.dt)) - 1: "after the press", int(round((t_slide + t_hold)
                                                                                            / model.dt)) - 1:
                "after the slide"}

    def on_step(state):
        if state.step in check_at:
            probe = TactileLog(model)  # one frame, read apart from the recorded ones
            probe(state)
            reaction = state.body_contact_force[model.body_index("finger")]
            checks.append((check_at[state.step], probe.total_normal(), float(reaction[1]),
                           float(np.nansum(probe.shear[-1][..., 0])), float(reaction[0])))

    result = sm.simulator(model, args.solver).run(record_every=5, on_record=log, on_step=on_step)
    if result.error:
        raise SystemExit(result.error)
    for label, sensed, reaction, shear_x, reaction_x in checks:
        print(f"{label}: tactile normal {sensed:.4g} N against the sphere's reaction {reaction:.4g} N "
              f"({sensed / reaction - 1:+.2%}); tactile shear x {shear_x:.4g} N against {-reaction_x:.4g} N")
    log.save(args.out / "tactile.npz")
    press_frame = int(np.argmax([np.nansum(n) for n in log.normal]))
    picture(log, args.out / "tactile-press.png", frame=press_frame)
    picture(log, args.out / "tactile-slide.png")
    animation(log, args.out / "tactile.gif", every=2)
    print(f"{len(log.times)} frames; wrote {args.out}/tactile.npz, tactile-press.png, tactile-slide.png, tactile.gif")


if __name__ == "__main__":
    main()
