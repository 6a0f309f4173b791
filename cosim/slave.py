"""A slave: one FMU instance behind a small protocol (libcosim's ``slave.hpp``).

:class:`Slave` is the protocol the algorithms and the execution use. Each FMI version
has its implementation (:class:`Fmi2Slave`, :class:`Fmi3Slave`), and model exchange has
its own (``cosim.me``); ``cosim.execution.make_slave`` picks one for an FMU.

Call order::

    1. s = Fmi2Slave(name, package)     # loads the shared library
    2. s.instantiate()
    3. s.setup(t0, t_stop)
    4. s.accessor(names).set(values)    # parameters and start values
    5. s.enter_initialization()
    6. s.accessor(...).set/get          # inputs, initial propagation
    7. s.exit_initialization()
    8. s.do_step(t, h) -> StepResult    # repeatedly, t from the master's step counter
    9. s.terminate(); s.free()

Values move through :class:`Accessor` objects made once per set of variables
(``s.accessor(names)``): they hold pre-allocated ctypes arrays and call the FMI
functions directly, so a macro step costs a handful of C calls and no allocation.
Every failing call raises :class:`~cosim.errors.FmuCallError` with the component, the
FMI function, the status, the simulation time and the FMU's recent log lines.
"""

from __future__ import annotations

import ctypes
from collections import deque
from collections.abc import Callable, Sequence
from enum import IntEnum
from typing import Any, ClassVar, Protocol

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Terminated
from fmpy.fmi2 import defaultCallbacks as _fmi2_default_callbacks
from fmpy.fmi3 import FMU3Slave

from . import blackbox
from .errors import FmuCallError, Status
from .fmu import FmuPackage, Variable

LogListener = Callable[[str, int, str, str], None]  # (component, status, category, message)


class StepResult(IntEnum):
    """What a completed ``do_step`` means for the master."""

    OK = 0
    TERMINATE = 1  #: the FMU asked to end the simulation (Discard + terminated / FMI 3 flag)


class _Group:
    """The variables of one FMI type within an accessor.

    ``values`` holds one slot per scalar and one run of ``size`` slots per FMI 3.0 array
    (an array moves whole); ``slots[j]`` is where the accessor's ``positions[j]``-th value
    lives. ``arrays`` lists each array's (value reference, first slot, size).
    """

    __slots__ = (
        "arrays", "convert_in", "convert_out", "getter", "n", "name",
        "positions", "setter", "slots", "values", "vrs",
    )  # fmt: skip

    def __init__(
        self,
        fns: tuple[Callable, Callable],
        ctype: Any,
        vrs: list[int],
        positions: list[int],
        convert_out: Callable | None,
        convert_in: Callable | None,
        name: str,
        slots: list[int] | None = None,
        arrays: list[tuple[int, int, int]] = (),  # type: ignore[assignment]
    ) -> None:
        self.getter, self.setter = fns
        self.n = len(vrs)
        self.vrs = (ctypes.c_uint32 * self.n)(*vrs)
        self.slots = list(range(self.n)) if slots is None else slots
        self.arrays = list(arrays)
        self.values = (ctype * (self.n + sum(size - 1 for _, _, size in self.arrays)))()
        self.positions = positions
        self.convert_out = convert_out
        self.convert_in = convert_in
        self.name = name


