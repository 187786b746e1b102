"""Report stage: design files -> pipeline -> self-contained HTML reports.

Public interface
----------------
* :class:`Section`, :class:`Table`, :class:`Figure`, :class:`Paragraph`: what a stage
  contributes (``section_<stage>(result, ...) -> Section``, in :mod:`flexctl.report.sections`).
* :func:`run_report`: the driver behind ``flexctl report``.
* :class:`Cache`, :class:`Progress`, :func:`atomic_directory`: the machinery.
"""
from .._lazy import lazy_exports

_EXPORTS = {**dict.fromkeys(("Figure", "Paragraph", "Section", "Table", "error_section",
                             "skipped_section"), "_section"),
            **dict.fromkeys(("atomic_directory", "atomic_write_bytes", "atomic_write_text"), "atomic"),
            "Cache": "cache", "input_hash": "cache", "STAGES": "pipeline", "build_report": "pipeline",
            "run_report": "pipeline", "Progress": "._progress", "write_summary": "summary"}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
