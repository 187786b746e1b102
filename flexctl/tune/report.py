"""The tuning report page: ``index.html`` and ``tune.json`` in a folder.

What it shows: the objective of every evaluation in order (feasible ones marked, the best so
far as a line), the start and the tuned settings, the binding requirement and scenario of
both, the nonlinear confirmation run by run, and the payload x stiffness heat maps of
residual vibration and closed-loop spectral radius of the start and the tuned controller
(the robustness section's figures, :func:`flexctl.report.sections.scenarios.plot_heat_map`).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_tune_report", "tune_summary", "plot_objective"]


def _ev_row(name: str, ev: Any) -> tuple:
    b = ev.binding or {}
    return (name, ev.status, ev.worst if math.isfinite(ev.worst) else None, ev.rho_max, b.get("check"),
            b.get("value"), b.get("limit"), b.get("scenario"), b.get("label"),
            ", ".join(f"{k} = {v:g}" for k, v in ev.values.items()))


def tune_summary(res: Any) -> dict:
    """JSON-ready: settings, objective history, start, best, confirmation, timing."""
    tune = res.problem.tune
    return {
        "design": res.problem.spec.file,
        "parameters": [{"name": p.name, "key": p.key, "index": p.index, "range": [p.low, p.high], "scale": p.scale}
                       for p in tune.parameters],
        "seed": tune.seed, "budget": tune.budget, "evaluations": len(res.history),
        "scenarios": len(res.problem.scenarios), "workers": res.workers,
        "seconds": res.seconds, "evaluations_per_second": res.evaluations_per_second,
        "first_feasible_s": res.first_feasible_s, "first_feasible_evaluation": res.first_feasible_eval,
        "confirm_seconds": res.confirm_seconds,
        "objective_definition": "unstable on k of n scenarios: 100 (1 + (k - 1 + min(rho_max - 1, 1) / 2) / n); infeasible: 1 + worst normalized value "
                                "+ mean of the scenarios' worst / 100; "
                                "feasible: mean over scenarios of each scenario's worst normalized value",
        "start": res.start.as_dict(), "best": res.best.as_dict(), "confirmed": res.confirmed,
        "confirmation": None if res.confirmation is None else res.confirmation.as_dict(),
        "attempts": [c.as_dict() for c in res.attempts],
        "history": [{"objective": e.objective, "status": e.status, "worst": e.worst if math.isfinite(e.worst)
                     else None, "values": e.values, "binding": e.binding} for e in res.history],
    }


def plot_objective(res: Any) -> bytes:
    """Objective of every evaluation (log scale), feasible ones marked, best so far as a line."""
    from ..report._mpl import figure, to_png

    obj = np.array([e.objective for e in res.history], float)
    k = np.arange(1, obj.size + 1)
    feas = np.array([e.feasible for e in res.history], bool)
    with figure(width=7.0, height=3.6) as (fig, ax):
        if obj.size:
            ax.semilogy(k[~feas], obj[~feas], "o", ms=3, color="0.55", label="infeasible / unstable")
            ax.semilogy(k[feas], obj[feas], "o", ms=4, color="tab:green", label="meets every requirement")
            ax.semilogy(k, np.minimum.accumulate(obj), "-", color="tab:blue", label="best so far")
        for y, txt in ((1.0, "feasible below"), (2.0, "infeasible above"), (100.0, "unstable above")):
            ax.axhline(y, color="0.3", lw=0.6, ls=":")
            ax.text(0.99, y, txt, transform=ax.get_yaxis_transform(), ha="right", va="bottom", fontsize=7)
        ax.set_xlabel("evaluation (each: every scenario on its full linear plant)")
        ax.set_ylabel("objective")
        ax.set_title("Objective vs evaluation", fontsize=9)
        ax.legend(fontsize=7, loc="center right")
        return to_png(fig)


def _map_study(res: Any, records: list[dict]) -> Any:
    from ..uncertainty import map_scenarios
    from ..verification.scenarios import ScenarioRun, ScenarioStudy

    unc = res.problem.spec.uncertainty
    payloads, pct, grid = map_scenarios(unc, res.problem.spec.arm)
    runs = tuple(ScenarioRun(scenario=sc, records=r["records"], spectral_radius=r["spectral_radius"], unstable=[])
                 for sc, r in zip(grid, records))
    return ScenarioStudy(unc, (), payloads, pct, runs, ())


def write_tune_report(res: Any, folder: str | Path, executor: Any, *, out_file: str | Path) -> dict:
    """Write ``index.html`` and ``tune.json`` into ``folder``; returns the summary."""
    from .._json import dump_json
    from ..report._section import Figure, Paragraph, Section, Table
    from ..report.atomic import atomic_write_text
    from ..report.html import render_page
    from ..report.sections.scenarios import plot_heat_map
    from .run import map_values

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    summary = tune_summary(res)
    spec = res.problem.spec
    tune = spec.tune
    cols = ("candidate", "status", "worst normalized value", "max spectral radius", "binding requirement",
            "value", "limit", "scenario", "scenario values", "settings")
    blocks: list = [
        Paragraph(f"Tuned parameters of [{spec.controller}]: " + ", ".join(
            f"{p.name} in [{p.low:g}, {p.high:g}] ({p.scale})" for p in tune.parameters)
            + f". Differential evolution (scipy), seed {tune.seed}, {len(res.history)} evaluations of "
              f"{len(res.problem.scenarios)} scenarios (the nominal arm, every vertex, the interior points) on "
              f"their full linear plants, {res.workers} worker(s), {res.seconds:.1f} s."),
        Paragraph("Objective: a loop unstable on k of the n scenarios scores 100 (1 + (k - 1 + min(rho_max - 1, 1) / 2) / n); a stable one "
                  "missing some requirement 1 + its worst normalized value (value / limit; 2 - value / limit "
                  "for min_damping) + the mean of the scenarios' worst values / 100; one meeting every "
                  "requirement on every scenario the mean over the scenarios of each scenario's worst "
                  "normalized value."),
        Table(cols, (_ev_row("start", res.start), _ev_row("tuned", res.best)), caption="Start and tuned candidate",
              id="tune-candidates", fmt=".5g"),
        Figure("objective", plot_objective(res), "Objective of every evaluation; feasible candidates in green."),
    ]
    c = res.confirmation
    if c is not None:
        rows = []
        for r in c.runs:
            for plant, rec in r["records"].items():
                failed = [ch["name"] for ch in rec["checks"] if not ch["passed"]]
                rows.append((r["scenario"], r["label"], plant, bool(rec["passed"]), ", ".join(failed) or None))
        blocks.append(Table(("scenario", "values", "plant", "passed", "failed checks"), tuple(rows),
                            caption="Confirmation of the tuned candidate: the nominal arm on the design model and "
                                    "the nominal arm, every vertex and the worst interior scenarios on the "
                                    "nonlinear plant", id="tune-confirmation"))
    else:
        blocks.append(Paragraph("No candidate met every requirement on every scenario's full linear plant: "
                                "nothing was confirmed on the nonlinear plant."))
    maps = {}
    for name, ev in (("start", res.start), ("tuned", res.best)):
        if ev.status == "failed":       # no controller to put on the grid
            blocks.append(Paragraph(f"The {name} candidate has no heat map: its synthesis fails ({ev.reason})."))
            continue
        recs = map_values(res.problem, ev.u, executor)
        maps[name] = _map_study(res, recs)
    limit = spec.requirements.residual_vibration_mm
    for what in ("residual_vibration", "spectral_radius"):
        for name in maps:
            blocks.append(Figure(f"{what}-{name}", plot_heat_map(maps[name], what, limit if what ==
                                                                 "residual_vibration" else None),
                                 f"{name.capitalize()} controller: {what.replace('_', ' ')} over payload x "
                                 "stiffness (full linear plant)."))
    status = "pass" if res.confirmed else "fail"
    verdict = (f"tuned design {out_file} meets every requirement on every scenario and is confirmed on the "
               "nonlinear plant" if res.confirmed else
               f"no candidate met every requirement within the budget; best written to {out_file} marked "
               "expected = 'fail'")
    section = Section("tune", "Tuning", status, tuple(blocks), {"tune": summary})
    atomic_write_text(folder / "index.html", render_page(f"tune {spec.name}", status, verdict, [section]))
    atomic_write_text(folder / "tune.json", dump_json(summary))
    return summary