class Accessor:
    """Reads or writes a fixed list of variables of one slave, in the given order.

    Preconditions: ``set(values)`` takes ``len(values) == len(names)``.
    """

    def __init__(self, slave: FmuSlave, variables: Sequence[Variable]) -> None:
        self.slave = slave
        self.names = [v.name for v in variables]
        self.groups = slave.groups(variables)
        g = self.groups[0] if len(self.groups) == 1 else None
        self._plain = g is not None and not g.arrays and g.positions == list(range(len(variables)))
        self._out: list[Any] = [None] * len(variables)
        if self._plain and self.groups[0].convert_out is None:
            self.get, self.set = self._fast_plain(self.groups[0])  # type: ignore[method-assign]

    def _fast_plain(self, g: _Group) -> tuple[Callable[[], list], Callable[[Sequence], None]]:
        """Closures for the hot path: one FMI type, in order, no conversion."""
        getter, setter, handle, vrs, n, values = g.getter, g.setter, self.slave.handle, g.vrs, g.n, g.values
        slave, get_name, set_name = self.slave, g.name.replace("X", "Get"), g.name.replace("X", "Set")

        def get() -> list:
            status = getter(handle, vrs, n, values)
            if status:
                slave.check(status, get_name)
            return values[:]

        def set_(new: Sequence) -> None:
            values[:] = new
            status = setter(handle, vrs, n, values)
            if status:
                slave.check(status, set_name)

        return get, set_

    def get(self) -> list[Any]:
        slave = self.slave
        for g in self.groups:
            status = g.getter(slave.handle, g.vrs, g.n, g.values)
            if status:
                slave.check(status, g.name.replace("X", "Get"))
            if g.arrays:
                slave.remember_arrays(g)
        if self._plain and self.groups[0].convert_out is None:
            return self.groups[0].values[:]
        out = self._out
        for g in self.groups:
            vals, conv = g.values, g.convert_out
            for slot, pos in zip(g.slots, g.positions, strict=True):
                out[pos] = vals[slot] if conv is None else conv(vals[slot])
        return list(out)

    def set(self, values: Sequence[Any]) -> None:
        slave = self.slave
        for g in self.groups:
            if self._plain and g.convert_in is None:
                g.values[:] = values
            else:
                if g.arrays:  # the elements not set here keep their last known values
                    slave.recall_arrays(g)
                conv = g.convert_in
                for slot, pos in zip(g.slots, g.positions, strict=True):
                    g.values[slot] = values[pos] if conv is None else conv(values[pos])
            status = g.setter(slave.handle, g.vrs, g.n, g.values)
            if status:
                slave.check(status, g.name.replace("X", "Set"))
            if g.arrays:
                slave.remember_arrays(g)


def _parse_start(text: str, kind: str | None) -> Any:
    """A start value as the model description writes it, as a Python value of ``kind``."""
    if kind == "real":
        return float(text)
    if kind == "int":
        return int(text)
    if kind == "bool":
        return text in ("true", "1")
    return text


def _encode(s: Any) -> bytes:
    return str(s).encode("utf-8")


def _decode(b: bytes | None) -> str:
    return "" if b is None else b.decode("utf-8", "replace")


_FMI2_TYPES = {  # kind -> (function suffix, ctype, out-conversion, in-conversion)
    "real": ("Real", ctypes.c_double, None, float),
    "int": ("Integer", ctypes.c_int32, None, int),
    "bool": ("Boolean", ctypes.c_int32, bool, int),
    "string": ("String", ctypes.c_char_p, _decode, _encode),
}
_FMI3_TYPES = {  # FMI type -> (function suffix, ctype, out, in)
    "Float64": ("Float64", ctypes.c_double, None, float),
    "Float32": ("Float32", ctypes.c_float, None, float),
    "Int32": ("Int32", ctypes.c_int32, None, int),
    "Int64": ("Int64", ctypes.c_int64, None, int),
    "Int16": ("Int16", ctypes.c_int16, None, int),
    "Int8": ("Int8", ctypes.c_int8, None, int),
    "UInt32": ("UInt32", ctypes.c_uint32, None, int),
    "UInt64": ("UInt64", ctypes.c_uint64, None, int),
    "UInt16": ("UInt16", ctypes.c_uint16, None, int),
    "UInt8": ("UInt8", ctypes.c_uint8, None, int),
    "Enumeration": ("Int64", ctypes.c_int64, None, int),
    "Boolean": ("Boolean", ctypes.c_bool, bool, bool),
    "String": ("String", ctypes.c_char_p, _decode, _encode),
}


