"""Run a sweep: one Dask task per sample, rows streamed to disk as they finish.

The evaluation is pluggable: ``evaluate(sample, context) -> mapping`` returns the
sample's metrics (numbers), its requirement checks (booleans under ``"pass.<name>"``,
optionally the checked value under ``"value.<name>"`` and a normalized margin, >= 0
passing, under ``"margin.<name>"``, which ranks the worst samples) and, when the sample
could not be verified (divergence...), a ``"failure"`` reason.
An exception raised by ``evaluate`` (solver error) also makes a failed row with its
reason.  ``context`` (the nominal controller and models) is shipped to the workers once.
"""
from __future__ import annotations

import asyncio
import logging
import math
import time
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from .._blas import single_threaded_blas
from .._progress import Progress
from .samples import SweepSample
from .store import ResultStore

__all__ = ["Evaluate", "SweepRun", "evaluate_row", "run_sweep", "run_serial", "make_client"]

#: distinct warning messages kept per row
_MAX_WARNINGS = 5
#: times a sample is submitted when its finished result is lost in transit
_MAX_RESUBMIT = 3

Evaluate = Callable[[SweepSample, Any], Mapping[str, Any]]


@dataclass(frozen=True)
class SweepRun:
    """What one invocation of :func:`run_sweep` did.

    Attributes
    ----------
    folder : Path
        The results folder.
    rows : tuple of dict
        Every row on disk after the run (finished earlier or now), in finishing order.
    ran, skipped : int
        Samples evaluated in this run / found finished on disk.
    seconds : float
        Wall time of the evaluation loop (s), cluster start-up excluded.
    workers : int
        Dask workers used (0: serial loop in this process).
    """

    folder: Path
    rows: tuple[dict[str, Any], ...]
    ran: int
    skipped: int
    seconds: float
    workers: int

    @property
    def samples_per_second(self) -> float:
        return self.ran / self.seconds if self.seconds > 0 else math.nan


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except (ImportError, ValueError):
        return "local"


def evaluate_row(sample: SweepSample, evaluate: Evaluate, context: Any) -> tuple[dict[str, Any], float, str]:
    """Evaluate one sample into a results row; never raises for a failing sample.

    Returns
    -------
    row : dict
        ``id, index, status, params, metrics, passed, reason, warnings`` (see :mod:`.store`);
        ``warnings`` lists the distinct warnings the evaluation raised (recorded, not printed).
    seconds : float
        Wall time of the evaluation (s).
    worker : str
        Name of the Dask worker (``"local"`` outside Dask).
    """
    t0 = time.perf_counter()
    metrics: dict[str, Any] = {}
    reason = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # emitted when the garbage collector happens to run, not by the evaluation: not reproducible
        warnings.simplefilter("ignore", ResourceWarning)
        try:
            # one BLAS thread, as in a Dask worker process (the nanny starts it so): the serial run
            # and the workers compute the same rows, and two workers do not fight over two cores
            with single_threaded_blas():
                out = dict(evaluate(sample, context))
            reason = out.pop("failure", None)
            metrics = out
        except Exception as exc:  # a failing sample is a result, recorded with its reason
            reason = f"{type(exc).__name__}: {exc}"
    seen = sorted({f"{w.category.__name__}: {str(w.message)[:200]}" for w in caught})
    checks = [bool(v) for k, v in metrics.items() if k.startswith("pass.")]
    status = "failed" if reason else "ok"
    passed = False if reason else (all(checks) if checks else None)
    row = {"id": sample.id, "index": sample.index, "status": status, "params": dict(sample.values),
           "metrics": metrics, "passed": passed, "reason": None if reason is None else str(reason),
           "warnings": seen[:_MAX_WARNINGS] + ([f"... {len(seen) - _MAX_WARNINGS} more"] if len(seen) > _MAX_WARNINGS
                                                else [])}
    return row, time.perf_counter() - t0, _worker_name()


def _failed_row(sample: SweepSample, reason: str) -> dict[str, Any]:
    return {"id": sample.id, "index": sample.index, "status": "failed", "params": dict(sample.values),
            "metrics": {}, "passed": False, "reason": reason, "warnings": []}


#: where a local cluster's scheduler serves HTTP: a free port on the loopback interface (``None``
#: would still bind the scheduler's HTTP server, to the fixed port 8787 on every interface)
LOCAL_HTTP_ADDRESS = "127.0.0.1:0"


