"""Rewrite the golden files from the current code: run only when a change of result is intended.

    python tests/golden/regenerate.py
"""

import json
from pathlib import Path

import springmesh as sm

HERE = Path(__file__).parent
CASES = ["paper-cube-sj"]


def compute(name: str) -> dict:
    scene = sm.load_scene(name)
    model = sm.build(scene)
    result = sm.simulator(model).run()
    m = sm.metrics.summary(model, result.state)
    return {
        "scene": name,
        "scene_hash": scene.hash(),
        "settled": result.settled,
        "settle_time_s": result.settle_time,
        "d_mean_m": m["d_mean_m"],
        "d_max_m": m["d_max_m"],
        "k_eq_N_per_m": m["k_eq_N_per_m"],
        "contact_force_N": m["contact_force_N"],
    }


if __name__ == "__main__":
    for name in CASES:
        (HERE / f"{name}.json").write_text(json.dumps(compute(name), indent=2) + "\n")
        print(f"wrote {name}.json")
