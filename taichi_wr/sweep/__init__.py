"""Parametric sweeps and fleets: many cases per batched kernel launch, Dask beyond one machine,
resumable Parquet results (``taichi-wr sweep``; docs/sweeps.md).

* :mod:`.cases` - the ``[sweep]`` table: grid, list or seeded random cases over dotted scene keys;
  case identities; chunks of cases that one batched run can carry;
* :mod:`.batch` - one chunk as ONE batched simulation (or static geometry launch), per-case metrics;
* :mod:`.runner` - the driver: in-process or on Dask, atomic per-chunk Parquet files, resume, lock;
* :mod:`.report` - summary table and heat maps.

Importing this package does not start Taichi or import Dask.
"""

from __future__ import annotations

from taichi_wr.sweep.cases import Case, expand_cases
from taichi_wr.sweep.report import plot_heatmap, print_summary
from taichi_wr.sweep.runner import local_cluster, read_results, run_sweep

__all__ = ["Case", "expand_cases", "local_cluster", "plot_heatmap", "print_summary", "read_results", "run_sweep"]
