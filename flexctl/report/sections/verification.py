"""Verification sections: time responses on each plant, closed-loop modes, requirements table.

:func:`run_verification` is the report's adapter to :mod:`flexctl.verification` (one
call per plant so the progress bar moves); :func:`section_verification` and
:func:`section_requirements_from` only read the :class:`VerificationResult` objects.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Mapping

import numpy as np

from .._mpl import figure, legend_outside, to_png
from .._section import Cell, Figure, Heading, Paragraph, Section, Table, skipped_section
from ..figures import PLANT_STYLE as _STYLE, plot_key_response
from .requirements import PLANT_LABEL, PLANTS, RequirementCheck, check_text, section_requirements

if TYPE_CHECKING:
    from ...spec import DesignSpec
    from ...synthesis.controller import Controller

__all__ = ["run_verification", "section_verification", "section_requirements_from", "design_summary", "solve_times",
           "plot_time_responses"]



# ----------------------------------------------------------------------------- adapter
def run_verification(ctx: Any) -> tuple[Any, list]:
    """Run the harness on every plant and build the verification and requirements sections.

    Without a controller (synthesis failed or skipped) the requirements table lists each
    requirement as not verified.
    """
    from ... import verification
    from ...plant import full_plant
    from ...verification.harness import linear_form

    spec = ctx.spec
    ctrl = ctx.results.get("synthesis")
    if ctrl is None:
        sec = skipped_section("verification", "Verification", ["synthesis"])
        return None, [sec, section_requirements(spec.requirements, None, "no controller was synthesized.")]
    reduced = ctx.design_model()
    bar = ctx.bar
    errors: dict[str, str] = {}

    # the eigen-analysis needs an LTI form: the controller's, or a stateful MPC's documented
    # linear equivalent (what it is while no bound is active; docs/CONTRACTS.md)
    lti_ctrl = linear_form(ctrl)

    def compute() -> dict[str, Any]:
        ref = verification.build_reference(spec)
        modal = ctx.models.modal(spec.arm)
        out: dict[str, Any] = {}
        modes = None
        for plant in PLANTS:
            try:
                if plant != "reduced" and modes is None and lti_ctrl is not None:
                    # shared by the linear and nonlinear runs, as verify_all does
                    modes = verification.closed_loop_modes(lti_ctrl, full_plant(modal, lti_ctrl.measurements))
                model = ctx.models.nonlinear(spec.arm) if plant == "nonlinear" else None
                out[plant] = verification.verify(spec, ctrl, plant, reduced=reduced, modal=modal,
                                                 baseline=out.get("reduced"),
                                                 modes=None if plant == "reduced" else modes, reference=ref,
                                                 model=model)
            except KeyboardInterrupt:
                raise
            except Exception as exc:       # the other plants still run; the report shows the error
                errors[plant] = f"{type(exc).__name__}: {exc}".splitlines()[0]
            if bar is not None:
                bar.advance(note=f"{plant} {'failed' if plant in errors else 'done'}")
        return out

    from ...pipeline import synthesize

    key = ctx.spec_key()
    # a run with a failed plant is not kept; the key holds the code of the runs and of the controller
    results, hit = ctx.cache.get_or_compute("verification", key, compute, (compute, synthesize),
                                            keep=lambda _: not errors)
    if hit:
        ctx.mark_hit("verification")
    if not results:
        from .._section import error_section

        exc = RuntimeError("; ".join(f"{p}: {e}" for p, e in errors.items()))
        return None, [error_section("verification", "Verification", exc),
                      section_requirements(spec.requirements, None, f"every plant failed ({exc}).")]
    note = linear_form_note(ctrl) if ctrl.lti is None and lti_ctrl is not None else ""
    motion, motion_note = arm_motion(ctx, key, results, (compute, synthesize))
    return results, [section_verification(results, spec, errors, note, motion, motion_note),
                     section_requirements_from(results, spec, errors)]


#: what the eigen-analysis reads for an MPC, run as a stateful runtime
_MPC_NOTE = ("Closed-loop eigenvalues and damping are those of the MPC's unconstrained linear equivalent "
             "(estimator + LQR with Riccati terminal cost), exact while no bound or soft constraint is active.")
#: ... and for an LTI controller run behind the quasi-static feed-forward prefilter, by controller kind
_PREFILTERED = {"hinf": ("H-infinity feedback K", "K's"), "lqg": ("LQG controller", "the LQG's")}


def linear_form_note(ctrl: Controller) -> str:
    """One sentence on which linear loop the closed-loop eigenvalues describe (stateful runtimes)."""
    if ctrl.feedforward_compliance is not None:
        what, whose = _PREFILTERED.get(ctrl.kind, (f"{ctrl.kind} controller", "the controller's"))
        return (f"Closed-loop eigenvalues and damping are those of the {what} alone: the quasi-static "
                f"feed-forward prefilter acts on the reference, outside the loop, so the loop's modes are exactly "
                f"{whose}.")
    if ctrl.kind == "mpc":
        return _MPC_NOTE
    return f"Closed-loop eigenvalues and damping are those of the {ctrl.kind} controller's documented linear equivalent."


def arm_motion(ctx: Any, key: Any, results: Mapping[str, Any], code: Any) -> tuple[Any, str]:
    """``((motion, filmstrip PNG, animation GIF) or None, why not)`` of the nonlinear run, cached
    with the verification's inputs, the code of the runs (``code``) and the source of the drawing code."""
    nl = results.get("nonlinear")
    if nl is None:
        return None, "no run on the full nonlinear plant"
    if nl.t.size < 2:
        return None, "the nonlinear run stopped at its first sample"
    from .. import figures_arm

    def compute() -> tuple[Any, bytes, bytes]:
        m = figures_arm.arm_motion(ctx.spec, nl)
        return m, figures_arm.plot_filmstrip(m), figures_arm.animate_motion(m)
    try:
        return ctx.cached("arm-motion", key, compute, (compute, *code)), ""
    except Exception as exc:        # the pictures are an extra: say why they are missing
        return None, f"{type(exc).__name__}: {exc}".splitlines()[0]


