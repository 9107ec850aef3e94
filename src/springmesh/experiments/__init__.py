"""Experiments: sweeps over scenes, a durable results store, executors (local, Dask), the paper's
protocol and the reports that set our numbers beside the published ones.

Pipeline: `sweep` / `paper` make Cases -> `runner.execute` runs them into a `store.ResultStore`
-> `report.write_report` turns the stored rows into CSV, Markdown tables and plots.
"""

from .store import ResultStore
from .sweep import Case, Sweep, load_sweep

__all__ = ["Case", "ResultStore", "Sweep", "load_sweep"]
