"""The fast solver on NVIDIA Warp (CPU or CUDA): solver.py has the scheme and its limits, kernels.py the kernels."""

from .solver import FastSolver, auto_substeps, pick_device

__all__ = ["FastSolver", "auto_substeps", "pick_device"]
