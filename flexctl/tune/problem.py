"""One tuning problem: a start design, its ``[tune]`` keys and its scenario set; the objective.

A candidate is a point ``u`` of the unit box, one coordinate per tuned key
(:class:`~flexctl.spec.TuneSpec`).  Its evaluation synthesizes the controller with the
candidate's settings on the nominal design model and verifies it on every scenario of the
design's ``[uncertainty]`` set (the nominal arm first, then every vertex, then the interior
points) on the scenario's full linear plant, with the scenario verification of
:func:`flexctl.verification.scenarios.verify_scenario`.

Objective (smaller is better)
-----------------------------
Each requirement check of each scenario gives a normalized value ``r = 1 - margin``
(:func:`~flexctl.verification.scenarios.check_margin`): ``value / limit`` for an upper bound,
``2 - value / limit`` for a lower bound (``min_damping``); ``r <= 1`` passes.  A value that
could not be measured (a run that never settles, a diverged run) counts as :data:`RATIO_CAP`.
``no_divergence`` counts 0 when the run completed, :data:`RATIO_CAP` otherwise; the
closed-loop stability check is the hard constraint below, not a normalized value.  The worst
normalized value ``w`` is the largest ``r`` over requirements x scenarios, the binding
requirement and scenario are where it occurs (the first, in scenario order, where it occurs;
among checks at the same ``r``, typically :data:`RATIO_CAP`, one that could not be measured or a
stopped run before a measured value).

* a loop unstable on some scenario (spectral radius of controller + full linear plant
  >= 1; a hard constraint): ``UNSTABLE (1 + (k - 1 + min(rho_max - 1, 1) / 2) / n)``, ``k`` the
  number of the ``n`` scenarios (the nominal arm included) on which the loop is unstable, rho_max
  the largest spectral radius: fewer unstable scenarios rank first, then the smaller radius, and
  the value stays in ``[UNSTABLE, 2 UNSTABLE)``.  After the first unstable scenario the others are
  not simulated, only their loop's eigenvalues computed (the verdict is settled; the count and the
  radius still tell the optimizer which unstable candidate is nearer to a stable one);
* a synthesis that fails (no stabilizing Riccati solution, ...): :data:`FAILED`;
* stable everywhere, some requirement missed (``w > 1``): ``1 + w + m / RATIO_CAP^2``, ``m`` the
  mean over the scenarios of each scenario's worst normalized value: among candidates whose worst
  value is the same (typically :data:`RATIO_CAP`, a run that never settles) the one closer to the
  requirements on average ranks first, and the term never reorders different ``w``;
* every requirement met on every scenario: the performance measure, the mean over the
  scenarios of each scenario's worst normalized value (clipped at 0), in ``[0, 1]``: the
  average margin left to the requirements.

So every feasible candidate ranks before every infeasible one, stable before unstable.
"""
from __future__ import annotations

import math
import time
import uuid
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ..pipeline import ModelCache, reduce_for, synthesize

if TYPE_CHECKING:
    from ..spec import DesignSpec, TuneSpec
    from ..reduction import ReductionResult
    from ..synthesis.controller import Controller

__all__ = ["TuneProblem", "Evaluation", "build_problem", "candidate_spec", "evaluate_candidate", "unstable_objective",
           "confirm_scenario", "map_scenario", "normalized_value", "worst_check", "RATIO_CAP", "UNSTABLE", "FAILED"]

#: normalized value of a check whose value could not be measured
RATIO_CAP = 10.0
#: objective offset of a candidate unstable on some scenario
UNSTABLE = 100.0
#: objective of a candidate whose synthesis failed
FAILED = 1.0e4
#: checks judged as the hard constraint (spectral radius), not as a normalized value
STABILITY_CHECKS = frozenset({"closed_loop_stable"})


def _nominal_scenario():
    from ..uncertainty import Scenario

    return Scenario(-1, "given", {})


@dataclass(frozen=True, eq=False)
class TuneProblem:
    """What every worker needs: the start design, the tuned keys, the scenarios.

    ``token`` identifies the problem in a worker's cache of the nominal design model; ``models``
    holds the modal models of the nominal and scenario arms, computed once in each process for
    every candidate (a forked worker starts with its parent's).
    """

    spec: DesignSpec
    scenarios: tuple
    token: str = field(default_factory=lambda: uuid.uuid4().hex)
    models: ModelCache = field(default_factory=ModelCache, repr=False)

    @property
    def tune(self) -> TuneSpec:
        return self.spec.tune


def build_problem(spec: DesignSpec, models: ModelCache | None = None) -> TuneProblem:
    """The problem of a design with ``[tune]`` and ``[uncertainty]`` tables (``models``: the
    modal models computed so far, e.g. by :func:`~flexctl.pipeline.check_design`)."""
    from ..design import check_tune_start
    from ..uncertainty import scenario_set

    if spec.tune is None:
        raise ValueError(f"{spec.file}: the design has no [tune] table")
    if spec.uncertainty is None:
        raise ValueError(f"{spec.file}: the design has no [uncertainty] table")
    check_tune_start(spec)
    return TuneProblem(spec=spec, scenarios=(_nominal_scenario(),) + tuple(scenario_set(spec.uncertainty)),
                       models=ModelCache() if models is None else models)


