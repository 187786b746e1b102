"""Run a tuning problem: differential evolution over the ``[tune]`` box, then the nonlinear confirmation.

The optimizer is :func:`scipy.optimize.differential_evolution` on the unit box of the tuned
keys, seeded (``[tune] seed``), with the start design as a member of the first population,
no gradient polish, and ``updating="deferred"``: each generation is one batch of candidates
evaluated in parallel by :class:`Executor` (the scenario stage's worker processes, or the workers
of a Dask scheduler as ``flexctl sweep`` uses them), returned in order, so the result does not depend
on how many workers ran it.  The run stops at ``[tune] budget`` evaluations.

The best candidate (least objective, :mod:`flexctl.tune.problem`) that meets every
requirement on every scenario's full linear plant is then confirmed: the nominal arm on the
design model, and the nominal arm, every vertex of the uncertainty box and the
``confirm_worst`` interior scenarios of least margin on the nonlinear plant.  If it fails
there, the next-best feasible candidate is tried (:data:`CONFIRM_ATTEMPTS` in all).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .problem import Evaluation, TuneProblem, confirm_scenario, evaluate_candidate, map_scenario

__all__ = ["Executor", "TuneResult", "Confirmation", "run_tune", "confirm", "map_values", "CONFIRM_ATTEMPTS"]

#: feasible candidates tried on the nonlinear plant, best first
CONFIRM_ATTEMPTS = 2


def _tune_task(problem: TuneProblem, task: tuple) -> Any:
    """``fn(problem, item)`` for ``task = (fn, item)``: one task of :class:`Executor`'s pool."""
    fn, item = task
    return fn(problem, item)


class Executor:
    """Ordered map of ``fn(problem, item)`` (``fn`` a module-level function): on the scenario
    stage's worker pool (:class:`flexctl.verification.scenarios._ScenarioPool`: in this process for
    ``workers == 1``, otherwise worker processes started once with the problem, which is inherited
    and not sent with each task, and which leave Ctrl-C to this process), or on a Dask client
    (``client`` or ``scheduler``, as :func:`flexctl.sweep.runner.make_client` makes it; the problem
    is scattered to its workers once)."""

    def __init__(self, problem: TuneProblem, workers: int = 2, scheduler: str | None = None, client: Any = None):
        from ..verification.scenarios import _ScenarioPool

        self.problem = problem
        self.workers = workers
        self._pool = None
        self._client = client
        self._own_client = False
        self._ctx = None
        if client is None and scheduler is not None:
            from ..sweep.runner import make_client

            self._client = make_client(scheduler)
            self._own_client = True
        if self._client is not None:
            self._ctx = self._client.scatter(problem, broadcast=True)
            self.workers = max(len(self._client.scheduler_info().get("workers", {})), 1)
        else:
            self._pool = _ScenarioPool(problem, workers, run=_tune_task)

    def map(self, fn: Callable, items: Sequence[Any], done: Callable[[Any], None] | None = None) -> list:
        """``[fn(problem, item) for item in items]``; ``done(result)`` as each finishes."""
        items = list(items)
        if self._client is not None:
            from distributed import as_completed as dask_completed

            futs = [self._client.submit(fn, self._ctx, it, pure=False) for it in items]
            index = {f.key: i for i, f in enumerate(futs)}
            out: list = [None] * len(items)
            for f in dask_completed(futs):
                out[index[f.key]] = f.result()
                if done:
                    done(out[index[f.key]])
            return out
        return self._pool.map([(fn, it) for it in items], lambda _i, r: done(r) if done else None)

    def close(self, stop: bool = False) -> None:
        """Release the workers; ``stop``: at once, running tasks abandoned (an interruption)."""
        if self._pool is not None:
            self._pool.close(stop=stop)
            self._pool = None
        if self._own_client and self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        self.close(stop=exc_type is not None)


@dataclass(frozen=True)
class Confirmation:
    """A candidate verified on the nonlinear plant (and the nominal arm on the design model)."""

    evaluation: Evaluation
    runs: tuple                # confirm_scenario records
    passed: bool
    failures: tuple            # (scenario, plant, check, value, limit) of each failed check

    def as_dict(self) -> dict:
        return {"values": self.evaluation.values, "passed": self.passed,
                "failures": [list(f) for f in self.failures], "runs": list(self.runs)}


@dataclass
class TuneResult:
    """What :func:`run_tune` found: every evaluation in order, the start, the best, its confirmation."""

    problem: TuneProblem
    history: list
    start: Evaluation
    best: Evaluation
    confirmation: Confirmation | None
    seconds: float
    confirm_seconds: float = 0.0
    first_feasible_s: float | None = None
    first_feasible_eval: int | None = None
    workers: int = 1
    attempts: list = field(default_factory=list)

    @property
    def confirmed(self) -> bool:
        return self.confirmation is not None and self.confirmation.passed

    @property
    def evaluations_per_second(self) -> float:
        return len(self.history) / self.seconds if self.seconds > 0 else math.nan


class _Batch:
    """The map DE calls with a generation: evaluates, records and reports each candidate."""

    def __init__(self, executor: Executor, budget: int, bar: Any, t0: float):
        self.executor, self.budget, self.bar, self.t0 = executor, budget, bar, t0
        self.history: list[Evaluation] = []
        self.first_feasible: tuple[float, int] | None = None

    def _done(self, ev: Evaluation) -> None:
        if ev.feasible and self.first_feasible is None:
            self.first_feasible = (time.perf_counter() - self.t0, -1)
        if self.bar is not None:
            self.bar.update("failed" if ev.status == "failed" else "ok", ev.feasible)

    def __call__(self, func: Callable, population: Any) -> list[float]:
        pts = [tuple(float(v) for v in x) for x in population]
        left = self.budget - len(self.history)
        run, skip = pts[:max(left, 0)], pts[max(left, 0):]
        evs = self.executor.map(evaluate_candidate, run, self._done)
        self.history.extend(evs)
        if self.first_feasible is not None and self.first_feasible[1] < 0:
            k = next(i for i, e in enumerate(self.history) if e.feasible)
            self.first_feasible = (self.first_feasible[0], k)
        return [e.objective for e in evs] + [math.inf] * len(skip)