# ----------------------------------------------------------------------------- figures
def plot_time_responses(results: Mapping[str, Any], what: str) -> bytes:
    """One time-response figure drawn from the results of every plant (legend beside the axes).

    ``what``: ``tip_deflection`` (mm, residual window shaded), ``tip_error`` (mm),
    ``joints`` (deg, with reference), ``torques`` (N m, with limits), ``tip_path`` (x-y, m).
    """
    any_r = next(iter(results.values()))
    if what == "tip_path":
        with figure(width=6.4, height=4.6) as (fig, ax):
            ax.plot(any_r.tip_xy_ref[:, 0], any_r.tip_xy_ref[:, 1], "k-", lw=0.8, label="rigid reference")
            for p, r in results.items():
                ax.plot(r.tip_xy[:, 0], r.tip_xy[:, 1], label=PLANT_LABEL[p], **_STYLE[p])
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.set_title("Tip position in the plane")
            legend_outside(ax)
            return to_png(fig)
    rows = 2 if what in ("joints", "torques") else 1
    with figure(rows, 1, width=7.6, height=2.6 * rows + 0.6, sharex=True) as (fig, axes):
        axes = np.atleast_1d(axes)
        if what == "tip_deflection":
            ax = axes[0]
            for p, r in results.items():
                ax.plot(r.t, 1e3 * r.tip_deflection, label=PLANT_LABEL[p], **_STYLE[p])
            w = any_r.metrics.get("residual_window_s")
            if w:
                ax.axvspan(w[0], w[1], color="0.85", label="residual window")
            ax.set_ylabel("tip deflection (mm)")
            ax.set_title("Elastic tip deflection of link 2")
        elif what == "tip_error":
            ax = axes[0]
            for p, r in results.items():
                ax.plot(r.t, 1e3 * r.tip_error, label=PLANT_LABEL[p], **_STYLE[p])
            for p, r in results.items():
                ts = r.metrics.get("settling_time_s")
                if ts is not None:
                    ax.axvline(ts, color=_STYLE[p].get("color", "k"), lw=0.7, ls="-.",
                               label=f"settling, {PLANT_LABEL[p]}")
            ax.set_ylabel("tip tracking error (mm)")
            ax.set_title("Transverse tip tracking error")
        elif what == "joints":
            for j, (ax, name) in enumerate(zip(axes, ("joint 1 angle theta1", "joint 2 angle alpha (relative)"))):
                ax.plot(any_r.t, np.degrees(any_r.theta_ref[:, j]), "k-", lw=0.8, label="reference")
                for p, r in results.items():
                    ax.plot(r.t, np.degrees(r.theta[:, j]), label=PLANT_LABEL[p], **_STYLE[p])
                ax.set_ylabel(f"{name} (deg)")
            axes[0].set_title("Joint angles")
        elif what == "torques":
            for j, ax in enumerate(axes):
                lim = any_r.torque_limit[j]
                ax.plot(any_r.t, any_r.tau_ff[:, j], "k-", lw=0.8, label="feed-forward")
                for p, r in results.items():
                    ax.plot(r.t, r.tau[:, j], label=f"applied, {PLANT_LABEL[p]}", **_STYLE[p])
                for sgn in (1, -1):
                    ax.axhline(sgn * lim, color="0.3", lw=0.8, ls="-.", label="torque limit" if sgn > 0 else None)
                ax.set_ylabel(f"joint {j + 1} torque (N m)")
            axes[0].set_title("Joint torques")
        else:
            raise ValueError(f"what={what!r}: must be one of tip_deflection, tip_error, joints, torques, tip_path")
        axes[-1].set_xlabel("time from the start of the motion (s)")
        legend_outside(axes[0])
        return to_png(fig)

