"""Units as FMI defines them, and the conversions between them.

An FMI unit is the exponents of the SI base units (kg, m, s, A, K, mol, cd, and rad,
which FMI counts as a base unit) with a factor and an offset: a value v in the unit is
``factor * v + offset`` in the base units (FMI 2.0 section 2.2.2, FMI 3.0 2.4.3). Two units
convert into each other when their exponents are equal.

A unit's definition comes from the FMU that names it (its ``UnitDefinitions`` with a
``BaseUnit``), else from :data:`KNOWN`, a small table of the unit names FMUs and data
loggers write. ``pint`` was weighed and not taken: FMI names units freely (``"m/s2"``,
``"N.m"``) and gives each its meaning in the model description, so the conversion must
be read from the FMU's own BaseUnit, which pint knows nothing of; the table covers the
names an FMU leaves undefined, in a few lines.

Call order::

    unit = unit_of("deg", package)            # -> Unit, or None when unknown
    gain, offset = conversion(src, dst)       # dst value = gain * src value + offset
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

#: The base units, in FMI's order.
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A unit: base-unit exponents (in :data:`BASE` order), factor and offset to them."""

    name: str
    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0

    def dimension(self) -> str:
        """The exponents written out, e.g. ``"m.s-1"`` (``"1"`` when dimensionless)."""
        parts = [f"{b}{'' if e == 1 else e}" for b, e in zip(BASE, self.exponents, strict=True) if e]
        return ".".join(parts) or "1"


def _unit(name: str, factor: float = 1.0, offset: float = 0.0, **exponents: int) -> Unit:
    return Unit(name, tuple(exponents.get(b, 0) for b in BASE), factor, offset)


_DEG = math.pi / 180.0
#: Unit names with no definition in their FMU (or in a data file), as FMUs write them.
KNOWN: dict[str, Unit] = {
    u.name: u
    for u in (
        _unit("1"),
        _unit("s", s=1), _unit("ms", 1e-3, s=1), _unit("min", 60.0, s=1), _unit("h", 3600.0, s=1),
        _unit("m", m=1), _unit("mm", 1e-3, m=1), _unit("cm", 1e-2, m=1), _unit("km", 1e3, m=1),
        _unit("kg", kg=1), _unit("g", 1e-3, kg=1),
        _unit("rad", rad=1), _unit("deg", _DEG, rad=1),
        _unit("m/s", m=1, s=-1), _unit("km/h", 1 / 3.6, m=1, s=-1),
        _unit("m/s2", m=1, s=-2), _unit("m/s^2", m=1, s=-2), _unit("g_n", 9.80665, m=1, s=-2),
        _unit("rad/s", rad=1, s=-1), _unit("deg/s", _DEG, rad=1, s=-1),
        _unit("rpm", 2 * math.pi / 60, rad=1, s=-1),
        _unit("rad/s2", rad=1, s=-2), _unit("deg/s2", _DEG, rad=1, s=-2),
        _unit("N", kg=1, m=1, s=-2), _unit("kN", 1e3, kg=1, m=1, s=-2),
        _unit("N.m", kg=1, m=2, s=-2), _unit("Nm", kg=1, m=2, s=-2),
        _unit("N/m", kg=1, s=-2), _unit("N.s/m", kg=1, s=-1),
        _unit("Pa", kg=1, m=-1, s=-2), _unit("bar", 1e5, kg=1, m=-1, s=-2),
        _unit("W", kg=1, m=2, s=-3), _unit("kW", 1e3, kg=1, m=2, s=-3),
        _unit("K", K=1), _unit("degC", 1.0, 273.15, K=1),
        _unit("kg.m2", kg=1, m=2),
        _unit("V", kg=1, m=2, s=-3, A=-1), _unit("A", A=1),
    )
}  # fmt: skip


def _from_fmpy(unit: Any) -> Unit | None:
    base = getattr(unit, "baseUnit", None)
    if base is None:
        return None
    exponents = tuple(int(getattr(base, b, 0) or 0) for b in BASE)
    return Unit(unit.name, exponents, float(base.factor or 1.0), float(base.offset or 0.0))


def unit_of(name: str | None, package: Any = None) -> Unit | None:
    """The definition of the unit ``name``: the FMU's (``package``, a
    :class:`~cosim.fmu.FmuPackage`, whose model description gives it a BaseUnit), else
    :data:`KNOWN`'s, else None."""
    if not name:
        return None
    if package is not None:
        for unit in getattr(package.model_description, "unitDefinitions", None) or ():
            if unit.name == name:
                defined = _from_fmpy(unit)
                if defined is not None:
                    return defined
    return KNOWN.get(name)


def conversion(src: Unit, dst: Unit) -> tuple[float, float] | None:
    """``(gain, offset)`` with ``dst value = gain * src value + offset``, or None when
    the units measure different quantities (their exponents differ)."""
    if src.exponents != dst.exponents:
        return None
    gain = src.factor / dst.factor
    return gain, (src.offset - dst.offset) / dst.factor


def display(unit: str | None, angle_unit: str | None) -> tuple[str | None, float]:
    """The unit a value in ``unit`` is shown in, and the factor to it: angles (rad,
    rad/s, rad/s2) in ``angle_unit`` (``"deg"``) when one is asked for, else ``unit``."""
    if angle_unit in (None, "rad") or unit is None or not unit.startswith("rad"):
        return unit, 1.0
    src, dst = KNOWN.get(unit), KNOWN.get(unit.replace("rad", angle_unit, 1))
    converted = None if src is None or dst is None else conversion(src, dst)
    if converted is None or converted[1] != 0.0:
        return unit, 1.0
    return dst.name, converted[0]


def si_name(unit: Unit) -> str | None:
    """The name in :data:`KNOWN` of the coherent SI unit of ``unit``'s dimension (factor 1,
    offset 0): ``"m/s"`` for km/h, ``"K"`` for degC, ``"rad"`` for deg; None if it has none."""
    return next(
        (
            u.name
            for u in KNOWN.values()
            if u.exponents == unit.exponents and (u.factor, u.offset) == (1.0, 0.0)
        ),
        None,
    )
