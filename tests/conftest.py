"""Shared fixtures: small scenes built from plain dicts, so each test states its physics."""

from __future__ import annotations

import copy

import pytest
import tomli_w

import springmesh as sm


def sheet(**over) -> dict:
    """A frozen-perimeter point-node sheet with anchor links and no load; override any section."""
    base = {
        "name": "test-sheet",
        "simulation": {"dt": 0.01, "duration": 20.0, "gravity": [0.0, -9.81, 0.0]},
        "mesh": {"topology": "grid", "cells": [6, 6], "spacing": 1.0,
                 "nodes": {"kind": "point", "mass": 0.01, "radius": 0.5, "gravity": False}},
        "links": {"law": "anchor", "stiffness": 10.0, "damping": 1.0, "tolerance": 0.0},
        "freeze": [{"select": "perimeter", "lock": "all"}],
    }
    out = copy.deepcopy(base)
    for key, value in over.items():
        section, _, field = key.partition("__")
        if field:
            node = out.setdefault(section, {})
            parts = field.split("__")
            for p in parts[:-1]:
                node = node.setdefault(p, {})
            node[parts[-1]] = value
        else:
            out[section] = value
    return out


def square_of_nodes(*, spacing: float = 1.0, frozen=(0, 1, 2), gravity=(0.0, -9.81, 0.0), duration: float = 2.0,
                    **over) -> dict:
    """One 1x1 grid cell of four 10 g point nodes (sphere radius 0.5 m), 4 links with negligible springs and
    no damping, the `frozen` nodes locked: the free ones move under `gravity` alone, for contact tests.
    Grid order: node 0 at the origin, 1 at +x, 2 at +z, 3 diagonal; override any section as in sheet()."""
    base = {
        "simulation": {"dt": 0.01, "duration": duration, "stop_when_settled": False, "gravity": list(gravity)},
        "mesh": {"topology": "grid", "cells": [1, 1], "spacing": spacing, "connectivity": 4,
                 "nodes": {"kind": "point", "mass": 0.01, "radius": 0.5, "gravity": True}},
        "links": {"law": "anchor", "stiffness": 1e-9, "damping": 0.0, "tolerance": 0.0},
        "freeze": [{"select": "indices", "indices": list(frozen), "lock": "all"}],
    }
    return sheet(**base, **over)


def build(data: dict):
    return sm.build(sm.scene_from_dict(data))


@pytest.fixture
def make_sheet():
    return sheet


# A sweep small enough to run many times: a 6x6-cell sheet of linear springs under a centre force.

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


def small_paper_toml(cells: int = 6, duration: float | None = None) -> str:
    """The paper-cube-sj preset's TOML on a coarse sheet (20 m over `cells` cells, r = spacing)."""
    from springmesh.scene import preset_text

    s = 20.0 / cells
    text = (preset_text("paper-cube-sj").replace("cells = [20, 20]", f"cells = [{cells}, {cells}]")
            .replace("spacing = 1.0            # 20 m / 20 cells", f"spacing = {s}").replace("radius = 1.0",
                f"radius = {s}"))
    return text.replace("duration = 60.0", f"duration = {duration}") if duration is not None else text


def free_port() -> int:
    """A local TCP port nobody listens on now (for a viewer under test)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
