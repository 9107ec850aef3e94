"""What the paper measures on a loaded sheet: D_mean, D_max, K_eq, the contact force on the load.

D_mean (the paper's Section 4.1): the mean vertical displacement of the non-frozen nodes from
their initial height, sign kept (negative for a dent). The original's chart script instead
averages only nodes that moved at least 1 mm (`threshold=0.001`); that variant makes K_eq
depend on the dented area, one of the reasons the paper's K_eq grows with load.
K_eq = m g / |D_mean| (the paper's Equation 1); for a scene loaded by [[forces]] instead of a body,
the total downward applied force takes the place of m g.
"""

from __future__ import annotations

import math

import numpy as np

from . import collision
from .model import Model
from .state import State


def displacement(model: Model, state: State) -> np.ndarray:
    """Vertical displacement of every node from its initial height [m], (node_count,)."""
    return state.positions[:, 1] - model.node_position[:, 1]


def _measured(model: Model, select: np.ndarray | None) -> np.ndarray:
    mask = ~model.node_frozen
    if select is not None:
        mask &= select
    return mask


def d_mean(model: Model, state: State, *, threshold: float | None = None, select: np.ndarray | None = None) -> float:
    """(model, state) -> D_mean [m]; `threshold` [m] drops nodes that moved less (default: the scene's)."""
    thr = model.d_mean_threshold if threshold is None else threshold
    dy = displacement(model, state)[_measured(model, select)]
    if thr > 0:
        dy = dy[np.abs(dy) >= thr]
    return float(dy.mean()) if dy.size else float("nan")


def d_max(model: Model, state: State, *, select: np.ndarray | None = None) -> float:
    """Largest vertical displacement of a non-frozen node, sign kept [m]."""
    dy = displacement(model, state)[_measured(model, select)]
    return float(dy[np.argmax(np.abs(dy))]) if dy.size else float("nan")


def load_weight(model: Model) -> float:
    """m g of the scene's load [N]; without a load body, the total applied downward node force [N]."""
    if model.load_index < 0:
        return float(-model.node_force[:, 1].sum()) if model.node_force.size else 0.0
    return float(model.body_mass[model.load_index] * np.linalg.norm(model.gravity))


def k_eq(model: Model, state: State, *, threshold: float | None = None) -> float:
    """K_eq = m g / |D_mean| [N/m]."""
    d = d_mean(model, state, threshold=threshold)
    w = load_weight(model)
    if not w or not math.isfinite(d) or d == 0:
        return float("nan")
    return w / abs(d)


def contact_force(model: Model, state: State) -> np.ndarray:
    """Contact force the mesh exerts on the load during the last step [N], (3,)."""
    if model.load_index < 0:
        return np.zeros(3)
    return state.body_contact_force[model.load_index].copy()


def normal_force(state: State, body: int) -> np.ndarray:
    """The part of the mesh's contact force on a body that is not friction [N], (3,): what a gripper's jaw
    squeezes with (each node squeezed d deep adds contact.stiffness x d). Where a solver could not measure
    friction (NaN), its contact force there is the normal force alone (docs/solvers.md)."""
    friction = state.body_friction_force[body]
    return state.body_contact_force[body] - np.where(np.isnan(friction), 0.0, friction)


def penetration(model: Model, state: State) -> float:
    """Deepest overlap of a node sphere into any body [m] (0 when none)."""
    _, _, _, depth, _ = collision.node_body(
        state.positions, model.node_radius, state.body_positions, state.body_rotations,
        model.body_half_extents, model.body_normal, model.body_shape,
    )
    return float(depth.max()) if depth.size else 0.0


LOAD_CARRIED_MIN = 0.01
"""Below this fraction of its weight carried by the mesh, a load body rests on nothing the metrics measure (it
missed the sheet, rolled off, or has not landed): K_eq = m g / |D_mean| would then read the weight over an
undented sheet, so it is NaN and the summary says why."""


def summary(model: Model, state: State) -> dict:
    """Every metric of one state, as plain floats (JSON-ready); `warnings` lists what makes a metric unusable."""
    out = {
        "time_s": state.time,
        "d_mean_m": d_mean(model, state),
        "d_mean_threshold_m": model.d_mean_threshold,
        "d_mean_1mm_m": d_mean(model, state, threshold=0.001),
        "d_max_m": d_max(model, state),
        "k_eq_N_per_m": k_eq(model, state),
        "k_eq_1mm_N_per_m": k_eq(model, state, threshold=0.001),
        "load_weight_N": load_weight(model),
    }
    warnings = []
    if model.load_index >= 0:
        name = model.body_name[model.load_index]
        out["load"] = name
        out["contact_force_N"] = float(contact_force(model, state)[1])
        out["load_position_m"] = [float(v) for v in state.body_positions[model.load_index]]
        out["penetration_m"] = penetration(model, state)
        weight = out["load_weight_N"]
        carried = out["contact_force_N"] / weight if weight else float("nan")
        out["load_carried_fraction"] = carried
        if weight and math.isfinite(carried) and carried < LOAD_CARRIED_MIN:
            out["k_eq_N_per_m"] = out["k_eq_1mm_N_per_m"] = float("nan")
            warnings.append(f"the load '{name}' is carried by the mesh with {out['contact_force_N']:.3g} N of its "
                            f"{weight:.3g} N weight (it missed the mesh, rolled off or has not landed): K_eq not given")
    out["warnings"] = warnings
    return out
