"""The campaign store: a SQLite index and one Parquet file per run.

Layout of a campaign directory::

    DIR/index.sqlite          runs(id, parameters, status, error, started, finished, wall_s, cpu_s,
                                   attempts, sim_status, reason, end_time, worker, peak_rss_mb)
                              metrics(id, name, value)
    DIR/runs/<id>.parquet     the run's recorded time series ("time" first), with the run's
                              id, parameters, status and events in the schema metadata
    DIR/campaign.toml         a copy of the campaign file (provenance)
    DIR/base.toml             a copy of its base scenario (provenance; a report's units)

Call order (driver side only; the driver is the only writer)::

    store = CampaignStore(DIR)            # creates or opens and locks; removes stale temp files
    store.plan(runs)                      # every planned run as 'pending' (existing rows kept)
    store.is_complete(run_id)             # 'done' in the index AND a readable Parquet file
    store.record(outcome)                 # Parquet (temp + os.replace), then one transaction
    store.close()

Atomicity: a Parquet file appears under its final name only once fully written and
fsynced; the index says 'done' only after that, in one transaction with the metrics. A
campaign killed at any point leaves either no file, a complete file, or a ``.tmp`` that
the next open deletes. A resume trusts a run only if both the index and the file agree.

One driver at a time: the store is held (``cosim.outputs.hold_folder``: an ``flock`` on
``DIR/.atvsim.lock``, released by the OS if the driver dies) from open to close, so a
second driver on it is refused at once (exit 3, naming the process that holds it) and no
run is done twice. An index that is not a SQLite database is refused naming it (exit 3);
a Parquet file or an index write that fails (a full disk) is an
:class:`~cosim.errors.OutputWriteError` naming the file (exit 6): the runs stored before
it stay stored, and the one under way stays pending, for a resume.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cosim.errors import OutputWriteError, SystemFileError
from cosim.observers import atomic_write
from cosim.outputs import hold_folder

from .spec import RunSpec

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY,
    parameters TEXT NOT NULL,
    status TEXT NOT NULL,
    error TEXT,
    started TEXT,
    finished TEXT,
    wall_s REAL,
    cpu_s REAL,
    attempts INTEGER NOT NULL DEFAULT 0,
    sim_status TEXT,
    reason TEXT,
    end_time REAL,
    worker TEXT,
    peak_rss_mb REAL
);
CREATE TABLE IF NOT EXISTS metrics (
    id TEXT NOT NULL REFERENCES runs(id),
    name TEXT NOT NULL,
    value REAL,
    PRIMARY KEY (id, name)
);
"""


class Status(StrEnum):
    PENDING = "pending"  #: planned, not (yet) finished
    DONE = "done"  #: the run function returned; its Parquet file is complete
    FAILED = "failed"  #: it raised, or its worker died more often than allowed


@dataclass
class RunOutcome:
    """What one attempt of a run produced, returned by the worker to the driver.

    ``started``/``finished`` are UTC ISO 8601 timestamps; ``wall_s`` [s] is the run
    function's wall time in the worker, ``cpu_s`` [s] its CPU time (the worker process's,
    all threads: a ``cpu_s`` well below ``wall_s`` means the worker waited for a core);
    ``peak_rss_mb`` [MiB] is the worker process's peak resident memory so far
    (``getrusage``). ``data`` is the recorded time series (possibly partial for a failed
    run, or empty).
    """

    id: str
    status: Status
    error: str = ""
    started: str = ""
    finished: str = ""
    wall_s: float = 0.0
    cpu_s: float = 0.0
    attempts: int = 1
    sim_status: str = ""
    reason: str = ""
    end_time: float = float("nan")
    worker: str = ""
    peak_rss_mb: float = float("nan")
    metrics: dict[str, float] = field(default_factory=dict)
    data: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    events: list[dict[str, Any]] = field(default_factory=list, repr=False)
    #: each recorded name's unit, as its FMU declares it (None: none declared)
    units: dict[str, str | None] = field(default_factory=dict, repr=False)


