"""The WSM's default ``excitation_gain``: the plant's LLT RMS per rad of the ground's roll
excitation RMS, on a straight run over rough ground that is not an evaluation case.

    .venv/bin/python benchmarks/excitation_gain.py [--vehicles ISM SISM+pilot] [--preset ideal]

Each vehicle is driven straight at 6 m/s (reached at 3 s) over ISO 8608 class D ground
(seed 101) for 16 s through ``plant+wsm`` (the sensors on ``--preset``, default ideal,
and the estimator). Two inputs are put through the indicator's ground filters at the
WSM's 20 ms (``controllers.indicator.ground_filter``, its default time constants): the
plant's contact-plane cross slope (the WSM's input before the sensors) and the
estimator's bank (its input now). From 3 s on: the excitation's RMS, the plant's LLT RMS,
their ratio [1/rad] and 3 times it (a Gaussian's peak over a run: the gain), and the
allowance the current default gain gives on that input (mean and max). The default is
3 times the ISM's ratio on the input the standard systems give the WSM
(docs/indicator.md, "The indicator on natural ground").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from atvsim.scenario import parse_scenario, run_scenario  # noqa: E402
from controllers import indicator as ind  # noqa: E402

DT = 0.02  #: the WSM's step [s]
START = 3.0  #: at speed from here [s]
INPUTS = {"cross slope (contact plane)": "plant.cross_slope", "estimator's bank": "estimator.bank_angle"}


def document(vehicle: str, preset: str) -> dict:
    morphology, pilot = vehicle.split("+")[0], vehicle.endswith("+pilot")
    return {
        "description": "straight at 6 m/s over ISO 8608 class D (seed 101): the excitation gain's run",
        "system": "plant+wsm",
        "stop": 16.0,
        "vehicle": {"morphology": morphology, "pilot": pilot},
        "ground": {"mu": 1.0, "terrain": [{"kind": "iso8608", "class": "D", "seed": 101, "length": 200.0}]},
        "inputs": {"speed": {"kind": "ramp", "start": 0.0, "end": START, "from": 0.0, "to": 6.0}},
        "outputs": {"variables": ["plant.LLT", "plant.cross_slope", "estimator.bank_angle"], "interval": DT},
        "sensors": {"preset": preset},
    }


def excitation(bank: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The input's excitation and roughness through the indicator's ground filters."""
    d = ind.IndicatorParams.__dataclass_fields__
    taus = [d[k].default for k in ("tau_bank", "tau_excitation", "tau_rough")]
    g = ind.GroundFilter(0.0, 0.0, 0.0, 0.0)
    exc, rough = np.zeros_like(bank), np.zeros_like(bank)
    for i, b in enumerate(bank):
        g = ind.ground_filter(g, i > 0, float(b), DT, *taus)
        exc[i] = b - g.fast - g.fast2 if i > 0 else 0.0
        rough[i] = g.roughness
    return exc, rough


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", nargs="+", default=["ISM", "SISM+pilot"])
    ap.add_argument("--preset", default="ideal")
    args = ap.parse_args()
    lines = [
        "| vehicle | input | excitation RMS [rad] | LLT RMS | LLT RMS / excitation RMS [1/rad] | 3 x that "
        f"| allowance at {ind.EXCITATION_GAIN:g} /rad, mean / max | max \\|LLT\\| |",
        "|---|---|---:|---:|---:|---:|---|---:|",
    ]
    for vehicle in args.vehicles:
        result = run_scenario(parse_scenario(document(vehicle, args.preset)))
        t = np.asarray(result["time"], dtype=float)
        llt = np.asarray(result["plant.LLT"], dtype=float)
        at = t >= START - 1e-9
        llt_rms = float(np.sqrt(np.mean(llt[at] ** 2)))
        for label, var in INPUTS.items():
            exc, rough = excitation(np.asarray(result[var], dtype=float))
            rms = float(np.sqrt(np.mean(exc[at] ** 2)))
            allowance = ind.allowance(rough[at], ind.EXCITATION_GAIN)
            lines.append(
                f"| {vehicle} | {label} | {rms:.4f} | {llt_rms:.3f} | {llt_rms / rms:.0f} "
                f"| {3 * llt_rms / rms:.0f} "
                f"| {allowance.mean():.2f} / {allowance.max():.2f} | {np.abs(llt).max():.3f} |"
            )
            print(lines[-1], flush=True)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
