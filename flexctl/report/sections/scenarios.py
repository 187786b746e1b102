"""Robustness section: the nominal controller verified on every scenario of the design's
``[uncertainty]`` set (:mod:`flexctl.verification.scenarios`).

:func:`run_scenarios` is the stage's adapter (cached like the others); :func:`section_scenarios`
only reads the :class:`~flexctl.verification.scenarios.ScenarioStudy`: pass fractions per
requirement and overall, the worst scenario per requirement with the command that re-runs it,
a table per plant with every scenario's values, payload x stiffness heat maps of the residual
vibration and of the closed-loop spectral radius, and the nominal vs worst-case tip response.
For an H-infinity design also its small-gain certificate and which W3 it is computed with, and the
small-gain number measured on the same scenario plants (:func:`hinf_scenario_robustness`).

:func:`run_stress` and :func:`section_stress` are the same for the design's harder ``[stress]``
set, which the report states and no requirement judges (its section is never a failure): the
stable fraction, the pass fraction on each plant, the worst scenario and the requirement that
binds there, each requirement's pass fraction, every scenario; no heat map, no figure.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Mapping

import numpy as np

from .._mpl import figure, to_png
from .._section import Figure, Paragraph, Section, Table
from .requirements import PLANT_LABEL, measured_cell

if TYPE_CHECKING:
    from ...spec import DesignSpec
    from ...uncertainty import UncertaintySpec
    from ...verification.scenarios import ScenarioStudy

__all__ = ["run_scenarios", "section_scenarios", "robust_summary", "plot_heat_map", "plot_worst_response",
           "run_stress", "section_stress", "stress_summary", "hinf_scenario_robustness", "TITLE", "STRESS_TITLE"]

TITLE = "Robustness: verification on the uncertainty scenarios"
STRESS_TITLE = "Robustness beyond the requirements: the harder [stress] set (reported, not judged)"


def run_scenarios(ctx: Any) -> tuple[Any, list[Section]]:
    """The stage: every scenario of ``ctx.spec.uncertainty`` (a short section without one); the
    scenario arms' models are the run's (``ctx.models``), shared by the designs on one arm."""
    spec = ctx.spec
    if spec.uncertainty is None:
        return None, [Section("scenarios", TITLE, "ok", (Paragraph(
            "The design file has no [uncertainty] table: it is verified on the nominal arm only."),),
            {"robust": None})]
    from ...verification.scenarios import verify_scenarios

    ctrl = ctx.results["synthesis"]
    red = ctx.design_model()
    bar = ctx.bar
    unc = spec.uncertainty
    if bar is not None:
        from ...uncertainty import map_scenarios

        bar.total = unc.n_vertices + unc.samples + min(unc.nonlinear_worst, unc.samples) + unc.n_vertices \
            + len(map_scenarios(unc, spec.arm)[2])

    def note(msg: str) -> None:
        if bar is not None:
            bar.advance(note=msg)

    from ...pipeline import synthesize

    study = ctx.cached("scenarios", ctx.spec_key(),
                       lambda: verify_scenarios(spec, ctrl, reduced=red, progress=note, models=ctx.models),
                       (verify_scenarios, synthesize))
    nominal = ctx.results.get("verification")
    hinf = None
    if ctrl.kind == "hinf" and ctrl.hinf_design is not None and ctrl.hinf_design.w3_fit is not None:
        hinf = ctx.cached("scenarios-small-gain", ctx.spec_key(),
                          lambda: hinf_scenario_robustness(spec, ctrl, ctx.models.modal),
                          (hinf_scenario_robustness, synthesize))
    return study, [section_scenarios(study, spec, nominal, hinf)]


def hinf_scenario_robustness(spec: DesignSpec, controller: Any, modal_of: Callable[[Any], Any]) -> dict:
    """The H-infinity design's robustness figures next to its scenario results: the synthesis
    certificate as computed (``controller.info``: which norm, its value and peak frequency, the check
    outside the fitted band, which W3) and the small-gain number measured on the nominal arm and every
    scenario plant of ``spec.uncertainty``
    (:func:`~flexctl.synthesis.hinf.envelope_small_gain`, the design's error kind; with the additive
    kind and a set that changes the rigid-body inertia also the output multiplicative one, the form
    that stays finite at DC).

    Parameters
    ----------
    spec : DesignSpec
        With an ``[uncertainty]`` table.
    controller : Controller
        ``kind="hinf"``, with its ``hinf_design`` and measured W3.
    modal_of : callable
        ``modal_of(arm)``: the complete modal model of an arm (the run's
        :meth:`~flexctl.pipeline.ModelCache.modal`, shared with the scenario verification).

    Returns
    -------
    dict
        ``certificate`` (``norm``, ``value``, ``peak_hz``, ``outside_band``, ``outside_band_hz``,
        ``certified``, ``uncertainty``, ``w3``, ``w3_plants``, ``w3_plant_count``, ``w3_scale``,
        ``w3_margin``, ``band_hz``), ``small_gain`` (one :func:`envelope_small_gain` dict per kind
        measured, the design's first), ``inertia_parameters`` (the set's parameters outside
        :data:`~flexctl.synthesis.hinf.RIGID_INVARIANT_PARAMETERS`) and ``scenarios`` (the plants:
        ``-1`` the nominal arm, then the scenario numbers).
    """
    from ...synthesis.hinf import RIGID_INVARIANT_PARAMETERS, envelope_small_gain
    from ...uncertainty import scenario_arm, scenario_set

    info, st = controller.info, controller.settings
    scen = scenario_set(spec.uncertainty)
    plants = (modal_of(spec.arm), *[modal_of(scenario_arm(spec.arm, sc)) for sc in scen])
    inertia = [p.name for p in spec.uncertainty.parameters if p.name not in RIGID_INVARIANT_PARAMETERS]
    kinds = [st["uncertainty"]] + (["output"] if st["uncertainty"] == "additive" and inertia else [])
    cert = {"norm": info.get("certificate"), "value": info.get("w3T_hinf"), "peak_hz": info.get("w3T_peak_hz"),
            "outside_band": info.get("error_T_outside"), "outside_band_hz": info.get("error_T_outside_hz"),
            "certified": info.get("robust_stability_certified"), "uncertainty": st["uncertainty"], "w3": st["w3"],
            "w3_plants": st["w3_plants"], "w3_plant_count": info.get("w3_plant_count", 1),
            "w3_scale": st["w3_scale"], "w3_margin": st["w3_margin"], "band_hz": [st["w3_from_hz"], st["w3_to_hz"]]}
    return {"certificate": cert, "small_gain": envelope_small_gain(controller, plants, kinds=kinds),
            "inertia_parameters": inertia, "scenarios": [-1] + [sc.index for sc in scen]}


_ERROR_NAME = {"output": "output multiplicative error Delta = (G_full - G_red) G_red^+",
               "additive": "additive error E = G_full - G_red"}


def _hinf_blocks(hinf: Mapping[str, Any], spec: DesignSpec) -> list[Paragraph]:
    """The H-infinity certificate and the measured small-gain numbers as the section states them."""
    c = hinf["certificate"]
    n_scen = len(hinf["scenarios"]) - 1
    lo, hi = c["band_hz"]
    norm = f"{c['norm']}_inf" if c["norm"] else "the certificate norm"
    if c["value"] is None:
        head = f"H-infinity certificate of the synthesis: {norm} could not be computed."
    else:
        head = (f"H-infinity certificate of the synthesis (continuous loop on the nominal design model): {norm} = "
                f"{c['value']:.4g} at {c['peak_hz']:.4g} Hz over the band W3 was fitted on ({lo:g} to {hi:g} Hz)")
        if c["outside_band"] is not None:
            m = "sigma(Delta) sigma(T)" if c["uncertainty"] == "output" else "sigma(E) sigma(K S)"
            head += (f"; outside that band, from 0.01 Hz to 1.2 x the highest modal frequency, max {m} = "
                     f"{c['outside_band']:.4g} at {c['outside_band_hz']:.4g} Hz")
        head += f"; certified (both below 1): {'yes' if c['certified'] else 'no'}."
    err = _ERROR_NAME[c["uncertainty"]]
    if c["w3_plants"] == "uncertainty":
        which = (f"W3 in it is the fitted bound (x {c['w3_margin']:g}) of the envelope, the largest value at each "
                 f"frequency, of the measured {err} of {c['w3_plant_count']} full linear plants against the nominal "
                 f"design model: the nominal arm and the {c['w3_plant_count'] - 1} scenarios of this set "
                 f"(w3_plants = \"uncertainty\"). When certified, it covers the continuous loop with each of these "
                 f"plants (those plants only, not the ones between them).")
    else:
        which = (f"W3 in it is the fitted bound (x {c['w3_margin']:g}) of the measured {err} of the nominal arm's "
                 f"full linear plant alone (w3_plants = \"nominal\"): it covers the truncated modes of the nominal arm, "
                 f"not the scenario plants.")
    if c["w3"] == "measured":
        which += (f" The synthesis imposed that bound times w3_scale = {c['w3_scale']:.4g}; the certificate uses the "
                  f"bound itself.")
    else:
        which += f" The synthesis did not impose it (w3 = \"{c['w3']}\"); the certificate is computed with it."
    blocks = [Paragraph(head + " " + which)]
    inertia = hinf["inertia_parameters"]
    for g in hinf["small_gain"]:
        k = hinf["scenarios"][g["plant"]]
        where = "the nominal arm" if k < 0 else f"scenario {k}"
        text = (f"Measured small-gain number over the nominal arm and the {n_scen} scenario plants, without a fitted "
                f"weight: max over f of sigma(envelope of the {_ERROR_NAME[g['kind']]}) x sigma({g['map']}) = "
                f"{g['value']:.4g} at {g['peak_hz']:.4g} Hz (error {g['error']:.4g} from {where}'s plant, "
                f"sigma({g['map']}) = {g['gain']:.4g}); the envelope peaks at {g['envelope_max']:.4g} at "
                f"{g['envelope_max_hz']:.4g} Hz. Grid: {g['n_grid']} frequencies, log-spaced from "
                f"{g['grid_hz'][0]:g} to {g['grid_hz'][1]:.4g} Hz plus every modal frequency of every plant; "
                f"{'below' if g['value'] < 1 else 'not below'} 1. ")
        if g["kind"] == "additive" and inertia:
            text += (f"The set varies {', '.join(inertia)}, which change the rigid-body inertia: the additive error of "
                     f"those plants has a double pole at s = 0 (it grows as 1/f^2 towards DC and is not a stable "
                     f"perturbation), so this number is not the small-gain condition the certificate rests on; the "
                     f"output multiplicative form, finite at DC, follows.")
        else:
            text += ("Below 1 it shows the small-gain condition at every grid frequency for each of these plants "
                     "(they share the design model's rigid-body poles and have no unstable one), hence a stable "
                     "continuous loop with each of them. It bounds nothing between the grid points or for plants "
                     "between the scenarios, and says nothing of the sampled loop, the nonlinear plant or "
                     "performance; above 1 it proves nothing (the condition is sufficient only). The spectral radius "
                     "of each scenario's sampled loop, above, is the direct test.")
        blocks.append(Paragraph(text))
    return blocks


def run_stress(ctx: Any) -> tuple[Any, list[Section]]:
    """The stage of the harder set: every scenario of ``ctx.spec.stress`` through the scenario
    verification (``which="stress"``), keyed by :meth:`~flexctl.report.stages.Context.stress_key`
    (a short section without a ``[stress]`` table)."""
    spec = ctx.spec
    if spec.stress is None:
        return None, [Section("stress", STRESS_TITLE, "ok", (Paragraph(
            "The design file has no [stress] table: no harder scenario set is reported."),), {"stress": None})]
    from ...verification.scenarios import verify_scenarios

    ctrl = ctx.results["synthesis"]
    red = ctx.design_model()
    bar = ctx.bar
    unc = spec.stress
    if bar is not None:
        bar.total = unc.n_vertices + unc.samples + min(unc.nonlinear_worst, unc.n_vertices + unc.samples)

    def note(msg: str) -> None:
        if bar is not None:
            bar.advance(note=msg)

    from ...pipeline import synthesize

    study = ctx.cached("stress", ctx.stress_key(),
                       lambda: verify_scenarios(spec, ctrl, reduced=red, progress=note, models=ctx.models,
                                                which="stress"),
                       (verify_scenarios, synthesize))
    return study, [section_stress(study, spec)]


def _stability(study: ScenarioStudy) -> tuple[int, int, float]:
    """Scenarios whose full linear loop is stable, scenarios with one, the largest spectral radius."""
    radii = [r.spectral_radius for r in study.runs if r.spectral_radius is not None]
    return sum(bool(r.stable) for r in study.runs), len(radii), max(radii)


def _set_table(unc: UncertaintySpec, caption: str, table_id: str) -> Table:
    """The varied parameters of a scenario set: range, unit, whether the feed-forward knows them."""
    return Table(("parameter", "unit", "low", "high", "known to the feed-forward"),
                 tuple((p.name, p.unit, p.low, p.high, "yes" if p.known else "no") for p in unc.parameters),
                 caption, table_id, ".6g")


def stress_summary(study: ScenarioStudy) -> dict:
    """The ``stress`` block of metrics.json: stable fraction, pass fraction (least over the plants and
    per plant, each over the scenarios run there), scenarios run per plant, the worst scenario on each
    plant with the requirement that binds there, the worst scenario per requirement."""
    s = study.summary()
    return {"stable_fraction": s["stable_fraction"], "pass_fraction": s["pass_fraction"],
            "pass_fraction_by_plant": s["pass_fraction_by_plant"], "scenarios": s["scenarios"],
            "runs_by_plant": {p: sum(p in r.records for r in study.runs) for p in study.plants()},
            "binding": {p: study.binding(p) for p in study.plants()}, "worst": s["worst"]}


def section_stress(study: ScenarioStudy, spec: DesignSpec) -> Section:
    """The harder set's section (module docstring): status ``ok`` whatever it finds."""
    unc = study.uncertainty
    s = study.summary()
    summ = stress_summary(study)
    known = [p.name for p in unc.parameters if p.known]
    unknown = [p.name for p in unc.parameters if not p.known]
    n, n_nl = s["scenarios"], s["nonlinear_runs"]
    blocks: list[Any] = [Paragraph(
        f"A harder scenario set than the [uncertainty] one, reported only: no requirement judges it and the "
        f"design's verdict does not depend on it. {n} scenarios: the {s['vertices']} vertices of the [stress] box "
        f"and {s['interior']} interior points drawn uniformly with seed {unc.seed}, numbered from 0 (re-run one "
        f"alone with `flexctl verify {spec.file} --stress-scenario K`). The controller is the nominal one; "
        + (f"the rigid feed-forward is computed with the scenario's {', '.join(known)} and the nominal value of "
           f"the other parameters ({', '.join(unknown) if unknown else 'none'}, unknown to it). " if known else
           "the rigid feed-forward is computed on the nominal arm in every scenario (no parameter of the set is "
           "known to it). ")
        + f"What ran on which "
        f"plant: every scenario on its full linear plant ({n} runs); on the full nonlinear plant only the "
        f"{unc.nonlinear_worst} scenarios with the least requirement margin on the linear plant ({n_nl} runs; "
        f"among equal margins, e.g. of runs that stopped or never settled, the larger spectral radius first, "
        f"an unstable loop before a stable one), so the nonlinear pass "
        f"fraction is over those worst scenarios, not over the set; no heat map.")]
    blocks.append(_set_table(unc, "The [stress] set", "stress-set"))
    by = s["pass_fraction_by_plant"]
    stable = s["stable_fraction"]
    parts = []
    if stable is not None:
        k, n_loops, rho = _stability(study)
        parts.append(f"stable fraction {stable:.3g} (full linear loop stable in {k} of {n_loops} scenarios, "
                     f"largest spectral radius {rho:.6f})")
    for p in study.plants():
        if by.get(p) is not None:
            k = summ["runs_by_plant"][p]
            parts.append(f"pass fraction on the {PLANT_LABEL[p]} {by[p]:.3g} (every requirement met in "
                         f"{sum(bool(r.passed(p)) for r in study.runs if p in r.records)} of {k} "
                         f"{'scenarios' if p == 'linear' else 'worst scenarios'})")
    blocks.append(Paragraph("On the [stress] set: " + "; ".join(parts) + "."))
    unstable = [r for r in study.runs if r.stable is False and r.unstable]
    if unstable:
        blocks.append(Paragraph("Unstable scenarios: " + "; ".join(
            f"{r.scenario.index} ({r.unstable[0]['origin']}, |z| = {r.unstable[0]['abs_z']:.6f})" for r in unstable)
            + "."))
    rows = []
    for p, b in summ["binding"].items():
        if b is not None:
            rows.append((PLANT_LABEL[p], b["scenario"], b["kind"], study.runs[b["scenario"]].scenario.label(), b["stable"],
                         b["requirement"], b["value"], b["limit"], b["unit"], bool(b["passed"]), b["command"]))
    blocks.append(Table(("plant", "worst scenario", "kind", "values", "stable", "binding requirement", "value",
                         "limit", "unit", "every requirement", "re-run it alone"), tuple(rows),
                        "Worst scenario of the [stress] set on each plant (least requirement margin) and the "
                        "requirement that binds there", "stress-binding", ".4g"))
    blocks.append(_requirement_table(study, "Pass fraction and worst scenario of each requirement on the [stress] "
                                     "set", "stress-robustness"))
    blocks += _scenario_tables(study, "Every scenario of the [stress] set on the {plant}", "stress-scenarios-")
    metrics = {"stress": summ, "requirements": s["requirements"], "set": _set_metrics(unc),
               "scenarios": _scenario_metrics(study)}
    return Section("stress", STRESS_TITLE, "ok", tuple(blocks), metrics)