def utc_now() -> str:
    """The current time, UTC, ISO 8601 with microseconds."""
    return datetime.now(UTC).isoformat(timespec="microseconds")


def _json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def write_parquet_atomic(
    path: Path,
    data: Mapping[str, np.ndarray],
    metadata: Mapping[str, str],
    units: Mapping[str, str | None] | None = None,
) -> None:
    """Write ``data`` (name -> 1-D array) as a Parquet file at ``path``, atomically, each
    column with its unit from ``units`` in its field's metadata (``unit``), as the
    master's ``results.parquet``.

    The table goes to a temporary file in the same folder, is fsynced, then moved onto
    ``path`` with ``os.replace`` (atomic on POSIX and Windows).
    """
    units = units or {}
    arrays = {k: pa.array(np.asarray(v)) for k, v in data.items()}
    fields = [
        pa.field(k, a.type, metadata={"unit": units[k]} if units.get(k) else None) for k, a in arrays.items()
    ]
    table = pa.Table.from_arrays(list(arrays.values()), schema=pa.schema(fields))
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    with atomic_write(path, "wb") as f:
        pq.write_table(table, f)


def parquet_readable(path: Path) -> bool:
    """Whether ``path`` is a Parquet file whose footer reads: a run's file that a killed
    writer did not leave cut short (what :meth:`CampaignStore.is_complete` trusts, and
    ``atvsim report`` checks)."""
    try:
        pq.read_metadata(path)
    except (OSError, pa.ArrowException):
        return False
    return True