def run_tune(problem: TuneProblem, *, executor: Executor, budget: int | None = None, progress: bool = False,
             confirm_candidates: bool = True) -> TuneResult:
    """Tune ``problem`` (module docstring) with at most ``budget`` evaluations (default ``[tune] budget``).

    ``confirm_candidates=False`` stops after the search (no nonlinear confirmation: the result
    is then never ``confirmed``)."""
    from scipy.optimize import differential_evolution

    from .._progress import Progress

    tune = problem.tune
    budget = tune.budget if budget is None else budget
    n = len(tune.parameters)
    pop = tune.popsize * n
    bar = Progress(budget, unit="evaluations") if progress else None
    t0 = time.perf_counter()
    batch = _Batch(executor, budget, bar, t0)
    x0 = np.clip(tune.start(problem.spec.controller_settings), 0.0, 1.0)

    def _stop(*_args: Any, **_kw: Any) -> bool:
        return len(batch.history) >= budget

    differential_evolution(_objective_placeholder, [(0.0, 1.0)] * n, popsize=tune.popsize,
                           maxiter=max(budget // pop, 1), tol=0.0, atol=0.0, rng=np.random.default_rng(tune.seed),
                           polish=False, updating="deferred", workers=batch, x0=x0, init="latinhypercube",
                           callback=_stop)
    seconds = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    hist = batch.history
    start = next((e for e in hist if np.allclose(e.u, x0)), None)
    if start is None:                               # not in the first batch (budget of zero evaluations)
        start = evaluate_candidate(problem, tuple(x0))
    best = min(hist, key=lambda e: e.objective) if hist else start
    res = TuneResult(problem, hist, start, best, None, seconds, workers=executor.workers,
                     first_feasible_s=None if batch.first_feasible is None else batch.first_feasible[0],
                     first_feasible_eval=None if batch.first_feasible is None else batch.first_feasible[1])
    t1 = time.perf_counter()
    seen: set = set()
    tried = 0
    for ev in sorted((e for e in hist if e.feasible and confirm_candidates), key=lambda e: e.objective):
        key = tuple(sorted(ev.values.items()))
        if key in seen:
            continue
        seen.add(key)
        c = confirm(problem, ev, executor, progress=progress)
        res.attempts.append(c)
        tried += 1
        if c.passed:
            res.confirmation, res.best = c, ev
            break
        if tried >= CONFIRM_ATTEMPTS:
            break
    if res.confirmation is None and res.attempts:
        res.confirmation = res.attempts[0]
        res.best = res.attempts[0].evaluation
    res.confirm_seconds = time.perf_counter() - t1
    return res


def _objective_placeholder(x: np.ndarray) -> float:   # pragma: no cover - the batch map evaluates
    raise AssertionError("evaluated through the batch map")


def confirmation_plan(problem: TuneProblem, ev: Evaluation) -> list[tuple[int, tuple[str, ...]]]:
    """(scenario index, plants) of the confirmation of ``ev`` (module docstring)."""
    worst = {i: w for i, w, _ in ev.per_scenario}
    interior = sorted((-worst.get(s.index, math.inf), s.index) for s in problem.scenarios if s.kind == "interior")
    plan = [(-1, ("reduced", "nonlinear"))]
    plan += [(s.index, ("nonlinear",)) for s in problem.scenarios if s.kind == "vertex"]
    plan += [(i, ("nonlinear",)) for _, i in interior[:problem.tune.confirm_worst]]
    return plan


def _confirm_item(problem: TuneProblem, item: tuple) -> dict:
    u, index, plants = item
    return confirm_scenario(problem, u, index, plants)


def confirm(problem: TuneProblem, ev: Evaluation, executor: Executor, progress: bool = False) -> Confirmation:
    """Verify candidate ``ev`` on the confirmation scenarios (module docstring)."""
    from .._progress import Progress

    plan = confirmation_plan(problem, ev)
    bar = Progress(len(plan), unit="nonlinear runs") if progress else None

    def done(r: dict) -> None:
        if bar is not None:
            bar.update("ok", all(rec["passed"] for rec in r["records"].values()))

    runs = executor.map(_confirm_item, [(ev.u, i, p) for i, p in plan], done)
    if bar is not None:
        bar.close()
    failures = []
    for r in runs:
        for plant, rec in r["records"].items():
            for c in rec["checks"]:
                if not c["passed"]:
                    failures.append((r["scenario"], plant, c["name"], c["value"], c["limit"]))
    return Confirmation(ev, tuple(runs), not failures, tuple(failures))


def _map_item(problem: TuneProblem, item: tuple) -> dict:
    u, k = item
    return map_scenario(problem, u, k)


def map_values(problem: TuneProblem, u: Sequence[float], executor: Executor) -> list[dict]:
    """Candidate ``u`` on every point of the heat-map grid (full linear plant), in grid order."""
    from ..uncertainty import map_scenarios

    _, _, grid = map_scenarios(problem.spec.uncertainty, problem.spec.arm)
    return executor.map(_map_item, [(tuple(u), k) for k in range(len(grid))])
