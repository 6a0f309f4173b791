"""Helpers that damage FMUs in precise ways, for the validation tests."""

from __future__ import annotations

import sys
import zipfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path


def rezip(
    src: Path,
    dest: Path,
    drop: Callable[[str], bool] = lambda name: False,
    replace: Mapping[str, bytes] | None = None,
    add: Iterable[tuple[str, bytes]] = (),
) -> Path:
    """Copy the FMU ``src`` to ``dest`` without members for which ``drop`` is true,
    with some members replaced and others added (names are written as given)."""
    replace = dict(replace or {})
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for info in zin.infolist():
            if drop(info.filename):
                continue
            zout.writestr(info, replace.pop(info.filename, None) or zin.read(info))
        for name, data in add:
            zout.writestr(zipfile.ZipInfo(name), data)
    return dest


def edit_model_description(src: Path, dest: Path, edit: Callable[[str], str]) -> Path:
    with zipfile.ZipFile(src) as z:
        xml = z.read("modelDescription.xml").decode()
    return rezip(src, dest, replace={"modelDescription.xml": edit(xml).encode()})


def run_alone(fmu: Path, outputs: Iterable[str], stop: float, h: float, start: Mapping | None = None):
    """Run ``fmu`` as the only component ``c`` under our master, recording ``c.<output>``."""
    from cosim import ComponentSpec, RecordSpec, SimulationSpec, SystemSpec, simulate

    spec = SystemSpec(
        [ComponentSpec("c", fmu, start=dict(start or {}))],
        SimulationSpec(step=h, stop=stop),
        record=RecordSpec(tuple(f"c.{o}" for o in outputs)),
    )
    return simulate(spec)


def many_outputs_fmu(dest: Path, n: int, unit: str | None = None) -> Path:
    """An FMI 2.0 co-simulation FMU ``many`` with one input ``u`` and ``n`` Real outputs
    ``y0`` ... (unit ``unit``), for validation only: its binary is this interpreter's ELF
    header alone, for this machine as validation checks (nothing is instantiated)."""
    from fmpy import platform

    unit_attr = f' unit="{unit}"' if unit else ""
    variables = [f'<ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"{unit_attr}/>'
                 "</ScalarVariable>"]  # fmt: skip
    variables += [
        f'<ScalarVariable name="y{i}" valueReference="{i + 1}" causality="output" variability="continuous">'
        f"<Real{unit_attr}/></ScalarVariable>"
        for i in range(n)
    ]
    outputs = "".join(f'<Unknown index="{i + 2}" dependencies=""/>' for i in range(n))
    xml = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiModelDescription fmiVersion="2.0" modelName="many" guid="{many}" numberOfEventIndicators="0">'
        '<CoSimulation modelIdentifier="many"/>'
        f"<ModelVariables>{''.join(variables)}</ModelVariables>"
        f"<ModelStructure><Outputs>{outputs}</Outputs></ModelStructure>"
        "</fmiModelDescription>"
    )
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.writestr(f"binaries/{platform}/many.so", Path(sys.executable).resolve().read_bytes()[:64])
    return dest


def logging_slave(fmu: Path | str, folder: Path, instance: str, logging_on: bool):
    """FMPy's ``FMU2Slave`` of ``fmu`` extracted into ``folder``, instantiated with
    ``loggingOn`` and a logger that keeps every message as ``(status, text)``, and
    initialised: ``(slave, messages)``, the FMI calls made by hand as a partner's master
    would."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import (
        FMU2Slave,
        calloc,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
        free,
    )

    md = read_model_description(str(fmu))
    messages: list[tuple[int, str]] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(
        lambda env, name, status, cat, msg: messages.append((status, msg.decode()))
    )
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu), str(folder)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=instance,
    )
    slave.instantiate(callbacks=callbacks, loggingOn=logging_on)
    slave._atvsim_callbacks = callbacks  # kept alive as long as the slave
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave, messages
