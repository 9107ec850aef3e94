"""Does Scene 2's grasp survive a tiny change? The preset run with its sphere moved by a few micrometres.

    python benchmarks/scene2_grasp.py [--runs 5] [--step 1e-6] [--solver fast] [--self-collision]

The cloth falls 7 m onto the sphere (friction 1) and folds over it; where its edge ends up is chaotic, so
a change far below anything physical (a micrometre, or float32 round-off in a kernel) moves the edge the
gripper closes on. Each run prints the least normal force of either jaw during the flip (t = 15..33 s;
each squeezed node carries about 200 N) and how many nodes are within 2.5 m of the pinch point at 33 s
(the grasped edge came along when there are some). Figures, not assertions.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import springmesh as sm
from springmesh import metrics


def one_run(shift: float, solver: str, self_collision: bool = False) -> tuple[float, int, float]:
    scene = sm.load_scene("unity-scene2-gripper")
    x, y, z = scene.bodies[0].position
    model = sm.build(scene.with_updates({"bodies.0.position": [x + shift, y, z],
                                         "contact.self_collision": self_collision}))
    sim = sm.simulator(model, solver)
    jaws = [model.body_name.index("gripper-jaw1"), model.body_name.index("gripper-jaw2")]
    least = [np.inf]

    def watch(s):
        if 15.0 <= s.time <= 33.0:
            least[0] = min(least[0], *(float(np.linalg.norm(metrics.normal_force(s, j))) for j in jaws))

    t0 = time.perf_counter()
    result = sim.run(33.0, on_step=watch)
    pinch = 0.5 * (result.state.body_positions[jaws[0]] + result.state.body_positions[jaws[1]])
    near = int((np.linalg.norm(result.state.positions - pinch, axis=1) < 2.5).sum())
    return least[0], near, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--step", type=float, default=1e-6, help="sphere shift between runs [m]")
    ap.add_argument("--solver", default="fast")
    ap.add_argument("--self-collision", action="store_true", help="node-node contact on, as in the original")
    a = ap.parse_args()
    held = 0
    for k in range(a.runs):
        least, near, wall = one_run(k * a.step, a.solver, a.self_collision)
        held += least > 0.0
        print(f"sphere moved {k * a.step * 1e6:5.1f} um along x: least jaw force in the flip {least:7.0f} N, "
              f"{near:3d} nodes near the pinch at 33 s ({wall:.0f} s)", flush=True)
    extra = ", self-collision on" if a.self_collision else ""
    print(f"the grasp held through the flip in {held} of {a.runs} runs ({a.solver} solver{extra})")


if __name__ == "__main__":
    main()