def candidate_spec(spec: DesignSpec, settings: Mapping[str, Any]) -> DesignSpec:
    """``spec`` with some controller settings replaced, validated by the controller's schema."""
    from ..settings import SETTINGS

    merged = {**spec.controller_settings, **settings}
    return replace(spec, controller_settings=SETTINGS[spec.controller].from_mapping(merged, file=spec.file))


def normalized_value(check: Mapping[str, Any]) -> float | None:
    """``r = 1 - margin`` of one requirement check (module docstring), capped at :data:`RATIO_CAP`;
    None for the closed-loop stability check (the hard constraint, judged on the spectral radius)."""
    from ..verification.scenarios import check_margin

    if check["name"] in STABILITY_CHECKS:
        return None
    if check["name"] == "no_divergence":
        return 0.0 if check["passed"] else RATIO_CAP
    m = check_margin(check["name"], check["value"], float(check["limit"]), bool(check["passed"]))
    r = 1.0 - m
    if not math.isfinite(r):
        return -math.inf if r < 0 else RATIO_CAP
    return min(r, RATIO_CAP)


@dataclass(frozen=True)
class Evaluation:
    """One candidate evaluated (JSON-ready through :meth:`as_dict`).

    ``worst`` is the largest normalized value, ``binding`` the check and scenario where it
    occurs (``{"check", "scenario", "value", "limit", "unit", "label"}``); ``per_scenario``
    each scenario's ``(index, worst r, spectral radius)`` (worst r None for a scenario after the
    first unstable one: not simulated); ``unstable_count`` the scenarios with spectral radius >= 1.
    """

    u: tuple
    values: dict
    objective: float
    status: str                    # feasible | infeasible | unstable | failed
    worst: float
    binding: dict | None
    rho_max: float | None
    performance: float | None
    per_scenario: tuple
    seconds: float
    reason: str = ""
    unstable_count: int = 0

    @property
    def feasible(self) -> bool:
        return self.status == "feasible"

    def as_dict(self) -> dict:
        return {"u": list(self.u), "values": self.values, "objective": self.objective, "status": self.status,
                "worst": self.worst if math.isfinite(self.worst) else None, "binding": self.binding,
                "rho_max": self.rho_max, "unstable_count": self.unstable_count, "performance": self.performance,
                "per_scenario": [list(p) for p in self.per_scenario], "seconds": self.seconds,
                "reason": self.reason}


_CACHE: dict[str, Any] = {}


def _reduced(problem: TuneProblem) -> ReductionResult:
    """The nominal design model, once per worker process (the tuned keys never change it)."""
    red = _CACHE.get(problem.token)
    if red is None:
        _CACHE.clear()
        red = _CACHE[problem.token] = reduce_for(problem.spec, problem.models)
    return red


def _controller(problem: TuneProblem, values: Mapping[str, float]) -> tuple[DesignSpec, Controller]:
    spec = candidate_spec(problem.spec, problem.tune.settings_of(values, problem.spec.controller_settings))
    return spec, synthesize(spec, _reduced(problem), problem.models)


def _unmeasured(check: Mapping[str, Any]) -> bool:
    """A failed check without a value, or a stopped run: at the cap it binds before a measured value."""
    return not check["passed"] and (check["value"] is None or check["name"] == "no_divergence")


def worst_check(checks: Sequence[Mapping[str, Any]]) -> tuple[tuple[float, bool], Mapping[str, Any] | None]:
    """``((r, unmeasured), check)`` of the binding check of one run: the largest normalized value,
    the first such check, one that was not measured (or the stopped run) before a measured one at
    the same value; ``((-inf, False), None)`` without a normalized check."""
    rank, bind = (-math.inf, False), None
    for c in checks:
        r = normalized_value(c)
        if r is not None and (r, _unmeasured(c)) > rank:
            rank, bind = (r, _unmeasured(c)), c
    return rank, bind


def unstable_objective(count: int, n: int, rho_max: float) -> float:
    """Objective of a candidate unstable on ``count >= 1`` of ``n`` scenarios, largest spectral radius
    ``rho_max >= 1`` (module docstring): in ``[UNSTABLE, 2 UNSTABLE)``, increasing in ``count``, then in
    ``rho_max`` (up to ``rho_max = 2``)."""
    return UNSTABLE * (1.0 + (count - 1 + min(rho_max - 1.0, 1.0) / 2.0) / n)