# ----------------------------------------------------------------------------- sections
def _vec(v: Any, j: int) -> float | None:
    if v is None:
        return None
    a = np.asarray(v, float)
    return float(a[j]) if a.ndim else float(a)


def _mm(v: Any) -> float | None:
    return None if v is None else 1e3 * float(v)


def _metric_rows(results: Mapping[str, Any]) -> list[tuple]:
    m = {p: r.metrics for p, r in results.items()}

    def cell(get: Callable[[dict], Any], x: dict) -> Any:
        try:
            return get(x)
        except (KeyError, IndexError, TypeError):     # a metric this harness does not report
            return None

    def row(label: str, get: Callable[[dict], Any]) -> tuple:
        return (label, *[cell(get, m[p]) if p in m else None for p in PLANTS])

    rows = [
        row("run complete", lambda x: "yes" if x["complete"] else "no"),
        row("simulated time (s)", lambda x: x["t_end_s"]),
        row("tip tracking error, RMS (mm)", lambda x: _mm(x["tip_error_rms_m"])),
        row("tip tracking error, max (mm)", lambda x: _mm(x["tip_error_max_m"])),
        row("tip deflection, max (mm)", lambda x: _mm(x["tip_deflection_max_m"])),
        row("residual vibration (mm)", lambda x: _mm(x["residual_vibration_m"])),
        row("settling time into the settling band, from the start of the motion (s)", lambda x: x["settling_time_s"]),
        row("tip tracking error at the end of the run (mm)", lambda x: _mm(x.get("tip_error_final_m"))),
        row("settling band (mm)", lambda x: _mm(x["settling_band_m"])),
    ]
    for j in range(2):
        rows += [
            row(f"joint {j + 1} error, max (deg)", lambda x, j=j: np.degrees(_vec(x["joint_error_max_rad"], j))),
            row(f"tau{j + 1} peak applied (N m)", lambda x, j=j: _vec(x["torque_peak_Nm"], j)),
            row(f"tau{j + 1} peak commanded (N m)", lambda x, j=j: _vec(x["torque_command_peak_Nm"], j)),
            row(f"tau{j + 1} RMS (N m)", lambda x, j=j: _vec(x["torque_rms_Nm"], j)),
            row(f"tau{j + 1} limit (N m)", lambda x, j=j: _vec(x["torque_limit_Nm"], j)),
            row(f"tau{j + 1} time saturated (s)", lambda x, j=j: _vec(x["saturation_time_s"], j)),
        ]
    rows.append(row("max |tip deflection - reduced| (mm): spillover",
                    lambda x: _mm(x.get("discrepancy_tip_deflection_m"))))
    rows.append(row("closed-loop spectral radius |z|",
                    lambda x: x["closed_loop"]["spectral_radius"] if "closed_loop" in x else None))
    rows.append(row("least closed-loop damping ratio",
                    lambda x: x["closed_loop"]["min_damping"] if "closed_loop" in x else None))
    return rows


def _solve_times(obj: Any, found: list[float]) -> list[float]:
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            if k == "solve_time" and isinstance(v, Mapping) and isinstance(v.get("max_s"), (int, float)):
                found.append(float(v["max_s"]))
            else:
                _solve_times(v, found)
    return found


