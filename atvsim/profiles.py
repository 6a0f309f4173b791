"""Input profiles of scenarios: one frozen record per kind, each parsed and sampled here.

A profile is a number (a constant) or a TOML table with ``kind``. Each kind is a frozen
dataclass: its fields are its keys (``metadata["key"]`` when the TOML key is a Python
keyword, as ``from``), a field without a default is required, and ``table(stop, dt)``
turns it into the master's ``(times, values, interpolation)``. :data:`KINDS` registers
them. Adding a kind means one class here, added to :data:`KINDS`, with its line in
``docs/scenarios.md`` and a test; nothing else changes.

Units: ``unit = "deg"`` scales the values by pi/180, ``"km/h"`` by 1/3.6, any unit of
:data:`UNITS` by its factor to SI; without one, values are SI. A file's column may say its
unit itself (``speed [km/h]``), and its time column's unit is converted to seconds
(``time [min]``). A profile's unit must have the dimension of the input it drives: the
scenario checks its named inputs (``atvsim.scenario``), the master every profile against
its target's declared unit (``cosim.system.InputProfile.unit``).

Size: no profile holds more than :data:`MAX_SAMPLES` points, a table's, a file's rows
(a CSV file is refused on its line count, a Parquet file on its footer, before any data
is read) or a sampled kind's over the run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from cosim.errors import Problems
from cosim.files import file_problem
from cosim.system import Interpolation
from cosim.units import KNOWN, conversion, unit_of

Table = tuple[tuple[float, ...], tuple[float, ...], Interpolation]
#: the most points any profile may have: a table's, a file's rows, or one sampled at the
#: base step over the run (``Profile.SAMPLED``, a lean): 2e6 points, five and a half hours
#: at 10 ms, some 130 MB as the tables hold them
MAX_SAMPLES = 2_000_000
#: A profile's ``unit``: ``"si"`` (the default: values as the FMUs take them) or any unit
#: of ``cosim.units.KNOWN`` that is a pure scale (``"deg"``, ``"km/h"``, ``"deg/s"``, ...)
UNITS = ("si", *(name for name, u in KNOWN.items() if u.offset == 0.0))


def _same_unit(a: str, b: str) -> bool:
    """Whether the unit names ``a`` and ``b`` are one unit (``"si"`` is none of them)."""
    ua, ub = unit_of(a), unit_of(b)
    return (
        ua is not None
        and ub is not None
        and (ua.exponents, ua.factor, ua.offset) == (ub.exponents, ub.factor, ub.offset)
    )


def _key(f: Any) -> str:
    return f.metadata.get("key", f.name)


@dataclass(frozen=True)
class Profile:
    """Base of the profile kinds. ``unit``: one of :data:`UNITS`."""

    KIND: ClassVar[str]
    #: sampled at the base step over the whole run (its table grows with stop / step)
    SAMPLED: ClassVar[bool] = False
    unit: str = field(default="si", kw_only=True)

    @property
    def declared_unit(self) -> str | None:
        """The unit the profile's values were given in (the scenario's ``unit``, or the
        file's), or None when they were given in SI without a unit."""
        return None if self.unit == "si" else self.unit

    @property
    def scale(self) -> float:
        """The factor to SI of :attr:`unit`."""
        return 1.0 if self.unit == "si" else KNOWN[self.unit].factor

    def table(self, stop: float, dt: float) -> Table:
        """``(times [s], values, interpolation)`` of the profile over ``[0, stop]``; ``dt`` is
        the base step [s], the sampling of kinds that are not piecewise linear."""
        raise NotImplementedError

    @classmethod
    def parse(cls, table: Mapping[str, Any], problems: Problems, key: str) -> Profile | None:
        """The record of ``table`` (its keys checked), or None with the problems added."""
        before = len(problems)
        own = [f for f in fields(cls) if f.name != "unit"]
        problems.keys(table, {"kind", "unit", *(_key(f) for f in own)}, key)
        problems.choice(table, "unit", key, UNITS)
        values: dict[str, Any] = {}
        for f in own:
            required = f.default is MISSING and f.default_factory is MISSING
            lo = f.metadata.get("lo", -math.inf)
            value = problems.number(table, _key(f), key, lo=lo, required=required)
            if value is not None:
                values[f.name] = value
        if len(problems) > before:
            return None
        profile = cls(**values, unit=table.get("unit", "si"))
        profile.check(problems, key)
        return profile if len(problems) == before else None

    def check(self, problems: Problems, key: str) -> None:
        """Consistency between fields (after each was checked alone)."""


@dataclass(frozen=True)
class Constant(Profile):
    """``value`` from t = 0."""

    KIND = "constant"
    value: float

    def table(self, stop: float, dt: float) -> Table:
        return (0.0,), (self.value * self.scale,), Interpolation.PREVIOUS