def evaluate_candidate(problem: TuneProblem, u: Sequence[float]) -> Evaluation:
    """Evaluate the candidate ``u`` on every scenario's full linear plant (module docstring)."""
    from .._blas import single_threaded_blas
    from ..exceptions import FlexctlError
    from ..verification.scenarios import verify_scenario

    t0 = time.perf_counter()
    u = tuple(float(x) for x in u)
    values = problem.tune.values(np.array(u))
    with single_threaded_blas():
        try:
            spec, ctrl = _controller(problem, values)
        except (FlexctlError, np.linalg.LinAlgError, ValueError) as exc:
            return Evaluation(u, values, FAILED, "failed", math.inf, None, None, None, (),
                              time.perf_counter() - t0, f"{type(exc).__name__}: {exc}")
        worst, binding, rho_max = -math.inf, None, 0.0
        rank = (-math.inf, False)
        per = []
        unstable = 0
        for sc in problem.scenarios:
            if unstable:
                rho = _spectral_radius(problem, spec, ctrl, sc)
                rho_max = max(rho_max, rho if rho is not None else 0.0)
                unstable += rho is not None and rho >= 1.0
                per.append((sc.index, None, rho))
                continue
            run = verify_scenario(spec, ctrl, sc, ("linear",), reduced=_reduced(problem), keep_series=False,
                                  modal_of=problem.models.modal)
            rho = run.spectral_radius
            rho_max = max(rho_max, rho if rho is not None else 0.0)
            s_rank, s_bind = worst_check(run.checks("linear"))
            s_worst = s_rank[0]
            per.append((sc.index, s_worst, rho))
            if s_rank > rank:
                rank, worst = s_rank, s_worst
                binding = None if s_bind is None else {
                    "check": s_bind["name"], "scenario": sc.index, "value": s_bind["value"],
                    "limit": s_bind["limit"], "unit": s_bind.get("unit", ""),
                    "label": sc.label() or "nominal arm", "plant": "linear", "note": s_bind.get("note", "")}
            if rho is not None and rho >= 1.0:
                unstable = 1
    if unstable:
        objective, status, perf = unstable_objective(unstable, len(problem.scenarios), rho_max), "unstable", None
    elif worst > 1.0:
        mean = float(np.mean([max(w, 0.0) for _, w, _ in per]))
        objective, status, perf = 1.0 + worst + mean / RATIO_CAP ** 2, "infeasible", None
    else:
        perf = float(np.mean([max(w, 0.0) for _, w, _ in per]))
        objective, status = perf, "feasible"
    return Evaluation(u, values, float(objective), status, worst, binding, rho_max, perf, tuple(per),
                      time.perf_counter() - t0, unstable_count=unstable)


def _spectral_radius(problem: TuneProblem, spec: DesignSpec, ctrl: Controller, sc: Any) -> float | None:
    """Spectral radius of ``ctrl`` in the sampled loop with scenario ``sc``'s full linear plant, as
    :func:`~flexctl.verification.scenarios.verify_scenario` computes it, without the simulation;
    None for a controller without a linear form."""
    from ..plant.modal import full_plant
    from ..uncertainty import scenario_arm
    from ..verification.harness import linear_form, verified_outputs
    from ..verification.modes import closed_loop_modes

    lin = linear_form(ctrl)
    if lin is None:
        return None
    G = full_plant(problem.models.modal(scenario_arm(spec.arm, sc)), verified_outputs(ctrl))
    return closed_loop_modes(lin, G).spectral_radius


def confirm_scenario(problem: TuneProblem, u: Sequence[float], index: int, plants: Sequence[str]) -> dict:
    """Verify candidate ``u`` on scenario ``index`` of the problem on ``plants``: the records
    (:class:`~flexctl.verification.scenarios.ScenarioRun` without time series)."""
    values = problem.tune.values(np.array(u, float))
    sc = next(s for s in problem.scenarios if s.index == index)
    return _confirm(problem, values, sc, plants)


def map_scenario(problem: TuneProblem, u: Sequence[float], k: int) -> dict:
    """Candidate ``u`` on point ``k`` of the payload x stiffness heat-map grid (full linear plant)."""
    from ..uncertainty import map_scenarios

    _, _, grid = map_scenarios(problem.spec.uncertainty, problem.spec.arm)
    return _confirm(problem, problem.tune.values(np.array(u, float)), grid[k], ("linear",))


def _confirm(problem: TuneProblem, values: Mapping[str, float], sc: Any, plants: Sequence[str]) -> dict:
    from .._blas import single_threaded_blas
    from ..verification.scenarios import verify_scenario

    with single_threaded_blas():
        spec, ctrl = _controller(problem, values)
        run = verify_scenario(spec, ctrl, sc, tuple(plants), reduced=_reduced(problem), keep_series=False,
                              modal_of=problem.models.modal)
    return {"scenario": sc.index, "values": dict(sc.values), "label": sc.label() or "nominal arm", "kind": sc.kind, "records": run.records,
            "spectral_radius": run.spectral_radius}
