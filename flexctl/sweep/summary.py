"""Sweep results summarized: pass rates, worst samples, boundaries.

Computed from the rows of ``results.jsonl`` only; the report and its figures draw
this object and compute nothing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..variation import PARAMETERS

__all__ = ["RequirementRate", "Boundary", "SweepSummary", "summarize", "boundary"]


@dataclass(frozen=True)
class RequirementRate:
    """Pass rate of one requirement over the samples where it was checked.

    ``passed / evaluated``; samples without this check (the evaluation raised before
    checking) are counted in ``not_evaluated``.
    """

    name: str
    passed: int
    evaluated: int
    not_evaluated: int

    @property
    def rate(self) -> float:
        return self.passed / self.evaluated if self.evaluated else math.nan


@dataclass(frozen=True)
class Boundary:
    """Where a varied parameter starts to make samples fail.

    Attributes
    ----------
    parameter : str
    pass_up_to : float or None
        Largest value ``v`` such that every sample with value <= ``v`` passes (whatever
        the other parameters); ``None`` when the smallest value already fails.
    first_failure_above : float or None
        Smallest value of a non-passing sample (``None``: every sample passes).
    pass_down_to : float or None
        Smallest value ``v`` such that every sample with value >= ``v`` passes.
    last_failure_below : float or None
        Largest value of a non-passing sample.
    sampled : (float, float)
        Smallest and largest sampled value.
    """

    parameter: str
    pass_up_to: float | None
    first_failure_above: float | None
    pass_down_to: float | None
    last_failure_below: float | None
    sampled: tuple[float, float]


def boundary(parameter: str, values: Sequence[float], passed: Sequence[bool]) -> Boundary:
    """:class:`Boundary` of ``parameter`` from sample values and their pass flags.

    Examples
    --------
    >>> b = boundary("payload_mass", [0.0, 0.01, 0.02, 0.03], [True, True, False, True])
    >>> b.pass_up_to, b.first_failure_above, b.pass_down_to
    (0.01, 0.02, 0.03)
    """
    v = np.asarray(values, float)
    ok = np.asarray(passed, bool)
    if v.size == 0:
        return Boundary(parameter, None, None, None, None, (math.nan, math.nan))
    bad = v[~ok]
    if bad.size == 0:
        return Boundary(parameter, float(v.max()), None, float(v.min()), None, (float(v.min()), float(v.max())))
    lo_bad, hi_bad = float(bad.min()), float(bad.max())
    below = v[v < lo_bad]
    above = v[v > hi_bad]
    return Boundary(parameter, float(below.max()) if below.size else None, lo_bad,
                    float(above.min()) if above.size else None, hi_bad, (float(v.min()), float(v.max())))


@dataclass(frozen=True)
class SweepSummary:
    """Everything the sweep report shows.

    Attributes
    ----------
    name, design : str
        Sweep label and controller design file.
    parameters : tuple of str
        Varied parameters.
    n_samples, n_ok, n_failed, n_passed : int
        Rows; verified; failed (solver error, divergence: not verified); passing every requirement.
    requirements : tuple of RequirementRate
    boundaries : tuple of Boundary
        One per varied parameter.
    worst : tuple of dict
        Worst rows (failed first, then non-passing, then by least margin).
    failures : tuple of dict
        Every failed row (with its reason).
    columns : dict
        ``"param.<name>"`` and ``"metric.<name>"`` -> float array over the rows
        (NaN where missing), plus ``"passed"`` (bool array) and ``"failed"``.
    metric_names : tuple of str
        Numeric metrics of the rows.
    design_boundaries : dict
        Several designs (metrics ``pass.<label>/...``): label -> boundaries of that design
        alone (a sample passes for it when all its checks pass); ``boundaries`` are those
        of every design together.
    """

    name: str
    design: str
    parameters: tuple[str, ...]
    n_samples: int
    n_ok: int
    n_failed: int
    n_passed: int
    requirements: tuple[RequirementRate, ...]
    boundaries: tuple[Boundary, ...]
    worst: tuple[dict[str, Any], ...]
    failures: tuple[dict[str, Any], ...]
    columns: Mapping[str, np.ndarray] = field(repr=False)
    metric_names: tuple[str, ...] = ()
    design_boundaries: Mapping[str, tuple[Boundary, ...]] = field(default_factory=dict)

    @property
    def pass_rate(self) -> float:
        """Fraction of all samples that passed every requirement (failed samples count as not passing)."""
        return self.n_passed / self.n_samples if self.n_samples else math.nan

    @property
    def figure_metrics(self) -> tuple[str, ...]:
        """Metrics drawn in the figures: the requirement values (``value.*``, without the 0/1
        divergence flag) when there are any, else every numeric metric; at most 12."""
        vals = tuple(m for m in self.metric_names if m.startswith("value.") and not m.endswith("no_divergence"))
        return (vals or tuple(m for m in self.metric_names if not m.startswith("margin.")) or self.metric_names)[:12]

    def boundary_of(self, parameter: str) -> Boundary | None:
        return next((b for b in self.boundaries if b.parameter == parameter), None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no arrays)."""
        return {
            "name": self.name, "design": self.design, "parameters": list(self.parameters),
            "samples": self.n_samples, "verified": self.n_ok, "failed": self.n_failed, "passed": self.n_passed,
            "pass_rate": self.pass_rate,
            "requirements": {r.name: {"passed": r.passed, "evaluated": r.evaluated, "rate": r.rate,
                                      "not_evaluated": r.not_evaluated} for r in self.requirements},
            "boundaries": {b.parameter: {"unit": PARAMETERS[b.parameter].unit, "pass_up_to": b.pass_up_to,
                                         "first_failure_above": b.first_failure_above,
                                         "pass_down_to": b.pass_down_to, "last_failure_below": b.last_failure_below,
                                         "sampled": list(b.sampled)} for b in self.boundaries},
            "design_boundaries": {label: {b.parameter: {"pass_up_to": b.pass_up_to,
                                                        "first_failure_above": b.first_failure_above}
                                          for b in bs} for label, bs in self.design_boundaries.items()},
            "worst": [{"id": r["id"], "passed": r["passed"], "reason": r["reason"], "params": r["params"],
                       "min_margin": _min_margin(r)} for r in self.worst],
        }