def solve_times(results: Mapping[str, Any] | None) -> dict[str, float]:
    """Largest per-sample controller solve time (s) reported by each plant's run (stateful
    controllers whose runtime reports ``statistics()``; empty otherwise)."""
    out = {}
    for p, r in (results or {}).items():
        found = _solve_times({"m": r.metrics, "i": r.info}, [])
        if found:
            out[p] = max(found)
    return out


def _wrap_phase(x: float) -> float:
    return (x + np.pi) % (2 * np.pi) - np.pi


def modes_table(cl: Mapping[str, Any], dt: float) -> tuple[Paragraph, Table]:
    """The least-damped closed-loop modes as a control engineer reads them: frequency (Hz) and
    damping ratio of the continuous equivalent, sorted by damping, aliased modes flagged."""
    nyq = 0.5 / dt
    rows = []
    for d in sorted(cl["least_damped"], key=lambda d: d["damping"]):
        f = d["frequency_hz"]
        if f > nyq:
            alias = abs(_wrap_phase(d["s_imag"] * dt)) / (2 * np.pi * dt)
            flag = Cell(True, f"aliased: above the {nyq:g} Hz Nyquist frequency, sampled as {alias:.4g} Hz", "never")
        else:
            flag = Cell(False, "no", "")
        rows.append((d["origin"], f, d["damping"], d["s_real"], d["abs_z"], flag))
    text = (f"Closed-loop eigenvalues of controller + full linear plant ({cl['plant_states']} plant and "
            f"{cl['controller_states']} controller states), the discrete loop at {1 / dt:g} Hz: spectral radius "
            f"{cl['spectral_radius']:.6g}, {'stable' if cl['stable'] else 'UNSTABLE'}.  Frequency and damping are "
            f"those of the continuous equivalent s = ln(z)/dt on the branch of the plant mode that dominates the "
            f"eigenvector: a mode above the {nyq:g} Hz Nyquist frequency keeps its physical frequency and damping "
            "(the principal branch would fold it below Nyquist and overstate its damping) and is flagged aliased, "
            "with the frequency the sampled loop sees.")
    table = Table(("dominant mode", "frequency (Hz)", "damping ratio", "Re s (1/s)", "|z|", "aliased"),
                  tuple(rows), f"The {len(rows)} least-damped closed-loop modes, full linear plant, by damping",
                  "closed-loop-modes", ".5g")
    return Paragraph(text), table


