"""Golden results of the presets, keyed by the scene's hash: a change shows up here, and is made on
purpose with tests/golden/regenerate.py. Tolerances: 1e-3 relative on the means and forces, since
the rest state is solved to the settle threshold (1e-4 of the load's weight); 1e-2 on D_max, a
single node under the cube, whose rest depends on the friction history (static friction holds
the nodes wherever they stopped, and the Newton path changes with solver settings)."""

import json
from pathlib import Path

import pytest

import springmesh as sm

from .regenerate import CASES, compute

HERE = Path(__file__).parent


@pytest.mark.parametrize("name", CASES)
def test_preset_result_unchanged(name):
    golden = json.loads((HERE / f"{name}.json").read_text())
    assert sm.load_scene(name).hash() == golden["scene_hash"], (
        f"preset {name} changed: if on purpose, run python tests/golden/regenerate.py and commit the file"
    )
    now = compute(name)
    assert now["settled"] and golden["settled"]
    for key, rel in (("d_mean_m", 1e-3), ("k_eq_N_per_m", 1e-3), ("contact_force_N", 1e-3), ("d_max_m", 1e-2)):
        assert now[key] == pytest.approx(golden[key], rel=rel), key
    # the settle time is when a slow creep first drops under the threshold: 20% is its resolution
    assert now["settle_time_s"] == pytest.approx(golden["settle_time_s"], rel=0.2)
