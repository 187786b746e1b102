"""Robustness section: the nominal controller verified on every scenario of the design's
``[uncertainty]`` set (:mod:`flexctl.verification.scenarios`).

:func:`run_scenarios` is the stage's adapter (cached like the others); :func:`section_scenarios`
only reads the :class:`~flexctl.verification.scenarios.ScenarioStudy`: pass fractions per
requirement and overall, the worst scenario per requirement with the command that re-runs it,
a table per plant with every scenario's values, payload x stiffness heat maps of the residual
vibration and of the closed-loop spectral radius, and the nominal vs worst-case tip response.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .._mpl import figure, to_png
from .._section import Figure, Paragraph, Section, Table
from .requirements import PLANT_LABEL

if TYPE_CHECKING:
    from ...spec import DesignSpec
    from ...verification.scenarios import ScenarioStudy

__all__ = ["run_scenarios", "section_scenarios", "robust_summary", "plot_heat_map", "plot_worst_response",
           "TITLE"]

TITLE = "Robustness: verification on the uncertainty scenarios"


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
    return study, [section_scenarios(study, spec, nominal)]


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


def section_scenarios(study: ScenarioStudy, spec: DesignSpec, nominal: Mapping[str, Any] | None = None) -> Section:
    """The robustness section of one design (module docstring)."""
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
    blocks.append(Table(("parameter", "unit", "low", "high", "known to the feed-forward"),
                        tuple((p.name, p.unit, p.low, p.high, "yes" if p.known else "no") for p in unc.parameters),
                        "Uncertainty set", "uncertainty-set", ".6g"))
    by = s["pass_fraction_by_plant"]
    stable = s["stable_fraction"]
    radii = [r.spectral_radius for r in study.runs if r.spectral_radius is not None]
    text = "; ".join(f"{PLANT_LABEL[p]}: every requirement met in {sum(bool(r.passed(p)) for r in study.runs if p in r.records)} "
                     f"of {sum(p in r.records for r in study.runs)} scenarios ({100 * by[p]:.0f} %)"
                     for p in plants if by.get(p) is not None)
    if stable is not None:
        text += (f"; full linear loop stable in {sum(bool(r.stable) for r in study.runs)} of {len(radii)} "
                 f"scenarios (largest spectral radius {max(radii):.6f})")
    blocks.append(Paragraph(f"Pass fraction (least over the plants): "
                            f"{'n/a' if s['pass_fraction'] is None else format(s['pass_fraction'], '.3g')}. {text}."))
    unstable = [r for r in study.runs if r.stable is False]
    if unstable:
        blocks.append(Paragraph("Unstable scenarios: " + "; ".join(
            f"{r.scenario.index} ({r.unstable[0]['origin']}, |z| = {r.unstable[0]['abs_z']:.6f})"
            for r in unstable if r.unstable) + "."))
    rows = []
    for name in study.check_names():
        w = s["worst"].get(name)
        fr = s["requirements"].get(name, {})
        rows.append((name, w["limit"] if w else None, *[_frac(fr.get(p)) for p in ("linear", "nonlinear")],
                     w["scenario"] if w else None, w["plant"] if w else None, w["value"] if w else None,
                     w["unit"] if w else "", w["command"] if w else ""))
    rows.append(("every requirement", None, *[_frac(by.get(p)) for p in ("linear", "nonlinear")],
                 None, None, None, "", ""))
    blocks.append(Table(("requirement", "limit", "pass fraction, full linear plant", "pass fraction, full nonlinear plant",
                         "worst scenario", "worst on", "worst value", "unit", "re-run it alone"), tuple(rows),
                        "Pass fraction and worst scenario of each requirement", "robustness", ".4g"))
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
    names = study.check_names()
    pnames = [p.name for p in unc.parameters]
    for p in plants:
        trows = []
        for r in study.runs:
            if p not in r.records:
                continue
            vals = {c["name"]: c["value"] for c in r.checks(p)}
            extra = ((r.spectral_radius, r.stable, r.unstable[0]["origin"] if r.unstable else "")
                     if p == "linear" else ())
            trows.append((r.scenario.index, r.scenario.kind, *[r.scenario.values[k] for k in pnames], *extra,
                          *[vals.get(c) for c in names], bool(r.passed(p))))
        head = ("K", "kind", *[f"{k} ({study.uncertainty.parameter(k).unit})" for k in pnames])
        if p == "linear":
            head += ("spectral radius", "stable", "unstable mode")
        blocks.append(Table(head + tuple(names) + ("every requirement",), tuple(trows),
                            f"Every scenario on the {PLANT_LABEL[p]}", f"scenarios-{p}", ".4g"))
    metrics = {
        "robust": robust_summary(study),
        "robust_checks": robust,
        "requirements": s["requirements"],
        "uncertainty": {"parameters": [{"name": p.name, "unit": p.unit, "low": p.low, "high": p.high,
                                        "known": p.known} for p in unc.parameters],
                        "samples": unc.samples, "seed": unc.seed, "nonlinear_worst": unc.nonlinear_worst},
        "scenarios": [{"index": r.scenario.index, "kind": r.scenario.kind, "values": dict(r.scenario.values),
                       "spectral_radius": r.spectral_radius, "stable": r.stable,
                       "unstable_modes": [u["origin"] for u in r.unstable], "command": cmd,
                       "plants": {pl: {"passed": rec["passed"],
                                       "checks": {c["name"]: {"value": c["value"], "passed": c["passed"]}
                                                  for c in rec["checks"]}} for pl, rec in r.records.items()}}
                      for r, cmd in zip(study.runs, study.commands)],
        "map": {"payload_kg": list(study.map_payloads), "stiffness_pct": list(study.map_stiffness_pct),
                "residual_vibration_mm": _map_grid(study, "residual_vibration_m").tolist() if study.map_runs else [],
                "spectral_radius": _map_grid(study, "spectral_radius").tolist() if study.map_runs else []},
    }
    return Section("scenarios", TITLE, status, tuple(blocks), metrics)
