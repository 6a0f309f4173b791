"""Cost of the WSM indicator FMU, and of adding it to the plant.

1. The bare C step (``benchmarks/c/wsm_step_bench.c`` linked with ``fmus/wsm/wsm_core.c``).
2. ``doStep`` of the WSM FMU through FMPy's ``FMU2Slave`` (setReal of the three inputs,
   doStep, getReal of the outputs), and the doStep alone. Goal: doStep <= 5 µs.
3. The closed system of the paper's Fig. 14 (plant + WSM at half the plant's rate)
   through the master, against the plant alone on the same inputs, both in this run.
   Goal: the closed system runs at >= 0.9x the plant-alone speed.

    .venv/bin/python benchmarks/bench_wsm.py [--out build/bench/wsm.md]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from cosim import load_system, simulate  # noqa: E402
from fmus.native import compile_shared_library  # noqa: E402, F401 - the same compiler setup
from fmus.plant import build_plant_fmu  # noqa: E402
from fmus.wsm.build import HERE as WSM_DIR  # noqa: E402
from fmus.wsm.build import build_wsm_fmu  # noqa: E402

FIG14 = REPO / "scenarios" / "systems" / "fig14_plant_wsm_system.toml"


def bare_c(tmp: Path, steps: int) -> float:
    exe = tmp / "wsm_step_bench"
    subprocess.run(
        [
            "cc",
            "-O2",
            "-std=c99",
            "-ffp-contract=off",
            f"-I{WSM_DIR}",
            str(REPO / "benchmarks" / "c" / "wsm_step_bench.c"),
            str(WSM_DIR / "wsm_core.c"),
            "-o",
            str(exe),
            "-lm",
        ],
        check=True,
    )
    runs = [
        float(
            subprocess.run([str(exe), str(steps)], capture_output=True, text=True, check=True).stdout.split()[
                0
            ]
        )
        for _ in range(3)
    ]
    return min(runs) / 1000.0  # µs


def through_fmpy(fmu: Path, steps: int) -> tuple[float, float]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="wsm",
    )
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    ins = [refs["v"], refs["delta"], refs["yaw_rate_measured"]]
    outs = [refs[n] for n in ("llt", "llt_predicted", "C", "yaw_rate", "beta")]
    full, bare = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        for k in range(steps):
            t = (k % 1000) * 0.01
            s.setReal(ins, [7.0, 0.0017 * t, 0.0024 * t])
            s.doStep(k * 0.01, 0.01)
            s.getReal(outs)
        full.append((time.perf_counter() - t0) / steps * 1e6)
        t0 = time.perf_counter()
        for k in range(steps):
            s.doStep(k * 0.01, 0.01)
        bare.append((time.perf_counter() - t0) / steps * 1e6)
    s.terminate()
    s.freeInstance()
    return min(full), min(bare)


def closed_vs_plant(fmus: dict, repeat: int) -> tuple[float, float]:
    spec = load_system(FIG14)
    spec = replace(spec, components=[replace(c, fmu=fmus[c.name]) for c in spec.components])
    plant_only = replace(
        spec,
        components=[c for c in spec.components if c.name == "plant"],
        connections=[],
        record=replace(spec.record, variables=("plant.LLT",)),
    )
    closed, alone = [], []
    for _ in range(repeat):
        closed.append(simulate(spec).wall_time)
        alone.append(simulate(plant_only).wall_time)
    return min(closed), min(alone)


def main() -> None:
    ap = argparse.ArgumentParser(description="WSM FMU benchmark")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(REPO / "build" / "bench" / "wsm.md"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmus = {"wsm": build_wsm_fmu(tmp), "plant": build_plant_fmu(tmp)}
        c_us = bare_c(tmp, args.steps * 5)
        full_us, step_us = through_fmpy(fmus["wsm"], args.steps)
        closed, alone = closed_vs_plant(fmus, args.repeat)
    stop = load_system(FIG14).simulation.stop
    lines = [
        "| measure | value | goal |",
        "|---|---:|---|",
        f"| bare C indicator step (4 classes, RK4, >= 2 substeps) | {c_us:.2f} µs | |",
        f"| FMU doStep through FMPy | {step_us:.2f} µs | <= 5 µs |",
        f"| FMU setReal + doStep + getReal through FMPy | {full_us:.2f} µs | |",
        f"| plant alone, Fig. 14 inputs ({stop:g} s) | {alone:.2f} s wall "
        f"({stop / alone:.1f}x real time) | |",
        f"| plant + WSM, Fig. 14 system | {closed:.2f} s wall ({stop / closed:.1f}x real time) | |",
        f"| closed-system speed / plant-alone speed | {alone / closed:.3f} | >= 0.9 |",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
