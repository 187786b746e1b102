"""Scenario verification: the nominal controller on every plant of a design's uncertainty set.

Each scenario of :func:`flexctl.uncertainty.scenario_set` is a perturbed arm.  Its
verification is the nominal one (:func:`flexctl.verification.verify`, as
:func:`~flexctl.verification.verify_all` runs it) with three things changed: the full
plants are built from the scenario's arm; the rigid feed-forward is computed on the arm
with the scenario's values of the parameters declared ``known`` (the nominal arm for the
others); the reduced-model baseline of the spillover metric is the nominal design model
driven by that feed-forward.  The controller is the nominal one.  A scenario equal to the
nominal arm therefore reproduces the nominal verification exactly.

Stability of each scenario is that of the sampled loop of the controller (its LTI form,
:func:`~flexctl.verification.harness.linear_form`) with the scenario's full linear plant:
spectral radius < 1 (:func:`~flexctl.verification.closed_loop_modes`, which also names the
plant mode of every unstable eigenvalue), the same eigen-analysis as the nominal verification.

:func:`verify_scenarios` runs every scenario on the full linear plant (an LTI controller
through the lifted loop), on the nonlinear plant every vertex of the box and the
``nonlinear_worst`` interior scenarios with the least requirement margin on the linear plant,
and the payload x stiffness grid of the heat maps on the linear plant.  On the design's harder,
reported set (``which="stress"``, the ``[stress]`` table) it runs every scenario on the full
linear plant and only the ``nonlinear_worst`` scenarios with the least margin there (vertices
or not) on the nonlinear plant, and no heat map: the same runs, fewer of them.  "Least margin"
ranks with :meth:`ScenarioRun.severity`: among runs of equal margin (those that stop or never
settle) the one whose loop has the larger spectral radius, an unstable one first, is the worse.  The nonlinear runs take
the design's integrator step (``verification.max_step``) without the nominal run's step check.  The reference and the
reduced-model baseline depend on a scenario only through its feed-forward arm
(:func:`scenario_baseline`): they are computed once for each distinct one.  A vertex starts on
the nonlinear plant as soon as its linear run gave the loop's eigen-analysis, the worst interior
scenarios as soon as every interior one has its linear margin.  Given a model cache
(``models``, a :class:`flexctl.pipeline.ModelCache`), the scenario arms' modal models and
nonlinear plants come from it and the ones built are kept in it, so that the designs sharing an
arm and an uncertainty set (the report's) build them once.

The runs are independent: ``workers`` processes run them (forked from this one on Linux, so the
design, the controller, the design model and the model cache are not sent; one BLAS thread each;
Ctrl-C stops them all): the linear runs, then the nonlinear ones (the longest), the heat map's
short runs last, so that neither process waits for the other at the end; the results are put back
in scenario order and are the serial run's (``workers=1``, in this process).
"""
from __future__ import annotations

import heapq
import itertools
import math
import multiprocessing
import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Callable, Iterable, Sequence

import numpy as np

from ..uncertainty import Scenario, UncertaintySpec, feedforward_arm, map_scenarios, scenario_arm, scenario_set

if TYPE_CHECKING:
    from ..params import ArmParams
    from ..plant.modal import ModalModel
    from ..reduction import ReductionResult
    from ..spec import DesignSpec, Requirements
    from ..synthesis.controller import Controller
    from .harness import VerificationResult
    from .modes import ClosedLoopModes
    from .reference import Reference

__all__ = ["ScenarioRun", "ScenarioStudy", "scenario_baseline", "verify_scenario", "verify_scenarios", "check_margin",
           "rerun_command", "default_workers", "set_spec", "ROBUST_CHECKS", "SET_OPTION"]

#: the requirement keys judged on the scenario study, not on one run
ROBUST_CHECKS = ("robust_pass_fraction", "robust_stable")

#: the design-file tables that declare a scenario set (the judged one, the harder reported one) and the
#: ``flexctl verify`` option that re-runs one scenario of each
SET_OPTION = {"uncertainty": "--scenario", "stress": "--stress-scenario"}


def set_spec(spec: DesignSpec, which: str = "uncertainty") -> DesignSpec:
    """``spec`` whose ``uncertainty`` is its scenario set ``which`` (``uncertainty`` or ``stress``,
    the design-file table): what :func:`verify_scenario` reads the ``known`` parameters from."""
    if which not in SET_OPTION:
        raise ValueError(f"which={which!r}: one of {', '.join(SET_OPTION)}")
    unc = getattr(spec, which)
    if unc is None:
        raise ValueError(f"{spec.file}: the design has no [{which}] table")
    return spec if which == "uncertainty" else replace(spec, uncertainty=unc)