@dataclass(frozen=True)
class Points(Profile):
    """``values`` at ``times`` [s], linear between them, held after the last."""

    KIND = "table"
    times: tuple[float, ...]
    values: tuple[float, ...]

    @classmethod
    def parse(cls, table: Mapping[str, Any], problems: Problems, key: str) -> Profile | None:
        before = len(problems)
        problems.keys(table, {"kind", "unit", "times", "values"}, key)
        problems.choice(table, "unit", key, UNITS)
        points = problems.points(table, key)
        if points is None:
            return None
        t, v = points
        if len(t) > MAX_SAMPLES:
            problems.add(
                Problems.join(key, "times"),
                f"{len(t)} points, more than the limit of {MAX_SAMPLES:.0e} points of a profile "
                "(MAX_SAMPLES): thin the table out, or give it as a file cut to the run",
            )
            return None
        return cls(tuple(t), tuple(v), unit=table.get("unit", "si")) if len(problems) == before else None

    def table(self, stop: float, dt: float) -> Table:
        scale = self.scale
        return tuple(map(float, self.times)), tuple(v * scale for v in self.values), Interpolation.LINEAR


@dataclass(frozen=True)
class Ramp(Profile):
    """``from`` until ``start`` [s], linear to ``to`` at ``end`` [s], then held."""

    KIND = "ramp"
    start: float
    end: float
    low: float = field(metadata={"key": "from"})
    high: float = field(metadata={"key": "to"})

    def check(self, problems: Problems, key: str) -> None:
        if self.end < self.start:
            problems.add(f"{key}.end", f"must be >= start ({self.start:g}), got {self.end:g}")

    def table(self, stop: float, dt: float) -> Table:
        s = self.scale
        t = (0.0, float(self.start), float(self.end))
        return t, (self.low * s, self.low * s, self.high * s), Interpolation.LINEAR


@dataclass(frozen=True)
class Step(Profile):
    """``from`` until ``time`` [s], then ``to``."""

    KIND = "step"
    time: float
    low: float = field(metadata={"key": "from"})
    high: float = field(metadata={"key": "to"})

    def table(self, stop: float, dt: float) -> Table:
        s = self.scale
        return (0.0, float(self.time)), (self.low * s, self.high * s), Interpolation.PREVIOUS


@dataclass(frozen=True)
class Sine(Profile):
    """``offset + amplitude * sin(2 pi frequency (t - start))`` from ``start`` [s] (``offset``
    before), ``frequency`` [Hz] >= 0; sampled at the base step, linear in between."""

    KIND = "sine"
    SAMPLED = True
    amplitude: float
    frequency: float = field(metadata={"lo": 0.0})
    offset: float = 0.0
    start: float = 0.0

    def table(self, stop: float, dt: float) -> Table:
        t = np.arange(0.0, stop + dt / 2, dt)
        wave = self.offset + self.amplitude * np.sin(
            2 * np.pi * self.frequency * np.maximum(t - self.start, 0)
        )
        return tuple(t), tuple(wave * self.scale), Interpolation.LINEAR


def _split_unit(name: str) -> tuple[str, str | None]:
    """``"steering [deg]"`` -> ("steering", "deg"); ``"speed"`` -> ("speed", None)."""
    name = name.strip()
    if name.endswith("]") and "[" in name:
        head, _, unit = name[:-1].rpartition("[")
        return head.strip(), unit.strip()
    return name, None


def _time_scale(path: Path, time_column: str, unit: str | None) -> tuple[float, float]:
    """(factor, offset) to seconds of the time column's ``unit`` (None: seconds); raises
    ValueError when the unit is unknown or not a time."""
    if unit is None:
        return 1.0, 0.0
    known = unit_of(unit)
    seconds = KNOWN["s"]
    factors = None if known is None else conversion(known, seconds)
    if factors is None:
        times = ", ".join(repr(n) for n, u in KNOWN.items() if u.exponents == seconds.exponents)
        what = "is not a unit atvsim knows" if known is None else f"is {known.dimension()}, not a time"
        raise ValueError(
            f"{path}: the time column '{time_column}' has the unit {unit!r}, which {what}; give {times}"
        )
    return factors


def _read_parquet(path: Path, time_column: str, column: str) -> tuple[dict, dict]:
    """The two columns of a Parquet file and every field's unit; refused on its footer's
    row count past :data:`MAX_SAMPLES`, before any data is read."""
    import pyarrow.parquet as pq

    try:
        file = pq.ParquetFile(path)
        rows, schema = file.metadata.num_rows, file.schema_arrow
    except Exception as err:
        raise ValueError(f"{path}: not a readable Parquet file ({err})") from err
    if rows > MAX_SAMPLES:
        raise ValueError(_too_many(path, f"{rows} rows"))
    try:
        table = file.read(columns=[n for n in dict.fromkeys((time_column, column)) if n in schema.names])
    except Exception as err:
        raise ValueError(f"{path}: not a readable Parquet file ({err})") from err
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() or None for f in schema}
    columns = {
        n: np.asarray(table.column(n).to_numpy(zero_copy_only=False), dtype=float) for n in table.column_names
    }
    return columns, units


