"""Write tests/data/wsm_vectors.json: inputs and the Python reference's outputs.

The shared test vectors of the WSM indicator: ``tests/test_wsm_vectors.py`` checks both
the Python reference (controllers/indicator.py) and the C FMU (fmus/wsm) against them.
Regenerate only when the model's equations change on purpose:

    .venv/bin/python tests/data/make_wsm_vectors.py
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from controllers import indicator as ind
from controllers import wsm

OUT = Path(__file__).with_name("wsm_vectors.json")
#: The vectors' own parameters (independent of the learnt fmus/wsm/wsm_parameters.json).
PARAMETERS = Path(__file__).with_name("wsm_vectors_parameters.json")
FIELDS = (
    "llt",
    "llt_predicted",
    "alarm",
    "selected",
    "C",
    "yaw_rate",
    "beta",
    "v_dot",
    "delta_dot",
    "bank_steady",
    "allowance",
)
DT, N = 0.01, 300
#: a softer roll (k_r scaled) whose steady state tips over (PHI_MAX) at moderate inputs:
#: the predicted LLT must keep the turn's sign there (+1 in a left turn, -1 in a right one)
SOFT_ROLL = 0.5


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
    # natural ground: a side slope entered (a smooth rise to 0.15 rad), rough (noise of
    # 0.01 rad), a bump under the left wheels at 2 s (0.06 rad for 0.1 s), a left turn
    rng = np.random.default_rng(11)
    rise = np.clip(t / 1.5, 0.0, 1.0)
    bank = 0.15 * rise**3 * (10 - 15 * rise + 6 * rise**2) + rng.normal(0.0, 0.01, N)
    bank += np.where((t >= 2.0) & (t < 2.1), 0.06, 0.0)
    steer = np.minimum(0.05 * t, 0.1)
    yield "rough slope and a bump", v, steer, gyro(high, params, v, steer, 0.15), bank
    # a quantised steering sensor (0.1 deg) reads a slow ramp (0.6 deg/s to 1.2 s, held
    # from there) as a staircase: the filtered rate falls below rate_floor between its
    # steps (rate_hold keeps its age), then stays there (the age ends after rate_hold)
    lsb = math.radians(0.1)
    steer = lsb * np.floor(math.radians(0.6) * np.minimum(t, 1.2) / lsb + 1e-9)
    yield "quantised slow ramp, then held", v, steer, gyro(high, params, v, steer), 0.0


def soft(params: ind.IndicatorParams) -> ind.IndicatorParams:
    """``params`` with the softer roll of SOFT_ROLL."""
    return replace(params, vehicle=replace(params.vehicle, k_r=params.vehicle.k_r * SOFT_ROLL))


def tipping_scenarios(params: ind.IndicatorParams):
    """Turns whose predicted steady state tips over, left and right (on the soft roll)."""
    t = np.arange(N) * DT
    high, v = params.classes[0], np.full(N, 6.0)
    for sign, side in ((1.0, "left"), (-1.0, "right")):
        steer = sign * np.minimum(0.15 * t, 0.35)
        yield f"prediction tips over in a {side} turn", v, steer, gyro(high, params, v, steer), 0.0


def main() -> None:
    params = ind.load_params(PARAMETERS)
    soft_params = soft(params)
    cases = []
    runs = [(c, params, {}) for c in scenarios(params)]
    runs += [(c, soft_params, {"k_r": soft_params.vehicle.k_r}) for c in tipping_scenarios(soft_params)]
    for (name, v, delta, r, bank), used, vehicle in runs:
        state, rows = ind.initial_state(used), []
        for k in range(N):
            b = float(np.broadcast_to(bank, (N,))[k])  # a bank for every step, or one for all
            state, out = ind.step(state, float(v[k]), float(delta[k]), float(r[k]), DT, used, b)
            rows.append([float(getattr(out, f)) for f in FIELDS])
        inputs = np.column_stack([v, delta, r, np.broadcast_to(bank, (N,))]).tolist()
        case = {"name": name, "dt": DT, "inputs": inputs, "outputs": rows}
        if vehicle:
            case["vehicle"] = vehicle  # the case's vehicle parameters differ from the file's
        cases.append(case)
    steady = []
    for v_ in (0.2, 3.0, 7.0, 9.0):
        for d in (-0.3, -0.05, 0.0, 0.1, 0.25):
            for k in range(len(params.classes)):
                for bank in (0.0, -0.12):
                    ss = ind.class_steady_state(params.vehicle, params.classes[k], v_, d, bank=bank)
                    row = [v_, d, k, bank, ss.beta, ss.yaw_rate, ss.roll, ss.a_y, ss.LLT, int(ss.converged)]
                    steady.append(row)
    tipped = []
    for v_ in (6.0, 7.0):
        for d in (-0.35, -0.3, 0.3, 0.35):
            ss = ind.class_steady_state(soft_params.vehicle, params.classes[0], v_, d)
            assert abs(ss.roll) >= wsm.PHI_MAX and math.copysign(1.0, d) == ss.LLT, (v_, d, ss)
            tipped.append([v_, d, 0, 0.0, ss.beta, ss.yaw_rate, ss.roll, ss.a_y, ss.LLT, int(ss.converged)])
    doc = {
        "format": "atvsim-wsm-vectors",
        "version": 4,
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
        "tipped_vehicle": {"k_r": soft_params.vehicle.k_r},
        "steady_state_tipped": tipped,
    }
    OUT.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    print(f"wrote {OUT} ({OUT.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