def check_margin(name: str, value: float | None, limit: float, passed: bool) -> float:
    """Normalized margin of one check (>= 0 passes): :func:`flexctl.verification.metrics.check_margin`,
    with ``-inf`` for a value that was not measured and for a failed check without a margin."""
    from .metrics import check_margin as margin

    m = margin(name, value, limit)
    if m is None:
        return math.inf if passed else -math.inf
    return float(m)


@dataclass(frozen=True, eq=False)
class ScenarioRun:
    """One scenario verified on some plants.

    Attributes
    ----------
    scenario : Scenario
    records : dict
        plant -> :meth:`VerificationResult.summary` (metrics, checks, passed, ...).
    spectral_radius : float or None
        Of the controller's LTI form with the scenario's full linear plant (None without one).
    unstable : list of dict
        Its unstable modes (:meth:`ClosedLoopModes.unstable`: ``origin`` names the plant mode).
    series : dict
        plant -> :class:`VerificationResult` (time series), kept for the runs the report draws.
    modes : ClosedLoopModes or None
        The eigen-analysis itself.
    """

    scenario: Scenario
    records: dict
    spectral_radius: float | None
    unstable: list
    series: dict = field(default_factory=dict)
    modes: ClosedLoopModes | None = None

    @property
    def stable(self) -> bool | None:
        return None if self.spectral_radius is None else self.spectral_radius < 1.0

    def passed(self, plant: str) -> bool | None:
        r = self.records.get(plant)
        return None if r is None else bool(r["passed"])

    def checks(self, plant: str) -> list[dict]:
        r = self.records.get(plant)
        return [] if r is None else r["checks"]

    def margin(self, plant: str = "linear") -> float:
        """Least normalized margin over the checks on ``plant`` (-inf when any is unmeasured)."""
        cs = self.checks(plant)
        return min((check_margin(c["name"], c["value"], float(c["limit"]), c["passed"]) for c in cs),
                   default=math.inf)

    def severity(self, plant: str = "linear") -> tuple[float, float]:
        """Sort key, worst first: the least margin on ``plant``, then, among runs of equal margin
        (typically ``-inf``: runs that stop or never settle), the larger spectral radius of the
        loop with the full linear plant first, so that an unstable scenario ranks before a stable one."""
        return self.margin(plant), -(self.spectral_radius if self.spectral_radius is not None else 0.0)


def scenario_baseline(spec: DesignSpec, controller: Controller, ff_arm: ArmParams, *, reduced: ReductionResult,
                      reduced_modes: ClosedLoopModes | None = None) -> tuple[Reference, VerificationResult]:
    """The reference of the scenarios whose feed-forward is computed on ``ff_arm``
    (:func:`~flexctl.uncertainty.feedforward_arm`) and the nominal design model driven by it: the
    reduced-model baseline of their spillover metric.  Both depend on a scenario only through its
    feed-forward arm, so that the scenarios with equal values of the ``known`` parameters share them.

    ``reduced_modes``: the loop's eigen-analysis with the design model, when already computed.
    """
    from .harness import verify
    from .reference import build_reference

    ref = build_reference(replace(spec, arm=ff_arm))
    return ref, verify(spec, controller, "reduced", reduced=reduced, reference=ref, modes=reduced_modes)


