"""Shared fixtures: small scenes built from plain dicts, so each test states its physics."""

from __future__ import annotations

import copy

import pytest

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


def build(data: dict):
    return sm.build(sm.scene_from_dict(data))


@pytest.fixture
def make_sheet():
    return sheet
