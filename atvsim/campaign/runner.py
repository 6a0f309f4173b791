"""Run a campaign on Dask distributed: resolve, skip what is complete, submit, store.

Call order::

    summary = run_campaign("campaign.toml", "out/campaign")            # embedded LocalCluster
    summary = run_campaign(path, outdir, scheduler="tcp://host:8786")  # an existing cluster

1. :func:`~atvsim.campaign.spec.load_campaign` validates the file; the base scenario is
   loaded (``load_fn``, default :func:`atvsim.scenario.load_scenario`) and the runs
   resolved, each with its id (the SHA-256 of its resolved scenario).
2. The store (``outdir``) is opened; every run is planned in the index; runs already
   complete (index says done *and* their Parquet file reads) are skipped.
3. Each remaining run is submitted as one Dask task (``pure=False``) running
   :func:`execute_run` in a worker process; it calls ``run_fn(scenario, None)``
   (default :func:`atvsim.scenario.run_scenario`), computes the metrics and returns a
   :class:`~atvsim.campaign.store.RunOutcome` holding the time series.
4. The driver (this process, the only writer) stores each outcome as it arrives:
   Parquet file atomically, then the index row in one transaction.

Failures: an exception inside the run (invalid scenario, failing FMU, missing metric
variable) is a failed run with its message, never retried. A worker that dies under a
run (``KilledWorker``) gets the run resubmitted, up to ``retries`` more attempts, then
the run is recorded failed with the error; the campaign goes on. Losing the scheduler
aborts the campaign (completed runs stay stored; a rerun resumes).

One run per process: pythonfmu FMUs share their process's interpreter, so each task
holds a process-wide lock while it runs; a worker started with several threads still
runs its tasks one at a time (the driver warns about such workers).
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing
import os
import resource
import shutil
import socket
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CosimError, OutputWriteError

from ..exit import at_exit_skip_destructors
from .spec import MetricSpec, RunSpec, check_runs, load_campaign, resolve_runs
from .store import CampaignStore, RunOutcome, Status, utc_now

log = logging.getLogger("atvsim")

RunFn = Callable[[dict[str, Any], Path | None], Any]
"""``run_fn(scenario, outdir) -> RunResult``-like (``.data``, ``.status``, ``.reason``,
``.events``, ``.end_time``); it must be picklable (a module-level function)."""
LoadFn = Callable[[Path], dict[str, Any]]

DEFAULT_RETRIES = 2
_PROCESS_LOCK = threading.Lock()


@dataclass(frozen=True)
class RunTask:
    """What a worker needs for one attempt of one run (shipped by Dask with cloudpickle)."""

    id: str
    scenario: dict[str, Any]
    metrics: tuple[MetricSpec, ...]
    run_fn: RunFn
    attempt: int = 1


@dataclass
class CampaignSummary:
    """The outcome of :func:`run_campaign`.

    ``total`` runs planned = ``done + failed + skipped`` (+ any left pending by an
    interruption). ``wall_s`` [s] is the whole call; ``startup_s`` [s] the part spent
    connecting to or starting the cluster. ``failures`` maps run id -> error message.
    """

    name: str
    outdir: Path
    total: int
    done: int = 0
    failed: int = 0
    skipped: int = 0
    wall_s: float = 0.0
    startup_s: float = 0.0
    workers: int = 0
    failures: dict[str, str] = field(default_factory=dict)

    @property
    def runs_per_hour(self) -> float:
        """Throughput of the runs executed now [1/h], cluster start-up excluded."""
        busy = self.wall_s - self.startup_s
        return (self.done + self.failed) * 3600.0 / busy if busy > 0 else float("nan")

    def __str__(self) -> str:
        on = f" on {self.workers} worker(s)" if self.workers else ""
        return (
            f"campaign {self.name}: {self.total} runs: {self.done} done, {self.failed} failed, "
            f"{self.skipped} skipped (already done); {self.wall_s:.1f} s wall{on}"
        )


# --------------------------------------------------------------------------- worker side


def _scenario_run(scenario: dict[str, Any], outdir: Path | None) -> Any:
    from ..scenario import run_scenario

    return run_scenario(scenario, outdir)


def _model_identity():
    from ..scenario import model_identity

    return model_identity


def _scenario_load(path: Path) -> dict[str, Any]:
    """The base scenario's document (the campaign's overrides go there), checked first."""
    from ..scenario import load_scenario

    return dict(load_scenario(path).document)


def _scenario_parse(doc: dict[str, Any]) -> Any:
    """Parse a run's scenario document (``atvsim.scenario.parse_scenario``): every
    problem of its keys and values, without building or running anything."""
    from ..scenario import parse_scenario

    return parse_scenario(doc)


def _peak_rss_mb() -> float:
    """Peak resident memory of this process [MiB] (Linux reports ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _event_dict(event: Any) -> dict[str, Any]:
    if dataclasses.is_dataclass(event):
        return {k: (str(v) if not isinstance(v, int | float | None) else v) for k, v in vars(event).items()}
    return {"message": str(event)}


class _Quiet:
    """Within a run on a worker, the project's logs (``cosim``, where the master echoes
    each event, and ``atvsim``) go nowhere: the run's events travel back in its outcome,
    and the driver prints its warnings above the progress bar, tagged with the run's id
    (``warning_lines``). Set under the process lock: one run per process at a time."""

    LOGGERS = ("cosim", "atvsim")

    def __enter__(self) -> None:
        self.handler = logging.NullHandler()
        self.saved = []
        for name in self.LOGGERS:
            logger = logging.getLogger(name)
            self.saved.append((logger, logger.propagate))
            logger.addHandler(self.handler)
            logger.propagate = False

    def __exit__(self, *exc: object) -> None:
        for logger, propagate in self.saved:
            logger.removeHandler(self.handler)
            logger.propagate = propagate


def warning_lines(outcome: RunOutcome) -> list[str]:
    """The run's warning and error events, one line each, named by the run's id."""
    out = []
    for e in outcome.events:
        if e.get("kind") in ("warning", "error"):
            t = e.get("time")
            when = "-" if t is None else f"{t:.6g}"
            where = f" [{e['component']}]" if e.get("component") else ""
            out.append(f"run {outcome.id[:12]}: t={when} {e['kind']}{where}: {e.get('message', '')}")
    return out


def execute_run(task: RunTask) -> RunOutcome:
    """Run one scenario in this worker process and return its outcome (never raises).

    Holds the process-wide lock for the whole run. An exception from ``run_fn`` or a
    metric becomes a failed outcome with ``"Type: message"``; partial results carried
    by the error (``err.result``) are kept. The master's log is quiet meanwhile
    (:class:`_Quiet`): its events are in the outcome.
    """
    if multiprocessing.parent_process() is not None:  # a worker process, not the driver
        at_exit_skip_destructors()  # its exit must not run pythonfmu's faulty destructor (atvsim.exit)
    with _PROCESS_LOCK, _Quiet():
        out = RunOutcome(task.id, Status.DONE, attempts=task.attempt, started=utc_now())
        out.worker = f"{socket.gethostname()}:{os.getpid()}"
        t0, c0 = time.perf_counter(), time.process_time()
        result = None
        try:
            result = task.run_fn(task.scenario, None)
            out.metrics = {m.name: m.evaluate(result.data) for m in task.metrics}
        except Exception as err:
            out.status = Status.FAILED
            out.error = f"{type(err).__name__}: {err}"
            result = result if result is not None else getattr(err, "result", None)
        out.wall_s = time.perf_counter() - t0
        out.cpu_s = time.process_time() - c0
        out.finished = utc_now()
        if result is not None:
            out.data = {k: np.asarray(v) for k, v in getattr(result, "data", {}).items()}
            out.units = {"time": "s", **dict(getattr(result, "units", None) or {})}
            out.sim_status = str(getattr(result, "status", "") or "")
            out.reason = str(getattr(result, "reason", "") or "")
            out.end_time = float(getattr(result, "end_time", float("nan")))
            out.events = [_event_dict(e) for e in getattr(result, "events", [])]
        out.peak_rss_mb = _peak_rss_mb()
        return out


# --------------------------------------------------------------------------- driver side


def _connect(scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    """A Dask client, and the embedded cluster it owns (None for an external scheduler)."""
    import dask
    from distributed import Client, LocalCluster

    if not log.isEnabledFor(logging.DEBUG):  # Dask logs every start and stop at INFO
        logging.getLogger("distributed").setLevel(logging.WARNING)
    if scheduler:
        client = Client(scheduler, timeout="30s")
        try:
            client.wait_for_workers(1, timeout=120)
        except TimeoutError as err:
            client.close()
            raise CosimError(f"no Dask worker joined the scheduler {scheduler} within 120 s") from err
        threaded = [a for a, w in client.scheduler_info()["workers"].items() if w.get("nthreads", 1) > 1]
        if threaded:
            log.warning(
                "workers %s have several threads; their runs serialize (one run per process). "
                "Start workers with --nthreads 1 and more --nworkers instead.",
                ", ".join(threaded),
            )
        return client, None
    n = workers or os.cpu_count() or 1
    # the worker's statistical profiler samples every thread's stack each 10 ms: no use here
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # a free port (only if bokeh is installed)
            # a worker's own errors reach the driver through its futures; what it logs at
            # ERROR is the cluster's shutdown (a heartbeat to a closed scheduler after an
            # interruption), which would print tracebacks under the terminal's last line
            silence_logs=logging.CRITICAL,
            # every worker death surfaces as KilledWorker, so the driver counts attempts
            scheduler_kwargs={"allowed_failures": 0},
        )
    return Client(cluster), cluster


def warm_up() -> None:
    """Import the run's modules in a worker before its first run (counted as start-up).

    The master (``atvsim.scenario``, FMPy, NumPy) and, when installed, Exudyn, which the
    plant FMU imports into this same interpreter on its first instantiation.
    """
    import importlib

    for name in ("atvsim.scenario", "exudyn"):
        try:
            importlib.import_module(name)
        except ImportError:
            log.debug("warm-up: %s not importable on this worker", name)


def _n_workers(client: Any) -> int:
    return len(client.scheduler_info().get("workers", {}))


def _prepare(
    path: Path, outdir: Path | None, load_fn: LoadFn | None
) -> tuple[Any, list[RunSpec], CampaignStore]:
    spec = load_campaign(path)
    base = (load_fn or _scenario_load)(spec.base)
    runs = resolve_runs(spec, base, None if load_fn else _model_identity())
    if load_fn is None:  # atvsim scenarios: every run's must parse before any runs
        check_runs(spec, runs, _scenario_parse)
    outdir = Path(outdir) if outdir is not None else Path("out") / spec.source.stem
    store = CampaignStore(outdir)
    # the campaign file and its base scenario, as run (the copy's relative base no
    # longer points anywhere; a report reads the base's profile units from base.toml)
    try:
        for source, name in ((spec.source, "campaign.toml"), (spec.base, "base.toml")):
            tmp = outdir / f".{name}.tmp"
            try:
                shutil.copyfile(source, tmp)
                os.replace(tmp, outdir / name)
            except OSError as err:
                tmp.unlink(missing_ok=True)
                raise OutputWriteError(outdir / name, err) from err
        store.plan(runs)
    except BaseException:
        store.close()
        raise
    return spec, runs, store


def run_campaign(
    path: Path | str,
    outdir: Path | str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    run_fn: RunFn | None = None,
    retries: int = DEFAULT_RETRIES,
    progress: bool = True,
    load_fn: LoadFn | None = None,
) -> CampaignSummary:
    """Run (or resume) the campaign ``path`` into ``outdir`` (default ``out/<file stem>``).

    ``scheduler``: the address of an existing Dask scheduler (``tcp://HOST:PORT``); by
    default an embedded ``LocalCluster`` of ``workers`` processes (default: the number
    of cores), one thread each. ``retries``: extra attempts for a run whose worker dies.
    ``run_fn``/``load_fn``: run and load a scenario (default :mod:`atvsim.scenario`).

    Raises:
        SystemFileError, InvalidSystemError: the campaign or its base scenario is invalid
            (before anything runs).
        CosimError: the cluster could not be reached or was lost.
    """
    t0 = time.perf_counter()
    spec, runs, store = _prepare(Path(path), Path(outdir) if outdir else None, load_fn)
    return run_all(spec.name, runs, store, spec.metrics, scheduler, workers, run_fn, retries, progress, t0)


def run_all(
    name: str,
    runs: list[RunSpec],
    store: CampaignStore,
    metrics: tuple[MetricSpec, ...] = (),
    scheduler: str | None = None,
    workers: int | None = None,
    run_fn: RunFn | None = None,
    retries: int = DEFAULT_RETRIES,
    progress: bool = True,
    t0: float | None = None,
) -> CampaignSummary:
    """Run the planned ``runs`` not yet complete in ``store`` on Dask (the engine of
    :func:`run_campaign`, for any set of runs: ``atvsim.evaluation`` uses it). Closes
    ``store``."""
    t0 = time.perf_counter() if t0 is None else t0
    summary = CampaignSummary(name, store.root, total=len(runs))
    try:
        todo = [r for r in runs if not store.is_complete(r.id)]
        summary.skipped = len(runs) - len(todo)
        if todo:
            client, cluster = _connect(scheduler, workers)
            client.run(warm_up)
            summary.startup_s = time.perf_counter() - t0
            summary.workers = _n_workers(client)
            try:
                _execute(client, metrics, todo, store, summary, run_fn or _scenario_run, retries, progress)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    finally:
        store.close()
        summary.wall_s = time.perf_counter() - t0
    return summary


def _execute(
    client: Any,
    metrics: tuple[MetricSpec, ...],
    todo: list[RunSpec],
    store: CampaignStore,
    summary: CampaignSummary,
    run_fn: RunFn,
    retries: int,
    progress: bool,
) -> None:
    """Keep every worker thread busy with one run; store outcomes as they complete.

    At most as many runs are in flight as the cluster has threads (asked again after
    each completion, so workers may join or leave): each worker then holds one task, a
    dying worker takes only its own run with it, and finished results do not pile up in
    worker memory. A run whose worker died goes back to the front of the queue.
    """
    from distributed import as_completed
    from tqdm import tqdm

    by_id = {r.id: r for r in todo}
    prior = {r.id: store.attempts(r.id) for r in todo}
    queue: deque[tuple[str, int]] = deque((r.id, 1) for r in todo)
    in_flight: dict[str, tuple[Any, str, int]] = {}
    finished = as_completed()

    def fill() -> None:
        window = max(1, sum(client.nthreads().values()))
        while queue and len(in_flight) < window:
            rid, attempt = queue.popleft()
            task = RunTask(rid, by_id[rid].scenario, metrics, run_fn, attempt=prior[rid] + attempt)
            fut = client.submit(execute_run, task, key=f"run-{rid[:16]}-{attempt}", pure=False)
            in_flight[fut.key] = (fut, rid, attempt)
            finished.add(fut)

    # disable=None: the bar hides itself when stderr is not a terminal (a log file, CI)
    bar = tqdm(
        total=len(todo), desc=summary.name, unit="run", disable=None if progress else True, dynamic_ncols=True
    )
    try:
        fill()
        for fut in finished:
            _, rid, attempt = in_flight.pop(fut.key)
            outcome = _collect(fut, rid, prior[rid] + attempt, attempt <= retries, summary.name)
            if outcome is None:
                log.info("run %s: its worker died (attempt %d); resubmitting", rid[:12], attempt)
                queue.appendleft((rid, attempt + 1))
            else:
                store.record(outcome, by_id[rid].parameters)
                for line in warning_lines(outcome):  # above the bar, not through it
                    bar.write(line, file=sys.stderr)
                summary.done += outcome.status is Status.DONE
                if outcome.status is not Status.DONE:
                    summary.failed += 1
                    summary.failures[rid] = outcome.error
                bar.update(1)
                bar.set_postfix(done=summary.done, failed=summary.failed, refresh=False)
            fill()
    except BaseException:
        client.cancel([f for f, _, _ in in_flight.values()], force=True)
        raise
    finally:
        bar.close()


def _collect(fut: Any, rid: str, attempts: int, may_retry: bool, name: str) -> RunOutcome | None:
    """The outcome of a finished future; None if its worker died and it may be retried."""
    from distributed.client import FutureCancelledError
    from distributed.scheduler import KilledWorker

    try:
        return fut.result()
    except KilledWorker as err:
        if may_retry:
            return None
        out = RunOutcome(rid, Status.FAILED, attempts=attempts, finished=utc_now())
        out.error = f"worker died {attempts} time(s) under this run: KilledWorker: {err}"
        return out
    except (FutureCancelledError, OSError) as err:
        raise CosimError(f"campaign {name}: lost the Dask cluster: {err}") from err
    except Exception as err:  # e.g. the task could not be (un)pickled on the worker
        out = RunOutcome(rid, Status.FAILED, attempts=attempts, finished=utc_now())
        out.error = f"{type(err).__name__}: {err}"
        return out
    finally:
        fut.release()