def verify_scenario(spec: DesignSpec, controller: Controller, scenario: Scenario,
                    plants: Sequence[str] = ("linear",), *, reduced: ReductionResult, keep_series: bool = True,
                    modes: ClosedLoopModes | None = None, reduced_modes: ClosedLoopModes | None = None,
                    modal_of: Callable[[ArmParams], ModalModel] | None = None,
                    nonlinear_of: Callable[[ArmParams], Any] | None = None,
                    baseline: tuple[Reference, VerificationResult] | None = None) -> ScenarioRun:
    """Verify the nominal ``controller`` of ``spec`` on one scenario (module docstring).

    Parameters
    ----------
    spec : DesignSpec
        The nominal design; ``spec.uncertainty`` says which parameters are known.
    scenario : Scenario
    plants : sequence of {'reduced', 'linear', 'nonlinear'}
        ``reduced`` is the nominal design model driven by the scenario's feed-forward.
    keep_series : bool
        Keep the :class:`VerificationResult` objects (time series) in ``series``.
    modes : ClosedLoopModes, optional
        The loop's eigen-analysis with the scenario's full plant, when already computed.
    reduced_modes : ClosedLoopModes, optional
        The loop's eigen-analysis with the design model (the same in every scenario).
    modal_of : callable, optional
        ``modal_of(arm)``: the complete modal model of an arm (a cache's, e.g.
        :meth:`flexctl.pipeline.ModelCache.modal`); computed from the arm when omitted.
    nonlinear_of : callable, optional
        ``nonlinear_of(arm)``: the full nonlinear plant of an arm
        (:func:`~flexctl.verification.harness.build_nonlinear_plant`, e.g. a cache's
        :meth:`flexctl.pipeline.ModelCache.nonlinear`); built for the run when omitted.
    baseline : (Reference, VerificationResult), optional
        :func:`scenario_baseline` of the scenario's feed-forward arm, when already computed.
    """
    from ..plant import build_fe_model, modal_analysis
    from ..plant.modal import full_plant
    from .harness import linear_form, verified_outputs, verify
    from .linear import LinearPlant
    from .modes import closed_loop_modes

    sspec = replace(spec, arm=scenario_arm(spec.arm, scenario))
    if baseline is None:
        baseline = scenario_baseline(spec, controller, feedforward_arm(spec.arm, spec.uncertainty, scenario),
                                     reduced=reduced, reduced_modes=reduced_modes)
    ref, base = baseline
    lin = linear_form(controller)
    find_modes = modes is None and lin is not None and any(p != "reduced" for p in plants)
    plant = None
    if find_modes or "linear" in plants:
        # the scenario's full plant, built and discretized once: the loop runs it, the eigen-analysis reads it
        outputs = verified_outputs(controller)
        modal = modal_analysis(build_fe_model(sspec.arm)) if modal_of is None else modal_of(sspec.arm)
        G = full_plant(modal, outputs)
        plant = LinearPlant(G, ref.dt, outputs)
        if find_modes:
            modes = closed_loop_modes(lin, G, zoh=plant.model if ref.dt == lin.dt else None)
    models = {"linear": plant, "nonlinear": None if nonlinear_of is None or "nonlinear" not in plants
              else nonlinear_of(sspec.arm)}
    results = {p: base if p == "reduced" else verify(sspec, controller, p, reduced=reduced, baseline=base,
                                                      modes=modes, reference=ref, model=models[p],
                                                      step_check=False)
               for p in plants}
    return ScenarioRun(scenario=scenario, records={p: r.summary() for p, r in results.items()},
                       spectral_radius=None if modes is None else modes.spectral_radius,
                       unstable=[] if modes is None else modes.unstable(),
                       series=dict(results) if keep_series else {}, modes=modes)


def rerun_command(spec: DesignSpec, scenario: Scenario, which: str = "uncertainty") -> str:
    """The command that re-runs one scenario of ``spec``'s set ``which`` alone."""
    return f"flexctl verify {spec.file} {SET_OPTION[which]} {scenario.index}"


