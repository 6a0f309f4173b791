"""Input profiles of scenarios: one frozen record per kind, each parsed and sampled here.

A profile is a number (a constant) or a TOML table with ``kind``. Each kind is a frozen
dataclass: its fields are its keys (``metadata["key"]`` when the TOML key is a Python
keyword, as ``from``), a field without a default is required, and ``table(stop, dt)``
turns it into the master's ``(times, values, interpolation)``. :data:`KINDS` registers
them. Adding a kind means one class here, added to :data:`KINDS`, with its line in
``docs/scenarios.md`` and a test; nothing else changes.

Angles: ``unit = "deg"`` scales the values by pi/180; otherwise values are SI.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, ClassVar

import numpy as np

from cosim.errors import Problems
from cosim.system import Interpolation

Table = tuple[tuple[float, ...], tuple[float, ...], Interpolation]
UNITS = ("si", "deg")


def _key(f: Any) -> str:
    return f.metadata.get("key", f.name)


@dataclass(frozen=True)
class Profile:
    """Base of the profile kinds. ``unit`` is ``"si"`` or ``"deg"``."""

    KIND: ClassVar[str]
    unit: str = field(default="si", kw_only=True)

    @property
    def scale(self) -> float:
        return math.pi / 180.0 if self.unit == "deg" else 1.0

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


#: kind -> its record; the order is the order in messages
KINDS: dict[str, type[Profile]] = {cls.KIND: cls for cls in (Constant, Points, Ramp, Step, Sine)}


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
