"""Observers only read: the recorder, the progress bar and the event log.

Observer protocol, called by the execution in this order::

    1. start(view)                 after initialization, at t0 (view: a
                                   cosim.view.ExecutionView, all an observer sees)
    2. after_step(k, t)            after every step the algorithm took, with the new
                                   counter k and t = t(k) [s]: k grows by one base step
                                   or more (what the algorithm reports)
    3. finish(result)              once, after the last completed step, also on failure

Files are written atomically (a temporary file in the same folder, then ``os.replace``),
so a killed run never leaves a half-written result that looks whole.
"""

from __future__ import annotations

import bisect
import contextlib
import csv
import io
import itertools
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .errors import OutputWriteError
from .result import RunResult
from .system import split_ref
from .view import ExecutionView


class Observer(Protocol):
    def start(self, view: ExecutionView) -> None: ...
    def after_step(self, k: int, t: float) -> None: ...
    def finish(self, result: RunResult) -> None: ...


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: The mode of the files the master writes: what ``open()`` gives under the user's umask
#: (read once, at import: toggling the process-wide umask later could race another
#: thread's file creation). ``tempfile.mkstemp`` alone gives 0o600.
FILE_MODE = 0o666 & ~_umask()


@contextmanager
def atomic_write(path: Path, mode: str = "w") -> Iterator[Any]:
    """Open a temporary file beside ``path``; move it onto ``path`` only on success, with
    the user's umask's mode (:data:`FILE_MODE`). An OS error (a full disk, a read-only
    folder) leaves ``path`` as it was and is raised as :class:`~cosim.errors.OutputWriteError`
    naming ``path``."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, mode, **({"newline": ""} if "b" not in mode else {})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException as err:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError) and not isinstance(err, OutputWriteError):
            raise OutputWriteError(path, err) from err  # a full disk, a read-only folder: named
        raise


class EventKind(StrEnum):
    STOP_CONDITION = "stop_condition"
    TERMINATED = "terminated"
    WARNING = "warning"
    ERROR = "error"
    COMPLETED = "completed"
    INTERRUPTED = "interrupted"
    CHANGE = "change"  #: a watched variable changed (``SimulationSpec.watch``)


@dataclass(frozen=True)
class Event:
    """One entry of the event log.

    ``time`` [s] is simulation time: for an FMU's log message, the communication point
    that the step during which the FMU logged it reached (as the row recorded there and a
    stop condition it set off); during initialization, the start time; during a step that
    failed, that step's start, as its failure.
    """

    time: float | None
    kind: EventKind
    component: str | None
    message: str


class EventLog:
    """Collects events: stop conditions met, FMU warnings and errors, terminations."""

    def __init__(self, echo: Callable[[Event], None] | None = None) -> None:
        self.events: list[Event] = []
        self.echo = echo
        self._stream: int | None = None  # the fd events are appended to as they happen

    @staticmethod
    def _line(e: Event) -> str:
        return json.dumps({**asdict(e), "kind": e.kind.value}) + "\n"

    def stream(self, path: Path) -> None:
        """Append each event to ``path`` through the OS as it is added (a supervised run:
        the file holds them if the process dies); :meth:`write` replaces it at the end.
        An OS error stops the stream (:meth:`write` reports the file)."""
        try:
            self._stream = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o666)
            os.write(self._stream, "".join(map(self._line, self.events)).encode())
        except OSError:
            self._close_stream()

    def _close_stream(self) -> None:
        if self._stream is not None:
            with contextlib.suppress(OSError):
                os.close(self._stream)
            self._stream = None

    def add(self, time: float | None, kind: EventKind, component: str | None, message: str) -> None:
        """``time``: rounded to 1e-12 s, so that t0 + k h prints as the step's time (13.37, not
        13.370000000000001)."""
        event = Event(None if time is None else round(time, 12), kind, component, message)
        self.events.append(event)
        if self._stream is not None:
            try:
                os.write(self._stream, self._line(event).encode())
            except OSError:
                self._close_stream()
        if self.echo is not None:
            self.echo(event)

    def write(self, path: Path) -> None:
        self._close_stream()
        with atomic_write(path) as f:
            for e in self.events:
                f.write(self._line(e))


class Recorder:
    """Records the chosen variables every ``every`` base steps, plus the last step.

    A row is recorded at t0, then at the first communication point at or past each
    multiple of ``every`` (at the multiple itself when the algorithm takes one base step
    at a time, as the fixed-step ones do), and at the last completed step.

    Columns: ``time`` then the recorded ``component.variable`` names. With an ``outdir``,
    ``results.csv`` is streamed: its header and ``results.units.json`` are written at
    :meth:`start`, and the rows reach the file at least every :attr:`FLUSH_SECONDS` of wall
    time, so that a killed run keeps everything up to its last flush. ``finish`` writes the
    last rows and ``results.parquet`` (whole, atomically: a Parquet file is readable only
    once its footer is written).
    """

    #: the longest wall time [s] a recorded row waits before it is on disk
    FLUSH_SECONDS = 1.0

    def __init__(
        self, names: list[str], every: int, outdir: Path | None = None, header_units: bool = False
    ) -> None:
        self.names = names
        #: the CSV header names each column's unit, ``plant.LLT [1]`` (``RecordSpec.header_units``)
        self.header_units = header_units
        self.every = every
        self.outdir = outdir
        self.rows: list[list[Any]] = []
        self._readers: list[tuple[Any, list[int]]] = []
        self._last_k = -1
        self._next_k = 0  # the counter at or past which the next row is due
        self.files: dict[str, Path] = {}
        #: column -> the unit its FMU declares (None: undeclared), known at :meth:`start`
        self.units: dict[str, str | None] = {"time": "s"}
        self._csv: int | None = None  # the streamed results.csv's fd, open between start and finish
        self._csv_path: Path | None = None
        self._csv_size = 0  # its size [bytes]: the header and whole rows only
        self._csv_failed: OutputWriteError | None = None  # a write failed: no more rows go there
        self._written = 0  # rows already in it
        self._buf = io.StringIO()  # one row at a time, as csv formats it
        self._writer = csv.writer(self._buf)
        self._flushed_at = 0.0

    def start(self, view: ExecutionView) -> None:
        """Make the readers, learn the units, open the CSV, record the row at t0."""
        by_comp: dict[str, list[tuple[int, str]]] = {}
        for col, ref in enumerate(self.names):
            comp, var = split_ref(ref)
            by_comp.setdefault(comp, []).append((col, var))
        self._readers = [
            (view.reader(c, [v for _, v in items]), [i for i, _ in items]) for c, items in by_comp.items()
        ]
        for ref in self.names:
            comp, var = split_ref(ref)
            self.units[ref] = view.variable(comp, var).unit
        self._view = view
        if self.outdir is not None:
            self._open_csv(self.outdir)
        self._sample(view.k, view.time)

    def _open_csv(self, outdir: Path) -> None:
        path = outdir / "results.csv"
        try:
            outdir.mkdir(parents=True, exist_ok=True)
            self._csv = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
            os.chmod(path, FILE_MODE)
        except OSError as err:
            raise OutputWriteError(path, err) from err
        self._csv_path, self._csv_size = path, 0
        self.files = {"csv": path}
        self._write_csv([self._header()])
        self.files["units"] = self._write_units(outdir)
        self._flushed_at = time.monotonic()

    def _write_csv(self, rows: list[list[Any]]) -> int:
        """Append rows to the streamed CSV through the OS (no Python buffer that a later
        flush could leave half written); the number of rows written. On an OS error (a full
        disk, a file past the process's size limit) the file is cut back to the last whole
        row that reached it, and no more rows go there: :class:`~cosim.errors.OutputWriteError`,
        saying what it keeps."""
        buf, writer = self._buf, self._writer
        parts = []
        for row in rows:
            buf.seek(0)
            buf.truncate()
            writer.writerow(row)
            parts.append(buf.getvalue().encode("utf-8"))
        ends = list(itertools.accumulate(map(len, parts)))  # the byte offset after each row
        data = parts[0] if len(parts) == 1 else b"".join(parts)
        done = 0
        try:
            while done < len(data):
                done += os.write(self._csv, memoryview(data)[done:])
        except OSError as err:
            whole = bisect.bisect_right(ends, done)  # the rows that reached the file whole
            with contextlib.suppress(OSError):  # else nothing more can be done
                os.ftruncate(self._csv, self._csv_size + (ends[whole - 1] if whole else 0))
            self._written += max(whole - 1, 0) if self._csv_size == 0 else whole  # the header is no row
            self._csv_failed = OutputWriteError(self._csv_path, err, kept=self.kept())
            raise self._csv_failed from err
        self._csv_size += len(data)
        return len(rows)

    def kept(self) -> str:
        """What the streamed CSV holds, in words (for an :class:`OutputWriteError`)."""
        if self._csv_path is None:
            return ""
        return f"{self._csv_path.name} keeps its header and {self._written} whole row(s)"

    def _header(self) -> list[str]:
        """The CSV's header: the names, each with `` [unit]`` when :attr:`header_units` (and
        the unit is declared), as atvsim's own file profiles read them."""
        names = ["time", *self.names]
        if not self.header_units:
            return names
        return [f"{n} [{self.units[n]}]" if self.units.get(n) else n for n in names]

    def _write_units(self, outdir: Path) -> Path:
        """``results.units.json``: the CSV's units beside it (its header stays FMPy's)."""
        path = outdir / "results.units.json"
        with atomic_write(path) as f:
            json.dump({name: self.units.get(name) for name in ["time", *self.names]}, f, indent=1)
        return path

    @staticmethod
    def _csv_rows(rows: list[list[Any]]) -> Iterator[list[Any]]:
        """Rows as the CSV holds them: floats with every digit (repr)."""
        return ([repr(v) if isinstance(v, float) else v for v in row] for row in rows)

    def flush(self) -> None:
        """Write the rows recorded since the last flush to results.csv (and to the OS)."""
        if self._csv is None or self._csv_failed is not None:
            return
        new = self.rows[self._written :]
        if new:
            self._written += self._write_csv(list(self._csv_rows(new)))
        self._flushed_at = time.monotonic()

    def _sample(self, k: int, t: float) -> None:
        row: list[Any] = [None] * (len(self.names) + 1)
        row[0] = round(t, 12)  # the step's time, as the events carry it: 0.35, not 0.35000000000000003
        for accessor, cols in self._readers:
            for col, value in zip(cols, accessor.get(), strict=True):
                row[col + 1] = value
        self.rows.append(row)
        self._last_k = k
        self._next_k = (k // self.every + 1) * self.every
        if self._csv is not None and time.monotonic() - self._flushed_at >= self.FLUSH_SECONDS:
            self.flush()

    def after_step(self, k: int, t: float) -> None:
        if k >= self._next_k:
            self._sample(k, t)

    def finish(self, result: RunResult) -> None:
        k = self._view.k
        if k != self._last_k and result.steps > 0:
            try:  # the last completed step, when it falls between two samples
                self._sample(k, self._view.time)
            except Exception as err:  # a failed FMU may not answer any more
                result.notes.append(f"the final state could not be recorded: {err}")
        if self.outdir is not None and self.names is not None:
            self.files = self.write(self.outdir)

    def close(self) -> None:
        """Flush and close the streamed CSV (idempotent; also after a failure). A write that
        fails here raises :class:`~cosim.errors.OutputWriteError` once; after it, or after
        one during the run, the CSV is left as it is (its whole rows)."""
        if self._csv is not None:
            try:
                self.flush()
            finally:
                os.close(self._csv)
                self._csv = None

    def columns(self) -> dict[str, np.ndarray]:
        """The recording as NumPy arrays, ``time`` first."""
        cols = ["time", *self.names]
        if not self.rows:
            return {c: np.array([]) for c in cols}
        return {c: np.array([r[i] for r in self.rows]) for i, c in enumerate(cols)}

    def write(self, outdir: Path) -> dict[str, Path]:
        """Finish ``results.csv`` (streamed since :meth:`start`, or written whole here)
        and write ``results.parquet`` and ``results.units.json``."""
        outdir.mkdir(parents=True, exist_ok=True)
        csv_path, pq_path = outdir / "results.csv", outdir / "results.parquet"
        failed: OutputWriteError | None = None
        if self._csv is not None or self._csv_path is not None:  # streamed since start, its units then
            try:
                self.close()
            except OutputWriteError as err:  # the Parquet file may still take every row
                failed = err
            units_path = outdir / "results.units.json"
        else:  # not streamed (no start): the whole table at once
            with atomic_write(csv_path) as f:
                w = csv.writer(f)
                w.writerow(self._header())
                w.writerows(self._csv_rows(self.rows))
            units_path = self._write_units(outdir)
        units = self.units
        fields, arrays = [], []
        for name, values in self.columns().items():
            array = pa.array(values)
            unit = units.get(name)
            fields.append(pa.field(name, array.type, metadata={"unit": unit} if unit else None))
            arrays.append(array)
        table = pa.Table.from_arrays(arrays, schema=pa.schema(fields))
        try:
            with atomic_write(pq_path, "wb") as f:
                pq.write_table(table, f)
        except OutputWriteError:
            if failed is not None:
                raise failed from None  # the first fault
            raise
        if failed is not None:
            self.files["parquet"] = pq_path
            raise failed
        return {"csv": csv_path, "parquet": pq_path, "units": units_path}


class Progress:
    """A progress bar (tqdm, on stderr) shown once a run has lasted ``after`` seconds [s],
    updated when the step counter reaches or passes each multiple of :attr:`EVERY`."""

    EVERY = 50  #: base steps between two updates

    def __init__(self, after: float = 2.0) -> None:
        self.after = after
        self._bar = None

    def start(self, view: ExecutionView) -> None:
        self._total = view.n_steps
        self._t0 = time.monotonic()
        self._done = 0
        self._next_k = self.EVERY

    def after_step(self, k: int, t: float) -> None:
        if k < self._next_k:
            return
        self._next_k = (k // self.EVERY + 1) * self.EVERY
        if self._bar is None:
            if time.monotonic() - self._t0 < self.after:
                return
            from tqdm import tqdm

            self._bar = tqdm(
                total=self._total,
                unit="step",
                file=sys.stderr,
                disable=None,  # hidden when stderr is not a terminal
                dynamic_ncols=True,
                desc="simulating",
                initial=self._done,
            )
        self._bar.update(k - self._done)
        self._bar.set_postfix_str(f"t={t:.3f} s", refresh=False)
        self._done = k

    def finish(self, result: RunResult) -> None:
        if self._bar is not None:
            self._bar.update(result.steps - self._done)
            self._bar.close()
