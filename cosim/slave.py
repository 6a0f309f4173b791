"""A slave: one FMU instance behind a small protocol (libcosim's ``slave.hpp``).

Call order::

    1. s = Slave(name, package)         # loads the shared library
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
from typing import Any

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Terminated
from fmpy.fmi2 import defaultCallbacks as _fmi2_default_callbacks
from fmpy.fmi3 import FMU3Slave

from .errors import FmuCallError, Status
from .fmu import FmuPackage, Variable

LogListener = Callable[[str, int, str, str], None]  # (component, status, category, message)


class StepResult(IntEnum):
    """What a completed ``do_step`` means for the master."""

    OK = 0
    TERMINATE = 1  #: the FMU asked to end the simulation (Discard + terminated / FMI 3 flag)


class _Group:
    """The variables of one FMI type within an accessor."""

    __slots__ = ("convert_in", "convert_out", "getter", "n", "name", "positions", "setter", "values", "vrs")

    def __init__(
        self,
        fns: tuple,
        ctype: Any,
        vrs: list[int],
        positions: list[int],
        convert_out: Callable | None,
        convert_in: Callable | None,
        name: str,
    ) -> None:
        self.getter, self.setter = fns
        self.n = len(vrs)
        self.vrs = (ctypes.c_uint32 * self.n)(*vrs)
        self.values = (ctype * self.n)()
        self.positions = positions
        self.convert_out = convert_out
        self.convert_in = convert_in
        self.name = name


class Accessor:
    """Reads or writes a fixed list of variables of one slave, in the given order.

    Preconditions: ``set(values)`` takes ``len(values) == len(names)``.
    """

    def __init__(self, slave: Slave, variables: Sequence[Variable]) -> None:
        self.slave = slave
        self.names = [v.name for v in variables]
        self.groups = slave._groups(variables)
        self._plain = len(self.groups) == 1 and self.groups[0].positions == list(range(len(variables)))
        self._out: list[Any] = [None] * len(variables)
        if self._plain and slave.fmi2 and self.groups[0].convert_out is None:
            self.get, self.set = self._fast_plain(self.groups[0])  # type: ignore[method-assign]

    def _fast_plain(self, g: _Group) -> tuple[Callable[[], list], Callable[[Sequence], None]]:
        """Closures for the hot path: one FMI 2.0 type, in order, no conversion."""
        getter, setter, handle, vrs, n, values = g.getter, g.setter, self.slave.handle, g.vrs, g.n, g.values
        slave, get_name, set_name = self.slave, g.name.replace("X", "Get"), g.name.replace("X", "Set")

        def get() -> list:
            status = getter(handle, vrs, n, values)
            if status:
                slave._status(status, get_name)
            return values[:]

        def set_(new: Sequence) -> None:
            values[:] = new
            status = setter(handle, vrs, n, values)
            if status:
                slave._status(status, set_name)

        return get, set_

    def get(self) -> list[Any]:
        slave = self.slave
        for g in self.groups:
            status = (
                g.getter(slave.handle, g.vrs, g.n, g.values)
                if slave.fmi2
                else g.getter(slave.handle, g.vrs, g.n, g.values, g.n)
            )
            if status:
                slave._status(status, g.name.replace("X", "Get"))
        if self._plain and self.groups[0].convert_out is None:
            return self.groups[0].values[:]
        out = self._out
        for g in self.groups:
            vals, conv = g.values, g.convert_out
            for j, pos in enumerate(g.positions):
                out[pos] = vals[j] if conv is None else conv(vals[j])
        return list(out)

    def set(self, values: Sequence[Any]) -> None:
        slave = self.slave
        for g in self.groups:
            if self._plain and g.convert_in is None:
                g.values[:] = values
            else:
                conv = g.convert_in
                for j, pos in enumerate(g.positions):
                    g.values[j] = values[pos] if conv is None else conv(values[pos])
            status = (
                g.setter(slave.handle, g.vrs, g.n, g.values)
                if slave.fmi2
                else g.setter(slave.handle, g.vrs, g.n, g.values, g.n)
            )
            if status:
                slave._status(status, g.name.replace("X", "Set"))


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


class Slave:
    """One FMU instance; see the module docstring for the call order.

    Attributes:
        name: the component's instance name.
        package: the opened FMU.
        log: the FMU's most recent log lines, ``"[STATUS] category: message"``.
        time: the simulation time [s] of the last call, for error messages.
    """

    LOG_LINES = 200
    FMI3_INSTANTIATE = "fmi3InstantiateCoSimulation"  #: the FMI 3.0 function, for messages

    def __init__(self, name: str, package: FmuPackage, on_log: LogListener | None = None) -> None:
        self.name = name
        self.package = package
        self.on_log = on_log
        self.log: deque[str] = deque(maxlen=self.LOG_LINES)
        self.time: float | None = None
        md = package.model_description
        self.fmi2 = package.fmi_major == 2
        cls = self._fmpy_class()
        try:
            self.fmu = cls(
                guid=md.guid,
                unzipDirectory=str(package.unzip_dir),
                modelIdentifier=package.model_identifier,
                instanceName=name,
            )
        except Exception as err:
            raise FmuCallError(name, "load shared library", None, None, detail=str(err)) from err
        self.handle: Any = None
        self._fns = self.fmu._functions
        self._fmi2_do_step = self._fns.get("fmi2DoStep")
        self._instantiated = False
        #: set once a call returned Fatal: FMI 2.0 then forbids any further call on
        #: any instance of this FMU, including fmi2FreeInstance (so it is not freed).
        self.fatal = False

    def _fmpy_class(self) -> type:
        return FMU2Slave if self.fmi2 else FMU3Slave

    # ------------------------------------------------------------------ logging
    def _logger(self, status: int, category: str, message: str) -> None:
        label = Status(status).name if status in Status._value2member_map_ else str(status)
        self.log.append(f"[{label}] {category}: {message}")
        if self.on_log is not None:
            self.on_log(self.name, status, category, message)

    def _fmi2_logger(self, env, instance, status, category, message) -> None:
        self._logger(status, _decode(category), _decode(message))

    def _fmi3_logger(self, env, status, category, message) -> None:
        self._logger(status, _decode(category), _decode(message))

    # ------------------------------------------------------------------ calls
    def _status(self, status: int, function: str) -> None:
        """Handle a non-OK status of ``function``; raise for Discard and worse."""
        if status == Status.WARNING:
            self._logger(Status.WARNING, "atvsim", f"{function} returned Warning")
            return
        raise self._error(function, status)

    def _error(self, function: str, status: int | None, detail: str = "") -> FmuCallError:
        if status == Status.FATAL:
            self.fatal = True
        return FmuCallError(self.name, function, status, self.time, self.log, detail=detail)

    def _call(self, function: str, call: Callable[[], Any]) -> Any:
        try:
            return call()
        except FMICallException as err:
            raise self._error(function, err.status) from err
        except FmuCallError:
            raise
        except Exception as err:
            raise FmuCallError(self.name, function, None, self.time, self.log, detail=str(err)) from err

    def instantiate(self) -> None:
        """Create the FMU instance, with logging routed to :attr:`log`."""
        if self.fmi2:
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(self._fmi2_logger)
            callbacks.allocateMemory = _fmi2_default_callbacks.allocateMemory
            callbacks.freeMemory = _fmi2_default_callbacks.freeMemory
            self._callbacks = callbacks
            self._call("fmi2Instantiate", lambda: self.fmu.instantiate(callbacks=callbacks, loggingOn=True))
        else:
            self._call(
                self.FMI3_INSTANTIATE,
                lambda: self.fmu.instantiate(loggingOn=True, logMessage=self._fmi3_logger),
            )
        self.handle = self.fmu.component
        self._instantiated = True

    def setup(self, start_time: float, stop_time: float | None) -> None:
        """Declare the experiment (FMI 2.0 fmi2SetupExperiment; FMI 3.0 takes it later)."""
        self.time = start_time
        self._experiment = (start_time, stop_time)
        if self.fmi2:
            self._call(
                "fmi2SetupExperiment",
                lambda: self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time),
            )

    def enter_initialization(self) -> None:
        """Enter initialization mode; start values are set before, inputs during."""
        if self.fmi2:
            self._call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)
        else:
            start_time, stop_time = self._experiment
            self._call(
                "fmi3EnterInitializationMode",
                lambda: self.fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time),
            )

    def exit_initialization(self) -> None:
        name = "fmi2ExitInitializationMode" if self.fmi2 else "fmi3ExitInitializationMode"
        self._call(name, self.fmu.exitInitializationMode)

    def accessor(self, names: Sequence[str]) -> Accessor:
        """Make an accessor for ``names`` (variables of this FMU, in this order)."""
        return Accessor(self, [self.package.variables[n] for n in names])

    def _groups(self, variables: Sequence[Variable]) -> list[_Group]:
        table: dict[str, list[tuple[int, int]]] = {}
        for pos, v in enumerate(variables):
            key = v.kind if self.fmi2 else v.type
            table.setdefault(key, []).append((v.value_reference, pos))
        groups = []
        prefix = "fmi2" if self.fmi2 else "fmi3"
        for key, items in table.items():
            suffix, ctype, out, conv_in = (_FMI2_TYPES if self.fmi2 else _FMI3_TYPES)[key]
            fns = (self._fns[f"{prefix}Get{suffix}"], self._fns[f"{prefix}Set{suffix}"])
            groups.append(
                _Group(
                    fns,
                    ctype,
                    [vr for vr, _ in items],
                    [p for _, p in items],
                    out,
                    conv_in,
                    f"{prefix}X{suffix}",
                )
            )
        return groups

    def do_step(self, t: float, h: float) -> StepResult:
        """Step from ``t`` to ``t + h`` [s]. Raises FmuCallError on Error/Fatal."""
        self.time = t
        if self.fmi2:
            status = self._fmi2_do_step(self.handle, t, h, 1)
            if status == Status.OK:
                return StepResult.OK
            if status == Status.WARNING:
                self._status(status, "fmi2DoStep")
                return StepResult.OK
            if status == Status.DISCARD and self._terminated():
                return StepResult.TERMINATE
            detail = "Discard without a termination request" if status == Status.DISCARD else ""
            raise self._error("fmi2DoStep", status, detail)
        _event, terminate, _early, _last = self._call("fmi3DoStep", lambda: self.fmu.doStep(t, h))
        return StepResult.TERMINATE if terminate else StepResult.OK

    def _terminated(self) -> bool:
        value = ctypes.c_int32(0)
        status = self._fns["fmi2GetBooleanStatus"](self.handle, fmi2Terminated, ctypes.byref(value))
        return status == Status.OK and bool(value.value)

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
            raise self._error(function, None, "the FMU does not declare canGetAndSetFMUstate")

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
                self.fmu.freeInstance()
            except Exception as err:  # the instance is gone either way; keep the cause in the log
                self.log.append(f"[ERROR] atvsim: freeInstance failed: {err}")
