"""Fuzz the native FMUs' parameters: each parameter in turn at 0, -1, 1e-300, 1e300, NaN,
+-inf and INT_MAX, then ten steps with plausible inputs. Each FMU must either refuse (the
set or the initialisation fails with a log line) or step to finite outputs; it must never
crash, hang or return a non-finite output.

    python tests/fuzz_native.py WSM.fmu CONTROLLER.fmu     # prints one line per FMU; exit 1 on a finding

``tests/test_native_fuzz.py`` runs it on the plain build in process, and on a build with
AddressSanitizer and UndefinedBehaviorSanitizer in a subprocess (libasan preloaded).
"""

from __future__ import annotations

import contextlib
import math
import sys
from pathlib import Path

VALUES = (0.0, -1.0, 1e-300, 1e300, math.nan, math.inf, -math.inf, 2147483647.0)
INT_VALUES = (0, -1, 2147483647, -2147483648, 1000000)
#: plausible inputs, per input name (the rest 0)
INPUTS = {
    "v": 6.0,
    "delta": 0.1,
    "yaw_rate_measured": 0.3,
    "v_rider": 6.0,
    "delta_rider": 0.1,
    "v_measured": 6.0,
}


def fuzz(fmu: Path, steps: int = 10, h: float = 0.02) -> tuple[int, int, list[str]]:
    """(cases refused, cases stepped, findings) for ``fmu``."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    md = read_model_description(str(fmu))
    unzip = extract(str(fmu))
    params = [v for v in md.modelVariables if v.causality == "parameter" and v.type in ("Real", "Integer")]
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    refused = stepped = 0
    findings: list[str] = []
    logged: list[str] = []

    def logger(env, instance, status, category, message):
        logged.append(message.decode(errors="replace") if message else "")

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = defaultCallbacks.allocateMemory
    callbacks.freeMemory = defaultCallbacks.freeMemory

    for p in params:
        for value in INT_VALUES if p.type == "Integer" else VALUES:
            logged.clear()
            # a new slave each time: FMPy's freeInstance also unloads the library
            slave = FMU2Slave(
                guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier
            )
            slave.instantiate(loggingOn=True, callbacks=callbacks)
            try:
                try:
                    if p.type == "Integer":
                        slave.setInteger([p.valueReference], [int(value)])
                    else:
                        slave.setReal([p.valueReference], [value])
                    slave.setupExperiment(startTime=0.0)
                    slave.enterInitializationMode()
                    slave.exitInitializationMode()
                except FMICallException:
                    refused += 1
                    if not logged:
                        findings.append(f"{p.name} = {value}: refused without a log line")
                    continue
                for k in range(steps):
                    for i in inputs:
                        if i.type == "Real":
                            slave.setReal([i.valueReference], [INPUTS.get(i.name, 0.0)])
                    slave.doStep(k * h, h)
                    values = slave.getReal([o.valueReference for o in outputs])
                    bad = [o.name for o, x in zip(outputs, values, strict=True) if not math.isfinite(x)]
                    if bad:
                        findings.append(f"{p.name} = {value}: step {k} gives non-finite {', '.join(bad)}")
                        break
                stepped += 1
            except FMICallException as err:
                findings.append(f"{p.name} = {value}: accepted, then a step failed: {err}")
            finally:
                with contextlib.suppress(FMICallException):
                    slave.terminate()
                slave.freeInstance()
    return refused, stepped, findings


def main(argv: list[str]) -> int:
    worst = 0
    for path in argv:
        refused, stepped, findings = fuzz(Path(path))
        name = Path(path).name
        print(f"{name}: {refused} refused, {stepped} stepped to finite outputs, {len(findings)} findings")
        for f in findings[:20]:
            print(f"  {f}")
        worst = max(worst, len(findings))
    return 1 if worst else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