def section_verification(results: Mapping[str, Any], spec: DesignSpec, errors: Mapping[str, str] | None = None,
                         note: str = "", motion: Any = None, motion_note: str = "") -> Section:
    """Time responses and metrics of the closed loop on every plant (VerificationResult objects).

    ``errors``: plant -> message, for plants whose run raised (shown, and the section is an error).
    ``motion``: ``(ArmMotion, filmstrip PNG, animation GIF)`` of the nonlinear run, or None
    (``motion_note`` says why).
    """
    errors = dict(errors or {})
    mv = spec.maneuver
    blocks: list[Any] = [
        Paragraph(f"Maneuver: {mv.kind}, theta1 {', '.join(f'{np.degrees(v):g}' for v in mv.theta1)} deg, "
                  f"alpha {', '.join(f'{np.degrees(v):g}' for v in mv.alpha)} deg, {mv.duration:g} s of motion "
                  f"and {mv.hold:g} s of hold; controller at {1 / spec.sample_time:g} Hz with rigid-body "
                  f"feed-forward, torque limits {spec.torque_limit[0]:g} and {spec.torque_limit[1]:g} N m on the "
                  "total torque; the same seeded measurement noise on every plant."),
    ]
    if note:
        blocks.append(Paragraph(note))
    for p, e in errors.items():
        blocks.append(Paragraph(f"The verification on the {PLANT_LABEL[p]} failed with an error: {e}"))
    for p, r in results.items():
        if r.diverged:
            blocks.append(Paragraph(f"The run on the {PLANT_LABEL[p]} stopped at {r.t[-1]:.3f} s: {r.reason}"))
    window = next((r.metrics.get("residual_window_s") for r in results.values()
                   if r.metrics.get("residual_window_s")), None)
    limit = getattr(spec.requirements, "residual_vibration_mm", None)
    lead = (Figure("key-response", plot_key_response(results, window, limit),
                   "Elastic tip deflection (top) and tip tracking error (bottom) on the reduced model, the full linear "
                   "plant and the full nonlinear plant; grey: the residual window, dashed: the residual-vibration "
                   "limit, dash-dot: each plant's settling time (into the settling band).",
                   alt="tip deflection and tip tracking error on the three plants"),)
    blocks.append(Heading("The arm's motion"))
    if motion is not None:
        m, strip, gif = motion
        scale = "at true scale" if m.exaggeration == 1 else f"multiplied by {m.exaggeration:g}"
        blocks += [
            Figure("arm-filmstrip", strip, f"The arm on the full nonlinear plant at {len(m.filmstrip)} instants "
                   f"(blue: link 1, red: link 2; grey: the rigid arm at the reference angles); each link's bending "
                   f"(distance from the line between its ends) {scale}, the largest {1e3 * m.max_deflection_m:.3g} mm.",
                   alt="filmstrip of the deformed arm"),
            Figure("arm-animation", gif, f"The whole maneuver, animated ({m.t.size} frames from {m.t[0]:.2f} s to "
                   f"{m.t[-1]:.2f} s; orange: the tip's path at true scale; bending {scale}).",
                   mime="image/gif", alt="animation of the arm's motion"),
        ]
    else:
        blocks.append(Paragraph(f"No picture of the arm's motion: {motion_note}."))
    cl = results["linear"].metrics.get("closed_loop") if "linear" in results else None
    if cl:
        par, tab = modes_table(cl, float(spec.sample_time))
        blocks += [Heading("Closed-loop modes"), par, tab]
        if cl["unstable"]:
            blocks.append(Table(("unstable mode", "frequency (Hz)", "|z|"),
                                tuple((d["origin"], d["frequency_hz"], d["abs_z"]) for d in cl["unstable"]),
                                "Unstable closed-loop modes", "closed-loop-unstable", ".5g"))
    metric_rows = tuple(_metric_rows(results))
    nl = results.get("nonlinear")
    summary = "Closed-loop metrics on each plant"
    if nl is not None and nl.metrics.get("tip_error_max_m") is not None:
        summary += (f": on the full nonlinear plant, peak tip error {1e3 * nl.metrics['tip_error_max_m']:.3g} mm, "
                    f"peak tip deflection {1e3 * nl.metrics['tip_deflection_max_m']:.3g} mm")
    blocks.append(Heading("Metrics and time responses"))
    blocks.append(Table(("metric", *[PLANT_LABEL[p] for p in PLANTS]), metric_rows,
                        "Closed-loop metrics", "verification-metrics", ".4g", summary=summary))
    if nl is not None and nl.info.get("step_check"):
        blocks.append(Paragraph(step_check_text(nl)))
    for what, cap in (("tip_path", "Tip position in the plane (m) on each plant and the rigid reference"),
                      ("joints", "Joint angles (deg) on each plant and their reference"),
                      ("torques", "Applied total torques (N m) on each plant, the feed-forward and the limits")):
        blocks.append(Figure(f"response-{what}", plot_time_responses(results, what), cap))
    solve = _solve_times({p: {"m": r.metrics, "i": r.info} for p, r in results.items()}, [])
    metrics: dict[str, Any] = {p: r.summary() for p, r in results.items()}
    metrics["maneuver"] = {"kind": mv.kind, "theta1_deg": [float(np.degrees(v)) for v in mv.theta1],
                           "alpha_deg": [float(np.degrees(v)) for v in mv.alpha], "duration_s": mv.duration,
                           "hold_s": mv.hold, "sample_time_s": spec.sample_time,
                           "torque_limit_Nm": list(spec.torque_limit)}
    if solve:
        metrics["solve_time_max_s"] = max(solve)
    if errors:
        metrics["errors"] = errors
    status = "error" if errors else ("pass" if all(r.passed for r in results.values()) else "fail")
    return Section("verification", "Verification on the reduced, full linear and full nonlinear plants", status,
                   tuple(blocks), metrics, lead=lead)


