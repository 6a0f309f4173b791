"""Input profiles of scenarios: one frozen record per kind, each parsed and sampled here.

A profile is a number (a constant) or a TOML table with ``kind``. Each kind is a frozen
dataclass: its fields are its keys (``metadata["key"]`` when the TOML key is a Python
keyword, as ``from``), a field without a default is required, and ``table(stop, dt)``
turns it into the master's ``(times, values, interpolation)``. :data:`KINDS` registers
them. Adding a kind means one class here, added to :data:`KINDS`, with its line in
``docs/scenarios.md`` and a test; nothing else changes.

Units: ``unit = "deg"`` scales the values by pi/180, ``"km/h"`` by 1/3.6, any unit of
:data:`UNITS` by its factor to SI; without one, values are SI.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from cosim.errors import Problems
from cosim.system import Interpolation
from cosim.units import KNOWN, unit_of

Table = tuple[tuple[float, ...], tuple[float, ...], Interpolation]
#: A profile's ``unit``: ``"si"`` (the default: values as the FMUs take them) or any unit
#: of ``cosim.units.KNOWN`` that is a pure scale (``"deg"``, ``"km/h"``, ``"deg/s"``, ...)
UNITS = ("si", *(name for name, u in KNOWN.items() if u.offset == 0.0))


def _same_unit(a: str, b: str) -> bool:
    """Whether the unit names ``a`` and ``b`` are one unit (``"si"`` is none of them)."""
    ua, ub = unit_of(a), unit_of(b)
    return (
        ua is not None
        and ub is not None
        and (ua.dimension, ua.factor, ua.offset)
        == (
            ub.dimension,
            ub.factor,
            ub.offset,
        )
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


def read_measured(path: Path, time_column: str, column: str) -> tuple[np.ndarray, np.ndarray, str | None]:
    """(times [s], values, unit or None) of two columns of a CSV or Parquet file.

    CSV: a header row of names, each optionally ``name [unit]``, then rows of numbers
    (comma-separated); units missing from the header may come from a ``<stem>.units.json``
    beside it (``{"column": "unit"}``, what ``atvsim run`` writes beside results.csv).
    Parquet: the columns by name, the unit in each field's metadata (``unit``). Raises
    ValueError naming the file and, where it applies, the row and the column: a missing
    column, a cell that is not a number, a NaN or infinite value, time not increasing,
    fewer than one row.
    """
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except Exception as err:
            raise ValueError(f"{path}: not a readable Parquet file ({err})") from err
        units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() or None for f in table.schema}
        columns = {
            n: np.asarray(table.column(n).to_numpy(zero_copy_only=False), dtype=float)
            for n in table.column_names
            if n in (time_column, column)
        }
        first_row = 0
    else:
        import csv

        try:
            with open(path, newline="") as f:
                rows = list(csv.reader(f))
        except (OSError, UnicodeDecodeError) as err:
            raise ValueError(f"{path}: cannot be read ({err})") from err
        if not rows:
            raise ValueError(f"{path}: empty; expected a header row of column names, then rows of numbers")
        header = [_split_unit(h) for h in rows[0]]
        index = {name: i for i, (name, _) in enumerate(header)}
        units = {name: unit for name, unit in header}
        sidecar = path.with_suffix(".units.json")  # atvsim's results.csv keeps its units there
        if sidecar.is_file():
            import json

            try:
                declared = json.loads(sidecar.read_text())
            except (OSError, ValueError) as err:
                raise ValueError(f"{sidecar}: not a JSON object of column units ({err})") from err
            units = {n: u if u is not None else declared.get(n) for n, u in units.items()}
        columns = {}
        for name in (time_column, column):
            if name not in index:
                continue
            i, out = index[name], []
            for r, row in enumerate(rows[1:], start=2):
                try:
                    out.append(float(row[i]))
                except (IndexError, ValueError):
                    cell = row[i] if i < len(row) else "(missing)"
                    raise ValueError(f"{path}: row {r}, column '{name}': {cell!r} is not a number") from None
            columns[name] = np.array(out)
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
