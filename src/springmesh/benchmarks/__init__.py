"""Benchmarks: the paper's sheets timed on every solver and peer (`springmesh bench`), Newton as a peer."""