def step_check_text(nl: Any) -> str:
    """What the nonlinear run's step check (:func:`flexctl.verification.harness.step_error`) found."""
    sc = nl.info["step_check"]
    integ = nl.info.get("integrator", {})
    steps = f" ({integ['steps']} steps)" if integ.get("steps") else ""
    head = (f"The full nonlinear plant is integrated at a step of {1e6 * sc['step_s']:.4g} us{steps}; the same run "
            f"at {1e6 * sc['check_step_s']:.4g} us estimates that step's error, taken of order {sc['order']} in "
            "the step (an overstatement where the scheme converges faster)")
    if "check_diverged" in sc:
        return head + f", but the run at the longer step stopped ({sc['check_diverged']}): no estimate."
    parts = [f"tip deflection within {1e3 * sc['tip_deflection_error_m']:.2g} mm over the run"]
    if sc.get("tip_deflection_error_window_m") is not None:
        parts[0] += f" and {1e3 * sc['tip_deflection_error_window_m']:.2g} mm in the residual window"
    for c in nl.checks:
        if "step_error" in c:
            text = check_text(c["name"])
            unit = f" {c['unit']}" if c["unit"] and c["unit"] != "1" else ""
            parts.append(f"{text.short if text else c['name']} {abs(c['step_error']):.2g}{unit}")
    within = sc.get("within_step_error") or []
    names = ", ".join((check_text(n).short if check_text(n) else n) for n in within)
    tail = (f" Within that error of its limit, and so not verified at this step (counted as failed; a shorter "
            f"verification.max_step decides it): {names}." if within
            else " No verdict is within that error of its limit.")
    return head + ": " + "; ".join(parts) + "." + tail


def section_requirements_from(results: Mapping[str, Any], spec: DesignSpec,
                              errors: Mapping[str, str] | None = None) -> Section:
    """The requirements table from the harness's checks on every plant.

    A plant in ``errors`` was not checked: no requirement can be declared met there.
    """
    names: list[str] = []
    for r in results.values():
        for c in r.checks:
            if c["name"] not in names:
                names.append(c["name"])
    checks = []
    for n in names:
        per = {p: next((c for c in r.checks if c["name"] == n), None) for p, r in results.items()}
        first = next(c for c in per.values() if c is not None)
        t = check_text(n)
        text, unit, sense = (n.replace("_", " "), first.get("unit", ""), "max") if t is None else \
            (t.label, t.unit, t.sense)
        notes = sorted({c["note"] for c in per.values() if c is not None and c.get("note")})
        desc = text + (f" ({'; '.join(notes)})" if notes else "")
        checks.append(RequirementCheck(n, desc, first.get("unit", unit), sense, float(first["limit"]),
                                       {p: (None if c is None else c["value"]) for p, c in per.items()},
                                       {p: bool(c["passed"]) for p, c in per.items() if c is not None}))
    return section_requirements(spec.requirements, checks, unchecked=tuple(errors or ()))


def design_summary(spec: DesignSpec, ctrl: Controller, results: Mapping[str, Any] | None,
                   req_section: Section | None) -> dict[str, Any]:
    """The row of this design in ``reports/summary.json`` (requirement values of the full nonlinear
    plant; ``None`` where that plant was not run)."""
    out: dict[str, Any] = {"controller": spec.controller,
                           "synthesis_time_s": (ctrl.info.get("synthesis_time_s") if ctrl is not None else None)}
    if req_section is not None and req_section.metrics.get("checked"):
        out["requirements_met"] = f"{req_section.metrics['met']}/{req_section.metrics['total']}"
    results = results or {}
    nl = results.get("nonlinear")
    if nl is not None:
        m = nl.metrics
        out["residual_vibration_mm"] = _mm(m.get("residual_vibration_m"))
        out["settling_time_s"] = m.get("settling_time_s")
        out["peak_torque_fraction"] = float(np.max(np.asarray(m["torque_command_peak_Nm"], float) /
                                                   np.asarray(m["torque_limit_Nm"], float)))
    lin = results.get("linear")
    if lin is not None and "closed_loop" in lin.metrics:
        out["min_damping"] = lin.metrics["closed_loop"]["min_damping"]
    solve = _solve_times({p: {"m": r.metrics, "i": r.info} for p, r in results.items()}, [])
    out["solve_time_s"] = max(solve) if solve else None
    return out


#: points kept per signal in ``series.json`` (the index page's overlay)
OVERLAY_POINTS = 800


def overlay_series(results: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The nonlinear plant's tip deflection and tip error (mm), thinned to about
    :data:`OVERLAY_POINTS` samples, for the index page's comparison of designs."""
    nl = (results or {}).get("nonlinear")
    if nl is None or nl.t.size == 0:
        return None
    k = max(1, int(np.ceil(nl.t.size / OVERLAY_POINTS)))
    return {"plant": "nonlinear", "t": nl.t[::k].tolist(), "tip_deflection_mm": (1e3 * nl.tip_deflection[::k]).tolist(),
            "tip_error_mm": (1e3 * nl.tip_error[::k]).tolist(),
            "residual_window_s": nl.metrics.get("residual_window_s")}
