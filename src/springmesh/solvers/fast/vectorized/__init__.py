"""The CPU-vectorized layout of the fast solver's hot loops: the link pass split in gather, law and scatter
launches over flat float arrays (split.py, with radial.py for distance and anchor links and configurable.py for
ConfigurableJoints), the node update and prediction on flat views (flat.py), and the CG scheme's product with the
links' blocks over runs (matvec.py) and its per-body passes (cgnodes.py). The general kernels (forces.links,
integration.update and .predict, cg.py's) compute the same and are what these are tested against."""
