"""The execution owns the slaves, the algorithm, the observers and the manipulators.

Call order::

    ex = Execution(resolved, outdir)      # validated system (cosim.validation);
                                          # algorithm=... to choose it (make_algorithm)
    result = ex.run()                     # initialize, step to the end, close

or, stepping by hand: ``ex.initialize()``, ``ex.step()`` while ``not ex.done``,
``ex.close()``. ``simulate(spec_or_path, outdir)`` does all of it from a spec or a file.

Whatever happens, ``close`` writes the results up to the last completed step, the
event log and ``summary.json`` into ``outdir``. On failure the raised error carries the
partial :class:`RunResult` as ``err.result``.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import platform
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from . import blackbox, kernel
from .algorithm import Algorithm, Coupling, python_algorithm
from .errors import CosimError, FmuCallError, OutputWriteError, Problems, Status, StepFailedError
from .fmu import FmuPackage
from .manipulators import Manipulator, ProfileDriver
from .me import ME2Slave, ME3Slave
from .observers import EventKind, EventLog, Observer, Progress, Recorder, atomic_write
from .outputs import RESULT_FILES, hold_folder, make_folder
from .result import RunResult, RunStatus
from .slave import Fmi2Slave, Fmi3Slave, LogListener, Slave
from .system import CouplingScheme, SystemSpec, load_system, split_ref
from .validation import ResolvedSystem, validate_system
from .view import ExecutionView

log = logging.getLogger("cosim")


def make_slave(name: str, package: FmuPackage, on_log: LogListener | None = None) -> Slave:
    """The slave of an FMU: per FMI version, co-simulation or model exchange."""
    if package.model_exchange:
        return (ME2Slave if package.fmi_major == 2 else ME3Slave)(name, package, on_log)
    return (Fmi2Slave if package.fmi_major == 2 else Fmi3Slave)(name, package, on_log)


def make_algorithm(resolved: ResolvedSystem, use_kernel: bool = True) -> Algorithm:
    """The algorithm of a validated system: the C kernel's fixed step where it applies and
    is available, else the Python one; logs which and why (``atvsim --debug`` shows it)."""
    sim = resolved.spec.simulation
    gauss_seidel = sim.algorithm == CouplingScheme.GAUSS_SEIDEL
    misfit = kernel.unsupported(resolved.packages, resolved.connections, sim.extrapolation)
    if not use_kernel:
        why = "the caller asked for the Python algorithm"
    elif misfit is not None:
        why = misfit
    elif kernel.library() is None:  # which logs a warning once when it cannot be built
        why = kernel.unavailable_reason()
    else:
        why = None
    if why is None:
        algorithm: Algorithm = kernel.KernelFixedStep(gauss_seidel)
        log.debug("algorithm: %s (FMI 2.0 co-simulation, Real connections)", algorithm.description)
    else:
        algorithm = python_algorithm(gauss_seidel)
        log.debug("algorithm: %s, because %s", algorithm.description, why)
    return algorithm


def _loop_note(cycle: list[str]) -> str:
    return (
        f"algebraic loop {' -> '.join(cycle)}: Jacobi steps it with every connection read at the "
        "previous communication point (a one-step delay), as libcosim's fixed-step algorithm does"
    )


class _StopConditions:
    """Reads the variables of every stop condition once per step and evaluates them."""

    def __init__(self, resolved: ResolvedSystem, slaves: dict[str, Slave]) -> None:
        self.conditions = resolved.conditions
        names = sorted({n for c in self.conditions for n in c.names})
        by_comp: dict[str, list[str]] = {}
        for ref in names:
            comp, var = split_ref(ref)
            by_comp.setdefault(comp, []).append(var)
        self._readers = [(comp, vars_, slaves[comp].accessor(vars_)) for comp, vars_ in by_comp.items()]

    def first_met(self) -> str | None:
        if not self.conditions:
            return None
        values: dict[str, Any] = {}
        for comp, vars_, accessor in self._readers:
            values.update({f"{comp}.{v}": x for v, x in zip(vars_, accessor.get(), strict=True)})
        for cond in self.conditions:
            if cond.evaluate([values[n] for n in cond.names]):
                return cond.text
        return None


class _Watch:
    """The watched variables (``SimulationSpec.watch``), read at every communication point:
    a change of a Boolean, Integer or String one is an event (kind ``change``), a Real
    one's largest magnitude is kept with its time. :meth:`summary` is what
    ``summary.json`` gives of each."""

    def __init__(self, resolved: ResolvedSystem, slaves: dict[str, Slave]) -> None:
        self.refs = list(resolved.watched)
        self.kinds = {ref: resolved.variable(ref).kind for ref in self.refs}
        by_comp: dict[str, list[str]] = {}
        for ref in self.refs:
            comp, var = split_ref(ref)
            by_comp.setdefault(comp, []).append(var)
        self._readers = [
            (comp, vars_, slaves[comp].accessor(vars_), resolved.factors.get(comp, 1))
            for comp, vars_ in by_comp.items()
        ]
        self.stats: dict[str, dict[str, Any]] = {}

    def _values(self, k: int | None = None) -> dict[str, Any]:
        """The watched values; at step counter ``k``, only those of components whose own
        step ends there (a component of decimation factor m > 1 has, between, the values
        of the end of a step still to come)."""
        values: dict[str, Any] = {}
        for comp, vars_, accessor, factor in self._readers:
            if k is None or k % factor == 0:
                values.update({f"{comp}.{v}": x for v, x in zip(vars_, accessor.get(), strict=True)})
        return values

    def start(self, t: float) -> None:
        for ref, value in self._values().items():
            if self.kinds[ref] == "real":
                self.stats[ref] = {"initial": value, "final": value, "peak_abs": abs(value), "peak_time": t}
            else:
                self.stats[ref] = {"initial": value, "final": value, "changes": 0, "first_change": None}

    def update(self, k: int, t: float, events: EventLog) -> None:
        for ref, value in self._values(k).items():
            st = self.stats[ref]
            if self.kinds[ref] == "real":
                if abs(value) > st["peak_abs"]:  # a NaN never passes: the peak stays finite
                    st["peak_abs"], st["peak_time"] = abs(value), t
            elif value != st["final"]:
                comp, var = split_ref(ref)
                events.add(t, EventKind.CHANGE, comp, f"{var}: {_shown(st['final'])} -> {_shown(value)}")
                st["changes"] += 1
                if st["first_change"] is None:
                    st["first_change"] = t
            st["final"] = value

    def summary(self) -> dict[str, dict[str, Any]]:
        return {ref: dict(st) for ref, st in self.stats.items()}


def _shown(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, str) else str(value)


class Execution:
    """One run of a validated system; see the module docstring for the call order."""

    def __init__(
        self,
        resolved: ResolvedSystem,
        outdir: Path | str | None = None,
        progress: bool = False,
        extra_observers: list[Observer] | None = None,
        algorithm: Algorithm | None = None,
        metadata: Mapping[str, Any] | None = None,
        trace_fmi: Callable[[str], None] | None = None,
        log_categories: Sequence[str] = (),
        step_timeout: float | None = None,
        inputs: Sequence[Path | str] = (),
        results: Sequence[str] = (),
    ) -> None:
        self.resolved = resolved
        #: files the run reads besides its system file and FMUs (a profile's CSV): none may
        #: lie in ``outdir`` (:func:`cosim.outputs.hold_folder`)
        self.inputs = [*_spec_inputs(resolved.spec), *inputs]
        #: the files an earlier run left in ``outdir`` that are moved to ``previous/``:
        #: the master's and the caller's (a plot)
        self.results = (*RESULT_FILES, *results)
        self.trace_fmi = trace_fmi
        #: the longest wall time [s] one macro step may take (None: no limit); see :meth:`_watchdog`
        self.step_timeout = step_timeout
        self._stepping: tuple[float, float, str] | None = None  # (wall start, t, who) of the step under way
        #: the FMUs' messages of the step under way (:meth:`_stamp_pending`)
        self._pending: list[tuple[EventKind, str, str]] = []
        self._who = ", ".join(f"'{c.name}'" for c in resolved.spec.components)
        self.log_categories = _check_categories(resolved, log_categories)
        # the C kernel calls the FMUs' functions itself, where no call can be traced
        self.algorithm: Algorithm = (
            algorithm if algorithm is not None else make_algorithm(resolved, use_kernel=trace_fmi is None)
        )
        self.spec: SystemSpec = resolved.spec
        #: what the run says of itself in the log and in summary.json's notes: the loader's
        #: choices (an imported SSP's coupling) and the algebraic loops Jacobi steps
        self.notes: list[str] = [*self.spec.notes, *map(_loop_note, resolved.loops)]
        for note in self.notes:
            log.info("%s", note)
        sim = self.spec.simulation
        self.t0, self.h, self.n_steps = sim.start, sim.step, resolved.n_steps
        self.outdir = Path(outdir) if outdir is not None else None
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.k = 0
        self.events = EventLog(
            echo=lambda e: log.log(
                logging.WARNING if e.kind in (EventKind.WARNING, EventKind.ERROR) else logging.INFO,
                "t=%s %s%s: %s",
                "-" if e.time is None else f"{e.time:.6g}",
                e.kind.value,
                f" [{e.component}]" if e.component else "",
                e.message,
            )
        )
        self.recorder = Recorder(
            resolved.recorded, resolved.record_every, self.outdir, self.spec.record.header_units
        )
        self.observers: list[Observer] = [self.recorder, *(extra_observers or [])]
        if progress:
            self.observers.append(Progress())
        self.manipulators: list[Manipulator] = [ProfileDriver(p) for p in self.spec.inputs]
        self.slaves: dict[str, Slave] = {}
        self.status: RunStatus | None = None
        self.reason = ""
        self._started = False
        self._moved = ""  # the summary's note on an earlier run's files moved aside
        self._box: blackbox.BlackBox | None = None  # a supervised run's (initialize)
        self._wall0 = time.monotonic()

    @property
    def time(self) -> float:
        """Simulation time [s] of the current communication point: t0 + k*h."""
        return self.t0 + self.k * self.h

    @property
    def done(self) -> bool:
        return self.status is not None

    def _on_log(self, component: str, status: int, category: str, message: str) -> None:
        if status >= Status.WARNING:
            kind = EventKind.WARNING if status <= Status.DISCARD else EventKind.ERROR
            if self._stepping is not None:  # during a step: stamped with its end, when it is known
                self._pending.append((kind, component, message))
            else:
                self.events.add(self.time, kind, component, message)
        elif category in self.log_categories.get(component, ()):
            # a category the user asked for (--log-categories): its messages are shown
            log.warning(
                "t=%s [%s] %s: %s",
                "-" if self.time is None else f"{self.time:.6g}",
                component,
                category,
                message,
            )

    def initialize(self) -> None:
        """Instantiate every slave, set start values, initialize, start the observers.

        Under a supervisor (:func:`cosim.blackbox.current`), each FMI call is marked in the
        black box, each recorded row reaches the OS before the next call, and each event
        is appended to ``events.jsonl`` as it happens: what the supervisor needs to complete
        the outputs of a process an FMU ended (``atvsim.supervise``)."""
        sim = self.spec.simulation
        box = self._box = blackbox.current()
        if box is not None:
            box.t0 = self.t0
            self.recorder.FLUSH_SECONDS = 0.0  # every row, as it is recorded
        if self.outdir is not None:  # replaced when the run ends; a killed run leaves this
            flush = self.recorder.FLUSH_SECONDS
            kept = (
                "every row recorded"
                if box is not None
                else f"the rows up to its last flush (at most {flush:g} s of wall time old)"
            )
            self._write_summary_file(
                {
                    "system": self.spec.source,
                    "status": "incomplete",
                    "reason": f"the run has not finished, or was killed: results.csv holds {kept}",
                    "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    "algorithm": self.algorithm.description,
                    "provenance": self.run_provenance,
                }
            )
            if box is not None:
                self.events.stream(self.outdir / "events.jsonl")
        for comp in self.spec.components:
            slave = make_slave(comp.name, self.resolved.packages[comp.name], on_log=self._on_log)
            self.slaves[comp.name] = slave
            if self.trace_fmi is not None:
                slave.trace(self.trace_fmi)
            slave.instantiate()
            if self.log_categories.get(comp.name):
                slave.set_log_categories(self.log_categories[comp.name])
            slave.setup(self.t0, sim.stop)
            # whole arrays (FMI 3.0) are given as lists: set element by element
            values = self.resolved.packages[comp.name].scalar_values({**comp.parameters, **comp.start})
            if values:
                slave.accessor(list(values)).set(list(values.values()))
            slave.enter_initialization()
        self.view = ExecutionView(
            self.slaves, self.resolved.factors, self.t0, self.h, self.n_steps, counter=lambda: self.k
        )
        self.algorithm.setup(
            Coupling(
                slaves=[self.slaves[n] for n in self.resolved.order],
                factors=self.resolved.factors,
                connections=self.resolved.connections,
                t0=self.t0,
                h=self.h,
                n_steps=self.n_steps,
                extrapolation=sim.extrapolation,
            )
        )
        for m in self.manipulators:
            m.start(self.view)
        self.algorithm.initialize()
        for slave in self.slaves.values():
            slave.exit_initialization()
        self.algorithm.after_initialization()
        self._stop = _StopConditions(self.resolved, self.slaves)
        self._watch = _Watch(self.resolved, self.slaves)
        self._watch.start(self.time)
        for o in self.observers:
            o.start(self.view)
        self._started = True

    def step(self) -> None:
        """One step of the algorithm, k -> k + the base steps it reports: manipulators,
        algorithm, observers, stop checks. Precondition: initialized and not done."""
        t = self.time
        for m in self.manipulators:
            m.before_step(self.k, t)
        self._stepping = (time.monotonic(), t, self._who)
        box = self._box.box if self._box is not None else None
        if box is not None:  # what the supervisor watches: the step under way
            box.k, box.stepping = self.k, 1
        try:
            outcome = self.algorithm.do_step(self.k)
        finally:
            if box is not None:
                box.stepping = 0
        self._stepping = None
        self.k += outcome.steps
        self._stamp_pending()
        for o in self.observers:
            o.after_step(self.k, self.time)
        self._watch.update(self.k, self.time, self.events)
        if outcome.terminated:
            self._end(
                RunStatus.TERMINATED,
                f"termination requested by {', '.join(outcome.terminated)}",
                EventKind.TERMINATED,
                outcome.terminated[0],
            )
        elif (met := self._stop.first_met()) is not None:
            self._end(RunStatus.STOPPED, f"stop condition met: {met}", EventKind.STOP_CONDITION)
        elif self.k >= self.n_steps:
            self._end(RunStatus.COMPLETED, "reached the stop time", EventKind.COMPLETED)

    def _stamp_pending(self) -> None:
        """The FMUs' messages of the step just taken, stamped with the communication point
        it reached (as the stop condition it may have set off and the row it recorded)."""
        pending, self._pending = self._pending, []
        for kind, component, message in pending:
            self.events.add(self.time, kind, component, message)

    def _end(self, status: RunStatus, reason: str, kind: EventKind, component: str | None = None) -> None:
        self.status, self.reason = status, reason
        self.events.add(self.time, kind, component, reason)

    def check_outdir(self) -> None:
        """Make the output folder and write a file in it, before anything runs, so that a
        folder that cannot take the results is refused now and not after the run
        (:func:`cosim.outputs.make_folder`: :class:`~cosim.errors.OutputFolderError`,
        saying what the path is)."""
        if self.outdir is not None:
            make_folder(self.outdir)

    def run(self) -> RunResult:
        """Initialize, step until done, close; return the result or raise with ``err.result``.

        The output folder is held for the whole run (:func:`cosim.outputs.hold_folder`):
        another process's run into it is refused, an input inside it is refused, and the
        files an earlier run left there are moved to ``previous/`` (the summary says so).

        SIGINT and SIGTERM (in the main thread) stop the run after the step under way: the
        step is not cut (an FMU would report it as its own fault), everything recorded is
        written, and the result is INTERRUPTED with :attr:`RunResult.signal`. A second
        signal, of either kind, is taken as the first: the run is already stopping.

        An output that cannot be written (:class:`~cosim.errors.OutputWriteError`: a full
        disk, a file too large) fails the run at the time it happened, with what was
        written before kept: ``results.csv`` ends at its last whole row."""
        if self.outdir is None:
            return self._run()
        with hold_folder(self.outdir, results=self.results, inputs=self.inputs) as held:
            self._moved = held.note
            return self._run()

    def _run(self) -> RunResult:
        self.check_outdir()
        if self.step_timeout is not None:
            threading.Thread(target=self._watchdog, name="atvsim-step-timeout", daemon=True).start()
        with self._signals():
            try:
                self.initialize()
                while not self.done:
                    if self._signal is not None:
                        self._interrupted()
                        break
                    self.step()
            except CosimError as err:
                if isinstance(err, OutputWriteError) and err.time is None:
                    err.time = self.time
                self._fail(err)
                err.result = self.close()
                raise
            return self.close()

    @contextlib.contextmanager
    def _signals(self) -> Iterator[None]:
        self._signal: int | None = None
        if threading.current_thread() is not threading.main_thread():
            yield  # a worker thread (a Dask worker's) cannot take signals: its process does
            return

        def handler(signum: int, frame: Any) -> None:
            # a second signal is taken as the first: raising it inside the step under way
            # would end the run as an FMU's fault (a Python FMU's KeyboardInterrupt) or
            # cut a file being written; --step-timeout or SIGKILL stop a step at once
            if self._signal is not None:
                log.warning(
                    "%s: already stopping after the step under way (SIGKILL stops at once)",
                    signal.Signals(signum).name,
                )
                return
            self._signal = signum
            log.warning("%s: stopping after the step under way", signal.Signals(signum).name)

        # a signal the process ignores (SIGINT of a background job, nohup) stays ignored
        wanted = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) is not signal.SIG_IGN]
        previous = {s: signal.signal(s, handler) for s in wanted}
        try:
            yield
        finally:
            for s, h in previous.items():
                signal.signal(s, h)

    def _watchdog(self) -> None:
        """Enforce :attr:`step_timeout`: a step past it cannot be cut (its FMU is in its
        own code, in C or in Python), so the watchdog writes what the run has (the rows,
        the events, a summary naming the step, its components and its time) and ends the
        process with exit code 4, as a failed run."""
        limit = float(self.step_timeout)  # type: ignore[arg-type]
        while not self.done:
            time.sleep(min(0.1, limit / 4))
            stepping = self._stepping
            if stepping is None or time.monotonic() - stepping[0] <= limit:
                continue
            started, t, who = stepping
            reason = (
                f"the step from t = {t:.6g} s of {who} has run {time.monotonic() - started:.1f} s of wall "
                f"time, past --step-timeout {limit:g} s: the process was stopped"
            )
            self.status, self.reason = RunStatus.FAILED, reason
            self.events.add(t, EventKind.ERROR, None, reason)
            if self.outdir is not None and self._started:
                self.recorder.flush()
                result = RunResult(RunStatus.FAILED, t, self.k, reason)
                result.files = dict(self.recorder.files)
                result.wall_time = time.monotonic() - self._wall0
                with contextlib.suppress(OutputWriteError):  # the process ends now, whatever
                    self.events.write(self.outdir / "events.jsonl")
                    result.files["events"] = self.outdir / "events.jsonl"
                    self._write_summary(result)
            sys.stderr.write(f"atvsim: run failed: {reason}\n")
            sys.stderr.flush()
            blackbox.mark_ended(4)  # a supervisor: the outputs are complete
            os._exit(4)

    def _interrupted(self) -> None:
        name = signal.Signals(self._signal).name
        self._end(RunStatus.INTERRUPTED, f"interrupted by {name}", EventKind.INTERRUPTED)

    def _fail(self, err: CosimError) -> None:
        self._stamp_pending()  # the failed step's messages, at its start as its failure
        self.status, self.reason = RunStatus.FAILED, str(err)
        failures = (
            err.failures
            if isinstance(err, StepFailedError)
            else [err]
            if isinstance(err, FmuCallError)
            else []
        )
        for f in failures:
            self.events.add(f.time, EventKind.ERROR, f.component, str(f).splitlines()[0])
        if not failures:
            self.events.add(self.time, EventKind.ERROR, None, str(err))

    def close(self) -> RunResult:
        """Finish observers, write results, free the slaves. Safe after any failure.

        An output that cannot be written here (:class:`~cosim.errors.OutputWriteError`)
        does not stop the others from being tried. It fails a run that had not failed
        already (and is then raised, with ``err.result``, once the rest is written); after
        another failure it is a note of the result."""
        failed_before = self.status is RunStatus.FAILED
        result = RunResult(self.status or RunStatus.FAILED, self.time, self.k, self.reason)
        result.notes.extend(self.notes)
        result.signal = getattr(self, "_signal", None) if self.status is RunStatus.INTERRUPTED else None
        errors: list[OutputWriteError] = []
        try:
            if self._started:
                for o in self.observers:
                    try:
                        o.finish(result)
                    except OutputWriteError as err:
                        errors.append(err)
        finally:
            self.recorder.close()  # the streamed CSV keeps its whole rows whatever failed
            self._free()
        if self._moved:
            result.notes.append(self._moved)
        result.data = self.recorder.columns() if self._started else {}
        result.units = dict(self.recorder.units)
        result.files = dict(self.recorder.files)
        result.watch = self._watch.summary() if self._started else {}
        result.wall_time = time.monotonic() - self._wall0
        if self.outdir is not None:
            try:
                self.events.write(self.outdir / "events.jsonl")
                result.files["events"] = self.outdir / "events.jsonl"
            except OutputWriteError as err:
                errors.append(err)
        for err in errors:
            err.time = self.time if err.time is None else err.time
            err.kept = err.kept or self.recorder.kept()
        if errors and not failed_before:
            self._fail(errors[0])
            result.status, result.reason, result.signal = RunStatus.FAILED, self.reason, None
        result.notes.extend(f"also: {err}" for err in errors[0 if failed_before else 1 :])
        result.events = list(self.events.events)
        if self.outdir is not None:
            try:
                self._write_summary(result)
            except OutputWriteError as err:  # what is on disk stays: the summary of the start
                err.time = self.time
                errors.append(err)
                if not failed_before and len(errors) == 1:
                    result.status, result.reason = RunStatus.FAILED, str(err)
        if errors and not failed_before:
            errors[0].result = result
            raise errors[0]
        return result

    def _free(self) -> None:
        failed = {getattr(e, "component", None) for e in self.events.events if e.kind is EventKind.ERROR}
        for name, slave in self.slaves.items():
            try:
                if self.status is not RunStatus.FAILED or name not in failed:
                    slave.terminate()
            except CosimError as err:
                self.events.add(self.time, EventKind.WARNING, name, f"terminate failed: {err}")
            finally:
                slave.free()

    @functools.cached_property
    def run_provenance(self) -> dict[str, Any]:
        """:func:`provenance` of this run, computed once for the summary at its start and its end."""
        return provenance(self.resolved, self.metadata)

    def _write_summary(self, result: RunResult) -> None:
        summary = {
            "system": self.spec.source,
            "status": result.status.value,
            "reason": result.reason,
            "end_time": result.end_time,
            "steps": result.steps,
            "algorithm": self.algorithm.description,
            "wall_time_s": result.wall_time,
            "rows": len(self.recorder.rows),
            "files": {k: p.name for k, p in result.files.items()},
            "notes": result.notes,
            "watch": result.watch,
            "provenance": self.run_provenance,
        }
        self._write_summary_file(summary)
        result.files["summary"] = self.outdir / "summary.json"

    def _write_summary_file(self, summary: Mapping[str, Any]) -> None:
        path = self.outdir / "summary.json"
        try:
            with atomic_write(path) as f:
                json.dump(summary, f, indent=2)
        except OSError as err:
            raise OutputWriteError(path, err) from err


def _check_categories(resolved: ResolvedSystem, categories: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """component -> the requested log categories its FMU declares; every requested one
    must be declared by some component (InvalidSystemError naming each FMU's)."""
    out: dict[str, tuple[str, ...]] = {}
    if not categories:
        return out
    declared = {
        name: tuple(c.name for c in pkg.model_description.logCategories)
        for name, pkg in resolved.packages.items()
    }
    for name, have in declared.items():
        out[name] = tuple(c for c in categories if c in have)
    unknown = [c for c in categories if not any(c in have for have in declared.values())]
    if unknown:
        problems = Problems(str(resolved.spec.source or "<system>"))
        listing = "; ".join(f"{n}: {', '.join(h) or 'none'}" for n, h in declared.items())
        for c in unknown:
            problems.add("--log-categories", f"no FMU declares the log category {c!r}; declared: {listing}")
        problems.raise_if_any()
    return out


def _spec_inputs(spec: SystemSpec) -> list[Path]:
    """The files a system reads: its system file (or SSP) and its FMUs."""
    out = [Path(c.fmu) for c in spec.components]
    if spec.source and Path(spec.source).is_file():
        out.append(Path(spec.source))
    return out


def simulate(
    system: SystemSpec | Path | str,
    outdir: Path | str | None = None,
    progress: bool = False,
    metadata: Mapping[str, Any] | None = None,
    trace_fmi: Callable[[str], None] | None = None,
    log_categories: Sequence[str] = (),
    step_timeout: float | None = None,
    inputs: Sequence[Path | str] = (),
    results: Sequence[str] = (),
) -> RunResult:
    """Validate and run ``system`` (a spec or a TOML path); write results into ``outdir``.
    ``metadata`` (JSON-able, e.g. the scenario a caller resolved) goes into
    ``summary.json``'s provenance. ``trace_fmi`` receives every FMI call, one line each
    (the Python algorithm then runs: the C kernel's calls cannot be traced);
    ``log_categories`` turns on only those FMU log categories (each must be declared by
    some component); ``step_timeout`` [s] ends the process (exit 4) when one macro step
    takes longer, after writing what the run has (:meth:`Execution._watchdog`);
    ``inputs``: the other files the run reads (a profile's CSV), which may not lie in
    ``outdir``; ``results``: the names of the caller's own files in ``outdir`` (a plot),
    moved aside with the master's when an earlier run left them (:func:`cosim.outputs.hold_folder`).

    Raises:
        SystemFileError, InvalidSystemError: before anything runs.
        StepFailedError, FmuCallError: the run failed; ``err.result`` holds the partial result.
    """
    spec = system if isinstance(system, SystemSpec) else load_system(system)
    return Execution(
        validate_system(spec),
        outdir,
        progress=progress,
        metadata=metadata,
        trace_fmi=trace_fmi,
        log_categories=log_categories,
        step_timeout=step_timeout,
        inputs=inputs,
        results=results,
    ).run()


#: Packages whose versions a run's provenance records, when installed (read from their
#: metadata: nothing is imported).
PROVENANCE_PACKAGES = ("atvsim", "fmpy", "numpy", "pyarrow", "lxml", "exudyn", "scipy", "dask", "distributed")


@functools.cache
def _versions() -> tuple[tuple[str, str], ...]:
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for name in PROVENANCE_PACKAGES:
        with contextlib.suppress(PackageNotFoundError):
            out.append((name, version(name)))
    return tuple(out)


@functools.cache
def _source_commit() -> str | None:
    """The git commit of the source tree this master runs from, with ``+dirty`` when it
    has uncommitted changes; None outside a git checkout (an installed package)."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        )
        if head.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items() if not str(k).startswith("__")}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    return str(value)


def provenance(resolved: ResolvedSystem, metadata: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """What made a run, for ``summary.json``: the atvsim version, the source commit when
    there is one, Python and the key packages' versions, each FMU's path, SHA-256 (the
    one its validation hashed it by) and parameters (and start values), and ``metadata``
    (the caller's: the resolved scenario)."""
    fmus = []
    for c in resolved.spec.components:
        package = resolved.packages[c.name]
        fmus.append(
            {
                "component": c.name,
                "path": str(Path(package.path).resolve()),
                "sha256": package.sha256,
                "parameters": _jsonable(dict(c.parameters)),
                "start": _jsonable(dict(c.start)),
            }
        )
    versions = dict(_versions())
    return {
        "atvsim": versions.get("atvsim", "unknown"),
        "commit": _source_commit(),
        "python": platform.python_version(),
        "packages": versions,
        "fmus": fmus,
        **_jsonable(dict(metadata or {})),
    }