@dataclass(frozen=True, eq=False)
class ScenarioStudy:
    """Every scenario of a design's uncertainty set, verified (module docstring).

    Attributes
    ----------
    uncertainty : UncertaintySpec
        The set (the design's ``[uncertainty]`` or ``[stress]`` table, ``which``).
    runs : tuple of ScenarioRun
        The scenario set in order: every run has ``linear``; vertices and the worst interior
        scenarios also ``nonlinear`` (of the ``stress`` set: the worst scenarios only).
    map_payloads, map_stiffness_pct : tuple of float
        Heat-map axes: payload (kg) and the common change of the links' E (%).
    map_runs : tuple of ScenarioRun
        The grid on the full linear plant, stiffness outer, payload inner.
    command : tuple of str
        Re-run command of each scenario (same order as ``runs``).
    which : str
        ``uncertainty`` (the judged set) or ``stress`` (the harder, reported one).
    """

    uncertainty: UncertaintySpec
    runs: tuple
    map_payloads: tuple
    map_stiffness_pct: tuple
    map_runs: tuple
    commands: tuple
    which: str = "uncertainty"

    def plants(self) -> tuple[str, ...]:
        return tuple(p for p in ("linear", "nonlinear") if any(p in r.records for r in self.runs))

    def check_names(self) -> list[str]:
        names: list[str] = []
        for r in self.runs:
            for p in r.records:
                for c in r.checks(p):
                    if c["name"] not in names:
                        names.append(c["name"])
        return names

    def pass_fraction(self, plant: str, check: str | None = None) -> float | None:
        """Fraction of the scenarios run on ``plant`` that pass ``check`` (every check: None)."""
        flags = []
        for r in self.runs:
            if plant not in r.records:
                continue
            if check is None:
                flags.append(r.passed(plant))
            else:
                c = next((c for c in r.checks(plant) if c["name"] == check), None)
                if c is not None:
                    flags.append(bool(c["passed"]))
        return float(np.mean(flags)) if flags else None

    def stable_fraction(self) -> float | None:
        flags = [r.stable for r in self.runs if r.stable is not None]
        return float(np.mean(flags)) if flags else None

    def worst(self, check: str) -> tuple[int, str, dict] | None:
        """(run index, plant, check) of the least margin of ``check`` over every scenario and plant."""
        best = None
        for i, r in enumerate(self.runs):
            for p in r.records:
                c = next((c for c in r.checks(p) if c["name"] == check), None)
                if c is None:
                    continue
                m = check_margin(c["name"], c["value"], float(c["limit"]), c["passed"])
                if best is None or m < best[0]:
                    best = (m, i, p, c)
        return None if best is None else best[1:]

    def worst_overall(self, plant: str) -> int | None:
        """Index of the run with the least margin over every check on ``plant``."""
        cand = [(r.severity(plant), i) for i, r in enumerate(self.runs) if plant in r.records]
        return min(cand)[1] if cand else None

    def binding(self, plant: str) -> dict | None:
        """The worst scenario on ``plant`` (:meth:`worst_overall`) and the check that binds there (its
        least margin): ``{scenario, kind, values, stable, passed, requirement, value, limit, unit,
        margin, command}``; None when no scenario ran on ``plant``."""
        i = self.worst_overall(plant)
        if i is None:
            return None
        r = self.runs[i]
        cs = r.checks(plant)
        c = min(cs, key=lambda c: check_margin(c["name"], c["value"], float(c["limit"]), c["passed"]),
                default=None)
        return {"scenario": r.scenario.index, "kind": r.scenario.kind, "values": dict(r.scenario.values),
                "stable": r.stable, "passed": r.passed(plant), "requirement": None if c is None else c["name"],
                "value": None if c is None else c["value"], "limit": None if c is None else c["limit"],
                "unit": None if c is None else c["unit"], "margin": r.margin(plant), "command": self.commands[i]}

    def robust_checks(self, requirements: Requirements) -> list[dict]:
        """The ``robust_*`` requirements the design lists, judged on this study."""
        out = []
        if requirements.robust_pass_fraction is not None:
            v = self.summary()["pass_fraction"]
            out.append({"name": "robust_pass_fraction", "value": v, "limit": requirements.robust_pass_fraction,
                        "unit": "1", "passed": v is not None and v >= requirements.robust_pass_fraction,
                        "note": "least over the plants of the fraction of scenarios meeting every requirement"})
        if requirements.robust_stable is not None:
            v = self.stable_fraction()
            out.append({"name": "robust_stable", "value": v, "limit": 1.0, "unit": "1",
                        "passed": v is not None and v >= 1.0,
                        "note": "fraction of scenarios whose full linear loop is stable"})
        return out

    def summary(self) -> dict:
        """JSON-ready ``robust`` block: pass fractions, stable fraction, worst scenario per requirement."""
        by_plant = {p: self.pass_fraction(p) for p in self.plants()}
        fracs = [v for v in by_plant.values() if v is not None]
        worst = {}
        requirements = {}
        for name in self.check_names():
            requirements[name] = {p: self.pass_fraction(p, name) for p in self.plants()}
            w = self.worst(name)
            if w is not None:
                i, p, c = w
                sc = self.runs[i].scenario
                worst[name] = {"scenario": sc.index, "plant": p, "value": c["value"], "limit": c["limit"],
                               "unit": c["unit"], "passed": bool(c["passed"]), "values": dict(sc.values),
                               "command": self.commands[i]}
        vert = sum(r.scenario.kind == "vertex" for r in self.runs)
        return {"scenarios": len(self.runs), "vertices": vert, "interior": len(self.runs) - vert,
                "nonlinear_runs": sum("nonlinear" in r.records for r in self.runs),
                "pass_fraction": min(fracs) if fracs else None, "pass_fraction_by_plant": by_plant,
                "stable_fraction": self.stable_fraction(), "requirements": requirements, "worst": worst}


