"""Write tests/data/controller_vectors.json: inputs and the Python limiter's outputs.

Shared test vectors of the corrective controller: ``tests/test_controller.py`` checks
both the Python reference (controllers/limiter.py) and the C FMU (fmus/controller).
Regenerate only when the law changes on purpose:

    .venv/bin/python tests/data/make_controller_vectors.py
"""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

from controllers import indicator as ind
from controllers import limiter as lim

OUT = Path(__file__).with_name("controller_vectors.json")
PARAMETERS = Path(__file__).with_name("wsm_vectors_parameters.json")
FIELDS = ("v_cmd", "brake", "delta_cmd", "v_max", "intervening")
DT, N = 0.02, 400


def scenarios():
    """(name, inputs per step: v_rider, delta_rider, v_measured, selected_class, bank_angle,
    yaw_rate_measured). The gyro reads the kinematic yaw rate v tan δ / L, except while
    the vehicle oversteers (twice that, from 6 s in the first case)."""
    rows = []
    for k in range(N):  # steering ramp at 7 m/s; the vehicle slows as commanded
        t = k * DT
        rows.append([7.0, math.radians(1.5 * t), 7.0 - 0.2 * max(0.0, t - 3.0), 0, 0.0])
    yield "ramp on high grip, oversteering from 6 s", rows
    rows = []
    for k in range(N):  # steering steps, the class changes to slippery at 4 s
        t = k * DT
        rows.append([6.0, math.radians(4.0 if t < 2 else 9.0 if t < 5 else 2.0), 6.0, 0 if t < 4 else 2, 0.0])
    yield "steps and a class change", rows
    rows = []
    for k in range(N):  # right-hand ramp on a slope whose left side is higher by 0.08 rad,
        t = k * DT  # which relieves the turn, then lower by 0.08 rad from 4 s, which adds to it
        bank = 0.08 if t < 4 else -0.08
        rows.append([7.0, -math.radians(1.5 * t), 7.0 - 0.2 * max(0.0, t - 3.0), 0, bank])
    yield "right-hand ramp on a bank", rows
    rows = []
    rng = random.Random(5)
    for k in range(N):  # a left-hand ramp on rough ground (0.005 rad of roll excitation) on a
        t = k * DT  # slope whose right side is higher by 0.1 rad (it adds to a left turn)
        rows.append([7.0, math.radians(1.5 * t), 7.0, 0, -0.1 + rng.gauss(0.0, 0.005)])
    yield "left-hand ramp on a rough slope", rows
    rows = []
    lsb = math.radians(0.1)
    for k in range(N):  # a quantised steering sensor (0.1 deg) reads a slow left-hand ramp
        t = k * DT  # (0.3 deg/s to 6 s, then held) as a staircase: rate_hold keeps its age
        rows.append([7.0, lsb * math.floor(math.radians(0.3) * min(t, 6.0) / lsb + 1e-9), 7.0, 0, 0.0])
    yield "quantised slow ramp, then held", rows


def main() -> None:
    params = lim.LimiterParams(indicator=ind.load_params(PARAMETERS))
    cases = []
    length = params.indicator.vehicle.a + params.indicator.vehicle.b
    for name, rows in scenarios():
        state, outs = lim.initial_state(params), []
        for k, row in enumerate(rows):
            v, d, vm, c, bank = row
            gyro = vm * math.tan(d) / length * (2.0 if name.endswith("from 6 s") and k * DT >= 6 else 1.0)
            row.append(gyro)
            state, out = lim.step(state, lim.LimiterInputs(v, d, vm, int(c), bank, gyro), DT, params)
            outs.append([float(getattr(out, f)) for f in FIELDS])
        cases.append({"name": name, "dt": DT, "inputs": rows, "outputs": outs})
    OUT.write_text(
        json.dumps(
            {
                "format": "atvsim-controller-vectors",
                "version": 2,
                "input_fields": [
                    "v_rider",
                    "delta_rider",
                    "v_measured",
                    "selected_class",
                    "bank_angle",
                    "yaw_rate_measured",
                ],
                "parameters": PARAMETERS.name,
                "output_fields": FIELDS,
                "cases": cases,
            },
            separators=(",", ":"),
        )
        + "\n"
    )
    print(f"wrote {OUT} ({OUT.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