def _min_margin(row: Mapping[str, Any]) -> float:
    m = [v for k, v in row["metrics"].items() if k.startswith("margin.") and v is not None]
    return float(min(m)) if m else math.nan


def _badness(row: Mapping[str, Any]) -> tuple:
    margin = _min_margin(row)
    return (row["status"] != "failed", row["passed"] is not False,
            margin if math.isfinite(margin) else math.inf, row["index"])


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def summarize(rows: Sequence[Mapping[str, Any]], *, parameters: Sequence[str], name: str = "sweep",
              design: str = "", worst: int = 5) -> SweepSummary:
    """Summarize sweep rows.

    Parameters
    ----------
    rows : sequence of dict
        Rows of ``results.jsonl`` (any order; sorted by sample index here).
    parameters : sequence of str
        Varied parameters (boundaries are computed for each).
    worst : int
        Number of worst rows kept.
    """
    rows = sorted(rows, key=lambda r: (r["index"], r["id"]))
    ok = [r for r in rows if r["status"] != "failed"]
    failures = tuple(r for r in rows if r["status"] == "failed")
    req_names = sorted({k[5:] for r in rows for k, v in r["metrics"].items() if k.startswith("pass.")})
    reqs = []
    for q in req_names:  # over every row that has the check (a diverged run has its checks too)
        vals = [r["metrics"].get(f"pass.{q}") for r in rows]
        vals = [v for v in vals if v is not None]
        reqs.append(RequirementRate(q, int(sum(bool(v) for v in vals)), len(vals), len(rows) - len(vals)))
    passed = np.array([r["passed"] is True for r in rows], bool)
    metric_names = tuple(sorted({k for r in rows for k, v in r["metrics"].items()
                                 if _is_number(v) and not k.startswith("pass.")}))
    columns: dict[str, np.ndarray] = {"passed": passed,
                                      "failed": np.array([r["status"] == "failed" for r in rows], bool)}
    for p in parameters:
        columns[f"param.{p}"] = np.array([float(r["params"].get(p, math.nan)) for r in rows], float)
    for m in metric_names:
        columns[f"metric.{m}"] = np.array([_num(r["metrics"].get(m)) for r in rows], float)
    bounds = tuple(boundary(p, columns[f"param.{p}"], passed) for p in parameters)
    labels = sorted({k[5:].split("/", 1)[0] for r in rows for k in r["metrics"] if k.startswith("pass.") and "/" in k})
    per_design = {}
    for label in labels:
        ok_label = np.array([bool(checks) and all(checks) for checks in
                             ([v for k, v in r["metrics"].items() if k.startswith(f"pass.{label}/")] for r in rows)])
        per_design[label] = tuple(boundary(p, columns[f"param.{p}"], ok_label) for p in parameters)
    worst_rows = tuple(sorted(rows, key=_badness)[:worst])
    return SweepSummary(name=name, design=design, parameters=tuple(parameters), n_samples=len(rows),
                        n_ok=len(ok), n_failed=len(failures), n_passed=int(passed.sum()),
                        requirements=tuple(reqs), boundaries=bounds, worst=worst_rows, failures=failures,
                        columns=columns, metric_names=metric_names, design_boundaries=per_design)


def _num(v: Any) -> float:
    return float(v) if _is_number(v) else math.nan
