"""Requirements section: every requirement of the design file, its measured values, pass/fail."""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ...spec import REQUIREMENT_TEXT, RUN_CHECK_TEXT, RequirementText
from .._section import Cell, Paragraph, Section, Table

__all__ = ["RequirementCheck", "requirement_list", "section_requirements", "with_robust_fractions", "check_text",
           "PLANTS", "PLANT_LABEL"]

PLANTS = ("reduced", "linear", "nonlinear")
#: plant -> its name in the report's sentences and headings
PLANT_LABEL = {"reduced": "reduced model", "linear": "full linear plant", "nonlinear": "full nonlinear plant"}


def check_text(name: str) -> RequirementText | None:
    """The words of a check (:data:`flexctl.spec.REQUIREMENT_TEXT`, or the checks every run gets,
    :data:`flexctl.spec.RUN_CHECK_TEXT`); None for a name neither table knows."""
    return REQUIREMENT_TEXT.get(name) or RUN_CHECK_TEXT.get(name)


@dataclass(frozen=True)
class RequirementCheck:
    """One requirement and what was measured on each plant (``None``: not measured there).

    ``passed`` maps plant -> bool for the plants it is checked on.
    """

    key: str
    description: str
    unit: str
    sense: str
    limit: float
    measured: Mapping[str, float | None]
    passed: Mapping[str, bool]
    unchecked: tuple[str, ...] = ()

    @property
    def verdict(self) -> bool | None:
        """False when it fails on any plant; True when it passes on every plant; None when some
        plant could not be checked (and none failed)."""
        if any(v is False for v in self.passed.values()):
            return False
        if not self.passed or self.unchecked:
            return None
        return True


def requirement_list(requirements: Any) -> list[tuple[str, float]]:
    """``(key, limit)`` of every requirement set in the design file, in schema order."""
    out = []
    for key in REQUIREMENT_TEXT:
        v = getattr(requirements, key, None)
        if v is not None:
            out.append((key, float(v)))
    return out


#: text of a value that was not measured because the quantity was never reached, by check
NEVER_TEXT = {"settling_time": "never settled", "settling_time_s": "never settled"}


def measured_cell(key: str, value: float | None, passed: bool | None, fmt: str = ".4g",
                  limit: float | None = None) -> Cell:
    """A measured value coloured by its check: a number above its limit in red, a quantity
    that was never reached (``None`` on a failed check, e.g. a settling time) as words.  With
    ``limit``, a value that misses it by less than ``fmt``'s last digit is shown with the digits
    that tell it from the limit (:func:`~flexctl.verification.metrics.value_text`)."""
    cls = "" if passed is None else ("pass" if passed else "fail")
    if value is None:
        if passed is False:
            return Cell(None, NEVER_TEXT.get(key, "not measured"), "never")
        return Cell(None, "\u2014", "")
    from ...verification.metrics import value_text

    digits = re.fullmatch(r"\.(\d+)g", fmt)
    text = (value_text(float(value), float(limit), int(digits.group(1))) if limit is not None and digits
            else format(float(value), fmt))
    return Cell(value, text, f"num {cls}".strip())


