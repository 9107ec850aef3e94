"""A sweep small enough to run many times: a 6x6-cell sheet of linear springs under a centre force."""

from __future__ import annotations

import pytest
import tomli_w

from ..conftest import sheet

CENTRE = 3 * 7 + 3  # node (3, 3) of a 6x6-cell grid


def force_sheet() -> dict:
    # anchor links with tolerance 0 on point nodes: zero-length springs, so the static response is
    # exactly linear in the force and in 1/k (the sweep tests use that as their independent check)
    return sheet(
        name="force-sheet",
        simulation={"dt": 0.02, "duration": 20.0},
        forces=[{"select": "indices", "indices": [CENTRE], "force": [0.0, -1.0, 0.0]}],
    )


SWEEP = {
    "name": "force-k",
    "base": "base.toml",
    "overrides": {"links.damping": 2.0},
    "axes": [
        {"links.stiffness": [10.0, 20.0]},
        {"forces.0.force": [[0.0, -1.0, 0.0], [0.0, -2.0, 0.0], [0.0, -4.0, 0.0]]},
    ],
}


@pytest.fixture
def sweep_file(tmp_path):
    (tmp_path / "base.toml").write_bytes(tomli_w.dumps(force_sheet()).encode())
    path = tmp_path / "sweep.toml"
    path.write_bytes(tomli_w.dumps(SWEEP).encode())
    return path