def _too_many(path: Path, what: str) -> str:
    return (
        f"{path}: {what}, more than the limit of {MAX_SAMPLES:.0e} points of a profile (MAX_SAMPLES): "
        "thin the file out, or cut it to the run"
    )


def _check_line_count(path: Path) -> None:
    """Refuse a CSV file of more lines than a header and :data:`MAX_SAMPLES` rows, counting
    its newlines (1 MiB at a time, up to the first past the limit) before any row is parsed."""
    lines = 0
    with open(path, "rb") as f:
        while lines <= MAX_SAMPLES + 1 and (chunk := f.read(1 << 20)):
            lines += chunk.count(b"\n")
    if lines > MAX_SAMPLES + 1:
        raise ValueError(_too_many(path, f"more than {MAX_SAMPLES} rows"))


def _read_csv(path: Path, time_column: str, column: str) -> tuple[dict, dict]:
    """The two columns of a CSV file, read row by row (only they are kept), and every
    column's unit; refused past :data:`MAX_SAMPLES` rows before any row is parsed."""
    import csv

    try:
        _check_line_count(path)
        with open(path, newline="") as f:
            reader = csv.reader(f)
            head = next(reader, None)
            if head is None:
                raise ValueError(
                    f"{path}: empty; expected a header row of column names, then rows of numbers"
                )
            header = [_split_unit(h) for h in head]
            index = {name: i for i, (name, _) in enumerate(header)}
            units = {name: unit for name, unit in header}
            wanted = {name: index[name] for name in (time_column, column) if name in index}
            out: dict[str, list[float]] = {name: [] for name in wanted}
            for r, row in enumerate(reader, start=2):
                if r - 1 > MAX_SAMPLES:
                    raise ValueError(_too_many(path, f"more than {MAX_SAMPLES} rows"))
                for name, i in wanted.items():
                    try:
                        out[name].append(float(row[i]))
                    except (IndexError, ValueError):
                        cell = row[i] if i < len(row) else "(missing)"
                        raise ValueError(
                            f"{path}: row {r}, column '{name}': {cell!r} is not a number"
                        ) from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise ValueError(f"{path}: cannot be read ({err})") from err
    sidecar = path.with_suffix(".units.json")  # atvsim's results.csv keeps its units there
    if sidecar.is_file():
        import json

        try:
            declared = json.loads(sidecar.read_text())
        except (OSError, ValueError) as err:
            raise ValueError(f"{sidecar}: not a JSON object of column units ({err})") from err
        units = {n: u if u is not None else declared.get(n) for n, u in units.items()}
    return {name: np.array(values) for name, values in out.items()}, units


def read_measured(path: Path, time_column: str, column: str) -> tuple[np.ndarray, np.ndarray, str | None]:
    """(times [s], values, unit or None) of two columns of a CSV or Parquet file.

    CSV: a header row of names, each optionally ``name [unit]``, then rows of numbers
    (comma-separated); units missing from the header may come from a ``<stem>.units.json``
    beside it (``{"column": "unit"}``, what ``atvsim run`` writes beside results.csv).
    Parquet: the columns by name, the unit in each field's metadata (``unit``). The time
    column's unit (``time [min]``, ``[ms]``) is converted to seconds; one that is not a time
    is refused. Raises ValueError naming the file and, where it applies, the row and the
    column: not a regular file (a device, a FIFO), more than :data:`MAX_SAMPLES` rows
    (refused before the data is read), a missing column, a cell
    that is not a number, a NaN or infinite value, time not increasing, no rows.
    """
    why = file_problem(path, "profile")
    if why is not None:
        raise ValueError(f"{path}: {why}")
    if path.suffix.lower() == ".parquet":
        columns, units = _read_parquet(path, time_column, column)
        first_row = 0
    else:
        columns, units = _read_csv(path, time_column, column)
        first_row = 2
    for name in (time_column, column):
        if name not in columns:
            have = ", ".join(sorted(units)) or "none"
            raise ValueError(f"{path}: no column '{name}'; the file has: {have}")
    t, v = columns[time_column], columns[column]
    if len(t) < 1:
        raise ValueError(f"{path}: no data rows")
    for name, a in ((time_column, t), (column, v)):
        bad = np.flatnonzero(~np.isfinite(a))
        if len(bad):
            row, value = bad[0] + first_row, float(a[bad[0]])
            raise ValueError(f"{path}: row {row}, column '{name}': {value!r} is not a finite number")
    factor, offset = _time_scale(path, time_column, units.get(time_column))
    if (factor, offset) != (1.0, 0.0):
        t = t * factor + offset
    steps = np.flatnonzero(np.diff(t) <= 0)
    if len(steps):
        r = steps[0] + 1
        raise ValueError(
            f"{path}: row {r + first_row}, column '{time_column}': time {float(t[r])!r} does not increase "
            f"(the row before has {float(t[r - 1])!r})"
        )
    return t, v, units.get(column)


