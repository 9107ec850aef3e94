"""The fast solver on NVIDIA Warp (CPU or CUDA). solver.py holds the scheme and its limits; the kernels are
split by pipeline stage: common.py (shared constants and helpers), forces.py (links and material elements),
contacts.py, integration.py (node update, prediction), cg.py (the CG scheme's solve), metrics.py; registered.py
runs laws registered outside the library; vectorized/ holds the CPU-vectorized layout of the hot loops."""

from .solver import FastSolver, auto_substeps, pick_device

__all__ = ["FastSolver", "auto_substeps", "pick_device"]
