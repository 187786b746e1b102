"""Controller section: type, order, sample time, settings, gains or gamma, poles."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .._section import Cell, Figure, Heading, Paragraph, Section, Table
from ._generic import result_rows

if TYPE_CHECKING:
    from ...spec import DesignSpec
    from ...synthesis.controller import Controller
    from ...verification.robustness import RobustnessComparison

__all__ = ["section_controller", "plot_poles"]

MAX_MATRIX = 40        # largest matrix (rows x cols) shown cell by cell


#: controller info key -> what the page calls it (keys not listed: underscores read as spaces)
INFO_LABELS = {
    "K_norm": "regulator gain norm ||K||_2",
    "L_norm": "estimator gain norm ||L||_2",
    "riccati_residual": "Riccati equation residual (relative)",
    "integrators": "integrator states",
    "measurement_std": "measurement noise standard deviations (SI)",
    "gamma": "closed-loop H-infinity norm gamma (weighted, design model)",
    "gamma_lmi": "gamma of the LMI solution",
    "gamma_design": "design level gamma (optimum plus backoff)",
    "backoff": "backoff over the optimal gamma (fraction)",
    "w_peak_rad_s": "frequency of the gamma peak (rad/s)",
    "cond_X": "condition number of the Riccati solution X",
    "cond_Y": "condition number of the Riccati solution Y",
    "cond_I_minus_XY": "condition number of I - XY",
    "lmi_margin": "LMI margin",
    "method": "LMI formulation",
    "solver": "SDP solver",
    "status": "solver status",
    "n_sdp": "semidefinite programs solved",
    "lmi_coordinates": "state coordinates of the LMI",
    "rebuilt_from": "controller rebuilt from",
    "gamma_lmi_consistent": "LMI gamma consistent with the closed loop",
    "generalized_plant_states": "generalized plant states",
    "min_damping_design": "least closed-loop damping ratio on the design model",
    "uncertainty": "error W3 bounds",
    "error_T_outside": "largest |E T| outside the W3 band",
    "error_T_outside_hz": "at (Hz)",
    "feedforward_prefilter": "feed-forward prefilter",
    "horizon": "prediction horizon (samples)",
}
#: info keys shown elsewhere on the page (header rows, the pole table, the certificate figure)
_NOT_IN_SUMMARY = ("order", "pole_domain", "variant", "certificate", "w3T_hinf", "w3T_peak_hz",
                   "robust_stability_certified")
KIND_NAMES = {"lqg": "LQG", "hinf": "H-infinity", "mpc": "MPC"}


def _label(key: str) -> str:
    return INFO_LABELS.get(key, key.replace("_", " "))


def _pole_arrays(info: Mapping[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for k, v in info.items():
        if "pole" in k and isinstance(v, (np.ndarray, list, tuple)) and np.ndim(v) == 1 and len(v) \
                and not isinstance(v[0], str):
            out[k] = np.asarray(v, complex)
    return out


def _pole_dt(domain: str, dt: float) -> float | None:
    """The sample time of a discrete pole set (its domain text starts with ``z``), None for ``s``."""
    return dt if domain.strip().lower().startswith("z") else None


def plot_poles(poles: Mapping[str, np.ndarray], domain: str, dt: float | None = None) -> bytes:
    """Pole map of the named pole sets in damping-vs-frequency coordinates (a discrete set by its
    continuous equivalent ``log(z)/dt``)."""
    from ..figures import mode_map_sets, plot_mode_map

    sets = mode_map_sets({k.replace("_", " "): p for k, p in poles.items()}, dt)
    where = "discrete, shown as s = ln(z)/dt" if dt is not None else "continuous"
    return plot_mode_map(sets, f"Poles on the design model ({where})", nyquist_hz=0.5 / dt if dt else None)


def _pole_table(poles: Mapping[str, np.ndarray], dt: float | None) -> Table:
    """Every pole as natural frequency (Hz) and damping, least damped first, one per conjugate pair."""
    from ..figures import continuous_equivalent

    rows, deadbeat = [], 0
    for name, p in poles.items():
        p = np.asarray(p, complex)
        if dt is not None:              # z = 0: gone after one sample, no continuous equivalent
            deadbeat += int(np.count_nonzero(p == 0))
            p = p[p != 0]
        s = continuous_equivalent(p, dt)
        for z, si in zip(p, s):
            if si.imag < -1e-12 * max(abs(si), 1.0):
                continue
            mag = abs(si)
            rows.append((name.replace("_", " "), float(mag / (2 * np.pi)), float(-si.real / mag) if mag else 1.0,
                         float(abs(z)) if dt is not None else float(si.real)))
    rows.sort(key=lambda r: (r[2], r[1]))
    last = "|z|" if dt is not None else "Re s (1/s)"
    least = rows[0] if rows else None
    summary = "Poles on the design model as frequency and damping" + (
        f": least damped {least[2]:.3g} at {least[1]:.4g} Hz ({least[0]})" if least else "")
    beat = (f"; not listed: {deadbeat} pole{'s' if deadbeat > 1 else ''} at z = 0 (deadbeat, no continuous "
            "equivalent)" if deadbeat else "")
    return Table(("pole set", "natural frequency (Hz)", "damping ratio", last), tuple(rows),
                 "Poles on the design model, least damped first (one per conjugate pair"
                 + ("; s = ln(z)/dt, principal branch" if dt is not None else "") + beat + ")",
                 "controller-poles", ".5g", summary=summary)


def _certificate_blocks(info: Mapping[str, Any]) -> list[Any]:
    """The H-infinity robust-stability certificate: the W3 figure and one sentence reading it."""
    if info.get("w3T_hinf") is None and "w3_curve" not in info:
        return []
    from ..figures import plot_w3

    cert = str(info.get("certificate", "||W3 T||"))
    val = info.get("w3T_hinf")
    peak = info.get("w3T_peak_hz")
    n = int(info.get("w3_plant_count", 1))          # full plants whose error W3 bounds
    blocks: list[Any] = [Heading("Robust stability: the model error and its bound W3")]
    if "w3_curve" in info:
        against = ("the full plant" if n == 1 else
                   f"{n} full plants (the nominal arm and the {n - 1} scenarios of the uncertainty set; "
                   "their envelope, the largest error at each frequency)")
        blocks.append(Figure("w3", plot_w3(info["w3_curve"], cert, val, peak, str(info.get("uncertainty", ""))),
                             f"Left: the error of the design model against {against}, measured, and the bound W3 "
                             "fitted over it; right: the certificate, the H-infinity norm of W3 times the closed-loop "
                             "map it multiplies (robust stability when below 1)."))
    if val is not None:
        ok = bool(info.get("robust_stability_certified", val < 1))
        blocks.append(Paragraph(
            f"Reading the certificate: {cert}_inf = {val:.3g}" + (f" (peak at {peak:.3g} Hz)" if peak else "")
            + (": below 1, so by the small-gain theorem the loop stays stable for every model error within W3, "
               + ("which covers the measured error of the truncated modes." if n == 1 else
                  f"which covers the measured errors of the {n} full plants it was fitted to (the nominal arm "
                  "and the scenarios of the uncertainty set).") if ok else
               ": not below 1, so the small-gain theorem gives no guarantee; stability on the full plant rests on "
               "the eigenvalue check of the verification only.")))
    return blocks


def section_controller(ctrl: Controller, spec: DesignSpec, margins_note: str = "",
                       robustness: RobustnessComparison | None = None) -> Section:
    """The synthesized :class:`~flexctl.synthesis.controller.Controller`.

    ``margins_note``: why the margins are missing ('' when shown).
    ``robustness``: :class:`flexctl.verification.robustness.RobustnessComparison` (or None): the
    reduced-vs-full table of margins (and, for H-infinity, closed-loop norms).
    """
    info = dict(ctrl.info)
    settings = dict(ctrl.settings)
    scalar_info = {k: v for k, v in info.items() if not isinstance(v, (np.ndarray, list, tuple, Mapping))}
    # wall times are shown in the run section only (the rest of the page is deterministic)
    shown = {_label(k): v for k, v in scalar_info.items()
             if not k.endswith("time_s") and k not in _NOT_IN_SUMMARY and k not in settings}
    for k in ("integrators", "measurement_std"):
        if isinstance(info.get(k), (list, tuple, np.ndarray)) and len(info[k]):
            shown[_label(k)] = [float(x) for x in info[k]] if k != "integrators" else [str(x) for x in info[k]]
    rows, _ = result_rows(shown)
    _, info_metrics = result_rows(scalar_info)
    name = KIND_NAMES.get(ctrl.kind, ctrl.kind)
    head = [("type", name + (f" ({settings['variant']})" if "variant" in settings else "")),
            ("sample time (s)", float(ctrl.dt)), ("order (states)", int(ctrl.order)),
            ("measurements", ", ".join(ctrl.measurements)),
            ("design model states", int(ctrl.design_model.nstates))]
    set_rows, set_metrics = result_rows(settings)
    red_sc = bool(getattr(getattr(spec, "reduction", None), "static_correction", False))
    set_rows = [(k, Cell("false", "false (the design model carries it: [reduction] static_correction = true)", "")
                 if k == "static_correction" and v == "false" and red_sc else v) for k, v in set_rows]
    blocks: list[Any] = [
        Paragraph(f"{name} controller designed on the {ctrl.design_model.nstates}-state reduced model"
                  + (" (with the truncated modes' static compliance as a feedthrough: [reduction] static_correction)"
                     if red_sc else "") + f", run sampled-data at {1.0 / ctrl.dt:g} Hz."),
        Table(("quantity", "value"), tuple(head + rows), "Controller summary", "controller-summary", collapse=False),
        Table(("setting", "value"), tuple(set_rows), f"[{ctrl.kind}] settings as designed", "controller-settings",
              summary=f"[{ctrl.kind}] settings as designed"),
    ]
    metrics: dict[str, Any] = {"kind": ctrl.kind, "dt": float(ctrl.dt), "order": int(ctrl.order),
                               "measurements": list(ctrl.measurements), **info_metrics,
                               "settings": set_metrics}
    for k, v in info.items():
        a = np.asarray(v) if isinstance(v, (np.ndarray, list, tuple)) else None
        if a is None or a.ndim != 2 or a.size > MAX_MATRIX or not np.isrealobj(a):
            continue
        cols = ("row", *[str(j + 1) for j in range(a.shape[1])])
        what = {"K": "regulator gain K (N m per state unit)", "L": "estimator gain L"}.get(k, _label(k))
        blocks.append(Table(cols, tuple((i + 1, *map(float, a[i])) for i in range(a.shape[0])),
                            f"{what}, {a.shape[0]} x {a.shape[1]}", f"controller-{k}", ".4g"))
        metrics[k] = a.tolist()
    blocks += _certificate_blocks(info)
    if margins_note:
        blocks.append(Paragraph(f"Loop margins {margins_note}."))
    if robustness is not None:
        from .robustness import robustness_blocks

        rb, metrics["robustness"] = robustness_blocks(robustness)
        blocks.append(Heading("Margins: reduced design model against the full plant"))
        blocks.extend(rb)
    poles = _pole_arrays(info)
    domain = str(info.get("pole_domain", "s"))
    dt = _pole_dt(domain, float(ctrl.dt))
    for k, p in poles.items():
        metrics[k] = p                     # JSON: one [real, imag] pair per pole (flexctl._json)
    if poles:
        blocks.append(Heading("Poles on the design model"))
        blocks.append(Figure("poles", plot_poles(poles, domain, dt),
                             "Poles on the design model: damping ratio against natural frequency"
                             + (" (discrete poles by s = ln(z)/dt; dashed: the Nyquist frequency)" if dt else "")
                             + "; the lower a pole, the less damped."))
        blocks.append(_pole_table(poles, dt))
    return Section("synthesis", "Controller", "ok", tuple(blocks), metrics)
