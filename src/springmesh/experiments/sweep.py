"""Sweep files: a base scene, overrides, and axes whose Cartesian product gives the cases.

A sweep file (TOML)::

    name = "cube-size"
    base = "paper-cube-sj"            # a preset name, or a scene file relative to this file
    solver = "native"                 # or fast, physx, mujoco
    batch = 0                         # fast: cases of one mesh shape per launch (springmesh.experiments.batch)

    [overrides]                       # dotted scene keys applied to every case
    "simulation.duration" = 60.0

    [[axes]]                          # one axis: its keys change together (zipped)
    "mesh.cells" = [[10, 10], [20, 20]]
    "mesh.spacing" = [2.0, 1.0]

    [[axes]]                          # axes combine as a Cartesian product
    "bodies.cube.mass" = {start = 1.0, stop = 10.0, num = 4}

A value list is either a TOML array or a range table: {start, stop, num} (evenly spaced, both ends
included) or {start, stop, step} (stop included when it falls on the grid).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import SceneError
from ..scene import Scene, load_scene


@dataclass(frozen=True)
class Case:
    """One run: a fully resolved scene, the solver, and the labels that place it in a table."""

    scene: Scene
    solver: str = "native"
    params: dict[str, Any] = field(default_factory=dict)
    """The swept values, by dotted scene key."""
    tags: dict[str, Any] = field(default_factory=dict)
    """Free labels for reports (joint, grid, variant...)."""
    relax: dict[str, Any] | None = None
    """Dynamic relaxation: {"after_s": t, "updates": {dotted scene key: value}}: a run not settled by t goes on from
    its state with the scene so updated (a drag, cheaper solver settings); None: one scene throughout."""

    @property
    def key(self) -> str:
        """Hash of the fully resolved scene, the solver and the relaxation: the case's identity in the results
        database."""
        relax = "" if self.relax is None else ":" + json.dumps(self.relax, sort_keys=True)
        return hashlib.sha256(f"{self.scene.hash()}:{self.solver}{relax}".encode()).hexdigest()[:16]

    def with_solver(self, solver: str) -> "Case":
        return Case(scene=self.scene, solver=solver, params=self.params, tags=self.tags, relax=self.relax)

    @property
    def label(self) -> str:
        if "title" in self.tags:
            return str(self.tags["title"])
        parts = [f"{k}={v}" for k, v in {**self.tags, **self.params}.items() if not isinstance(v, (list, dict))]
        return ", ".join(parts) or self.scene.name


class RangeSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    start: float
    stop: float
    num: int | None = None
    step: float | None = None

    @model_validator(mode="after")
    def _one_of(self):
        if (self.num is None) == (self.step is None):
            raise ValueError("a range needs exactly one of `num` (count, both ends included) or `step`")
        if self.num is not None and self.num < 1:
            raise ValueError(f"num = {self.num}: need at least 1 value")
        if self.step is not None and (self.step == 0 or (self.stop - self.start) / self.step < 0):
            raise ValueError(f"step = {self.step} never reaches stop = {self.stop} from start = {self.start}")
        return self

    def values(self) -> list[float]:
        if self.num is not None:
            if self.num == 1:
                return [self.start]
            return [self.start + (self.stop - self.start) * i / (self.num - 1) for i in range(self.num)]
        count = int(math.floor((self.stop - self.start) / self.step + 1e-9)) + 1
        return [self.start + i * self.step for i in range(count)]


class SweepSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = "sweep"
    """Shown in progress bars and reports."""
    base: str
    """A preset name or a scene file (relative paths start at the sweep file's folder)."""
    solver: Literal["native", "fast", "physx", "mujoco"] = "native"
    """The solver of every case (fast, physx and mujoco need their extras)."""
    batch: int = Field(0, ge=0)
    """fast only: run up to this many cases of one mesh shape in one launch (0 or 1: one by one)."""
    overrides: dict[str, Any] = {}
    """Dotted scene keys set in every case."""
    axes: list[dict[str, list[Any] | RangeSpec]] = []
    """Each entry is one axis; keys inside an entry are zipped and must have equal lengths."""

    @model_validator(mode="after")
    def _equal_lengths(self):
        for i, axis in enumerate(self.axes):
            if not axis:
                raise ValueError(f"axes[{i}] is empty: give at least one dotted scene key with its values")
            lengths = {k: len(_values(v)) for k, v in axis.items()}
            if len(set(lengths.values())) > 1:
                raise ValueError(f"axes[{i}]: zipped keys need equal lengths, got {lengths}")
            if 0 in lengths.values():
                raise ValueError(f"axes[{i}]: an empty value list gives no cases")
        return self


def _values(v) -> list:
    return v.values() if isinstance(v, RangeSpec) else list(v)


@dataclass
class Sweep:
    spec: SweepSpec
    base: Scene
    source: str

    def cases(self) -> list[Case]:
        """Every case of the product, in axis order (the last axis varies fastest)."""
        base = self.base.with_updates(self.spec.overrides) if self.spec.overrides else self.base
        columns = []
        for axis in self.spec.axes:
            keys = list(axis)
            vals = [_values(axis[k]) for k in keys]
            columns.append([dict(zip(keys, row)) for row in zip(*vals)])
        out = []
        for combo in itertools.product(*columns) if columns else [()]:
            params: dict[str, Any] = {}
            for part in combo:
                params.update(part)
            try:
                scene = base.with_updates(params) if params else base
            except SceneError as err:
                raise SceneError(f"{self.source}: the case {json.dumps(params)} is not a valid scene:\n{err}") from None
            out.append(Case(scene=scene, solver=self.spec.solver, params=params, tags={"sweep": self.spec.name}))
        return out


def load_sweep(path: str | Path) -> Sweep:
    """(sweep TOML path) -> Sweep, or SceneError naming the bad field."""
    p = Path(path)
    if not p.is_file():
        raise SceneError(f"{p}: no such sweep file")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{p}: not valid TOML: {err}") from None
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        lines = [f"{p}: invalid sweep file"]
        for e in err.errors():
            loc = ".".join(str(x) for x in e["loc"]) or "(top level)"
            msg = e["msg"].removeprefix("Value error, ")
            if e["type"] == "extra_forbidden":
                msg = "unknown key (allowed: name, base, solver, batch, overrides, axes)"
            lines.append(f"  field `{loc}`: {msg}")
        raise SceneError("\n".join(lines)) from None
    base_path = (p.parent / spec.base) if spec.base.endswith(".toml") else Path(spec.base)
    base = load_scene(base_path)
    return Sweep(spec=spec, base=base, source=str(p))
