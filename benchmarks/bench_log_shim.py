"""Cost of the log shim in front of the FMI 2.0 plant's pythonfmu binary.

Usage (one process, pinned to one CPU; about 30 s)::

    .venv/bin/python benchmarks/bench_log_shim.py [--repeat 5] [--steps 400] [--cpu 0]

The plant FMU is built twice in the same run, with the shim (what ``standard_fmu("plant")``
is) and without (pythonfmu's binary alone), and both are driven through FMPy's
``FMU2Slave`` with debug logging off, as a plain master calls them:

1. **fmi2DoStep**: ``--steps`` steps of 10 ms at constant inputs (5 m/s, 0.05 rad steering)
   after 0.5 s of settling. Both FMUs run side by side on the same trajectory, in turn
   every 10 steps (so a load elsewhere on the machine slows both alike); ``--repeat``
   such runs. Reported: the mean per step, the ratio of the totals and the median of the
   chunks' paired ratios.
2. **A call that stays in C**: ``fmi2GetRealStatus(fmi2LastSuccessfulTime)``, answered by
   pythonfmu's C++ without Python, 200 000 calls through ctypes per run, in turn every
   10 000: the difference per call is
   the shim's own cost (one more function call and a pointer load), which the step ratio
   cannot resolve.

The garbage collector is off while timing; the machine should be otherwise idle.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave, fmi2LastSuccessfulTime  # noqa: E402

import plant_exudyn  # noqa: E402
from fmus.build import build_python_fmu  # noqa: E402
from fmus.plant import SCRIPT  # noqa: E402

H = 0.01
SETTLE = 50
CALLS = 200_000


def build(dest: Path, shim: bool) -> Path:
    package = Path(plant_exudyn.__file__).resolve().parent
    return build_python_fmu(SCRIPT, dest, project_files=[package], handle_state=True, log_shim=shim)


class Plant:
    """One started instance of a plant FMU, through FMPy, debug logging off."""

    def __init__(self, fmu: Path, work: Path) -> None:
        md = read_model_description(str(fmu))
        refs = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=extract(str(fmu), str(work)),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="plant",
        )
        self.slave.instantiate(loggingOn=False)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.slave.setReal([refs["speed_ref"], refs["steering"]], [5.0, 0.05])
        self.t = 0.0
        self.steps(SETTLE)

    def steps(self, n: int) -> float:
        """Wall time [s] of n steps."""
        do_step, component = self.slave.fmi2DoStep, self.slave.component
        start = time.perf_counter()
        for _ in range(n):
            do_step(component, self.t, H, 1)
            self.t += H
        return time.perf_counter() - start

    def status_calls(self, n: int) -> float:
        """Wall time [s] of n fmi2GetRealStatus calls, straight through ctypes."""
        function = self.slave.dll.fmi2GetRealStatus
        function.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
        function.restype = ctypes.c_int
        value, component = ctypes.c_double(), self.slave.component
        ref = ctypes.byref(value)
        start = time.perf_counter()
        for _ in range(n):
            function(component, fmi2LastSuccessfulTime, ref)
        return time.perf_counter() - start

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


CHUNK_STEPS, CHUNK_CALLS = 10, 10_000


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--cpu", type=int, default=0, help="CPU to pin to (default 0); -1: no pinning")
    args = parser.parse_args()
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})
    step: dict[bool, list[float]] = {True: [], False: []}  # per chunk, per step [s]
    call: dict[bool, list[float]] = {True: [], False: []}  # per chunk, per call [s]
    with tempfile.TemporaryDirectory(prefix="atvsim_bench_shim_") as tmp:
        root = Path(tmp)
        fmus = {shim: build(root / f"shim_{shim}", shim) for shim in (True, False)}
        gc.disable()
        try:
            for k in range(args.repeat):
                plants = {shim: Plant(fmus[shim], root / f"x_{shim}_{k}") for shim in (True, False)}
                for j in range(args.steps // CHUNK_STEPS):  # both on the same trajectory, in turn
                    for shim in (True, False) if j % 2 == 0 else (False, True):
                        step[shim].append(plants[shim].steps(CHUNK_STEPS) / CHUNK_STEPS)
                for j in range(CALLS // CHUNK_CALLS):
                    for shim in (True, False) if j % 2 == 0 else (False, True):
                        call[shim].append(plants[shim].status_calls(CHUNK_CALLS) / CHUNK_CALLS)
                for plant in plants.values():
                    plant.close()
        finally:
            gc.enable()
    print(
        f"plant FMU through FMPy, debug logging off; {args.repeat} runs of {args.steps} steps of {H} s, "
        f"the two FMUs in turn every {CHUNK_STEPS} steps / {CHUNK_CALLS} calls"
    )
    print("| per step / per call | with shim | without | ratio of totals | median of paired ratios |")
    print("|---|---|---|---|---|")
    for label, data, unit, scale in (
        ("fmi2DoStep (mean)", step, "ms", 1e3),
        ("fmi2GetRealStatus (mean)", call, "us", 1e6),
    ):
        mean = {s: statistics.fmean(data[s]) for s in (True, False)}
        paired = statistics.median(a / b for a, b in zip(data[True], data[False], strict=True))
        print(
            f"| {label} | {mean[True] * scale:.4g} {unit} | {mean[False] * scale:.4g} {unit} "
            f"| {mean[True] / mean[False]:.4f} | {paired:.4f} |"
        )
    diff = (statistics.fmean(call[True]) - statistics.fmean(call[False])) * 1e9
    print(f"shim's own cost per call (difference of the means): {diff:.0f} ns")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
