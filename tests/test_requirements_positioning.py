"""Positioning requirements with known answers: final tip position error over the last 0.1 s,
settling into an absolute band, overshoot past the target along the path.

Two known-answer cases: the rigid arm following the quintic exactly (no error, no overshoot,
settling into the band where the chord to the target equals the band: a closed form), and a
constructed straight-line tip path with a sine overshoot of known height and a known final
offset."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from flexctl.design import Requirements, load_design
from flexctl.verification import build_reference
from flexctl.verification.harness import arrival_direction
from flexctl.verification.metrics import FINAL_WINDOW_S, requirement_checks, run_metrics
from flexctl.verification.reference import Reference
from flexctl.pipeline import ModelCache

#: the modal models of the arms this module meets, computed once
CACHE = ModelCache()

ROOT = Path(__file__).resolve().parents[1]


def _metrics(ref, xy, *, band=None):
    """run_metrics of a run whose tip follows ``xy`` (shape (n, 2)); no torque, no deflection."""
    n = ref.n
    target = ref.tip_xy[-1]
    e = arrival_direction(ref)
    z1, z2 = np.zeros(n), np.zeros((n, 2))
    return run_metrics(ref.t, z1, z1, z2, z2, z2.astype(bool), z2, tip_to_target=np.linalg.norm(xy - target, axis=1),
                       dt=ref.dt, t_motion_end=ref.t_motion_end, t_final=ref.t[-1], window=(0.5, 1.0),
                       tip_travel=ref.tip_travel, torque_limit=(1.0, 0.5), diverged=False,
                       reduced_tip_deflection=None, modes=None, settling_band=band,
                       tip_past_target=None if e is None else (xy - target) @ e)


def _quintic(u):
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def test_rigid_arm_on_the_quintic_settles_into_the_absolute_band_in_closed_form():
    """The rigid tip (radius R = L1 + L2, pure joint-1 move by Theta) is within b of the target once
    the chord 2 R sin(d/2) <= b, d = Theta (1 - s(u)): the settling time is the root u* T."""
    spec = load_design(ROOT / "designs" / "lqg.toml")
    ref = build_reference(spec)
    R = sum(ref.lengths)
    Theta = ref.q[-1, 0] - ref.q[0, 0]
    T = ref.t_motion_end
    for band in (2e-3, 1e-2):
        m = _metrics(ref, ref.tip_xy, band=band)
        d = 2 * np.arcsin(band / (2 * R))
        u = brentq(lambda u: Theta * (1 - _quintic(u)) - d, 0.5, 1.0)
        assert m["settling_band_m"] == band
        assert m["settling_time_s"] == pytest.approx(u * T, abs=ref.dt)
        assert m["tip_position_error_final_m"] == pytest.approx(0.0, abs=1e-12)
        assert m["overshoot_m"] == 0.0                     # the rigid path never passes the target
    # the 2 mm band is reached later than the default 2 % band (27.9 mm here)
    default = _metrics(ref, ref.tip_xy)
    assert default["settling_band_m"] == pytest.approx(0.02 * ref.tip_travel)
    assert default["settling_time_s"] < _metrics(ref, ref.tip_xy, band=2e-3)["settling_time_s"]


def _line_reference(dt=1e-3, t_final=2.0, T=1.0, length=1.0):
    """A constructed reference: the rigid tip moves along x from 0 to ``length`` by the quintic."""
    t = np.arange(int(round(t_final / dt)) + 1) * dt
    s = _quintic(np.clip(t / T, 0.0, 1.0))
    xy = np.column_stack([length * s, np.zeros_like(t)])
    z = np.zeros((t.size, 2))
    return Reference(t=t, dt=dt, q=z, qd=z, tau_ff=z, tip_xy=xy, t_motion_end=T, tip_travel=length,
                     lengths=(0.5, 0.5))


def test_constructed_path_with_known_overshoot_final_error_and_settling():
    """The tip follows the reference, then passes the target by h sin(pi (t - 1)/0.5) over 1-1.5 s,
    then ramps to an offset c short of the target (1.5-1.6 s) and stays: overshoot h, final error c,
    settling into the band b when h sin(.) falls back below b: t = 1 + 0.5 (1 - asin(b/h)/pi)."""
    h, c, b = 3e-3, 0.7e-3, 2e-3
    ref = _line_reference()
    t = ref.t
    x = ref.tip_xy[:, 0].copy()
    bump = (t >= 1.0) & (t <= 1.5)
    x[bump] = 1.0 + h * np.sin(np.pi * (t[bump] - 1.0) / 0.5)
    ramp = (t > 1.5) & (t < 1.6)
    x[ramp] = 1.0 - c * (t[ramp] - 1.5) / 0.1
    x[t >= 1.6] = 1.0 - c
    xy = np.column_stack([x, np.zeros_like(x)])
    assert arrival_direction(ref) == pytest.approx([1.0, 0.0])
    m = _metrics(ref, xy, band=b)
    assert m["overshoot_m"] == pytest.approx(h, rel=1e-12)          # the peak is a sample (t = 1.25 s)
    assert m["tip_position_error_final_m"] == pytest.approx(c, rel=1e-12)
    assert m["settling_time_s"] == pytest.approx(1.0 + 0.5 * (1 - np.arcsin(b / h) / np.pi), abs=ref.dt)
    # the last 0.1 s only: an error before the window does not count
    x2 = x.copy()
    x2[t < 2.0 - FINAL_WINDOW_S - 0.01] += 0.05
    assert _metrics(ref, np.column_stack([x2, 0 * x2]), band=b)["tip_position_error_final_m"] == \
        pytest.approx(c, rel=1e-12)

    req = Requirements(settling_time=1.5, settling_band_mm=2.0, final_tip_error_mm=1.0, overshoot_mm=2.5)
    checks = {k["name"]: k for k in requirement_checks(req, m, diverged=False, reason="", modes=None,
                                                       stateful=False)}
    assert checks["final_tip_error_mm"]["value"] == pytest.approx(0.7) and checks["final_tip_error_mm"]["passed"]
    assert checks["overshoot_mm"]["value"] == pytest.approx(3.0) and not checks["overshoot_mm"]["passed"]
    assert checks["settling_time"]["passed"] and "band 2 mm" in checks["settling_time"]["note"]
    tight = replace(req, final_tip_error_mm=0.5, overshoot_mm=3.5, settling_time=1.3)
    checks = {k["name"]: k["passed"] for k in requirement_checks(tight, m, diverged=False, reason="", modes=None,
                                                                 stateful=False)}
    assert checks == {"no_divergence": True, "settling_time": False, "final_tip_error_mm": False, "overshoot_mm": True}


def test_a_run_that_does_not_complete_has_no_final_error_or_overshoot():
    ref = _line_reference()
    m = _metrics(ref, ref.tip_xy, band=2e-3)
    m_div = run_metrics(ref.t[:100], *(np.zeros(100),) * 2, *(np.zeros((100, 2)),) * 2, np.zeros((100, 2), bool),
                        np.zeros((100, 2)), tip_to_target=np.ones(100), dt=ref.dt, t_motion_end=1.0, t_final=2.0,
                        window=(0.5, 1.0), tip_travel=1.0, torque_limit=(1.0, 0.5), diverged=True,
                        reduced_tip_deflection=None, modes=None, settling_band=2e-3, tip_past_target=np.ones(100))
    assert m["tip_position_error_final_m"] == 0.0
    assert m_div["tip_position_error_final_m"] is None and m_div["overshoot_m"] is None
    checks = requirement_checks(Requirements(final_tip_error_mm=1.0, overshoot_mm=1.0), m_div, diverged=True,
                                reason="diverged", modes=None, stateful=False)
    assert [c["passed"] for c in checks] == [False, False, False]


def test_harness_reports_the_positioning_metrics_of_the_default_design():
    """On the full linear plant the default LQG's final error and overshoot are measured; the band
    of the design file is the one reported."""
    from flexctl.pipeline import reduce_for, synthesize
    from flexctl.verification import verify

    spec = load_design(ROOT / "designs" / "lqg.toml")
    spec = replace(spec, requirements=replace(spec.requirements, settling_band_mm=2.0, final_tip_error_mm=1.0,
                                              overshoot_mm=5.0))
    red = reduce_for(spec, CACHE)
    r = verify(spec, synthesize(spec, red, CACHE), "reduced", reduced=red)
    m = r.metrics
    assert m["settling_band_m"] == 2e-3
    d = np.linalg.norm(r.tip_xy - build_reference(spec).tip_xy[-1], axis=1)
    assert m["tip_position_error_final_m"] == pytest.approx(d[r.t >= r.t[-1] - 0.1 - 1e-12].max(), rel=1e-12)
    assert {c["name"] for c in r.checks} >= {"final_tip_error_mm", "overshoot_mm", "settling_time"}
