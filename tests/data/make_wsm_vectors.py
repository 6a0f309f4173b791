"""Write tests/data/wsm_vectors.json: inputs and the Python reference's outputs.

The shared test vectors of the WSM indicator: ``tests/test_wsm_vectors.py`` checks both
the Python reference (controllers/indicator.py) and the C FMU (fmus/wsm) against them.
Regenerate only when the model's equations change on purpose:

    .venv/bin/python tests/data/make_wsm_vectors.py
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from controllers import indicator as ind
from controllers import wsm

OUT = Path(__file__).with_name("wsm_vectors.json")
#: The vectors' own parameters (independent of the learnt fmus/wsm/wsm_parameters.json).
PARAMETERS = Path(__file__).with_name("wsm_vectors_parameters.json")
FIELDS = ("llt", "llt_predicted", "alarm", "selected", "C", "yaw_rate", "beta", "v_dot", "delta_dot")
DT, N = 0.01, 300


def gyro(
    cls: ind.GroundClass, params: ind.IndicatorParams, v: np.ndarray, delta: np.ndarray, bank: float = 0.0
) -> np.ndarray:
    """A synthetic gyro: the yaw rate of a WSM on ground ``cls``, plus small noise."""
    p = replace(params.vehicle, C=cls.C, S=cls.S)
    rng = np.random.default_rng(7)
    x, out = np.zeros(4), []
    for k in range(len(v)):
        x = wsm.rk4_step(k * DT, x, np.array([v[k], 0.0, delta[k], bank]), DT, p)
        out.append(x[1] + rng.normal(0.0, 0.003))
    return np.array(out)


def scenarios(params: ind.IndicatorParams):
    t = np.arange(N) * DT
    high, slippery = params.classes[0], params.classes[1]
    v = np.full(N, 7.0)
    yield "ramp on high grip", v, 0.08 * t, gyro(high, params, v, 0.08 * t), 0.0
    steer = np.where(t < 0.5, 0.0, np.minimum((t - 0.5) * 0.2, 0.3))
    yield "turn on slippery ground", v, steer, gyro(slippery, params, v, steer), 0.0
    v_start = np.minimum(t * 3.0, 6.0)  # pulls away from rest: the u_min hold, v_dot
    yield (
        "start from rest and turn",
        v_start,
        0.05 * np.sin(2 * t),
        gyro(high, params, v_start, 0.05 * np.sin(2 * t)),
        0.0,
    )
    # on a slope whose left side is 0.1 rad higher, from rest (the static lean), then a right turn
    yield "right turn on a bank", v_start, -0.08 * t, gyro(high, params, v_start, -0.08 * t, 0.1), 0.1


def main() -> None:
    params = ind.load_params(PARAMETERS)
    cases = []
    for name, v, delta, r, bank in scenarios(params):
        state, rows = ind.initial_state(params), []
        for k in range(N):
            state, out = ind.step(state, float(v[k]), float(delta[k]), float(r[k]), DT, params, bank)
            rows.append([float(getattr(out, f)) for f in FIELDS])
        inputs = np.column_stack([v, delta, r, np.full(N, bank)]).tolist()
        cases.append({"name": name, "dt": DT, "inputs": inputs, "outputs": rows})
    steady = []
    for v_ in (0.2, 3.0, 7.0, 9.0):
        for d in (-0.3, -0.05, 0.0, 0.1, 0.25):
            for k in range(len(params.classes)):
                for bank in (0.0, -0.12):
                    ss = ind.class_steady_state(params.vehicle, params.classes[k], v_, d, bank=bank)
                    row = [v_, d, k, bank, ss.beta, ss.yaw_rate, ss.roll, ss.a_y, ss.LLT, int(ss.converged)]
                    steady.append(row)
    doc = {
        "format": "atvsim-wsm-vectors",
        "version": 2,
        "parameters": PARAMETERS.name,
        "output_fields": FIELDS,
        "indicator": cases,
        "input_fields": ["v", "delta", "yaw_rate_measured", "bank_angle"],
        "steady_state_fields": [
            "v",
            "delta",
            "class",
            "bank",
            "beta",
            "yaw_rate",
            "roll",
            "a_y",
            "llt",
            "converged",
        ],
        "steady_state": steady,
    }
    OUT.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    print(f"wrote {OUT} ({OUT.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
