"""A Robotiq 2F-85 on MuJoCo grasps a hanging cloth's edge, lifts it 10 cm and holds it, with the finger forces.

The cloth is the `robotiq-cloth` preset (20 cm, 10x10 cells of rest-length springs, hung by its top
edge); the gripper is MuJoCo Menagerie's 2F-85 model, its fingers driven by the model's own actuator,
its base moved by a scripted mount (springmesh.grasping.robotiq). Every step, each finger's normal
and friction force on the cloth (mj_contactForce over its two pads' contacts) goes to grasp.csv; the
script prints them at the script's milestones, says how long the cloth stayed grasped after the lift
began, and draws the last state (grasp.png). --quick holds 1 s at the top instead of 5.5 s.

Needs the gripper extra: pip install 'springmesh[gripper]'.

    python examples/06_robotiq_grasp.py [--quick] [--out results/example-06]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import springmesh as sm
from springmesh.grasping import robotiq


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="hold 1 s at the top")
    ap.add_argument("--out", type=Path, default=Path("results/example-06"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    model = sm.build(sm.load_scene("robotiq-cloth"))
    plan = robotiq.GraspPlan(target=robotiq.default_target(model), hold=1.0 if args.quick else 5.5)
    res = robotiq.run(model, plan)
    rows = np.asarray(res.rows)
    T = plan.times()
    for t, what in ((T[2], "fingers start closing"), (T[3], "closed"), (T[4], "lift starts"),
                    (T[5], "lifted"), (T[6], "end of hold")):
        r = rows[np.argmin(np.abs(rows[:, 0] - t))]
        print(f"t = {t:5.2f} s  {what:22s} left {r[3]:6.2f} N normal, {r[4]:5.2f} N friction ({int(r[7])} nodes)   "
              f"right {r[5]:6.2f} N, {r[6]:5.2f} N ({int(r[8])} nodes)")
    held = res.held_for >= plan.lift_time + plan.hold - 1e-6
    print(("held" if held else "NOT held") + f" for {res.held_for:.2f} s after the lift began; "
          f"the grasped nodes rose {res.lift_reached * 100:.1f} cm of the gripper's {plan.lift * 100:.0f} cm")
    res.write_csv(args.out / "grasp.csv")
    robotiq.picture(model, res, args.out / "grasp.png", title=f"Robotiq 2F-85 on MuJoCo, t = {plan.duration:.1f} s")
    print(f"wall time {res.wall_time:.1f} s; wrote {args.out / 'grasp.csv'} and {args.out / 'grasp.png'}")


if __name__ == "__main__":
    main()
