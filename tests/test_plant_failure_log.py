"""Why the plant FMU failed, as a plain FMPy call sees it (issue 26 §B): the reason (the
plant's exception) through the FMI logger, with debug logging off.

Measured with pythonfmu 0.7.0 and pythonfmu3: every exception in the plant's Python code
becomes Fatal (pythonfmu maps any Python exception to Fatal, and ``do_step``'s boolean to
OK or Discard, a Discard that also says "terminated", as a rollover does), so no call of
the plant can return Error instead. The FMI 3.0 plant (pythonfmu3) logs the reason whatever
``loggingOn``. pythonfmu's own binary drops every message while debug logging is off (its
C++ ``PyLogger::log``), so the FMI 2.0 plant has the log shim in front of it
(``fmus/c/pythonfmu_shim``): pythonfmu logs everything to the shim, which passes warnings
and errors always and the rest as the master asked (tests/test_log_shim.py). Real FMPy,
the real plant FMUs (docs/exchange.md, "When the plant fails")."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.catalog import standard_fmu

from .fmu_tools import logging_slave

fmpy = pytest.importorskip("fmpy")

pytestmark = pytest.mark.exudyn

#: a value inside the model description's [0, 0.01] that the plant refuses when it starts
#: (0 means the morphology's step; 1e-5 s is the least other), so that FMPy sets it
FAULT = {"internal_step": 1e-6}
REASON = "internal_step = 1e-06 s: valid are >= 1e-05"


def _run(version: str, debug_logging: bool) -> list[tuple[int, str]]:
    """(status, message) of every message the plant FMU logged in a plain simulate_fmu
    that fails when the plant starts."""
    messages: list[tuple[int, str]] = []

    def fmi2(env, instance, status, category, message):
        messages.append((status, message.decode()))

    def fmi3(env, status, category, message):
        messages.append((status, message.decode()))

    with pytest.raises(Exception, match="failed with status 4"):
        fmpy.simulate_fmu(
            str(standard_fmu("plant", version)),
            stop_time=0.05,
            start_values=FAULT,
            debug_logging=debug_logging,
            logger=fmi2 if version == "2.0" else fmi3,
        )
    return messages


def test_the_fmi3_plant_reports_why_it_failed_without_debug_logging():
    messages = _run("3.0", debug_logging=False)
    assert any(status >= 3 and REASON in text and "PlantParameterError" in text for status, text in messages)


def test_the_fmi2_plant_reports_why_it_failed_with_debug_logging():
    messages = _run("2.0", debug_logging=True)
    assert any(status >= 3 and REASON in text and "PlantParameterError" in text for status, text in messages)


def test_the_fmi2_plant_reports_why_it_failed_without_debug_logging():
    messages = _run("2.0", debug_logging=False)
    assert any(status >= 3 and REASON in text and "PlantParameterError" in text for status, text in messages)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_a_step_that_diverges_reports_why_without_debug_logging(version):
    """A NaN drive torque (speed control off) from t = 0.03 s: the step's Newton iteration
    diverges, Fatal; the logger of a plain simulate_fmu gets the PlantDivergedError."""
    sig = np.array(
        [(0.0, 0.0), (0.029, 0.0), (0.03, np.nan), (1.0, np.nan)],
        dtype=[("time", np.float64), ("drive_torque", np.float64)],
    )
    messages: list[tuple[int, str]] = []

    def fmi2(env, instance, status, category, message):
        messages.append((status, message.decode()))

    def fmi3(env, status, category, message):
        messages.append((status, message.decode()))

    with pytest.raises(Exception, match="DoStep failed with status 4"):
        fmpy.simulate_fmu(
            str(standard_fmu("plant", version)),
            stop_time=0.1,
            start_values={"speed_control": False},
            input=sig,
            debug_logging=False,
            logger=fmi2 if version == "2.0" else fmi3,
        )
    assert messages and all(status == 4 for status, _ in messages), messages
    reason = "PlantDivergedError('plant diverged in the step from t = 0.03 s"
    assert any(reason in m for _, m in messages), messages


@pytest.mark.parametrize("logging_on", [True, False], ids=["logging-on", "logging-off"])
def test_a_failed_step_names_the_mismatch_and_atvsims_master_names_time_and_reason(tmp_path, logging_on):
    """A step that does not start where the plant is (FMPy's FMU2Slave, called by hand):
    Fatal, the plant's PlantUsageError in the log, debug logging on or off; and atvsim's
    master puts the FMU's log into its error, with the function and the time."""
    from cosim import ComponentSpec, SimulationSpec, SystemSpec, simulate
    from cosim.errors import CosimError

    fmu = str(standard_fmu("plant"))
    slave, messages = logging_slave(fmu, tmp_path / "x", "plant", logging_on)
    with pytest.raises(Exception, match="status 4"):
        slave.doStep(currentCommunicationPoint=5.0, communicationStepSize=0.01)
    assert any("PlantUsageError('step(t=5.0, h=0.01) but the plant is at t = 0.0')" in m for _, m in messages)

    spec = SystemSpec(
        [ComponentSpec("plant", standard_fmu("plant"), parameters=FAULT)],
        SimulationSpec(step=0.01, stop=0.02),
        [],
    )
    with pytest.raises(CosimError) as err:
        simulate(spec, tmp_path / "run")
    text = str(err.value)
    assert "fmi2ExitInitializationMode" in text and "at t = 0 s" in text and REASON in text, text