def make_client(scheduler: str | None = None, workers: int = 2) -> Any:
    """A Dask client: on ``scheduler`` (an address) or on a new process ``LocalCluster``.

    The local cluster has ``workers`` single-threaded worker processes, worker saturation 1 (no
    task queued behind the running one), its scheduler's HTTP server (the dashboard, when bokeh is
    installed) on a free port of the loopback interface, so that local clusters running at once
    do not contend for one port, and is closed with the client (``client.close();
    client.cluster.close()``).
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return Client(scheduler, timeout="15s")
    import dask

    # One task per worker at a time (no queued tasks on a worker): a worker that dies takes
    # only its running sample with it, and samples last seconds, so prefetching gains nothing.
    # The cluster's own logs are silenced up to CRITICAL: a sample's failure reaches the sweep as
    # its row's error, a lost worker is restarted by its nanny, and after a Ctrl-C the workers that
    # are still finishing would otherwise log their lost scheduler heartbeat on the user's terminal.
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=LOCAL_HTTP_ADDRESS, silence_logs=logging.CRITICAL,
                               preload=["flexctl.sweep._worker_signals"])   # Ctrl-C is the client's
    return Client(cluster)


def _identity(x: Any) -> Any:
    return x


def _pending(samples: Sequence[SweepSample], store: ResultStore) -> list[SweepSample]:
    return [s for s in samples if s.id not in store.done]


def run_serial(samples: Sequence[SweepSample], evaluate: Evaluate, context: Any, folder: str | Path, *,
               retry_failed: bool = False, progress: bool = False) -> SweepRun:
    """The same sweep as :func:`run_sweep` as a plain loop in this process."""
    with ResultStore.open(folder, retry_failed=retry_failed) as store:
        todo = _pending(samples, store)
        bar = Progress(len(todo), len(samples) - len(todo)) if progress else None
        t0 = time.perf_counter()
        for s in todo:
            row, sec, worker = evaluate_row(s, evaluate, context)
            store.write(row, seconds=sec, worker=worker)
            if bar:
                bar.update(row["status"], row["passed"])
        dt = time.perf_counter() - t0
        if bar:
            bar.close()
        return SweepRun(Path(folder), tuple(store.rows), len(todo), len(samples) - len(todo), dt, 0)


def run_sweep(samples: Sequence[SweepSample], evaluate: Evaluate, context: Any, folder: str | Path, *,
              client: Any = None, scheduler: str | None = None, workers: int = 2, retry_failed: bool = False,
              progress: bool = False) -> SweepRun:
    """Run the samples not yet on disk as Dask tasks; write each row once, as it finishes.

    Parameters
    ----------
    samples : sequence of SweepSample
    evaluate : callable
        ``evaluate(sample, context) -> mapping`` (module-level, picklable).
    context : object
        Shipped once (the argument of one task whose result every sample task depends on).
    folder : path
        Results folder (``results.jsonl``; created; resumed when it exists).
    client : distributed.Client, optional
        Use this client (left open).  Otherwise one is made by :func:`make_client`
        from ``scheduler`` / ``workers`` and closed at the end.
    retry_failed : bool
        Run again the samples recorded as failed.
    progress : bool
        Draw a progress bar on stderr.

    Notes
    -----
    A worker that dies mid-task makes the scheduler run the task elsewhere (up to
    ``distributed.scheduler.allowed-failures`` times); only the client writes rows,
    once per id, so a retried task is written once.  A task that kills too many
    workers is recorded as failed (``KilledWorker``).
    """
    from distributed import KilledWorker, as_completed

    store = ResultStore.open(folder, retry_failed=retry_failed)
    own = client is None
    try:
        todo = _pending(samples, store)
        skipped = len(samples) - len(todo)
        if not todo:
            return SweepRun(Path(folder), tuple(store.rows), 0, skipped, 0.0, 0)
        if own:
            client = make_client(scheduler, workers)
        n_workers = len(client.scheduler_info().get("workers", {}))
        bar = Progress(len(todo), skipped) if progress else None
        t0 = time.perf_counter()
        token = uuid.uuid4().hex[:8]
        # The context travels once, inside the graph, as the argument of a task: workers fetch
        # its result from each other, and the scheduler recomputes it if every holder dies
        # (scattered data would be lost with its workers).
        ctx = client.submit(_identity, context, key=f"flexctl-sweep-context-{token}", pure=False)
        by_key: dict[str, SweepSample] = {}
        attempts: dict[str, int] = {}

        def submit(s: SweepSample) -> Any:
            attempts[s.id] = attempts.get(s.id, 0) + 1
            f = client.submit(evaluate_row, s, evaluate, ctx, pure=False,
                              key=f"flexctl-sweep-{s.id}-{token}-{attempts[s.id]}")
            by_key[f.key] = s
            return f

        queue = as_completed([submit(s) for s in todo])
        for fut in queue:
            s = by_key.pop(fut.key)
            try:
                row, sec, worker = fut.result()
            except KilledWorker as exc:          # it killed allowed-failures + 1 workers
                row, sec, worker = _failed_row(s, f"KilledWorker: {exc}"), None, None
            except (Exception, asyncio.CancelledError) as exc:
                # finished, but its result was lost with its worker before the client got it
                fut.release()
                if attempts[s.id] < _MAX_RESUBMIT:
                    queue.add(submit(s))
                    continue
                row, sec, worker = _failed_row(s, f"{type(exc).__name__}: {exc}"), None, None
            fut.release()
            store.write(row, seconds=sec, worker=worker)
            if bar:
                bar.update(row["status"], row["passed"])
        dt = time.perf_counter() - t0
        if bar:
            bar.close()
        return SweepRun(Path(folder), tuple(store.rows), len(todo), skipped, dt, n_workers)
    finally:
        store.close()
        if own and client is not None:
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None:
                cluster.close()