class Slave(Protocol):
    """One FMU instance, as the algorithms and the execution see it.

    Call order: see the module docstring. Preconditions: ``accessor`` names variables of
    the FMU; ``do_step(t, h)`` takes the time [s] of the master's step counter and a step
    ``h`` > 0 [s]; ``get_state``/``set_state`` need ``canGetAndSetFMUstate``.

    Attributes:
        name: the component's instance name.
        package: the opened FMU.
        log: the FMU's most recent log lines, ``"[STATUS] category: message"``.
        time: the simulation time [s] of the last call, for error messages.
        fatal: True once a call returned Fatal; nothing more is called on the instance.
    """

    name: str
    package: FmuPackage
    log: deque[str]
    time: float | None
    fatal: bool

    def instantiate(self) -> None: ...
    def setup(self, start_time: float, stop_time: float | None) -> None: ...
    def enter_initialization(self) -> None: ...
    def exit_initialization(self) -> None: ...
    def accessor(self, names: Sequence[str]) -> Accessor: ...
    def do_step(self, t: float, h: float) -> StepResult: ...

    def check(self, status: int, function: str) -> None:
        """Handle a non-OK ``status`` returned by ``function``: log a Warning, raise worse."""
        ...

    def error(self, function: str, status: int | None, detail: str = "") -> FmuCallError:
        """The error of a failed call (marks the slave fatal on Fatal)."""
        ...

    def terminate_requested(self) -> bool:
        """After a step returned Discard: whether the FMU asked to end the simulation."""
        ...

    def get_state(self) -> Any: ...
    def set_state(self, state: Any) -> None: ...
    def terminate(self) -> None: ...
    def free(self) -> None: ...


