"""Other masters run our FMUs: atvsim's master, a hand-written FMPy loop, libcosim
(libcosimpy) and ecos (ecospy) drive the same FMU with the same inputs and step, and
the largest output differences against atvsim's master are tabulated.

    python3 dev.py exchange            # installs the bench extra, then runs this
    .venv/bin/python benchmarks/cross_master.py [-o out/exchange/results.md]

Cases: the WSM FMU on shared test vector 0, the controller FMU on its vector 0, the
plant FMU (pythonfmu, Exudyn) for 5 s of the Fig. 6 inputs, and the FMI 3.0 variants of
the WSM, the controller and the plant (pythonfmu3; libcosim does not load FMI 3.0: its
process crashes). An input
of step k is set before the step from t_k; the outputs after it are compared. A master
that cannot run a case is reported with its reason. The pass mark is 1e-9 (absolute,
on outputs of order 1 to 1e4).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DATA = ROOT / "tests" / "data"
TOLERANCE = 1e-9


@dataclass
class Case:
    name: str
    fmu: Path
    dt: float
    inputs: dict[str, np.ndarray]  # name -> value per step
    outputs: tuple[str, ...]

    @property
    def n(self) -> int:
        return len(next(iter(self.inputs.values())))


def _types(fmu: Path) -> dict[str, tuple[str, int]]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    kind = {"Float64": "Real", "Int32": "Integer"}
    return {v.name: (kind.get(v.type, v.type), v.valueReference) for v in md.modelVariables}


def run_atvsim(case: Case) -> np.ndarray:
    from cosim import (
        ComponentSpec,
        InputProfile,
        Interpolation,
        RecordSpec,
        SimulationSpec,
        SystemSpec,
        simulate,
    )

    times = tuple(k * case.dt for k in range(case.n))
    spec = SystemSpec(
        [ComponentSpec("m", case.fmu)],
        SimulationSpec(step=case.dt, stop=case.n * case.dt),
        inputs=[
            InputProfile(f"m.{name}", times, tuple(float(x) for x in u), Interpolation.PREVIOUS)
            for name, u in case.inputs.items()
        ],
        record=RecordSpec(tuple(f"m.{o}" for o in case.outputs)),
    )
    r = simulate(spec)
    return np.column_stack([np.asarray(r[f"m.{o}"], float)[1:] for o in case.outputs])


def run_fmpy(case: Case) -> np.ndarray:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(case.fmu))
    types = _types(case.fmu)
    fmi3 = md.fmiVersion == "3.0"
    cls = FMU3Slave if fmi3 else FMU2Slave
    s = cls(
        guid=md.guid,
        unzipDirectory=extract(str(case.fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="m",
    )
    s.instantiate()
    if fmi3:
        s.enterInitializationMode(startTime=0.0)
    else:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    s.exitInitializationMode()
    acc = {
        "Real": (s.setFloat64, s.getFloat64) if fmi3 else (s.setReal, s.getReal),
        "Integer": (s.setInt32, s.getInt32) if fmi3 else (s.setInteger, s.getInteger),
        "Boolean": (s.setBoolean, s.getBoolean),
    }
    rows = []
    for k in range(case.n):
        for name, u in case.inputs.items():
            typ, vr = types[name]
            acc[typ][0]([vr], [int(u[k]) if typ == "Integer" else float(u[k])])
        s.doStep(k * case.dt, case.dt)
        rows.append([float(acc[types[o][0]][1]([types[o][1]])[0]) for o in case.outputs])
    s.terminate()
    s.freeInstance()
    return np.array(rows)


def run_libcosim(case: Case) -> np.ndarray:
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    types = _types(case.fmu)
    execution = CosimExecution.from_step_size(step_size=round(case.dt * 1e9))
    slave = CosimLocalSlave(fmu_path=str(case.fmu), instance_name="m")
    index = execution.add_local_slave(local_slave=slave)
    if index < 0:
        raise RuntimeError(f"add_local_slave: {get_last_error_message()}")
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    setters = {"Real": manipulator.slave_real_values, "Integer": manipulator.slave_integer_values}
    getters = {
        "Real": observer.last_real_values,
        "Integer": observer.last_integer_values,
        "Boolean": observer.last_boolean_values,
    }
    rows = []
    for k in range(case.n):
        for name, u in case.inputs.items():
            typ, vr = types[name]
            setters[typ](index, [vr], [int(u[k]) if typ == "Integer" else float(u[k])])
        if not execution.step(step_count=1):
            raise RuntimeError(f"step {k}: {get_last_error_message()}")
        rows.append(
            [
                float(getters[types[o][0]](slave_index=index, variable_references=[types[o][1]])[0])
                for o in case.outputs
            ]
        )
    return np.array(rows)


def run_ecos(case: Case) -> np.ndarray:
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    types = _types(case.fmu)
    structure = EcosSimulationStructure()
    structure.add_model("m", str(case.fmu))
    sim = EcosSimulation(step_size=case.dt, structure=structure)
    try:
        if not sim.init(start_time=0.0):
            raise RuntimeError(f"init: {EcosLib.get_last_error()}")
        setters = {"Real": sim.set_real, "Integer": sim.set_integer}
        getters = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool}
        rows = []
        for k in range(case.n):
            for name, u in case.inputs.items():
                typ = types[name][0]
                setters[typ](f"m::{name}", int(u[k]) if typ == "Integer" else float(u[k]))
            sim.step(1)
            rows.append([float(getters[types[o][0]](f"m::{o}")) for o in case.outputs])
        sim.terminate()
        return np.array(rows)
    finally:
        sim.free()
        structure.free()


MASTERS: dict[str, Callable[[Case], np.ndarray]] = {
    "atvsim": run_atvsim,
    "fmpy": run_fmpy,
    "libcosim": run_libcosim,
    "ecos": run_ecos,
}


def cases(build: Path) -> list[Case]:
    from atvsim.scenario import load_scenario, scenario_system
    from fmus.controller.build import build_controller_fmu
    from fmus.plant import build_plant_fmu
    from fmus.wsm.build import build_wsm_fmu

    wsm_v = json.loads((DATA / "wsm_vectors.json").read_text())
    ctl_v = json.loads((DATA / "controller_vectors.json").read_text())
    w, c = wsm_v["indicator"][0], ctl_v["cases"][0]
    wu, cu = np.array(w["inputs"]), np.array(c["inputs"])
    w_in = {n: wu[:, i] for i, n in enumerate(("v", "delta", "yaw_rate_measured"))}
    c_in = {n: cu[:, i] for i, n in enumerate(("v_rider", "delta_rider", "v_measured", "selected_class"))}
    w_out = ("llt", "llt_predicted", "yaw_rate", "beta", "C", "selected_class", "alarm")
    c_out = (*ctl_v["output_fields"][:4], "intervening")
    (build / "2").mkdir(parents=True, exist_ok=True)
    (build / "3").mkdir(exist_ok=True)
    out = [
        Case("WSM (FMI 2.0)", build_wsm_fmu(build / "2", DATA / wsm_v["parameters"]), w["dt"], w_in, w_out),
        Case(
            "controller (FMI 2.0)",
            build_controller_fmu(build / "2", DATA / ctl_v["parameters"]),
            c["dt"],
            c_in,
            c_out,
        ),
        Case(
            "WSM (FMI 3.0)",
            build_wsm_fmu(build / "3", DATA / wsm_v["parameters"], "3.0"),
            w["dt"],
            w_in,
            w_out,
        ),
        Case(
            "controller (FMI 3.0)",
            build_controller_fmu(build / "3", DATA / ctl_v["parameters"], "3.0"),
            c["dt"],
            c_in,
            c_out,
        ),
    ]
    doc = load_scenario(ROOT / "scenarios/paper/fig06_rollover_high_grip.toml")
    spec = scenario_system(doc)
    dt, n = 0.01, 500
    t = np.arange(n) * dt
    p_in = {}
    for prof in spec.inputs:
        comp, var = prof.target.split(".", 1)
        if comp == "plant":
            p_in[var] = np.interp(t, prof.times, prof.values)
    plant_outputs = ("LLT", "speed", "yaw_rate", "roll")
    out.append(Case("plant (FMI 2.0, pythonfmu)", build_plant_fmu(build / "2"), dt, p_in, plant_outputs))
    out.append(
        Case("plant (FMI 3.0, pythonfmu3)", build_plant_fmu(build / "3", "3.0"), dt, p_in, plant_outputs)
    )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(ROOT / "out" / "exchange" / "results.md"))
    args = ap.parse_args(argv)
    rows = [
        "| case | steps | " + " | ".join(f"{m}: max abs diff" for m in MASTERS if m != "atvsim") + " |",
        "|---|---|" + "---|" * (len(MASTERS) - 1),
    ]
    worst = 0.0
    with tempfile.TemporaryDirectory(prefix="atvsim-xmaster-") as tmp:
        for case in cases(Path(tmp)):
            ref = run_atvsim(case)
            cells = []
            for name, run in MASTERS.items():
                if name == "atvsim":
                    continue
                if name == "libcosim" and "FMI 3.0" in case.name:
                    cells.append("n/a (libcosim loads FMI 1.0/2.0 only; it crashes on 3.0)")
                    continue
                try:
                    diff = float(np.max(np.abs(run(case) - ref)))
                except Exception as err:  # a master that cannot run the case is reported, not fatal
                    traceback.print_exc(file=sys.stderr)
                    cells.append(f"n/a ({type(err).__name__}: {str(err)[:60]})")
                    continue
                worst = max(worst, diff)
                cells.append(f"{diff:.1e}" + ("" if diff <= TOLERANCE else " ✗"))
            rows.append(f"| {case.name} | {case.n} | " + " | ".join(cells) + " |")
            print(rows[-1], flush=True)
    text = "\n".join(rows) + f"\n\nPass mark {TOLERANCE:g} absolute; worst difference {worst:.1e}.\n"
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    Path(args.output).write_text(text)
    print(f"\nwrote {args.output}")
    return 0 if worst <= TOLERANCE else 1


if __name__ == "__main__":
    sys.exit(main())