def default_workers() -> int:
    """Worker processes of :func:`verify_scenarios` by default: the cores this process may run on."""
    from .._validate import usable_cpus

    return usable_cpus()


#: (task function, its context) in a worker process of :class:`_ScenarioPool`
_CONTEXT: tuple | None = None


#: a worker's single-threaded BLAS block, open between its tasks too (each task's own is then free),
#: and ``len(sys.modules)`` when it found the libraries
_BLAS_BLOCK: tuple[Any, int] = (None, -1)


def _hold_single_threaded_blas() -> None:
    """In a worker: keep a :func:`~flexctl._blas.single_threaded_blas` block open, opened again when a
    module was imported since it found the libraries (so that the tasks' blocks stay free)."""
    global _BLAS_BLOCK
    from .._blas import single_threaded_blas

    block, modules = _BLAS_BLOCK
    if modules == len(sys.modules):
        return
    if block is not None:
        block.__exit__(None, None, None)
    block = single_threaded_blas()
    block.__enter__()
    _BLAS_BLOCK = (block, len(sys.modules))


def _keep_freed_memory() -> None:
    """In a worker (a process of its own): the C allocator (glibc) keeps the memory numpy frees for
    the next allocation instead of returning it to the system.  A scenario allocates and frees
    arrays of a few MB many times over (the plant, the eigen-analysis' iterations, the loop); each
    one returned to the system is mapped in again page by page at the next.  Elsewhere (no
    ``mallopt``), nothing changes."""
    import ctypes
    import ctypes.util

    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c")).mallopt
    except (OSError, AttributeError, TypeError):
        return
    m_trim_threshold, m_mmap_threshold = -1, -3                 # glibc's malloc.h
    mallopt(m_mmap_threshold, 64 << 20)                         # arrays below 64 MB from the heap
    mallopt(m_trim_threshold, 256 << 20)                        # up to 256 MB of it kept when freed


def _start_worker(run: Callable[[Any, Any], Any], context: Any, pids: Any) -> None:
    """A worker's initializer: report its process id on ``pids`` (the parent's to stop it), keep
    ``run`` and ``context`` for the tasks."""
    global _CONTEXT
    pids.put(os.getpid())
    _CONTEXT = (run, context)
    # Ctrl-C reaches the whole process group; it is the parent's to handle (it stops the workers)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _keep_freed_memory()
    _hold_single_threaded_blas()


def _run_task(context: tuple, task: tuple) -> Any:
    """One task of :func:`verify_scenarios`, with one BLAS thread (the serial run and the workers
    compute the same numbers):

    * ``("baseline", ff_arm)``: :func:`scenario_baseline` of that feed-forward arm;
    * ``("scenario", scenario, plants, keep_series, modes, keep_modes, baseline, send)``:
      :func:`verify_scenario`, and the models of the scenario's arm named in ``send`` (``modal``,
      ``nonlinear``: the ones the parent process's cache lacks), ``(run, {kind: model})``.
    """
    from .._blas import single_threaded_blas

    spec, controller, reduced, red_modes, models = context
    with single_threaded_blas():
        if task[0] == "baseline":
            return scenario_baseline(spec, controller, task[1], reduced=reduced, reduced_modes=red_modes)
        _, scenario, plants, keep_series, modes, keep_modes, baseline, send = task
        run = verify_scenario(spec, controller, scenario, plants, reduced=reduced, keep_series=keep_series,
                              modes=modes, reduced_modes=red_modes, baseline=baseline,
                              modal_of=None if models is None else models.modal,
                              nonlinear_of=None if models is None else models.nonlinear)
    built = {kind: models.kept(kind, scenario_arm(spec.arm, scenario)) for kind in send}
    return (run if keep_modes else replace(run, modes=None)), built


def _worker_task(task: Any) -> Any:
    run, context = _CONTEXT
    _hold_single_threaded_blas()
    return run(context, task)


