"""Write tests/data/estimator_vectors.json: sensor readings and the Python reference's estimates.

The shared test vectors of the estimator: ``tests/test_estimator.py`` checks both the
Python reference (controllers/estimator.py) and the C FMU (fmus/estimator) against them.
The readings are the sensor models' (controllers/sensors.py) on synthetic rides: at rest
on a bank, then pulling away and turning, with each preset's errors. Regenerate only when
the estimator's equations change on purpose:

    .venv/bin/python tests/data/make_estimator_vectors.py
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from make_sensor_vectors import ride

from controllers import estimator, sensors

OUT = Path(__file__).with_name("estimator_vectors.json")
N = 300


def at_rest_first(t: np.ndarray, rest: float, bank: float, **kw) -> np.ndarray:
    """:func:`ride` from ``rest`` [s] on, at rest before, the specific force tilted by ``bank``."""
    truth = ride(np.maximum(t - rest, 0.0), **kw)
    still = t < rest
    truth[still] = 0.0
    c, s = math.cos(bank), math.sin(bank)
    fy, fz = truth[:, 4].copy(), truth[:, 5].copy()
    fz[still] = sensors.G0
    truth[:, 4], truth[:, 5] = c * fy + s * fz, -s * fy + c * fz
    return truth


def cases():
    t = np.arange(N) * 0.01
    yield (
        {"name": "automotive: at rest on a bank, then pulling away into a turn", "preset": "automotive",
         "seed": 1, "dt": 0.01},
        at_rest_first(t, 1.0, 0.1),
    )  # fmt: skip
    t2 = np.arange(N) * 0.02
    yield (
        {"name": "consumer, 4WD, steps of 20 ms, slipping rear wheels", "preset": "consumer", "seed": 2,
         "dt": 0.02, "values": {"drive": 4, "roll_gradient": 0.005}},
        at_rest_first(t2, 0.5, -0.05, slip=0.3),
    )  # fmt: skip
    yield (
        {"name": "ideal, no filters, half the GNSS speed", "preset": "ideal", "seed": 0, "dt": 0.01,
         "values": {"tau_speed": 0.0, "roll_frequency": 20.0, "gnss_weight": 0.5, "still_time": 0.0}},
        at_rest_first(t, 0.3, 0.0, yaw_max=-0.6),
    )  # fmt: skip
    bumpy = at_rest_first(t, 0.5, 0.2, v_max=3.0)
    bumpy[150:153, 5] += 15.0  # a bump: past the accelerometer gate
    yield (
        {"name": "automotive on a steep bank, a bump, the mount at the axle", "preset": "automotive",
         "seed": 3, "dt": 0.01, "values": {"imu_x": 0.0, "imu_z": 0.0, "accel_gate": 1.0}},
        bumpy,
    )  # fmt: skip


def readings_of(case: dict, truth: np.ndarray) -> np.ndarray:
    """The sensor readings after each step (the first: the turn-on readings)."""
    params, dt = sensors.PRESETS[case["preset"]], case["dt"]
    state = sensors.initial_state(params, case["seed"], truth[0].tolist())
    rows = [list(state.readings)]
    for k in range(1, len(truth)):
        state, readings = sensors.step(state, truth[k].tolist(), (k - 1) * dt, dt, params)
        rows.append(list(readings))
    names = list(sensors.READINGS)
    return np.array(rows)[:, [names.index(n) for n in estimator.INPUTS]]


def run(case: dict, readings: np.ndarray) -> list[list[float]]:
    params = estimator.with_values(estimator.EstimatorParams(), **case.get("values", {}))
    state = estimator.initial_state(params)
    rows = [list(state.outputs)]
    for k in range(1, len(readings)):
        state, out = estimator.step(state, readings[k].tolist(), case["dt"], params)
        rows.append(list(out))
    return rows


def main() -> None:
    out = {
        "format": "atvsim-estimator-vectors",
        "version": 1,
        "inputs": list(estimator.INPUTS),
        "outputs": list(estimator.OUTPUTS),
        "cases": [],
    }
    for case, truth in cases():
        readings = readings_of(case, truth)
        rows = run(case, readings)
        assert all(math.isfinite(x) for row in rows for x in row)
        out["cases"].append({**case, "inputs": readings.tolist(), "outputs": rows})
    OUT.write_text(json.dumps(out, separators=(",", ":")) + "\n")
    print(f"wrote {OUT} ({len(out['cases'])} cases)")


if __name__ == "__main__":
    main()