class CampaignStore:
    """The index and run files of one campaign directory. Not thread-safe: one writer."""

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root)
        self.runs_dir = self.root / "runs"
        self.index = self.root / "index.sqlite"
        self._hold = contextlib.ExitStack()
        # before anything is touched: another driver's temp files are its own
        self._hold.enter_context(hold_folder(self.root, "campaign store"))
        try:
            try:
                self.runs_dir.mkdir(parents=True, exist_ok=True)
                for stale in self.runs_dir.glob(".*.tmp"):
                    stale.unlink(missing_ok=True)
            except OSError as err:
                raise OutputWriteError(self.runs_dir, err) from err
            self.db = sqlite3.connect(self.index, isolation_level=None)
            with self._sql():
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.execute("PRAGMA synchronous=FULL")
                self.db.executescript(SCHEMA)
        except BaseException:
            self._hold.close()
            raise

    @contextlib.contextmanager
    def _sql(self):
        """SQLite's errors as the store's: a file that is not a database is the user's
        input (SystemFileError, exit 3), a full disk an OutputWriteError (exit 6), each
        naming the index."""
        try:
            yield
        except sqlite3.DatabaseError as err:
            text = str(err)
            if isinstance(err, sqlite3.OperationalError) and ("full" in text or "disk I/O" in text):
                number = 28 if "full" in text else 5  # ENOSPC, EIO
                raise OutputWriteError(self.index, OSError(number, f"SQLite: {text}")) from err
            if isinstance(err, sqlite3.OperationalError) and "readonly" in text:
                raise OutputWriteError(self.index, OSError(30, f"SQLite: {text}")) from err  # EROFS
            raise SystemFileError(
                f"{self.index}: the campaign index cannot be read ({text}); move it aside to start "
                "the store anew (its runs/*.parquet files are kept)"
            ) from err

    def close(self) -> None:
        try:
            self.db.close()
        finally:
            self._hold.close()

    def __enter__(self) -> CampaignStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def parquet_path(self, run_id: str) -> Path:
        return self.runs_dir / f"{run_id}.parquet"

    def plan(self, runs: Iterable[RunSpec]) -> None:
        """Insert every run not yet in the index as pending (one transaction)."""
        rows = [(r.id, _json(r.parameters), Status.PENDING.value) for r in runs]
        with self._sql(), self._transaction():
            self.db.executemany("INSERT OR IGNORE INTO runs (id, parameters, status) VALUES (?, ?, ?)", rows)

    def is_complete(self, run_id: str) -> bool:
        """True if the index says done and the Parquet file exists with a readable footer."""
        with self._sql():
            row = self.db.execute("SELECT status FROM runs WHERE id = ?", (run_id,)).fetchone()
        if row is None or row[0] != Status.DONE.value:
            return False
        return parquet_readable(self.parquet_path(run_id))

    def attempts(self, run_id: str) -> int:
        """How many attempts earlier campaign invocations recorded for this run."""
        with self._sql():
            row = self.db.execute("SELECT attempts FROM runs WHERE id = ?", (run_id,)).fetchone()
        return 0 if row is None else int(row[0] or 0)

    def record(self, outcome: RunOutcome, parameters: Mapping[str, Any]) -> None:
        """Store one finished attempt: its Parquet file first, then its index row and metrics.

        A failed run's partial data, if any, is written too (as the master writes partial
        results), but the run stays 'failed', so a resume runs it again.
        """
        if outcome.data:
            meta = {
                "atvsim.run_id": outcome.id,
                "atvsim.parameters": _json(parameters),
                "atvsim.status": outcome.status.value,
                "atvsim.sim_status": outcome.sim_status,
                "atvsim.reason": outcome.reason,
                "atvsim.events": _json(outcome.events),
            }
            write_parquet_atomic(self.parquet_path(outcome.id), outcome.data, meta, outcome.units)
        with self._sql(), self._transaction():
            self.db.execute(
                "INSERT INTO runs (id, parameters, status) VALUES (?, ?, ?) ON CONFLICT(id) DO NOTHING",
                (outcome.id, _json(parameters), Status.PENDING.value),
            )
            self.db.execute(
                "UPDATE runs SET status=?, error=?, started=?, finished=?, wall_s=?, cpu_s=?, attempts=?, "
                "sim_status=?, reason=?, end_time=?, worker=?, peak_rss_mb=? WHERE id=?",
                (
                    outcome.status.value,
                    outcome.error or None,
                    outcome.started or None,
                    outcome.finished or None,
                    outcome.wall_s,
                    outcome.cpu_s,
                    outcome.attempts,
                    outcome.sim_status or None,
                    outcome.reason or None,
                    outcome.end_time,
                    outcome.worker or None,
                    outcome.peak_rss_mb,
                    outcome.id,
                ),
            )
            self.db.execute("DELETE FROM metrics WHERE id = ?", (outcome.id,))
            self.db.executemany(
                "INSERT INTO metrics (id, name, value) VALUES (?, ?, ?)",
                [(outcome.id, k, v) for k, v in outcome.metrics.items()],
            )

    def rows(self) -> list[dict[str, Any]]:
        """Every run row as a dict (``parameters`` decoded), ordered by id."""
        with self._sql():
            cur = self.db.execute("SELECT * FROM runs ORDER BY id")
            fetched = cur.fetchall()
        names = [d[0] for d in cur.description]
        out = []
        for row in fetched:
            rec = dict(zip(names, row, strict=True))
            rec["parameters"] = json.loads(rec["parameters"])
            out.append(rec)
        return out

    def metrics(self) -> dict[str, dict[str, float]]:
        """run id -> metric name -> value."""
        out: dict[str, dict[str, float]] = {}
        with self._sql():
            fetched = self.db.execute("SELECT id, name, value FROM metrics ORDER BY id, name").fetchall()
        for rid, name, value in fetched:
            out.setdefault(rid, {})[name] = value
        return out

    def _transaction(self) -> _Transaction:
        return _Transaction(self.db)


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT``, or ``ROLLBACK`` on any exception."""

    def __init__(self, db: sqlite3.Connection) -> None:
        self.db = db

    def __enter__(self) -> None:
        self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self.db.execute("ROLLBACK" if exc_type is not None else "COMMIT")
