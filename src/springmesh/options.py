"""Options: the settings a solver reads besides the model's arrays, as frozen values.

The scene format (scene.py) documents and validates every field and holds its default; `build` copies the
resolved values into these objects on the Model, so that no solver reads the scene. A caller changes a
solver's settings by passing other options, `simulator(model, "fast", options=replace(model.options.fast,
scheme="jacobi"))`, never by editing a module.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Provenance:
    """Where a model came from: metadata for results and recordings, never read by a solver."""

    name: str
    """The scene's name."""
    scene_hash: str
    """Content hash of the fully resolved scene (Scene.hash)."""
    scene_toml: str
    """The resolved scene as TOML, so that a recording can be replayed and rebuilt."""


@dataclass(frozen=True)
class ContactOptions:
    """Contact rules every solver applies (scene [contact])."""

    damping_ratio: float
    """Normal damping as a fraction of critical for a node against a fixed surface [-]."""
    friction_combine: str
    """How two friction coefficients combine: average, minimum, multiply or maximum."""
    restitution_combine: str
    """How two bouncinesses combine, as friction_combine."""
    bounce_threshold: float
    """Approach speed below which contacts do not bounce [m/s]."""
    slip_speed: float
    """Sliding speed at which friction reaches its dynamic value [m/s]."""
    self_collision: bool
    """Node-node contact between node spheres."""


@dataclass(frozen=True)
class SettleOptions:
    """When a run stops as settled (scene [simulation] and [simulation.settle])."""

    stop_when_settled: bool
    """End a run once the settle test has held for `hold` seconds."""
    hold: float
    """[s] the settle test must hold this long."""
    test: str = "residual"
    """residual (speeds and the static residual) or drift (the windowed D_mean and load height): SettleSpec.test."""


@dataclass(frozen=True)
class NativeOptions:
    """The native solver's Newton loop (scene [solver])."""

    newton_iterations: int
    """Most Newton iterations per implicit step."""
    newton_tolerance: float | None
    """[N] largest unbalanced force a converged step leaves; None: 0.1 x the model's settle force."""


@dataclass(frozen=True)
class PhysxOptions:
    """PhysX through SAPIEN (scene [physx])."""

    position_iterations: int
    """PGS position iterations."""
    velocity_iterations: int
    """PGS velocity iterations."""
    sleep_threshold: float
    """[m^2/s^2] mass-normalised kinetic energy below which a body sleeps."""
    frozen_nodes: str
    """unity (a lock flag, the node keeps its mass in the solve) or kinematic (truly fixed)."""


@dataclass(frozen=True)
class MujocoOptions:
    """MuJoCo (scene [mujoco])."""

    substeps: int
    """MuJoCo steps per model dt."""
    integrator: str
    """discrete, implicitfast, implicit, Euler or RK4 (scene [mujoco] integrator)."""


@dataclass(frozen=True)
class FastOptions:
    """The fast solver (scene [fast]), and the choice of its CPU code paths (not in the scene format)."""

    device: str
    """cpu, cuda, cuda:N or auto."""
    substeps: int | None
    """Substeps per model dt; None: chosen from the model (fast.auto_substeps)."""
    scheme: str
    """cg (backward Euler by conjugate gradients) or jacobi (one block-Jacobi sweep a substep)."""
    cg_iterations: int | None
    """CG iterations per substep; None: chosen from the model (fast.auto_cg_iterations)."""
    flush_subnormals: bool = True
    """On the CPU, flush subnormal floats to zero while stepping: faster, and the same D_mean to 6 digits."""
    split_passes: bool = True
    """Run the links of each law in three launches over flat float arrays (fast/vectorized/split.py), which the
    CPU runs 8 links at a time, and on the cg scheme the product with their blocks over the same runs
    (fast/vectorized/matvec.py); off: every link in the one general link kernel and product."""
    flat_kernels: bool = True
    """Update nodes and predict poses (fast/vectorized/flat.py), and on the cg scheme set up and iterate the
    solve body by body (fast/vectorized/cgnodes.py), on flat float arrays instead of vec3 arrays."""
    cpu_block: int = 4096
    """Links per launch of a split pass on the CPU, so that a block's inputs and results (up to 228 bytes a link)
    stay in a core's L2 cache from gather to scatter."""
    min_run: int = 256
    """Links in a run of consecutive nodes worth their own launches on the CPU; shorter runs go through the
    indexed gather."""
    fused_runs: bool = True
    """On the jacobi scheme, read, compute and write a run of links in one launch on the state's rows."""
    fused_max_nodes: int = 8192
    """fused_runs up to this many nodes, all scenes of a batch together; above it a run takes two launches,
    whose extra accumulators then cost less than the fused launch's scattered writes (docs/fast-solver.md)."""


@dataclass(frozen=True)
class SolverOptions:
    """Each solver's options; a solver reads its own."""

    native: NativeOptions
    physx: PhysxOptions
    mujoco: MujocoOptions
    fast: FastOptions
