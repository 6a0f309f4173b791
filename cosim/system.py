"""The system description: typed records, and their TOML form.

A system is components (FMU instances), connections between their variables, input
profiles, a simulation setup (algorithm, step, start, stop, stop conditions) and a
recording setup. Build one in Python::

    from cosim import ComponentSpec, Connection, SimulationSpec, SystemSpec

    spec = SystemSpec(
        components=[ComponentSpec("integ", "integrator.fmu", parameters={"x0": 1.0}),
                    ComponentSpec("gain", "gain.fmu", parameters={"k": -1.0})],
        connections=[Connection.parse("integ.y -> gain.u"), Connection.parse("gain.y -> integ.u")],
        simulation=SimulationSpec(step=0.01, stop=5.0, algorithm="gauss-seidel"),
    )

or load the same from TOML with :func:`load_system` (see ``docs/system-format.md``).
Loading checks the file's shape and reports every problem at once; checking against the
FMUs themselves is :func:`cosim.validation.validate_system`.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from .errors import NameFormatError, Problems, SystemFileError
from .files import read_text

StartValue = float | int | bool | str


class CouplingScheme(StrEnum):
    """How the slaves of one macro step see each other's outputs: the ``algorithm`` key of
    a system file. An :class:`~cosim.algorithm.Algorithm` object implements a scheme."""

    JACOBI = "jacobi"  #: every slave uses the outputs of the previous communication point
    GAUSS_SEIDEL = "gauss-seidel"  #: slaves step in dependency order, using fresh outputs


class Extrapolation(StrEnum):
    """How an input is held between the communication points of a slower source."""

    HOLD = "hold"  #: zero-order hold of the last published value
    LINEAR = "linear"  #: linear extrapolation from the last two published values


class Interpolation(StrEnum):
    """How an input profile is evaluated between its points."""

    LINEAR = "linear"
    PREVIOUS = "previous"  #: piecewise constant, the value of the last point passed


def split_ref(ref: str) -> tuple[str, str]:
    """Split ``"component.variable"`` at the first dot (variables may contain dots)."""
    comp, dot, var = ref.strip().partition(".")
    if not dot or not comp or not var:
        raise NameFormatError(f"'{ref}' is not of the form 'component.variable'")
    return comp, var


@dataclass(frozen=True)
class ComponentSpec:
    """One FMU instance.

    Attributes:
        name: the instance name, unique in the system.
        fmu: path of the ``.fmu`` archive (relative paths are taken from the current
            folder in Python, from the system file's folder in TOML).
        parameters: values for variables of causality ``parameter``, set before
            initialisation.
        start: start values for other settable variables (inputs, states, locals
            with ``initial`` exact or approx).
        step: the component's communication step [s]; an integer multiple of the
            system's base step. None means the base step.
    """

    name: str
    fmu: Path | str
    parameters: Mapping[str, StartValue] = field(default_factory=dict)
    start: Mapping[str, StartValue] = field(default_factory=dict)
    step: float | None = None


@dataclass(frozen=True)
class Connection:
    """``source`` (an output) feeds ``target`` (an input): target = gain*source + offset.

    Giving ``gain`` or ``offset`` (even 1 and 0) declares a transform: it converts a
    number to Real and accepts differing units as converted.

    ``delay=True`` declares an explicit one-step delay: the target sees the source's value
    of the previous communication point even under Gauss-Seidel, which breaks an
    algebraic loop through this connection.
    """

    source: str
    target: str
    gain: float | None = None
    offset: float | None = None
    delay: bool = False

    @property
    def has_transform(self) -> bool:
        return self.gain is not None or self.offset is not None

    @staticmethod
    def parse(text: str, **kwargs: Any) -> Connection:
        """Build a connection from ``"a.y -> b.u"``."""
        src, arrow, dst = text.partition("->")
        if not arrow:
            raise NameFormatError(f"connection '{text}' is not of the form 'a.y -> b.u'")
        return Connection(src.strip(), dst.strip(), **kwargs)

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}"


@dataclass(frozen=True)
class InputProfile:
    """A time table driving one input: ``target`` takes ``values`` at ``times`` [s].

    ``unit`` is the unit of ``values`` (a name of ``cosim.units.KNOWN`` or of the target
    FMU's ``UnitDefinitions``); None means the target's own. Validation refuses a unit
    whose dimension is not the target's, and converts one of its dimension into the
    target's unit."""

    target: str
    times: tuple[float, ...]
    values: tuple[float, ...]
    interpolation: Interpolation = Interpolation.LINEAR
    unit: str | None = None


@dataclass(frozen=True)
class SimulationSpec:
    """The master's setup: base step [s], start and stop time [s], algorithm.

    ``stop_when`` holds stop conditions such as ``"abs(plant.LLT) >= 1"``; the run
    stops cleanly after the first communication step at which any is true.

    ``watch`` names variables (``component.variable``) the run reports on in
    ``summary.json`` whether recorded or not: each change of a Boolean, Integer or
    Enumeration one is an event (``events.jsonl``, kind ``change``, at the communication
    point where it is first seen), and a Real one's largest magnitude is kept with its time.
    """

    step: float
    stop: float
    start: float = 0.0
    algorithm: CouplingScheme = CouplingScheme.JACOBI
    extrapolation: Extrapolation = Extrapolation.HOLD
    stop_when: tuple[str, ...] = ()
    watch: tuple[str, ...] = ()


@dataclass(frozen=True)
class RecordSpec:
    """Which variables to record and how often.

    ``variables`` are glob patterns over ``component.variable``. A pattern with a
    wildcard matches outputs only; a pattern without one names any variable exactly
    (an input, a parameter, a local). The default records every output. ``interval``
    [s] must be a multiple of the base step; None records every base step.
    """

    variables: tuple[str, ...] = ("*",)
    interval: float | None = None
    #: results.csv's header names each column's unit, ``plant.LLT [1]`` (off: FMPy's plain names)
    header_units: bool = False


@dataclass(frozen=True)
class SystemSpec:
    """A whole system. ``source`` names the file it came from, for messages; ``notes`` say
    what its loader chose where the file said nothing (an imported SSP's coupling, step
    and stop time): the run logs them and writes them into ``summary.json``."""

    components: Sequence[ComponentSpec]
    simulation: SimulationSpec
    connections: Sequence[Connection] = ()
    inputs: Sequence[InputProfile] = ()
    record: RecordSpec = RecordSpec()
    source: str | None = None
    notes: tuple[str, ...] = field(default=(), compare=False)

    def component(self, name: str) -> ComponentSpec:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)


# --------------------------------------------------------------------------- TOML

_TOP_KEYS = {"simulation", "components", "connections", "inputs", "record", "description"}
_SIM_KEYS = {"step", "start", "stop", "algorithm", "extrapolation", "stop_when", "watch"}
_COMP_KEYS = {"fmu", "parameters", "start", "step"}
_CONN_KEYS = {"from", "to", "gain", "offset", "delay"}
_INPUT_KEYS = {"target", "times", "values", "interpolation", "unit"}
_RECORD_KEYS = {"variables", "interval", "header_units"}


_DEFAULT = SimulationSpec(step=1.0, stop=0.0)  #: the defaults of the optional keys, from the record


def _read_simulation(r: Problems, doc: Mapping[str, Any]) -> SimulationSpec:
    sim = doc.get("simulation")
    if not isinstance(sim, dict):
        r.add("simulation", "missing table [simulation] with at least 'step' and 'stop'")
        return _DEFAULT
    r.keys(sim, _SIM_KEYS, "simulation")
    step = r.number(sim, "step", "simulation", positive=True)
    stop = r.number(sim, "stop", "simulation")
    for k, v in (("step", step), ("stop", stop)):
        if v is None and k not in sim:
            r.add(f"simulation.{k}", "missing; it is required (a number of seconds)")
    return SimulationSpec(
        step=step or 1.0,
        stop=stop if stop is not None else 0.0,
        start=r.number(sim, "start", "simulation", default=_DEFAULT.start),
        algorithm=r.enum(sim, "algorithm", "simulation", CouplingScheme, _DEFAULT.algorithm),
        extrapolation=r.enum(sim, "extrapolation", "simulation", Extrapolation, _DEFAULT.extrapolation),
        stop_when=r.strings(sim, "stop_when", "simulation", _DEFAULT.stop_when),
        watch=r.strings(sim, "watch", "simulation", _DEFAULT.watch),
    )


def _read_values(r: Problems, table: Any, key: str) -> dict[str, StartValue]:
    if table is None:
        return {}
    if not isinstance(table, dict):
        r.add(key, "must be a table of variable = value")
        return {}
    out = {}
    for name, value in table.items():
        if isinstance(value, float) and not math.isfinite(value):
            r.add(f"{key}.{name}", f"{value!r} is not a finite number: give a finite value")
        elif isinstance(value, bool | int | float | str):
            out[name] = value
        else:
            r.add(f"{key}.{name}", f"must be a number, boolean or string, got {value!r}")
    return out


def _read_components(r: Problems, doc: Mapping[str, Any], base: Path) -> list[ComponentSpec]:
    comps = doc.get("components")
    if not isinstance(comps, dict) or not comps:
        r.add("components", "missing: declare each FMU instance as [components.NAME] with 'fmu'")
        return []
    result = []
    for name, table in comps.items():
        key = f"components.{name}"
        if not isinstance(table, dict):
            r.add(key, "must be a table with at least 'fmu'")
            continue
        r.keys(table, _COMP_KEYS, key)
        parameters = _read_values(r, table.get("parameters"), f"{key}.parameters")
        start = _read_values(r, table.get("start"), f"{key}.start")
        step = r.number(table, "step", key, positive=True)
        fmu = table.get("fmu")
        if not isinstance(fmu, str):
            r.add(f"{key}.fmu", "missing: the path of the .fmu file, relative to this file")
            continue
        path = (base / fmu) if not Path(fmu).is_absolute() else Path(fmu)
        result.append(ComponentSpec(name, path, parameters=parameters, start=start, step=step))
    return result


def _read_connection(r: Problems, item: Any, key: str) -> Connection | None:
    if isinstance(item, str):
        try:
            return Connection.parse(item)
        except ValueError as err:
            r.add(key, str(err))
            return None
    if not isinstance(item, dict) or "from" not in item or "to" not in item:
        r.add(key, "must be 'a.y -> b.u' or a table with 'from' and 'to'")
        return None
    r.keys(item, _CONN_KEYS, key)
    delay = item.get("delay", False)
    if not isinstance(delay, bool):
        r.add(f"{key}.delay", "must be true or false")
        delay = False
    return Connection(
        str(item["from"]),
        str(item["to"]),
        gain=r.number(item, "gain", key),
        offset=r.number(item, "offset", key),
        delay=delay,
    )


def _read_inputs(r: Problems, doc: Mapping[str, Any]) -> list[InputProfile]:
    result = []
    for i, item in enumerate(doc.get("inputs", [])):
        key = f"inputs[{i}]"
        if not isinstance(item, dict):
            r.add(key, "must be a table with 'target', 'times' and 'values'")
            continue
        r.keys(item, _INPUT_KEYS, key)
        points = r.points(item, key)
        if points is None:
            continue
        times, values = points
        if not isinstance(item.get("target"), str):
            r.add(f"{key}.target", "missing: the input to drive, 'component.variable'")
            continue
        interp = r.enum(item, "interpolation", key, Interpolation, Interpolation.LINEAR)
        unit = item.get("unit")
        if unit is not None and (not isinstance(unit, str) or not unit):
            r.add(f"{key}.unit", "must be a unit name such as 'deg' or 'km/h' (the values' unit)")
            unit = None
        result.append(
            InputProfile(item["target"], tuple(map(float, times)), tuple(map(float, values)), interp, unit)
        )
    return result


def _read_record(r: Problems, doc: Mapping[str, Any]) -> RecordSpec:
    rec = doc.get("record", {})
    if not isinstance(rec, dict):
        r.add("record", "must be a table with 'variables' and 'interval'")
        return RecordSpec()
    r.keys(rec, _RECORD_KEYS, "record")
    return RecordSpec(
        variables=r.strings(rec, "variables", "record", ("*",)),
        interval=r.number(rec, "interval", "record", positive=True),
        header_units=r.choice(rec, "header_units", "record", (True, False), False),
    )


def system_from_dict(doc: Mapping[str, Any], source: str = "<dict>", base: Path | None = None) -> SystemSpec:
    """Build a :class:`SystemSpec` from a parsed TOML document; report every problem."""
    r = Problems(source)
    r.keys(doc, _TOP_KEYS, "")
    base = base or Path.cwd()
    components = _read_components(r, doc, base)
    raw_conns = doc.get("connections", [])
    if not isinstance(raw_conns, list):
        r.add("connections", "must be a list of 'a.y -> b.u' strings or [[connections]] tables")
        raw_conns = []
    connections = [
        c
        for i, item in enumerate(raw_conns)
        if (c := _read_connection(r, item, f"connections[{i}]")) is not None
    ]
    spec = SystemSpec(
        components=components,
        simulation=_read_simulation(r, doc),
        connections=connections,
        inputs=_read_inputs(r, doc),
        record=_read_record(r, doc),
        source=source,
    )
    r.raise_if_any()
    return spec


def read_toml(path: Path | str, kind: str) -> dict[str, Any]:
    """The document of the TOML file ``path`` (a ``kind`` file: "system", "scenario", ...).

    Raises SystemFileError: the file is missing, not a regular file (a device, a FIFO),
    larger than ``cosim.files.MAX_TEXT_BYTES``, unreadable or not valid TOML.
    """
    path = Path(path)
    text = read_text(path, kind)  # a regular file of bounded size (cosim.files), else SystemFileError
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SystemFileError(f"{path}: not valid TOML: {err}") from err
    except RecursionError as err:  # tomllib parses nested arrays and tables recursively
        raise SystemFileError(
            f"{path}: not valid TOML here: its arrays or inline tables are nested too deeply to read"
        ) from err


def load_system(path: Path | str) -> SystemSpec:
    """Read a system TOML file. FMU paths are taken relative to the file's folder.

    Raises:
        SystemFileError: the file is missing or not valid TOML.
        InvalidSystemError: the file's content is malformed (every problem listed).
    """
    path = Path(path)
    return system_from_dict(read_toml(path, "system"), source=str(path), base=path.parent)
