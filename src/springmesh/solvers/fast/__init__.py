"""The fast solver on NVIDIA Warp (CPU or CUDA): solver.py has the scheme and its limits, kernels.py the kernels,
radial.py the distance and anchor links' pass written for the CPU's vector units."""

from .solver import FastSolver, auto_substeps, pick_device

__all__ = ["FastSolver", "auto_substeps", "pick_device"]