def robust_summary(study: ScenarioStudy) -> dict:
    """The ``robust`` block of metrics.json and summary.json: pass fraction, stable fraction, worst per
    requirement."""
    s = study.summary()
    return {"pass_fraction": s["pass_fraction"], "stable_fraction": s["stable_fraction"], "worst": s["worst"],
            "pass_fraction_by_plant": s["pass_fraction_by_plant"], "scenarios": s["scenarios"]}


def _map_grid(study: ScenarioStudy, key: str) -> np.ndarray:
    """(n_stiffness, n_payload) array of ``key`` over the heat-map runs (nan where not measured)."""
    n_p, n_e = len(study.map_payloads), len(study.map_stiffness_pct)
    out = np.full((n_e, n_p), np.nan)
    for k, r in enumerate(study.map_runs):
        i, j = divmod(k, n_p)
        if key == "spectral_radius":
            v = r.spectral_radius
        else:
            m = r.records["linear"]["metrics"]
            v = m.get(key)
            v = None if v is None else 1e3 * v
        out[i, j] = np.nan if v is None else v
    return out


def plot_heat_map(study: ScenarioStudy, what: str, limit: float | None = None) -> bytes:
    """Payload x stiffness heat map of ``what`` (``residual_vibration`` in mm, ``spectral_radius``) on
    the full linear plant; cells whose loop is unstable are marked."""
    key = "residual_vibration_m" if what == "residual_vibration" else "spectral_radius"
    grid = _map_grid(study, key)
    unstable = np.array([[r.stable is False for r in study.map_runs[i * len(study.map_payloads):
                                                                     (i + 1) * len(study.map_payloads)]]
                         for i in range(len(study.map_stiffness_pct))])
    pay = 1e3 * np.asarray(study.map_payloads)
    pct = np.asarray(study.map_stiffness_pct)
    from matplotlib.patches import Rectangle

    with figure(width=6.4, height=4.6) as (fig, ax):
        shown = np.where(unstable, np.nan, grid) if what == "residual_vibration" else grid
        cmap = "viridis" if what == "residual_vibration" else "magma"
        im = ax.imshow(shown, origin="lower", aspect="auto", cmap=cmap, interpolation="nearest",
                       extent=(-0.5, len(pay) - 0.5, -0.5, len(pct) - 0.5))
        cb = fig.colorbar(im, ax=ax)
        cb.set_label("residual vibration (mm)" if what == "residual_vibration" else "spectral radius |z|max")
        for i in range(len(pct)):
            for j in range(len(pay)):
                v = grid[i, j]
                if unstable[i, j]:
                    ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1.0, 1.0, fill=False, hatch="xx", ec="red", lw=1.5))
                    txt = "unstable" if what == "residual_vibration" else f"{v:.5f}\nunstable"
                elif np.isnan(v):
                    txt = "n/a"
                else:
                    over = limit is not None and v > limit
                    txt = (f"{v:.3g}" + (" !" if over else "")) if what == "residual_vibration" else f"{v:.5f}"
                ax.text(j, i, txt, ha="center", va="center", fontsize=7, color="black",
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", alpha=0.8, lw=0))
        ax.set_xticks(range(len(pay)), [f"{v:.3g}" for v in pay])
        ax.set_yticks(range(len(pct)), [f"{v:+.3g}" for v in pct])
        ax.set_xlabel("payload mass (g)")
        ax.set_ylabel("Young's modulus of the links (% change)")
        ax.grid(False)
        head = ("Residual vibration, full linear plant" if what == "residual_vibration"
                else "Closed-loop spectral radius, full linear plant")
        ax.set_title(head + (f" (limit {limit:g} mm; ! over)" if limit is not None else "") + "; hatched: unstable",
                     fontsize=8)
        return to_png(fig)


def plot_worst_response(study: ScenarioStudy, nominal: Mapping[str, Any] | None) -> bytes | None:
    """Tip tracking error and tip deflection: the nominal arm and the worst scenario on each plant."""
    worst = {p: study.worst_overall(p) for p in study.plants()}
    series = {p: study.runs[i].series.get(p) for p, i in worst.items() if i is not None}
    series = {p: r for p, r in series.items() if r is not None}
    if not series:
        return None
    style = {"linear": "--", "nonlinear": "-"}
    with figure(2, 1, height=5.6, sharex=True) as (fig, axes):
        for p in ("linear", "nonlinear"):
            nom = (nominal or {}).get(p)
            if nom is not None:
                axes[0].plot(nom.t, 1e3 * nom.tip_error, color="0.45", ls=style[p], label=f"nominal, {PLANT_LABEL[p]}")
                axes[1].plot(nom.t, 1e3 * nom.tip_deflection, color="0.45", ls=style[p])
            r = series.get(p)
            if r is not None:
                k = study.runs[worst[p]].scenario.index
                axes[0].plot(r.t, 1e3 * r.tip_error, color="C3" if p == "nonlinear" else "C0", ls=style[p],
                             label=f"worst scenario {k}, {PLANT_LABEL[p]}")
                axes[1].plot(r.t, 1e3 * r.tip_deflection, color="C3" if p == "nonlinear" else "C0", ls=style[p])
        axes[0].set_ylabel("tip tracking error (mm)")
        axes[1].set_ylabel("tip deflection (mm)")
        axes[1].set_xlabel("time (s)")
        axes[0].set_title("Nominal arm vs worst scenario (least requirement margin)")
        axes[0].legend(fontsize=7)
        return to_png(fig)


def _frac(v: float | None) -> float | None:
    return None if v is None else float(v)


def _requirement_table(study: ScenarioStudy, caption: str, table_id: str) -> Table:
    """Each requirement's pass fraction per plant and worst scenario (with its re-run command), then
    every requirement together."""
    s = study.summary()
    by = s["pass_fraction_by_plant"]
    rows = []
    for name in study.check_names():
        w = s["worst"].get(name)
        fr = s["requirements"].get(name, {})
        rows.append((name, w["limit"] if w else None, *[_frac(fr.get(p)) for p in ("linear", "nonlinear")],
                     w["scenario"] if w else None, w["plant"] if w else None, w["value"] if w else None,
                     w["unit"] if w else "", w["command"] if w else ""))
    rows.append(("every requirement", None, *[_frac(by.get(p)) for p in ("linear", "nonlinear")],
                 None, None, None, "", ""))
    return Table(("requirement", "limit", "pass fraction, full linear plant", "pass fraction, full nonlinear plant",
                  "worst scenario", "worst on", "worst value", "unit", "re-run it alone"), tuple(rows),
                 caption, table_id, ".4g")


def _scenario_tables(study: ScenarioStudy, caption: str, id_prefix: str) -> list[Table]:
    """One table per plant: every scenario run there, its values, (linear) its spectral radius, each
    check's value and whether it meets every requirement; ``caption`` names the ``{plant}``."""
    names = study.check_names()
    pnames = [p.name for p in study.uncertainty.parameters]
    tables = []
    for p in study.plants():
        trows = []
        for r in study.runs:
            if p not in r.records:
                continue
            checks = {c["name"]: c for c in r.checks(p)}
            extra = ((r.spectral_radius, r.stable, r.unstable[0]["origin"] if r.unstable else "")
                     if p == "linear" else ())
            # each check's value against its limit: a value that misses it by less than the shown
            # digits is shown with the digits that tell it from the limit
            cells = [None if (c := checks.get(n)) is None or c["value"] is None
                     else measured_cell(n, c["value"], bool(c["passed"]), ".4g", float(c["limit"])) for n in names]
            trows.append((r.scenario.index, r.scenario.kind, *[r.scenario.values[k] for k in pnames], *extra,
                          *cells, bool(r.passed(p))))
        head = ("K", "kind", *[f"{k} ({study.uncertainty.parameter(k).unit})" for k in pnames])
        if p == "linear":
            head += ("spectral radius", "stable", "unstable mode")
        tables.append(Table(head + tuple(names) + ("every requirement",), tuple(trows),
                            caption.format(plant=PLANT_LABEL[p]), f"{id_prefix}{p}", ".4g"))
    return tables


def _set_metrics(unc: Any) -> dict:
    """The set's table as metrics.json states it."""
    return {"parameters": [{"name": p.name, "unit": p.unit, "low": p.low, "high": p.high, "known": p.known}
                           for p in unc.parameters],
            "samples": unc.samples, "seed": unc.seed, "nonlinear_worst": unc.nonlinear_worst}


def _scenario_metrics(study: ScenarioStudy) -> list[dict]:
    """Every scenario of the study as metrics.json states it: values, stability, each plant's checks."""
    return [{"index": r.scenario.index, "kind": r.scenario.kind, "values": dict(r.scenario.values),
             "spectral_radius": r.spectral_radius, "stable": r.stable,
             "unstable_modes": [u["origin"] for u in r.unstable], "command": cmd,
             "plants": {pl: {"passed": rec["passed"],
                             "checks": {c["name"]: {"value": c["value"], "passed": c["passed"]}
                                        for c in rec["checks"]}} for pl, rec in r.records.items()}}
            for r, cmd in zip(study.runs, study.commands)]


def section_scenarios(study: ScenarioStudy, spec: DesignSpec, nominal: Mapping[str, Any] | None = None,
                      hinf: Mapping[str, Any] | None = None) -> Section:
    """The robustness section of one design (module docstring); ``hinf``: :func:`hinf_scenario_robustness`
    of an H-infinity design."""
    unc = study.uncertainty
    s = study.summary()
    plants = study.plants()
    known = [p.name for p in unc.parameters if p.known]
    n = s["scenarios"]
    blocks: list[Any] = [Paragraph(
        f"{n} scenarios: the {s['vertices']} vertices of the uncertainty box and {s['interior']} interior points "
        f"drawn uniformly with seed {unc.seed}, numbered from 0 (re-run one alone with "
        f"`flexctl verify {spec.file} --scenario K`). The controller is the nominal one (synthesized once on the "
        f"nominal design model); the rigid feed-forward is computed with the scenario's "
        f"{', '.join(known) if known else 'nothing (every parameter unknown)'} and the nominal value of the other "
        f"parameters. Every scenario runs on its full linear plant; on the full nonlinear plant every vertex and "
        f"the {unc.nonlinear_worst} interior scenarios with the least requirement margin on the linear plant "
        f"({s['nonlinear_runs']} runs). Stable: spectral radius < 1 of the sampled loop of the controller "
        f"with the scenario's full linear plant.")]
    blocks.append(_set_table(unc, "Uncertainty set", "uncertainty-set"))
    by = s["pass_fraction_by_plant"]
    stable = s["stable_fraction"]
    text = "; ".join(f"{PLANT_LABEL[p]}: every requirement met in {sum(bool(r.passed(p)) for r in study.runs if p in r.records)} "
                     f"of {sum(p in r.records for r in study.runs)} scenarios ({100 * by[p]:.0f} %)"
                     for p in plants if by.get(p) is not None)
    if stable is not None:
        k, n_loops, rho = _stability(study)
        text += f"; full linear loop stable in {k} of {n_loops} scenarios (largest spectral radius {rho:.6f})"
    blocks.append(Paragraph(f"Pass fraction (least over the plants): "
                            f"{'n/a' if s['pass_fraction'] is None else format(s['pass_fraction'], '.3g')}. {text}."))
    unstable = [r for r in study.runs if r.stable is False]
    if unstable:
        blocks.append(Paragraph("Unstable scenarios: " + "; ".join(
            f"{r.scenario.index} ({r.unstable[0]['origin']}, |z| = {r.unstable[0]['abs_z']:.6f})"
            for r in unstable if r.unstable) + "."))
    if hinf is not None:
        blocks += _hinf_blocks(hinf, spec)
    blocks.append(_requirement_table(study, "Pass fraction and worst scenario of each requirement", "robustness"))
    robust = study.robust_checks(spec.requirements)
    if robust:
        blocks.append(Table(("requirement", "value", "limit", "result"),
                            tuple((c["name"], c["value"], c["limit"], bool(c["passed"])) for c in robust),
                            "Robust requirements of the design file", "robust-requirements", ".4g"))
        status = "pass" if all(c["passed"] for c in robust) else "fail"
    else:
        blocks.append(Paragraph("The design lists no robust_* requirement: this section measures the "
                                "robustness; the design's verdict does not depend on it."))
        status = "ok"
    if study.map_runs:
        lim = spec.requirements.residual_vibration_mm
        blocks.append(Figure("heatmap-residual", plot_heat_map(study, "residual_vibration", lim),
                             "Residual vibration (mm) over payload x link stiffness (both links' E changed "
                             "together; other parameters nominal), full linear plant; hatched cells: unstable loop"))
        blocks.append(Figure("heatmap-spectral-radius", plot_heat_map(study, "spectral_radius"),
                             "Closed-loop spectral radius over payload x link stiffness, full linear plant; "
                             "hatched cells: unstable loop (|z| >= 1)"))
    else:
        blocks.append(Paragraph("No heat map: the uncertainty set varies neither the payload nor the link stiffness."))
    fig = plot_worst_response(study, nominal)
    if fig is not None:
        blocks.append(Figure("tip-nominal-vs-worst", fig,
                             "Tip tracking error and tip deflection (mm): nominal arm and the scenario with the "
                             "least requirement margin on each plant"))
    blocks += _scenario_tables(study, "Every scenario on the {plant}", "scenarios-")
    metrics = {
        "robust": robust_summary(study),
        "robust_checks": robust,
        "requirements": s["requirements"],
        "uncertainty": _set_metrics(unc),
        "scenarios": _scenario_metrics(study),
        "map": {"payload_kg": list(study.map_payloads), "stiffness_pct": list(study.map_stiffness_pct),
                "residual_vibration_mm": _map_grid(study, "residual_vibration_m").tolist() if study.map_runs else [],
                "spectral_radius": _map_grid(study, "spectral_radius").tolist() if study.map_runs else []},
    }
    if hinf is not None:
        metrics["hinf"] = dict(hinf)
    return Section("scenarios", TITLE, status, tuple(blocks), metrics)
