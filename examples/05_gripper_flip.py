"""The original's Scene 2: a cloth dropped onto a sphere, then a two-jaw gripper grasps its edge and flips it.

Runs the `unity-scene2-gripper` preset on the fast solver, or with --solver native on the float64
reference (the gripper's sequence is scripted in the scene file's [[grippers]] table; springmesh.grippers
turns it into two kinematic box jaws). Every step it reads each jaw's normal and friction force from the
cloth and writes them to contacts.csv, prints them at the sequence's milestones and says when the jaws
lost the cloth, if they did; a picture of the last state goes to gripper.png. --quick stops after the
grasp, 2 s into the flip (17 s simulated).

The fast solver takes well under a minute for the 40 s; the native one, 16 to 18 minutes on a 2-core
machine (docs/grippers.md).

--self-collision switches node-node contact on, as in the original (the cloth drapes wider; the grasp
holds, and the run takes about twice as long: docs/grippers.md).

    python examples/05_gripper_flip.py [--quick] [--solver fast|native] [--self-collision] [--out results/example-05]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

import springmesh as sm
from springmesh import metrics
from springmesh.viewer import sheet_picture


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="stop 2 s into the flip (17 s simulated)")
    ap.add_argument("--solver", choices=["fast", "native"], default="fast",
                    help="fast: Warp kernels, float32 (default); native: the float64 implicit reference")
    ap.add_argument("--self-collision", action="store_true", help="node-node contact on, as in the original")
    ap.add_argument("--out", type=Path, default=Path("results/example-05"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    scene = sm.load_scene("unity-scene2-gripper")
    if args.self_collision:
        scene = scene.with_updates({"contact.self_collision": True})
    model = sm.build(scene)
    jaws = [i for i, name in enumerate(model.body_name) if "-jaw" in name]
    gripper = scene.grippers[0]
    ends = gripper.start + np.cumsum([step.duration for step in gripper.sequence])
    k = [step.action for step in gripper.sequence].index("turn")
    turn = (ends[k - 1], ends[k])  # the flip: both jaws must touch the cloth all through it
    milestones = {gripper.start: "sequence starts", **{float(t): f"{step.action} done"
                                                       for t, step in zip(ends, gripper.sequence)},
                  float(np.mean(turn)): "half way through the turn"}
    sim = sm.simulator(model, args.solver)
    rows, held = [], {"lost": None, "checked": 0}

    def log(s: sm.State) -> None:
        normal = [float(np.linalg.norm(metrics.normal_force(s, j))) for j in jaws]
        friction = [float(np.linalg.norm(s.body_friction_force[j])) for j in jaws]
        rows.append([s.time, *normal, *friction])
        if turn[0] <= s.time <= turn[1] + 1e-9:
            held["checked"] += 1
            if held["lost"] is None and not all(n > 0 for n in normal):
                held["lost"] = s.time
        for t, what in milestones.items():
            if abs(s.time - t) < 0.5 * model.dt:
                print(f"t = {t:5.1f} s  {what:26s} normal {normal[0]:7.1f} / {normal[1]:7.1f} N   "
                      f"friction {friction[0]:7.1f} / {friction[1]:7.1f} N")

    result = sim.run(17.0 if args.quick else None, on_step=log)
    with open(args.out / "contacts.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        names = [model.body_name[j] for j in jaws]
        w.writerow(["t_s", *(f"{n}_normal_N" for n in names), *(f"{n}_friction_N" for n in names)])
        w.writerows([[f"{v:.6g}" for v in r] for r in rows])
    if result.error:
        print(f"the run stopped: {result.error}")
    flip = f"the flip (t = {turn[0]:.0f}..{turn[1]:.0f} s)"
    if held["lost"] is not None:
        print(f"the jaws lost the cloth at t = {held['lost']:.2f} s, during {flip}")
    elif result.state.time >= turn[1] - 1e-9:
        print(f"the grasp held through {flip}")
    else:
        print(f"the grasp held up to t = {result.state.time:.1f} s, {held['checked']} steps into {flip}")
    sheet_picture(model, result.state, args.out / "gripper.png", title=f"Scene 2 at t = {result.state.time:.1f} s")
    during = [max(r[1], r[2]) for r in rows if turn[0] <= r[0] <= turn[1]]
    if during:
        print(f"the jaws' largest normal force during the flip: {max(during):.0f} N")
    print(f"{args.solver} solver, wall time {result.wall_time:.1f} s; wrote {args.out / 'contacts.csv'} and "
          f"{args.out / 'gripper.png'}")


if __name__ == "__main__":
    main()