class _ScenarioPool:
    """Ordered map of ``run(context, task)`` over tasks (default :func:`_run_task`, a scenario of a
    study): in this process (``workers == 1``) or on ``workers`` processes started once (forked on
    Linux: ``context`` is inherited, not sent; each task and its result are), which ignore Ctrl-C
    (the parent stops them).  ``run`` is a module-level function (sent by name elsewhere).

    Each worker reports its process id when it starts (on ``_pids``), so that :meth:`close` can stop
    the workers without the executor's internals."""

    def __init__(self, context: Any, workers: int, run: Callable[[Any, Any], Any] = _run_task):
        self.context = context
        self.workers = workers
        self.run = run
        self._pool: ProcessPoolExecutor | None = None
        if workers > 1:
            fork = sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()
            mp = multiprocessing.get_context("fork" if fork else None)
            self._pids = mp.SimpleQueue()
            self._pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker,
                                             initargs=(run, context, self._pids), mp_context=mp)

    def map(self, tasks: Sequence[Any], done: Callable[[int, Any], None]) -> list:
        """``[run(context, t) for t in tasks]``; ``done(i, result)`` in this process as task ``i`` finishes."""
        res: list = [None] * len(tasks)

        def finished(i: int, r: Any) -> tuple:
            res[i] = r
            done(i, r)
            return ()

        self.run_all([(0, i, t) for i, t in enumerate(tasks)], finished)
        return res

    def run_all(self, entries: Iterable[tuple[Any, Any, Any]],
                done: Callable[[Any, Any], Iterable[tuple[Any, Any, Any]]]) -> None:
        """Run every ``(priority, key, task)`` entry, the least ``priority`` first (equal ones in the
        order given): ``done(key, run(context, task))`` is called in this process as each finishes
        and returns the entries that may run from then on (tasks that needed its result).

        The workers are given one task each and one more queued, the rest are held here, so that a
        task made ready later still runs before the queued ones of a greater priority."""
        heap: list = []
        order = itertools.count()

        def push(new: Iterable[tuple[Any, Any, Any]]) -> None:
            for priority, key, task in new:
                heapq.heappush(heap, (priority, next(order), key, task))

        push(entries)
        if self._pool is None:
            from .._blas import single_threaded_blas

            with single_threaded_blas():        # held over every task, as a worker holds one (free in the tasks)
                while heap:
                    _, _, key, task = heapq.heappop(heap)
                    push(done(key, self.run(self.context, task)))
            return
        running: dict = {}
        while heap or running:
            while heap and len(running) <= self.workers:
                _, _, key, task = heapq.heappop(heap)
                running[self._pool.submit(_worker_task, task)] = key
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in finished:
                push(done(running.pop(f), f.result()))

    def close(self, stop: bool = False) -> None:
        """Shut the workers down; ``stop``: at once, their running tasks abandoned (an interruption
        or a failed task)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if stop:
            pids = set()
            while not self._pids.empty():
                pids.add(self._pids.get())
            for proc in multiprocessing.active_children():      # the workers still running
                if proc.pid in pids:
                    proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        self._pids.close()

    def __enter__(self) -> "_ScenarioPool":
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        self.close(stop=exc_type is not None)


def verify_scenarios(spec: DesignSpec, controller: Controller, *, reduced: ReductionResult,
                     progress: Callable[[str], None] | None = None, workers: int | None = None,
                     models: Any = None, which: str = "uncertainty") -> ScenarioStudy:
    """Verify ``controller`` on every scenario of ``spec.uncertainty`` (module docstring), or of
    ``spec.stress`` with ``which="stress"`` (nonlinear plant on the worst scenarios only, no heat map).

    ``workers``: processes running the scenarios (default :func:`default_workers`; 1: one after
    the other in this process).  ``progress(message)`` is called in this process as each
    scenario finishes.  ``models``: where the scenario arms' modal models and nonlinear plants
    are kept (a :class:`flexctl.pipeline.ModelCache`; the models the workers build are kept in
    it too), so that the designs sharing an arm and an uncertainty set build them once; without
    one each run builds its own.
    """
    from .harness import linear_form
    from .modes import closed_loop_modes

    spec = set_spec(spec, which)
    unc = spec.uncertainty
    judged = which == "uncertainty"             # the judged set: every vertex on the nonlinear plant, a heat map
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers={workers!r}: must be a whole number >= 1")
    if multiprocessing.current_process().daemon:
        workers = 1                             # a daemonic process may not start processes
    note = progress or (lambda _msg: None)
    scen = scenario_set(unc)
    payloads, pct, grid = map_scenarios(unc, spec.arm) if judged else ((), (), ())
    lin = linear_form(controller)
    red_modes = None if lin is None else closed_loop_modes(lin, reduced.system, reduced.kept_modes)
    n_tasks = len(scen) + len(grid)
    workers = min(workers, max(n_tasks, 1))

    # the tasks, least priority first: the baselines (every run needs one), every scenario on the
    # linear plant, the nonlinear runs (a vertex's once its linear run gave the loop's eigen-analysis,
    # the worst interior scenarios once every interior one has its linear margin), the heat map
    items = [(i, sc) for i, sc in enumerate(scen)] + [(len(scen) + j, sc) for j, sc in enumerate(grid)]
    scenario_of = dict(items)
    ff_of = {i: feedforward_arm(spec.arm, unc, sc) for i, sc in items}
    waiting: dict = {}                          # feed-forward arm -> the runs waiting for its baseline
    for i, _sc in items:
        waiting.setdefault(ff_of[i], []).append(i)
    # the scenarios whose worst ``nonlinear_worst`` (on the linear plant) also run on the nonlinear plant
    ranked_pool = [i for i, sc in enumerate(scen) if sc.kind != "vertex" or not judged]
    baselines: dict = {}
    out: dict[int, ScenarioRun] = {}
    nl_runs: dict[int, ScenarioRun] = {}
    in_pool = workers > 1

    def task(i: int, plant: str, modes: ClosedLoopModes | None = None) -> tuple[int, tuple, tuple]:
        """The entry of scenario ``i`` (a heat-map point from ``len(scen)`` on) on ``plant``."""
        sc = scenario_of[i]
        kind = "modal" if plant == "linear" else "nonlinear"
        # the models of the scenario's arm a worker builds that this process's cache lacks
        send = (kind,) if in_pool and models is not None and models.kept(kind, scenario_arm(spec.arm, sc)) is None \
            else ()
        heat_map = i >= len(scen)
        priority = 3 if heat_map else 1 if plant == "linear" else 2
        return (priority, (plant, i), ("scenario", sc, (plant,), not heat_map, modes,
                                       not heat_map and plant == "linear", baselines[ff_of[i]], send))

    def done(key: tuple, result: Any) -> list:
        if key[0] == "baseline":
            baselines[key[1]] = result
            return [task(i, "linear") for i in waiting.pop(key[1])]
        plant, i = key
        run, built = result
        for kind, model in built.items():
            if model is not None:
                models.keep(kind, scenario_arm(spec.arm, scenario_of[i]), model)
        if plant == "nonlinear":
            nl_runs[i] = run
            note(f"scenario {run.scenario.index} nonlinear")
            return []
        out[i] = run
        if i >= len(scen):
            note("heat map")
            return []
        note(f"scenario {run.scenario.index} linear")
        if run.scenario.kind == "vertex" and judged:
            return [task(i, "nonlinear", run.modes)]
        if all(k in out for k in ranked_pool):
            ranked = sorted((out[k].severity("linear"), k) for k in ranked_pool)
            return [task(k, "nonlinear", out[k].modes) for _, k in ranked[:unc.nonlinear_worst]]
        return []

    # the baselines of the scenarios before those of the heat map's points only
    ff_arms = sorted(waiting, key=lambda arm: min(waiting[arm]) >= len(scen))
    with _ScenarioPool((spec, controller, reduced, red_modes, models), workers) as pool:
        pool.run_all([(0, ("baseline", arm), ("baseline", arm)) for arm in ff_arms], done)
    runs = [out[i] for i in range(len(scen))]
    for i, nl in nl_runs.items():
        runs[i] = replace(runs[i], records={**runs[i].records, **nl.records},
                          series={**runs[i].series, **nl.series})
    map_runs = [out[len(scen) + j] for j in range(len(grid))]
    study = ScenarioStudy(unc, tuple(runs), payloads, pct, tuple(map_runs),
                          tuple(rerun_command(spec, r.scenario, which) for r in runs), which)
    # only the worst run on each plant keeps its time series (the nominal vs worst-case figure)
    keep = {(study.worst_overall(p), p) for p in study.plants()}
    for i, r in enumerate(study.runs):
        for p in list(r.series):
            if (i, p) not in keep:
                del r.series[p]
    return study
