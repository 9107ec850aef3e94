"""One scene run to a results folder (`springmesh run`): the run, then its state, summary, contact log,
recording and picture, each written even when the run failed or was interrupted, so that nothing computed
is lost.

    result, summary = run_to_folder(model, sim, Path("results/x"), solver="native", contact_log=True)
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .. import __version__, metrics
from ..model import Model
from ..simulation import RunResult, Simulator

CONTACT_COLUMNS = ["t_s", "body", "normal_x_N", "normal_y_N", "normal_z_N", "friction_x_N", "friction_y_N",
                   "friction_z_N", "normal_N", "friction_N"]


def clean(obj):
    """NaN and infinities become None so that the JSON is standard; -0.0 (round-off) becomes 0.0."""
    if isinstance(obj, float):
        return (obj if obj != 0 else 0.0) if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    return obj


class ContactLog:
    """Every step, each body's normal and friction force from the mesh [N], for contacts.csv."""

    def __init__(self, model: Model):
        self.model = model
        self.rows: list[list] = []

    def __call__(self, state) -> None:
        friction = state.body_friction_force
        for b, name in enumerate(self.model.body_name):
            normal = metrics.normal_force(state, b)
            self.rows.append([state.time, name, *normal, *friction[b], float(np.linalg.norm(normal)),
                              float(np.linalg.norm(friction[b]))])

    def write(self, path: Path) -> Path:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CONTACT_COLUMNS)
            w.writerows([[f"{v:.10g}" if isinstance(v, float) else v for v in r] for r in self.rows])
        return path


def run_to_folder(model: Model, sim: Simulator, out: Path, *, solver: str, duration: float | None = None,
                  progress=None, record: bool = False, record_every: int = 5, contact_log: bool = False,
                  picture: bool = True, tactile: bool = False) -> tuple[RunResult, dict]:
    """(model, its simulator, folder) -> (the run's result, the summary written to summary.json).

    Writes state.npz and summary.json, and where asked contacts.csv, recording.npz, sheet.png and the top layer's
    tactile images (tactile.npz, tactile.png, every `record_every` steps). The contact log and the tactile frames
    are written even when the run raises (Ctrl-C included); the summary's status says how the run ended.
    """
    from .runner import git_commit

    out.mkdir(parents=True, exist_ok=True)
    rec = None
    if record:
        from ..viewer.recording import Recording

        rec = Recording.for_model(model)
        rec.add(model, sim.state())
    log = ContactLog(model) if contact_log else None
    touch = None
    if tactile:
        from ..viewer.tactile import TactileLog

        touch = TactileLog(model)
    recorders = [r for r in ((lambda st: rec.add(model, st)) if rec is not None else None, touch) if r is not None]

    def on_record(st):
        for r in recorders:
            r(st)

    try:
        result = sim.run(duration, progress=progress, record_every=record_every,
                         on_record=on_record if recorders else None, on_step=log)
    finally:
        if log is not None:
            log.write(out / "contacts.csv")
        if touch is not None and touch.times:
            touch.save(out / "tactile.npz")
    state_path = result.state.save(out / "state.npz", frozen=model.node_frozen)
    if rec is not None:
        if rec.times[-1] < result.state.time:
            rec.add(model, result.state)
        rec.save(out / "recording.npz")
    summary = {
        "scene": model.provenance.name,
        "scene_hash": model.provenance.scene_hash,
        "solver": solver,
        "springmesh": __version__,
        "git_commit": git_commit(),
        "status": "failed" if result.error else ("settled" if result.settled else "not settled"),
        "settled": result.settled,
        "settle_time_s": result.settle_time,
        "error": result.error,
        "steps": result.steps,
        "dt_s": model.dt,
        "wall_time_s": result.wall_time,
        "max_speed_m_per_s": result.max_speed,
        "residual_force_N": result.residual_force,
        "settle_thresholds": {"speed_m_per_s": model.settle_speed, "force_N": model.settle_force,
                              "hold_s": model.settle.hold},
        "nodes": model.node_count,
        "links": model.link_count,
        "metrics": metrics.summary(model, result.state),
        "state": str(state_path),
        **({"recording": str(out / "recording.npz")} if rec is not None else {}),
        **({"contact_log": str(out / "contacts.csv")} if contact_log else {}),
    }
    if touch is not None:
        if touch.times[-1] < result.state.time:
            touch(result.state)
            touch.save(out / "tactile.npz")
        from ..viewer.tactile import picture as tactile_picture

        summary["tactile"] = str(out / "tactile.npz")
        summary["tactile_picture"] = str(tactile_picture(touch, out / "tactile.png"))
    if picture and not result.error:
        from ..viewer import sheet_picture

        summary["picture"] = str(out / "sheet.png")
        sheet_picture(model, result.state, out / "sheet.png",
                      title=f"{model.provenance.name}: D_mean = {summary['metrics']['d_mean_m']:.3f} m")
    summary = clean(summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return result, summary


__all__ = ["CONTACT_COLUMNS", "ContactLog", "clean", "run_to_folder"]
