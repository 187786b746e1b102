"""Robustness sweeps: Monte Carlo / grid verification over plant variations, on Dask.

Pipeline: sweep file -> :class:`SweepSpec` -> :func:`draw_samples` -> :func:`run_sweep`
(one task per sample, rows streamed to ``results.jsonl``) -> :func:`summarize` ->
:func:`flexctl.sweep.report.write_sweep_report` (not imported here: it loads matplotlib,
which the workers do not need).
"""
from . import modes
from ..variation import PARAMETERS, ParameterInfo, apply_to_arm
from .runner import SweepRun, evaluate_row, make_client, run_serial, run_sweep
from .samples import SweepSample, draw_samples, sample_id
from .spec import Distribution, SweepSpec, apply_to_design_mapping, load_sweep, sweep_from_mapping
from .store import ResultStore, read_rows, write_parquet
from .summary import Boundary, SweepSummary, summarize

__all__ = ["modes", "PARAMETERS", "ParameterInfo", "apply_to_arm", "apply_to_design_mapping", "SweepRun",
           "evaluate_row", "make_client", "run_serial", "run_sweep", "SweepSample", "draw_samples",
           "sample_id", "Distribution", "SweepSpec", "load_sweep", "sweep_from_mapping", "ResultStore",
           "read_rows", "write_parquet", "Boundary", "SweepSummary", "summarize"]