def section_requirements(requirements: Any, checks: Sequence[RequirementCheck] | None, reason: str = "",
                         unchecked: tuple[str, ...] = (), robust: Mapping[str, float | None] | None = None
                         ) -> Section:
    """The requirements table (``id="requirements"``), shown on the page's opening screen.

    Parameters
    ----------
    requirements : flexctl.spec.Requirements
    checks : sequence of RequirementCheck or None
        ``None`` when the design could not be verified (``reason`` says why); the table then
        lists each requirement with no measured value and no verdict.
    robust : mapping, optional
        Requirement key -> fraction of the robustness scenarios in which it passes (a column
        when given).
    """
    window = getattr(requirements, "residual_window", None)
    rows = []
    if checks is None:
        for key, limit in requirement_list(requirements):
            t = REQUIREMENT_TEXT[key]
            rows.append((t.label, ("<= " if t.sense == "max" else ">= ") + f"{limit:g}", t.unit, None, None, None,
                         "not verified"))
        status = "missing"
        verdicts: list[Any] = []
    else:
        if unchecked:
            from dataclasses import replace
            checks = [replace(c, unchecked=tuple(unchecked)) for c in checks]
        for c in checks:
            rows.append((c.description, ("<= " if c.sense == "max" else ">= ") + f"{c.limit:g}", c.unit,
                         *[measured_cell(c.key, c.measured.get(p), c.passed.get(p), limit=c.limit) for p in PLANTS],
                         c.verdict if c.verdict is not None else "not checked"))
        verdicts = [c.verdict for c in checks]
        status = "fail" if any(v is False for v in verdicts) else \
            ("pass" if checks and all(v is True for v in verdicts) else "missing")
    blocks: list[Any] = []
    if window is not None:
        blocks.append(Paragraph(f"Residual window: {window[0]:g} s to {window[1]:g} s after the end of the motion."))
    if checks is None:
        blocks.append(Paragraph(f"Not verified: {reason}"))
    elif unchecked:
        blocks.append(Paragraph("Not checked on the " + ", ".join(unchecked) + " plant (its run failed): "
                                "no requirement can be declared met there."))
    cols = ("requirement", "limit", "unit", "reduced model", "full linear plant", "full nonlinear plant", "result")
    if robust and checks is not None:
        cols += ("robust pass fraction (scenarios)",)
        rows = [(*r, robust.get(c.key)) for r, c in zip(rows, checks)]
    blocks.append(Table(cols, tuple(rows), "Requirements: the value measured on each plant against its limit",
                        "requirements", ".4g", collapse=False))
    metrics: dict[str, Any] = {
        "window_s": list(window) if window is not None else None,
        "requirements": {k: v for k, v in requirement_list(requirements)},
        "checked": checks is not None,
    }
    if checks is not None:
        metrics["checks"] = [{"key": c.key, "limit": c.limit, "unit": c.unit, "measured": dict(c.measured),
                              "passed": dict(c.passed), "verdict": c.verdict} for c in checks]
        metrics["met"] = sum(v is True for v in verdicts)
        metrics["total"] = len(verdicts)
    return Section("requirements", "Requirements", status, (), metrics, lead=tuple(blocks))


def failed_text(check: Mapping[str, Any]) -> str:
    """A failed requirement in words for the verdict line: what, where, the value against the limit
    (``check``: one entry of the requirements section's ``checks``)."""
    from ...verification.metrics import value_text

    bad = [PLANT_LABEL.get(p, p) for p, ok in check["passed"].items() if not ok]
    if check["key"] == "no_divergence":
        return "the run diverged on the " + ", ".join(bad)
    if check["key"] == "closed_loop_stable":
        return "the closed loop is unstable on the " + ", ".join(bad)
    text = check_text(check["key"])
    what = check["key"].replace("_", " ") if text is None else text.short
    unit = f" {check['unit']}" if check.get("unit") and check["unit"] != "1" else ""
    parts = []
    for p, ok in check["passed"].items():
        if ok:
            continue
        v = check["measured"].get(p)
        shown = (NEVER_TEXT.get(check["key"], "not measured") if v is None
                 else f"{value_text(float(v), float(check['limit']), 3)}{unit}")
        parts.append(f"{shown} on the {PLANT_LABEL.get(p, p)}")
    sign = ">=" if text is not None and text.sense == "min" else "<="
    return f"{what} {', '.join(parts)} (limit {sign} {check['limit']:g}{unit})"


def with_robust_fractions(sections: Sequence[Section]) -> list[Section]:
    """``sections`` with the requirements table given a robust pass-fraction column when the
    scenario section measured one: per requirement, the least over plants of the fraction of
    scenarios in which it passes (the scenario section's own numbers, unchanged)."""
    from dataclasses import replace

    sections = list(sections)
    scen = next((s for s in sections if s.key == "scenarios"), None)
    fr = (scen.metrics.get("requirements") if scen is not None else None) or {}
    i = next((k for k, s in enumerate(sections) if s.key == "requirements"), None)
    if not fr or i is None:
        return sections
    robust = {}
    for name, by_plant in fr.items():
        vals = [float(v) for v in (by_plant or {}).values() if isinstance(v, (int, float))]
        robust[name] = min(vals) if vals else None
    req = sections[i]
    lead = []
    for b in req.lead:
        if isinstance(b, Table) and b.id == "requirements" and "robust pass fraction" not in " ".join(b.columns):
            keys = [c["key"] for c in req.metrics.get("checks", [])]
            if len(keys) == len(b.rows):
                b = replace(b, columns=b.columns + ("robust pass fraction (scenarios, least over plants)",),
                            rows=tuple((*r, robust.get(k)) for r, k in zip(b.rows, keys)))
        lead.append(b)
    sections[i] = replace(req, lead=tuple(lead))
    return sections