class FmuSlave:
    """What every FMI version shares: loading, logging, errors, accessors, states.

    A subclass gives the FMPy class (``FMPY_CLASS``), the function prefix and the
    variable types of its version, and the calls whose signatures differ.
    """

    LOG_LINES = 200
    FMPY_CLASS: ClassVar[type]
    PREFIX: ClassVar[str]  #: "fmi2" or "fmi3"
    #: type key -> (function suffix, ctype, out-conversion, in-conversion)
    TYPES: ClassVar[dict[str, tuple[str, Any, Callable | None, Callable | None]]]

    def __init__(self, name: str, package: FmuPackage, on_log: LogListener | None = None) -> None:
        self.name = name
        self.package = package
        self.on_log = on_log
        self.log: deque[str] = deque(maxlen=self.LOG_LINES)
        self.time: float | None = None
        #: the black box of a supervised run (:mod:`cosim.blackbox`): each FMI call of this
        #: slave is marked in it; None in process
        self.box = blackbox.current()
        self.box_id = self.box.component_id(name) if self.box is not None else -1
        md = package.model_description
        try:
            # loading runs the library's constructors: the FMU's code, marked as such
            self.fmu = self._call(
                "load shared library",
                lambda: self.FMPY_CLASS(
                    guid=md.guid,
                    unzipDirectory=str(package.unzip_dir),
                    modelIdentifier=package.model_identifier,
                    instanceName=name,
                ),
                plain=True,
            )
        except Exception as err:
            raise FmuCallError(name, "load shared library", None, None, detail=str(err)) from err
        self.handle: Any = None
        #: value reference -> the array's last known values (FMI 3.0 sets arrays whole)
        self._arrays: dict[int, list[Any]] = {}
        self._tracer: Callable[[str], None] | None = None  #: see :meth:`trace`
        self._instantiated = False
        #: set once a call returned Fatal: FMI 2.0 then forbids any further call on
        #: any instance of this FMU, including fmi2FreeInstance (so it is not freed).
        self.fatal = False

    def raw_function(self, name: str) -> Any:
        """The FMU's raw ctypes function ``name`` (e.g. ``"fmi2DoStep"``), for C callers."""
        return self.fmu._functions[name]

    def function(self, name: str) -> Any:
        """The FMU's ctypes function ``name`` (e.g. ``"fmi2DoStep"``), for Python callers:
        marked in the black box around each call under a supervisor (:mod:`cosim.blackbox`),
        and wrapped to log each call once :meth:`trace` is on."""
        raw = self.fmu._functions[name]
        call = raw if self.box is None else self.box.wrap(self.box_id, name, raw, lambda: self.time)
        if self._tracer is None:
            return call

        def traced(*args: Any) -> Any:
            res = call(*args)
            self.fmu._log_fmi_args(name, raw.argnames, raw.argtypes, args, raw.restype, res)
            return res

        return traced

    def trace(self, logger: Callable[[str], None]) -> None:
        """Log every FMI call of this slave, FMPy's way (``fmpy --fmi-logging``): each line
        the call with its arguments and its status, prefixed by the instance name. Set
        before :meth:`instantiate`."""
        self._tracer = logger
        self.fmu.fmiCallLogger = lambda message: logger(f"[{self.name}] {message}")
        if hasattr(self, "_do_step"):
            self._do_step = self.function(f"{self.PREFIX}DoStep")

    def set_log_categories(self, categories: Sequence[str]) -> None:
        """Turn on the FMU's debug logging for ``categories`` only (fmi2/fmi3SetDebugLogging)."""
        self._call(f"{self.PREFIX}SetDebugLogging", lambda: self.fmu.setDebugLogging(True, list(categories)))

    # ------------------------------------------------------------------ logging
    def _logger(self, status: int, category: str, message: str) -> None:
        label = Status(status).name if status in Status._value2member_map_ else str(status)
        self.log.append(f"[{label}] {category}: {message}")
        if self.on_log is not None:
            self.on_log(self.name, status, category, message)

    # ------------------------------------------------------------------ calls
    def check(self, status: int, function: str) -> None:
        """Handle a non-OK status of ``function``; raise for Discard and worse."""
        if status == Status.WARNING:
            self._logger(Status.WARNING, "atvsim", f"{function} returned Warning")
            return
        raise self.error(function, status)

    def error(self, function: str, status: int | None, detail: str = "") -> FmuCallError:
        if status == Status.FATAL:
            self.fatal = True
        return FmuCallError(self.name, function, status, self.time, self.log, detail=detail)

    def _call(self, function: str, call: Callable[[], Any], plain: bool = False) -> Any:
        """``call()``, an FMPy call of the FMI function ``function``, with its failure as
        :class:`FmuCallError` (unless ``plain``); marked in the black box, if any."""
        box = self.box
        if box is not None:
            name = function if function.startswith(("fmi", "load")) else self.PREFIX + function
            box.enter(self.box_id, box.function_id(name), self.time)
        try:
            return call()
        except FMICallException as err:
            if plain:
                raise
            raise self.error(function, err.status) from err
        except FmuCallError:
            raise
        except Exception as err:
            if plain:
                raise
            raise FmuCallError(self.name, function, None, self.time, self.log, detail=str(err)) from err
        finally:
            if box is not None:
                box.leave()

    def setup(self, start_time: float, stop_time: float | None) -> None:
        """Declare the experiment: start and stop time [s]."""
        self.time = start_time
        self._experiment = (start_time, stop_time)

    def exit_initialization(self) -> None:
        self._call(f"{self.PREFIX}ExitInitializationMode", self.fmu.exitInitializationMode)

    def accessor(self, names: Sequence[str]) -> Accessor:
        """Make an accessor for ``names`` (variables of this FMU, in this order)."""
        return Accessor(self, [self.package.variables[n] for n in names])

    def _type_key(self, variable: Variable) -> str:
        raise NotImplementedError

    def _raw(self, function: Any, n_values: int) -> Callable:
        """A getter or setter called as ``f(handle, vrs, n, values)``; ``n_values`` is
        the length of ``values`` (more than ``n`` when arrays are among the vrs)."""
        return function

    def groups(self, variables: Sequence[Variable]) -> list[_Group]:
        """The variables split by FMI type, each with its raw get and set function.

        An array element brings its whole array into the group, once however many of
        its elements are named."""
        table: dict[str, list[tuple[Variable, int]]] = {}
        for pos, v in enumerate(variables):
            table.setdefault(self._type_key(v), []).append((v, pos))
        groups = []
        for key, items in table.items():
            suffix, ctype, out, conv_in = self.TYPES[key]
            vrs, slots, arrays, first = [], [], {}, 0
            for v, _ in items:
                if not v.is_element:
                    vrs.append(v.value_reference)
                    slots.append(first)
                    first += 1
                    continue
                if v.value_reference not in arrays:
                    arrays[v.value_reference] = (first, v)
                    vrs.append(v.value_reference)
                    first += v.size
                slots.append(arrays[v.value_reference][0] + v.index)
            fns = (
                self._raw(self.function(f"{self.PREFIX}Get{suffix}"), first),
                self._raw(self.function(f"{self.PREFIX}Set{suffix}"), first),
            )
            name = f"{self.PREFIX}X{suffix}"
            runs = [(vr, at, v.size) for vr, (at, v) in arrays.items()]
            groups.append(_Group(fns, ctype, vrs, [p for _, p in items], out, conv_in, name, slots, runs))
            for vr, (_, v) in arrays.items():
                if vr not in self._arrays:
                    self._arrays[vr] = self._array_start(v, conv_in)
        return groups

    def _array_start(self, element: Variable, conv_in: Callable | None) -> list[Any]:
        """The start values of ``element``'s array (zeros where none is declared)."""
        starts = [
            e.start for e in self.package.variables.values() if e.array == element.array and e.is_element
        ]
        zero = b"" if element.kind == "string" else False if element.kind == "bool" else 0
        values = [zero if s is None else _parse_start(s, element.kind) for s in starts]
        return [v if conv_in is None else conv_in(v) for v in values]

    def remember_arrays(self, g: _Group) -> None:
        """Keep the arrays of ``g`` as last read or written, for partial sets."""
        for vr, at, size in g.arrays:
            self._arrays[vr] = g.values[at : at + size]

    def recall_arrays(self, g: _Group) -> None:
        """Fill the arrays of ``g`` with their last known values."""
        for vr, at, size in g.arrays:
            g.values[at : at + size] = self._arrays[vr]

    def terminate_requested(self) -> bool:
        return False

    def get_state(self) -> Any:
        """Save the FMU's state (requires canGetAndSetFMUstate)."""
        self._require_state("GetFMUstate")
        return self._call("GetFMUstate", self.fmu.getFMUState)

    def set_state(self, state: Any) -> None:
        """Restore a state saved by :meth:`get_state` of this instance."""
        self._require_state("SetFMUstate")
        self._call("SetFMUstate", lambda: self.fmu.setFMUState(state))

    def _require_state(self, function: str) -> None:
        if not self.package.interface.canGetAndSetFMUstate:
            raise self.error(function, None, "the FMU does not declare canGetAndSetFMUstate")

    def terminate(self) -> None:
        if self._instantiated and not self.fatal:
            self._call("Terminate", self.fmu.terminate)

    def free(self) -> None:
        """Free the instance; safe to call more than once and after a failure.

        After a Fatal status nothing is called (FMI 2.0, section 2.1.3): the instance
        is left allocated until the process ends.
        """
        if self._instantiated and not self.fatal:
            self._instantiated = False
            try:
                self._call(f"{self.PREFIX}FreeInstance", self.fmu.freeInstance, plain=True)
            except Exception as err:  # the instance is gone either way; keep the cause in the log
                self.log.append(f"[ERROR] atvsim: freeInstance failed: {err}")