@dataclass(frozen=True)
class Measured(Profile):
    """A column of a CSV or Parquet file against its time column (a logged ride).

    ``path`` is relative to the scenario file; ``column`` and ``time`` (default
    ``"time"``) name the columns; ``interpolation`` is ``linear`` (default) or
    ``previous``. The column's unit comes from the file (a CSV header ``name [unit]``, a
    Parquet field's ``unit``); ``unit = "deg"`` in the scenario says it for a file that
    does not, and a unit in the file wins over none. Before the first time the first
    value holds, after the last the last. The file is read when the scenario is parsed,
    so a bad file fails before anything runs, naming the file, the row and the column.
    """

    KIND = "file"
    path: str
    column: str
    time: str = "time"
    interpolation: str = "linear"
    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()
    #: the column's unit as the file gives it (its values are converted to SI), or None
    file_unit: str | None = None

    @property
    def declared_unit(self) -> str | None:
        return self.file_unit or super().declared_unit

    @classmethod
    def parse(cls, table: Mapping[str, Any], problems: Problems, key: str) -> Profile | None:
        before = len(problems)
        problems.keys(table, {"kind", "unit", "path", "column", "time", "interpolation"}, key)
        problems.choice(table, "unit", key, UNITS)
        problems.choice(table, "interpolation", key, tuple(i.value for i in Interpolation))
        names = {}
        for k, required in (("path", True), ("column", True), ("time", False)):
            value = table.get(k)
            if value is None and not required:
                continue
            if not isinstance(value, str) or not value:
                problems.add(
                    Problems.join(key, k), "must be a non-empty string" + (" (required)" if required else "")
                )
            else:
                names[k] = value
        if len(problems) > before:
            return None
        source = Path(problems.source)
        path = Path(names["path"])
        path = path if path.is_absolute() else source.parent / path
        try:
            t, v, file_unit = read_measured(path, names.get("time", "time"), names["column"])
        except ValueError as err:
            problems.add(Problems.join(key, "path"), str(err))
            return None
        unit = table.get("unit", "si")
        if file_unit and "unit" in table and not _same_unit(unit, file_unit):
            problems.add(
                Problems.join(key, "unit"),
                f"{unit!r}, but {path}'s column '{names['column']}' says {file_unit!r}: the file's "
                "unit is used; remove 'unit' or make it the file's",
            )
            return None
        if file_unit:  # to SI, as the FMUs take them (cosim.units: FMI's unit model)
            known = unit_of(file_unit)
            if known is None:
                problems.add(
                    Problems.join(key, "column"),
                    f"{path}: column '{names['column']}' has the unit {file_unit!r}; known units: "
                    + ", ".join(repr(u) for u in KNOWN),
                )
                return None
            v = v * known.factor + known.offset
            unit = "si"
        return cls(
            names["path"],
            names["column"],
            names.get("time", "time"),
            table.get("interpolation", "linear"),
            tuple(map(float, t)),
            tuple(map(float, v)),
            file_unit or None,
            unit=unit,
        )

    def table(self, stop: float, dt: float) -> Table:
        scale = self.scale
        return self.times, tuple(x * scale for x in self.values), Interpolation(self.interpolation)


#: kind -> its record; the order is the order in messages
KINDS: dict[str, type[Profile]] = {cls.KIND: cls for cls in (Constant, Points, Ramp, Step, Sine, Measured)}


def parse_profile(value: Any, problems: Problems, key: str) -> Profile | None:
    """The profile record of a number or a table (``kind`` defaults to ``table`` when the
    table has ``times``, else ``constant``); None, with the problems added, if invalid."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value):
            problems.add(key, f"must be a finite number, got {value!r}")
            return None
        return Constant(float(value))
    if not isinstance(value, dict):
        problems.add(key, f"must be a number or a table with 'kind' ({', '.join(KINDS)})")
        return None
    kind = value.get("kind", "table" if "times" in value else "constant")
    if kind not in KINDS:
        problems.add(f"{key}.kind", f"{kind!r} is not valid; valid values: {', '.join(map(repr, KINDS))}")
        return None
    return KINDS[kind].parse(value, problems, key)
