r"""Link laws: the force and its derivatives for one 3-vector measure per link.

Every law here is written as an energy of one 3-vector Delta that depends on the two linked
bodies; the solver provides Delta and its Jacobian, the law returns

* ``g = dU/dDelta``        spring force on Delta [N] (or [N m] for angular laws), shape (n, 3);
* ``H = d2U/dDelta2``      its stiffness [N/m], shape (n, 3, 3), kept symmetric positive
  semi-definite so that the implicit solver's matrix stays SPD (the force itself is exact);
* ``D``                    damping on dDelta/dt [N s/m], shape (n, 3, 3).

The generalized force on the bodies is ``-J^T (g + D dDelta/dt)``. The equations, with the
Unity/PhysX behaviour they reproduce, are in docs/link-laws.md.

Laws
----
distance
    Delta = x_a - x_b, L = |Delta|: U = k/2 (L - L0)^2; damping c along the link.
anchor (Unity SpringJoint as the original sets it up; PhysX 4 distance joint)
    Delta = x_a - (x_b + R_b r0): A's centre against a point fixed to B at their initial offset
    r0, so the point turns with B. Zero rest length with a dead zone: with
    upper = max_distance + tolerance and lower = min_distance - tolerance,
    e = L - upper (L > upper), e = L - lower (L < lower), else 0; |g| = k e along Delta,
    damping c along Delta even inside the dead zone.
configurable (Unity ConfigurableJoint as the original sets it up; PhysX D6 joint)
    Same Delta; linear drive g = k Delta, D = c I (no dead zone), plus a soft spherical limit:
    beyond L > limit a spring k_lim (L - limit) and damper c_lim along Delta (the damper ramped in
    over the first LIMIT_DAMPER_RAMP of the limit beyond it).
angular drive (the ConfigurableJoint's angular X and YZ drives)
    phi = log(R_a R_b^T), the relative rotation vector from the initial (identity) relative
    orientation: g = k_r phi, D = c_r I. PhysX drives twist and swing separately with
    the same k_r; for small angles that equals an isotropic drive on phi.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

EPS_LENGTH = 1e-12  # [m] below this a link has no direction


class LinkLaw(enum.IntEnum):
    """Closed set of link laws."""

    DISTANCE = 0
    ANCHOR = 1
    CONFIGURABLE = 2

    @classmethod
    def parse(cls, name: str) -> "LinkLaw":
        return cls[name.upper()]


def _direction(delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    length = np.linalg.norm(delta, axis=1)
    has_dir = length > EPS_LENGTH
    unit = np.where(has_dir[:, None], delta / np.maximum(length, EPS_LENGTH)[:, None], 0.0)
    return length, unit, has_dir


def _radial_spring(unit, length, k, e, active=None):
    """Force and SPD stiffness of |g| = k e along unit, e being the stretch beyond the free length.

    `active` marks links whose spring is engaged (default: e != 0); a rest-length spring exactly at
    rest is engaged (its stiffness k n n^T is there), an anchor inside its dead zone is not.
    """
    g = (k * e)[:, None] * unit
    nn = unit[:, :, None] * unit[:, None, :]
    eye = np.eye(3)[None]
    # Transverse term k*e/L: the exact Hessian; negative in compression, dropped there.
    trans = np.clip(k * e / np.maximum(length, EPS_LENGTH), 0.0, None)
    H = k[:, None, None] * nn + trans[:, None, None] * (eye - nn)
    active = (e != 0.0) if active is None else active
    H = np.where(active[:, None, None], H, 0.0)
    return g, H


def _damper(damping, unit, axis):
    """Damper c along `axis` (default: the current direction of Delta)."""
    u = unit if axis is None else axis
    return damping[:, None, None] * u[:, :, None] * u[:, None, :]


def distance_law(delta, stiffness, damping, rest_length, axis=None, length0=None):
    """(Delta, k, c, L0) -> g, H, D for a classical rest-length spring-damper.

    `axis`, (n, 3) unit vectors or zeros, fixes the damper's direction; the native solver
    passes the direction at the start of the step so that the damping is linear in the
    new velocities (a zero-length link's direction is undefined at rest). `length0`, the length at the
    start of the step, is there for laws whose damping depends on it (configurable); this one ignores it.
    """
    length, unit, has_dir = _direction(delta)
    e = np.where(has_dir, length - rest_length, 0.0)
    g, H = _radial_spring(unit, length, stiffness, e, has_dir)
    D = _damper(damping, unit, axis)
    return g, H, D


def anchor_law(delta, stiffness, damping, tolerance, min_distance, max_distance, axis=None, length0=None):
    """(Delta, k, c, tolerance, min, max) -> g, H, D for the Unity SpringJoint (zero-length, dead zone)."""
    length, unit, has_dir = _direction(delta)
    upper = max_distance + tolerance
    lower = min_distance - tolerance
    e = np.where(length > upper, length - upper, np.where(length < lower, length - lower, 0.0))
    e = np.where(has_dir, e, 0.0)
    g, H = _radial_spring(unit, length, stiffness, e)
    return g, H, _damper(damping, unit, axis)


LIMIT_DAMPER_RAMP = 0.01
"""The soft limit's damper grows from 0 to c_lim over this fraction of the limit beyond it. Switched on
at once, its force jumps by c_lim |v| as a link crosses the limit, and a Newton iteration whose solution
sits on the limit cannot converge at any step size (the native solver failed the 50x50 CJ sheet at
t = 1.33 s that way; benchmarks/native_hard_cases.py cj50 runs it). Rest states are unchanged: at rest no damper
acts."""


def configurable_law(delta, stiffness, damping, limit, limit_stiffness, limit_damping, axis=None, length0=None):
    """(Delta, k, c, limit, k_lim, c_lim) -> g, H, D for the Unity ConfigurableJoint's linear part.

    `length0` (default |Delta|) is the length at which the limit's damper ramp is read. The native
    solver passes the length at the start of the step, as it fixes the damper's `axis` there: the
    damper is then linear in the step's velocities. Read at the current length, the ramp's slope
    (c_lim / (LIMIT_DAMPER_RAMP limit) times the link's speed, 4000 N/m for the paper's CJ links at
    2 m/s against their k = 10 N/m) is a stiffness the step's matrix does not hold, and Newton
    converged only linearly wherever a link sat in the ramp.
    """
    length, unit, _ = _direction(delta)
    eye = np.eye(3)[None]
    g = stiffness[:, None] * delta
    H = stiffness[:, None, None] * eye
    D = damping[:, None, None] * np.broadcast_to(eye, (delta.shape[0], 3, 3))
    over = length > limit
    e = np.where(over, length - limit, 0.0)
    g_lim, H_lim = _radial_spring(unit, length, limit_stiffness, e)
    e_ramp = e if length0 is None else np.maximum(length0 - limit, 0.0)
    ramp = np.clip(e_ramp / np.maximum(LIMIT_DAMPER_RAMP * limit, 1e-300), 0.0, 1.0)
    D = D + _damper(limit_damping * ramp, unit, axis)
    return g + g_lim, H + H_lim, D


def angular_drive_law(phi, stiffness, damping):
    """(relative rotation vector [rad], k_r [N m/rad], c_r [N m s/rad]) -> g [N m], H, D."""
    eye = np.broadcast_to(np.eye(3), (phi.shape[0], 3, 3))
    return stiffness[:, None] * phi, stiffness[:, None, None] * eye, damping[:, None, None] * eye


# ---------------------------------------------------------------------------------------------- registry


@dataclass(frozen=True)
class Parameter:
    """A per-link constant a law reads besides k and c: the Model field holding it, its unit and meaning."""

    field: str
    """Model field, (link_count,)."""
    unit: str
    doc: str


@dataclass(frozen=True, eq=False)
class Law:
    """One link law, declared once: everything the scene, the solvers, the materials and the tests need of it.

    numpy(delta, k, c, *parameters, axis=None, length0=None) -> (g, H, D) is the law the native solver uses
    (this module's functions). fast() returns the law's Warp function, which the fast solver's kernel for
    registered laws calls (the built-in laws, fast = None, have the fast solver's own kernels):
    (delta: vec3, length: float, u: vec3, k: float, c: float, p: array2d, e: int) -> (g: vec3, kh_u, kh_i,
    c_u, c_i), the force on Delta and its stiffness and damping as a u u^T + b I, with p[e, i] the link's
    i-th parameter (solvers/fast/registered.py). `engines` maps an engine to the reason it cannot express
    the law; an engine not named there has a mapping of its own.
    """

    name: str
    doc: str
    numpy: Callable
    parameters: tuple[Parameter, ...] = ()
    anchored: bool = True
    """Delta = x_a - (x_b + R_b r0), to a point fixed to b (turns with b); False: x_a - x_b, centre to centre."""
    rigid_nodes: bool = False
    """The law turns the nodes (needs mesh.nodes.kind = "rigid")."""
    angular_drive: bool = False
    """The link also carries an angular drive on the nodes' relative rotation (angular_drive_law)."""
    zero_length: bool = True
    """For calibration from a material: a zero-length spring (True) or a rest-length one (False)."""
    fast: Callable[[], object] | None = None
    fast_functions: tuple[str, ...] = ()
    """Built-in laws: the Warp functions in springmesh/solvers/fast/forces.py that hold the law's arithmetic, which
    every launch shape of the fast solver's link pass calls (the counterparts of `numpy`)."""
    engines: dict[str, str] = field(default_factory=dict)
    code: int = -1
    """Stored in Model.link_law; set by register()."""

    def params(self, model, sel) -> list[np.ndarray]:
        """The law's parameters for the links `sel` of `model`, in declaration order."""
        return [getattr(model, p.field)[sel] for p in self.parameters]


_NO_ENGINE = "a law registered outside springmesh has no engine mapping; run it on the native or fast solver"

LAWS: dict[str, Law] = {}
"""Every link law by name, the built-in ones first (their codes are LinkLaw's)."""


def register(law: Law) -> Law:
    """Add a law to the registry and return it with its code; a scene's links.law may then name it.

    A law from outside the library runs on the native solver and, given `fast`, on the fast solver; the
    engines refuse it unless its `engines` says otherwise.
    """
    if law.name in LAWS:
        raise ValueError(f"a link law named {law.name!r} is registered already")
    code = len(LAWS)
    engines = law.engines if code < len(LinkLaw) else {"physx": _NO_ENGINE, "mujoco": _NO_ENGINE, **law.engines}
    LAWS[law.name] = out = Law(**{**law.__dict__, "code": code, "engines": engines})
    return out


def unregister(name: str) -> None:
    """Remove a law registered outside the library (tests use it to leave the registry as they found it)."""
    law = LAWS[name]
    if law.code < len(LinkLaw) or law.code != len(LAWS) - 1:
        raise ValueError(f"link law {name!r}: only the last law registered outside the library can be removed")
    del LAWS[name]


def law(key: str | int) -> Law:
    """A law by name or by its code in Model.link_law."""
    if isinstance(key, str):
        try:
            return LAWS[key]
        except KeyError:
            raise KeyError(f"unknown link law {key!r}; registered: {', '.join(LAWS)}") from None
    for candidate in LAWS.values():
        if candidate.code == int(key):
            return candidate
    raise KeyError(f"no link law has code {key}")


def law_names() -> tuple[str, ...]:
    return tuple(LAWS)


_LIMIT = (Parameter("link_limit", "m", "soft spherical limit radius"),
          Parameter("link_limit_stiffness", "N/m", "the limit's spring"),
          Parameter("link_limit_damping", "N s/m", "the limit's damper"))

register(Law(
    "distance", "rest-length spring-damper between node centres (textbook springs; Newton's, MuJoCo's tendons)",
    distance_law, (Parameter("link_rest_length", "m", "rest length"),), anchored=False, zero_length=False,
    fast_functions=("distance_stretch", "tension_across")))
register(Law(
    "anchor", "Unity SpringJoint: zero-length spring to a point fixed to b, with a dead zone (PhysX distance joint)",
    anchor_law, (Parameter("link_tolerance", "m", "dead zone"), Parameter("link_min_distance", "m", "min distance"),
                 Parameter("link_max_distance", "m", "max distance")),
    fast_functions=("anchor_stretch", "tension_across")))
register(Law(
    "configurable", "Unity ConfigurableJoint: 3-axis linear drive, soft spherical limit, angular drives (PhysX D6)",
    configurable_law, _LIMIT, rigid_nodes=True, angular_drive=True,
    fast_functions=("limit_damper", "tension_across")))