class Fmi2Slave(FmuSlave):
    """An FMI 2.0 co-simulation FMU."""

    FMPY_CLASS = FMU2Slave
    PREFIX = "fmi2"
    TYPES = _FMI2_TYPES

    def __init__(self, name: str, package: FmuPackage, on_log: LogListener | None = None) -> None:
        super().__init__(name, package, on_log)
        self._do_step = self.function("fmi2DoStep") if "fmi2DoStep" in self.fmu._functions else None

    def _type_key(self, variable: Variable) -> str:
        return variable.kind

    def _fmi2_logger(self, env, instance, status, category, message) -> None:
        self._logger(status, _decode(category), _decode(message))

    def instantiate(self) -> None:
        """Create the FMU instance, with logging routed to :attr:`log`."""
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(self._fmi2_logger)
        callbacks.allocateMemory = _fmi2_default_callbacks.allocateMemory
        callbacks.freeMemory = _fmi2_default_callbacks.freeMemory
        self._callbacks = callbacks
        self._call("fmi2Instantiate", lambda: self.fmu.instantiate(callbacks=callbacks, loggingOn=True))
        self.handle = self.fmu.component
        self._instantiated = True

    def setup(self, start_time: float, stop_time: float | None) -> None:
        """Declare the experiment (fmi2SetupExperiment)."""
        super().setup(start_time, stop_time)
        self._call(
            "fmi2SetupExperiment", lambda: self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        )

    def enter_initialization(self) -> None:
        """Enter initialization mode; start values are set before, inputs during."""
        self._call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)

    def do_step(self, t: float, h: float) -> StepResult:
        """Step from ``t`` to ``t + h`` [s]. Raises FmuCallError on Error/Fatal."""
        self.time = t
        status = self._do_step(self.handle, t, h, 1)
        if status == Status.OK:
            return StepResult.OK
        if status == Status.WARNING:
            self.check(status, "fmi2DoStep")
            return StepResult.OK
        if status == Status.DISCARD and self.terminate_requested():
            return StepResult.TERMINATE
        detail = "Discard without a termination request" if status == Status.DISCARD else ""
        raise self.error("fmi2DoStep", status, detail)

    def terminate_requested(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated), asked after a Discard."""
        value = ctypes.c_int32(0)
        status = self.function("fmi2GetBooleanStatus")(self.handle, fmi2Terminated, ctypes.byref(value))
        return status == Status.OK and bool(value.value)


class Fmi3Slave(FmuSlave):
    """An FMI 3.0 co-simulation FMU."""

    FMPY_CLASS = FMU3Slave
    PREFIX = "fmi3"
    TYPES = _FMI3_TYPES
    INSTANTIATE = "fmi3InstantiateCoSimulation"  #: the FMI 3.0 function, for messages

    def _type_key(self, variable: Variable) -> str:
        return variable.type

    def _raw(self, function: Any, n_values: int) -> Callable:
        # FMI 3.0 getters and setters also take nValues: the values' count, arrays included
        return lambda handle, vrs, n, values: function(handle, vrs, n, values, n_values)

    def _fmi3_logger(self, env, status, category, message) -> None:
        self._logger(status, _decode(category), _decode(message))

    def instantiate(self) -> None:
        """Create the FMU instance, with logging routed to :attr:`log`."""
        self._call(
            self.INSTANTIATE, lambda: self.fmu.instantiate(loggingOn=True, logMessage=self._fmi3_logger)
        )
        self.handle = self.fmu.component
        self._instantiated = True

    def enter_initialization(self) -> None:
        """Enter initialization mode with the experiment of :meth:`setup`."""
        start_time, stop_time = self._experiment
        self._call(
            "fmi3EnterInitializationMode",
            lambda: self.fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time),
        )

    def do_step(self, t: float, h: float) -> StepResult:
        """Step from ``t`` to ``t + h`` [s]; the FMU's terminateSimulation flag ends the run."""
        self.time = t
        _event, terminate, _early, _last = self._call("fmi3DoStep", lambda: self.fmu.doStep(t, h))
        return StepResult.TERMINATE if terminate else StepResult.OK
