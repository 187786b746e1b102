"""Metrics of one closed-loop run and the requirement checks.

Definitions (SI; the report shows mm and degrees, labelled)
-----------------------------------------------------------
* tip tracking error: the transverse deviation of the tip from the rigid reference
  tip (linear plants: ``tip - tip_ref`` in the small-displacement coordinate;
  nonlinear: the component of ``tip_xy - tip_xy_ref`` normal to the rigid link 2),
  RMS and max over the whole run;
* residual vibration: peak ``|tip_deflection|`` over ``[T + w0, T + w1]``, T the end
  of the motion and ``(w0, w1)`` ``requirements.residual_window``;
* settling time (the classical point-to-point definition): time from the start
  of the motion (t = 0) from which the tip's distance to its final target (the rigid
  tip at the end of the maneuver) stays within the settling band (below);
  ``None`` when it has not settled by the end of the run.  A rigid arm following the
  quintic exactly settles at 0.865 s of a 1 s move into the 2 % band (seed arm), so the figure measures
  lag and overshoot of the whole arm, not only the residual vibration;
* settling band: ``requirements.settling_band_mm`` when given (an absolute band, the
  positioning engineer's tolerance), else 2 % of the rigid tip's path length;
* final tip error: ``|tip error|`` at the last sample (a slow closed-loop pole or a
  steady-state offset shows here); the final tip position error
  (``final_tip_error_mm``) is the largest distance of the tip to its final target over
  the last :data:`FINAL_WINDOW_S` of the run;
* overshoot: the largest distance the tip goes past its final target along the path,
  ``max(0, max_t (tip(t) - target) . e)`` with ``e`` the unit direction in which the
  rigid tip arrives at the target;
* torques: peak and RMS of the applied (saturated) total torque per joint, peak of
  the commanded ``tau_ff + u``, peak / limit, time spent saturated;
* discrepancy: max ``|tip_deflection - tip_deflection_reduced|`` over the common
  samples: the spillover of the truncated modes.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:                       # the report and the CLI read value_text without python-control
    from .modes import ClosedLoopModes

__all__ = ["run_metrics", "requirement_checks", "settling_time", "check_margin", "value_text", "FINAL_WINDOW_S",
           "LOWER_BOUND_CHECKS", "NO_MARGIN_CHECKS"]

#: length (s) of the end of the run over which the final tip position error is taken
FINAL_WINDOW_S = 0.1


def settling_time(t: np.ndarray, err: np.ndarray, t0: float, band: float) -> float | None:
    """Time after ``t0`` from which ``|err| <= band`` holds to the end (s); None if not settled.

    0 when ``|err| <= band`` already holds at every sample from ``t0`` on.
    """
    after = t >= t0 - 1e-12
    out = np.flatnonzero(after & (np.abs(err) > band))
    if out.size == 0:
        return 0.0
    last = out[-1]
    if last == t.shape[0] - 1:
        return None
    return float(t[last + 1] - t0)


def run_metrics(t: np.ndarray, tip_error: np.ndarray, tip_deflection: np.ndarray, tau: np.ndarray,
                tau_cmd: np.ndarray, saturated: np.ndarray, joint_error: np.ndarray, *,
                tip_to_target: np.ndarray, dt: float,
                t_motion_end: float, t_final: float, window: tuple[float, float], tip_travel: float,
                torque_limit: tuple[float, float], diverged: bool, reduced_tip_deflection: np.ndarray | None,
                modes: ClosedLoopModes | None, settling_band: float | None = None,
                tip_past_target: np.ndarray | None = None) -> dict:
    """The JSON-ready metrics of one run (module docstring); arrays of shape (n,) or (n, 2).

    ``tip_to_target`` (m, shape (n,)) is the distance of the tip to its final target (the
    rigid tip at the end of the maneuver), the settling time's signal.  ``settling_band``
    (m) is the absolute settling band (default 2 % of ``tip_travel``); ``tip_past_target``
    (m, shape (n,)) the tip's signed position past the target along the arrival direction
    (the overshoot's signal; None: overshoot not measured).
    """
    lim = np.asarray(torque_limit, float)
    complete = not diverged and t.shape[0] > 0 and t[-1] >= t_final - 0.5 * dt
    w0, w1 = t_motion_end + window[0], t_motion_end + window[1]
    inwin = (t >= w0 - 1e-12) & (t <= w1 + 1e-12)
    residual = float(np.max(np.abs(tip_deflection[inwin]))) if complete and inwin.any() else None
    band = 0.02 * tip_travel if settling_band is None else float(settling_band)
    settle = settling_time(t, tip_to_target, 0.0, band) if complete else None
    final = t >= t_final - FINAL_WINDOW_S - 1e-12
    final_err = float(np.max(tip_to_target[final])) if complete and final.any() else None
    overshoot = (float(max(0.0, np.max(tip_past_target))) if complete and tip_past_target is not None
                 and tip_past_target.size else None)
    peak = np.max(np.abs(tau), axis=0)
    m = {
        "samples": int(t.shape[0]),
        "t_end_s": float(t[-1]) if t.size else 0.0,
        "complete": bool(complete),
        "tip_error_rms_m": float(np.sqrt(np.mean(tip_error**2))),
        "tip_error_max_m": float(np.max(np.abs(tip_error))),
        "tip_deflection_max_m": float(np.max(np.abs(tip_deflection))),
        "residual_vibration_m": residual,
        "residual_window_s": [w0, w1],
        "settling_time_s": settle,
        "settling_band_m": band,
        "tip_error_final_m": float(abs(tip_error[-1])) if t.size else None,
        "tip_position_error_final_m": final_err,
        "overshoot_m": overshoot,
        "joint_error_max_rad": np.max(np.abs(joint_error), axis=0),
        "joint_error_final_rad": np.abs(joint_error[-1]),
        "torque_peak_Nm": peak,
        "torque_rms_Nm": np.sqrt(np.mean(tau**2, axis=0)),
        "torque_command_peak_Nm": np.max(np.abs(tau_cmd), axis=0),
        "torque_limit_Nm": lim,
        "torque_peak_fraction": peak / lim,
        "saturation_time_s": saturated.sum(axis=0) * dt,
    }
    if reduced_tip_deflection is not None:
        k = min(reduced_tip_deflection.shape[0], tip_deflection.shape[0])
        m["discrepancy_tip_deflection_m"] = float(np.max(np.abs(tip_deflection[:k] - reduced_tip_deflection[:k])))
    if modes is not None:
        m["closed_loop"] = modes.summary()
    return m


def requirement_checks(req, metrics: dict, *, diverged: bool, reason: str, modes: ClosedLoopModes | None,
                       stateful: bool) -> list[dict]:
    """One check per requirement of the design file, plus stability and divergence.

    Each: ``{name, value, limit, unit, passed}``, ``name`` the requirement's key as the design
    file's ``[requirements]`` table writes it (:data:`flexctl.spec.REQUIREMENT_TEXT`), or
    ``no_divergence`` / ``closed_loop_stable`` for the run checks
    (:data:`flexctl.spec.RUN_CHECK_TEXT`).  ``value`` is ``None`` when it could not be measured
    (a run that diverged or a controller without an LTI form); then ``passed`` is False.
    """
    checks: list[dict] = []

    def add(name: str, value, limit, unit: str, ok: bool | None, note: str = "") -> None:
        c = {"name": name, "value": value, "limit": limit, "unit": unit,
             "passed": bool(ok) if value is not None and ok is not None else False}
        if note:
            c["note"] = note
        checks.append(c)

    add("no_divergence", 0.0 if not diverged else 1.0, 0.0, "", not diverged, reason)
    if modes is not None:
        bad = modes.unstable()
        add("closed_loop_stable", modes.spectral_radius, 1.0, "|z|", modes.stable,
            "unstable: " + "; ".join(f"{u['origin']} |z| = {u['abs_z']:.4g}" for u in bad) if bad else "")
    if req.residual_vibration_mm is not None:
        v = metrics["residual_vibration_m"]
        add("residual_vibration_mm", None if v is None else 1e3 * v, req.residual_vibration_mm, "mm",
            v is not None and 1e3 * v <= req.residual_vibration_mm)
    if req.settling_time is not None:
        v = metrics["settling_time_s"]
        band = metrics["settling_band_m"]
        add("settling_time", v, req.settling_time, "s", v is not None and v <= req.settling_time,
            (f"band {1e3 * band:.4g} mm" if req.settling_band_mm is not None else "")
            if v is not None else "not settled by the end of the run")
    if req.final_tip_error_mm is not None:
        v = metrics.get("tip_position_error_final_m")
        add("final_tip_error_mm", None if v is None else 1e3 * v, req.final_tip_error_mm, "mm",
            v is not None and 1e3 * v <= req.final_tip_error_mm,
            f"largest distance to the target over the last {FINAL_WINDOW_S:g} s" if v is not None
            else "run not complete")
    if req.overshoot_mm is not None:
        v = metrics.get("overshoot_m")
        add("overshoot_mm", None if v is None else 1e3 * v, req.overshoot_mm, "mm",
            v is not None and 1e3 * v <= req.overshoot_mm, "" if v is not None else "not measured")
    if req.min_damping is not None:
        if modes is None:
            add("min_damping", None, req.min_damping, "1", None,
                "no linear closed loop (stateful controller)" if stateful else "not computed")
        else:
            least = modes.least_damped(1)
            add("min_damping", modes.min_damping, req.min_damping, "1", modes.min_damping >= req.min_damping,
                f"least damped: {least[0]['origin']}" if least else "")
    if req.max_torque_fraction is not None:
        v = float(np.max(metrics["torque_command_peak_Nm"] / metrics["torque_limit_Nm"]))
        add("max_torque_fraction", v, req.max_torque_fraction, "1", v <= req.max_torque_fraction,
            "peak commanded |tau_ff + u| / limit")
    if req.max_tip_error_mm is not None:
        v = 1e3 * metrics["tip_error_max_m"]
        add("max_tip_error_mm", v, req.max_tip_error_mm, "mm", v <= req.max_tip_error_mm)
    return checks


def value_text(value: float, limit: float, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits, or as many more as it takes for the text to read
    on the same side of the limit (``limit`` as ``:g`` prints it) as the value is, and not as the limit
    unless the two are equal: a value that misses its limit by less than the last printed digit does
    not print as the limit, nor past it.

    Examples
    --------
    >>> from flexctl.verification.metrics import value_text
    >>> value_text(0.4999, 0.5), value_text(0.0009999999, 0.001), value_text(0.001, 0.001)
    ('0.4999', '0.0009999999', '0.001')
    >>> value_text(0.499951, 0.499952), value_text(0.4, 0.5, 20)
    ('0.49995', '0.4')
    """
    shown = float(f"{limit:g}")
    for d in range(max(int(digits), 1), 18):
        text = f"{value + 0.0:.{d}g}"
        t = float(text)
        if value == shown or (t != shown and (t > shown) == (value > shown)):
            return text
    return repr(float(value))


#: requirement checks whose value must stay above the limit (the others: below)
LOWER_BOUND_CHECKS = frozenset({"min_damping"})
#: checks without a meaningful margin
NO_MARGIN_CHECKS = frozenset({"no_divergence"})


def check_margin(name: str, value: float | None, limit: float) -> float | None:
    """Normalized margin of a requirement check: >= 0 passes, < 0 fails.

    ``1 - value/limit`` for an upper bound, ``value/limit - 1`` for a lower bound
    (``value`` itself when the lower bound is 0); ``None`` when the value was not measured.

    Examples
    --------
    >>> from flexctl.verification.metrics import check_margin
    >>> check_margin("residual_vibration_mm", 0.25, 0.5), check_margin("min_damping", 0.003, 0.001)
    (0.5, 2.0)
    """
    if value is None or name in NO_MARGIN_CHECKS:
        return None
    if name in LOWER_BOUND_CHECKS:
        return value / limit - 1.0 if limit > 0 else value
    return 1.0 - value / limit if limit > 0 else -value
