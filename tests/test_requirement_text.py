"""The one table of requirement words (:data:`flexctl.spec.REQUIREMENT_TEXT`) and the names of the
results' checks: every requirement key of every shipped design is checked under that same key."""
from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from flexctl.design import REQUIREMENTS_SCHEMA, load_design
from flexctl.results import Verification
from flexctl.spec import REQUIREMENT_TEXT, RUN_CHECK_TEXT, Requirements
from flexctl.verification.metrics import LOWER_BOUND_CHECKS, requirement_checks

ROOT = Path(__file__).resolve().parents[1]
#: ``[requirements]`` keys that set how a requirement is measured, not a limit
PARAMETERS = ("residual_window", "settling_band_mm")
#: requirements judged on the uncertainty scenarios (flexctl.verification.scenarios), not on one run
ROBUST = ("robust_pass_fraction", "robust_stable")
DESIGNS = sorted(p for p in (ROOT / "designs").glob("*.toml")
                 if "design" in tomllib.loads(p.read_text(encoding="utf-8")))


def test_the_table_has_every_requirement_key_in_the_design_file_order():
    limits = [f.name for f in dataclasses.fields(Requirements) if f.name not in PARAMETERS]
    assert list(REQUIREMENT_TEXT) == limits == [k for k in REQUIREMENTS_SCHEMA if k not in PARAMETERS]
    for key, t in {**REQUIREMENT_TEXT, **RUN_CHECK_TEXT}.items():
        assert t.sense in ("max", "min") and t.label and t.short, key
    assert {k for k, t in REQUIREMENT_TEXT.items() if t.sense == "min"} - set(ROBUST) == set(LOWER_BOUND_CHECKS)


def test_shipped_designs_are_found():
    assert len(DESIGNS) >= 10 and ROOT / "designs" / "lqg.toml" in DESIGNS


def _metrics(**over):
    m = {"residual_vibration_m": 2e-4, "settling_time_s": 1.25, "settling_band_m": 2e-3,
         "tip_position_error_final_m": 3e-4, "overshoot_m": 1e-3, "tip_error_max_m": 4e-3,
         "torque_command_peak_Nm": np.array([0.5, 0.1]), "torque_limit_Nm": np.array([1.0, 0.5])}
    m.update(over)
    return m


@pytest.mark.parametrize("path", DESIGNS, ids=[p.name for p in DESIGNS])
def test_every_requirement_of_a_shipped_design_is_a_check_of_the_same_name(path):
    """The harness's checks of the design's requirements, as the results present them: one per
    requirement key given (the robust ones come from the scenarios), under that key, with the
    table's unit; besides them only the checks every run gets."""
    req = load_design(path).requirements
    given = [k for k in REQUIREMENT_TEXT if getattr(req, k) is not None]
    assert given, path.name
    harness = requirement_checks(req, _metrics(), diverged=False, reason="", modes=None, stateful=True)
    harness += [{"name": k, "value": 1.0, "limit": float(getattr(req, k)), "unit": "1", "passed": True}
                for k in ROBUST if getattr(req, k) is not None]
    result = Verification.from_result(SimpleNamespace(plant="linear", passed=True, diverged=False, reason="",
                                                      metrics={**_metrics(), "closed_loop": None},
                                                      checks=harness))
    names = [c.name for c in result.checks]
    assert names[0] == "no_divergence" and sorted(names[1:]) == sorted(given) and len(set(names)) == len(names)
    for key in given:
        c = result.check(key)
        assert c.unit == REQUIREMENT_TEXT[key].unit and c.limit == pytest.approx(float(getattr(req, key))), key
    assert [c["name"] for c in result.to_dict()["checks"]] == names


def test_checks_keep_their_values_under_the_requirement_key():
    req = Requirements(residual_vibration_mm=0.5, max_tip_error_mm=3.0, overshoot_mm=2.0, final_tip_error_mm=1.0)
    harness = requirement_checks(req, _metrics(), diverged=False, reason="", modes=None, stateful=True)
    res = Verification.from_result(SimpleNamespace(plant="reduced", passed=False, diverged=False, reason="",
                                                   metrics=_metrics(), checks=harness))
    assert [c.name for c in res.checks] == [c["name"] for c in harness]     # the harness names them by key
    got = {c.name: (c.value, c.passed) for c in res.checks}
    assert got == {"no_divergence": (0.0, True), "residual_vibration_mm": (pytest.approx(0.2), True),
                   "final_tip_error_mm": (pytest.approx(0.3), True), "overshoot_mm": (pytest.approx(1.0), True),
                   "max_tip_error_mm": (pytest.approx(4.0), False)}
    with pytest.raises(KeyError, match="residual_vibration_mm"):
        res.check("residual_vibration")                 # the key without its unit names no check


def test_the_requirements_table_reads_the_same_verified_or_not():
    """A requirement's row has the table's words, unit and sense whether the design was verified
    (the harness's checks) or not (the design file's keys alone)."""
    from flexctl.report.sections.requirements import section_requirements
    from flexctl.report.sections.verification import section_requirements_from

    req = Requirements(residual_vibration_mm=0.5, settling_time=1.5, min_damping=1e-3, max_torque_fraction=0.9,
                       max_tip_error_mm=5.0, final_tip_error_mm=1.0, overshoot_mm=2.0)
    harness = requirement_checks(req, _metrics(), diverged=False, reason="", modes=None, stateful=True)
    for c in harness:
        c.pop("note", None)                              # the notes are appended to the label
    results = {p: SimpleNamespace(checks=harness) for p in ("reduced", "linear", "nonlinear")}
    spec = SimpleNamespace(requirements=req)

    def rows(section):
        (table,) = [b for b in section.lead if getattr(b, "id", "") == "requirements"]
        return {r[0]: r[1:3] for r in table.rows}

    verified, unverified = rows(section_requirements_from(results, spec)), rows(section_requirements(req, None, "x"))
    assert {k: v for k, v in verified.items() if k != RUN_CHECK_TEXT["no_divergence"].label} == unverified
    assert unverified[REQUIREMENT_TEXT["min_damping"].label] == (">= 0.001", "1")
    assert unverified[REQUIREMENT_TEXT["residual_vibration_mm"].label] == ("<= 0.5", "mm")
    assert len(unverified) == 7
