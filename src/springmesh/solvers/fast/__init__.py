"""The fast solver on NVIDIA Warp (CPU or CUDA): solver.py has the scheme and its limits, kernels.py the kernels,
split.py the link passes written for the CPU's vector units: radial.py for distance and anchor links,
configurable.py for ConfigurableJoints."""

from .solver import FastSolver, auto_substeps, pick_device

__all__ = ["FastSolver", "auto_substeps", "pick_device"]
