"""The log shim in front of pythonfmu's binary (``fmus/c/pythonfmu_shim``,
``build_python_fmu(..., log_shim=True)``): which messages reach a master's logger, with
debug logging off and on, through real FMPy; the same FMU built without the shim beside
it. The plant's own failures are tests/test_plant_failure_log.py."""

from __future__ import annotations

import ctypes
import zipfile
from pathlib import Path

import pytest

from fmus.build import SHIM_SOURCE, build_python_fmu
from fmus.native import compile_shared_library

from .fmu_tools import logging_slave

fmpy = pytest.importorskip("fmpy")
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.compiler

SCRIPT = Path(__file__).parent / "fmus_py" / "atvsim_test_log.py"
OK, WARNING, FATAL = 0, 1, 4

#: every function of the FMI 2.0 co-simulation API (fmi2FunctionTypes.h)
FMI2_CS_FUNCTIONS = [
    "GetTypesPlatform",
    "GetVersion",
    "SetDebugLogging",
    "Instantiate",
    "FreeInstance",
    "SetupExperiment",
    "EnterInitializationMode",
    "ExitInitializationMode",
    "Terminate",
    "Reset",
    "GetReal",
    "GetInteger",
    "GetBoolean",
    "GetString",
    "SetReal",
    "SetInteger",
    "SetBoolean",
    "SetString",
    "GetFMUstate",
    "SetFMUstate",
    "FreeFMUstate",
    "SerializedFMUstateSize",
    "SerializeFMUstate",
    "DeSerializeFMUstate",
    "GetDirectionalDerivative",
    "SetRealInputDerivatives",
    "GetRealOutputDerivatives",
    "DoStep",
    "CancelStep",
    "GetStatus",
    "GetRealStatus",
    "GetIntegerStatus",
    "GetBooleanStatus",
    "GetStringStatus",
]


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[bool, Path]:
    """shim? -> the test FMU built with (True) and without (False) the log shim."""
    root = tmp_path_factory.mktemp("log_shim")
    return {shim: build_python_fmu(SCRIPT, root / str(shim), log_shim=shim) for shim in (True, False)}


def _simulate(fmu: Path, debug_logging: bool) -> list[tuple[int, str | None, str]]:
    """(status, category, message) of every message of a plain simulate_fmu that fails in
    the step from t = 0.03 s."""
    messages: list[tuple[int, str | None, str]] = []

    def logger(env, instance, status, category, message):
        messages.append((status, category and category.decode(), message.decode()))

    with pytest.raises(Exception, match="fmi2DoStep failed with status 4"):
        fmpy.simulate_fmu(
            str(fmu),
            stop_time=0.1,
            output_interval=0.01,
            start_values={"fail_time": 0.035},
            debug_logging=debug_logging,
            logger=logger,
        )
    return messages


def test_the_shim_compiles_without_warnings_and_exports_the_whole_cs_api(tmp_path):
    shim = compile_shared_library(
        [SHIM_SOURCE],
        tmp_path / "shim.so",
        extra_cflags=["-std=c99", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden"],
    )
    library = ctypes.CDLL(str(shim))  # loads nothing more until a function is called
    missing = [name for name in FMI2_CS_FUNCTIONS if not hasattr(library, f"fmi2{name}")]
    assert missing == []


def test_the_fmu_holds_the_shim_and_pythonfmus_library_beside_it(built):
    with zipfile.ZipFile(built[True]) as shimmed, zipfile.ZipFile(built[False]) as plain:
        inner = shimmed.read("binaries/linux64/atvsim_test_log_pythonfmu.so")
        assert inner == plain.read("binaries/linux64/atvsim_test_log.so")
        assert shimmed.read("binaries/linux64/atvsim_test_log.so") != inner
        # the other platforms' binaries stay pythonfmu's own
        dll = "binaries/win64/atvsim_test_log.dll"
        assert shimmed.read(dll) == plain.read(dll)
    assert validate_fmu(str(built[True])) == []


def test_with_debug_logging_off_warnings_and_the_failure_reach_the_logger_but_not_ok(built):
    messages = _simulate(built[True], debug_logging=False)
    statuses = [status for status, _, _ in messages]
    assert OK not in statuses
    warnings = [m for s, _, m in messages if s == WARNING]
    assert warnings == [f"warning from t = {t} s" for t in ("0", "0.01", "0.02")]
    assert statuses[-1] == FATAL and "deliberate failure in the step from t = 0.03 s" in messages[-1][2]
    # without the shim, pythonfmu drops them all
    assert _simulate(built[False], debug_logging=False) == []


def test_with_debug_logging_on_the_shim_passes_what_pythonfmu_passes(built):
    messages = _simulate(built[True], debug_logging=True)
    assert messages == _simulate(built[False], debug_logging=True)
    assert {s for s, _, _ in messages} == {OK, WARNING, FATAL}


def test_set_debug_logging_chooses_the_categories_below_warning(built, tmp_path):
    """fmi2SetDebugLogging (FMU2Slave called by hand): the master's categories choose the
    OK messages; warnings pass whatever it chose; logging off again drops the OK ones."""
    slave, messages = logging_slave(built[True], tmp_path / "x", "log", logging_on=False)
    t = 0.0

    def step() -> list[tuple[int, str]]:
        nonlocal t
        messages.clear()
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=0.01)
        t += 0.01
        return [(status, text.split(" from")[0]) for status, text in messages]

    assert step() == [(WARNING, "warning")]
    slave.setDebugLogging(True, ["logAll"])  # the category of the OK messages
    assert step() == [(OK, "ok"), (WARNING, "warning")]
    slave.setDebugLogging(True, ["logStatusError"])
    assert step() == [(WARNING, "warning")]
    slave.setDebugLogging(True, [])  # all categories
    assert step() == [(OK, "ok"), (WARNING, "warning")]
    slave.setDebugLogging(False, [])
    assert step() == [(WARNING, "warning")]
    slave.terminate()
    slave.freeInstance()


@pytest.mark.parametrize("shim", [True, False], ids=["shim", "pythonfmu"])
def test_fmu_states_get_set_serialize_and_deserialize_through_the_shim(built, tmp_path, shim):
    from fmpy import extract, read_model_description

    fmu = str(built[shim])
    md = read_model_description(fmu)
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(fmu, str(tmp_path / "x")),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="state",
    )
    y = next(v.valueReference for v in md.modelVariables if v.name == "y")
    messages: list[tuple[int, str]] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(
        lambda env, name, status, cat, msg: messages.append((status, msg.decode()))
    )
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    slave.instantiate(callbacks=callbacks, loggingOn=False)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    state = slave.getFMUstate()
    data = slave.serializeFMUstate(state)
    slave.doStep(currentCommunicationPoint=0.1, communicationStepSize=0.2)
    assert slave.getReal([y]) == [pytest.approx(0.3)]
    slave.setFMUstate(state)
    assert slave.getReal([y]) == [pytest.approx(0.1)]
    slave.doStep(currentCommunicationPoint=0.1, communicationStepSize=0.4)
    restored = slave.deSerializeFMUstate(data)
    slave.setFMUstate(restored)
    assert slave.getReal([y]) == [pytest.approx(0.1)]
    slave.freeFMUstate(restored)
    slave.freeFMUstate(state)
    slave.terminate()
    slave.freeInstance()
    assert [status for status, _ in messages] == ([WARNING] * 3 if shim else [])
