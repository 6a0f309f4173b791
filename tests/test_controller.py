"""The corrective controller: its Python reference and C FMU on shared vectors, and the
closed loop on the real plant: the open loop rolls over, the closed loop does not."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from atvsim.scenario import load_scenario, run_scenario
from controllers import indicator as ind
from controllers import limiter as lim
from cosim import RunStatus
from fmus.controller.build import build_controller_fmu

from .tiering import split

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parents[1]
VECTORS = json.loads((DATA / "controller_vectors.json").read_text())
PARAMS = lim.LimiterParams(indicator=ind.load_params(DATA / VECTORS["parameters"]))


def close(actual, expected, what):
    np.testing.assert_allclose(
        np.asarray(actual, float), np.asarray(expected, float), rtol=1e-9, atol=1e-12, err_msg=what
    )


def test_max_safe_speed_is_where_the_steady_llt_meets_the_limit():
    from controllers import wsm

    vehicle, high = PARAMS.indicator.vehicle, PARAMS.indicator.classes[0]
    v = lim.max_safe_speed(math.radians(8.0), vehicle, high, 0.8, 1.0, 15.0)
    C, S = high.at(wsm.nsm_steady_llt(v, math.radians(8.0), vehicle))
    steady = wsm.steady_state(v, math.radians(8.0), replace(vehicle, C=C, S=S))
    assert pytest.approx(0.8, abs=1e-6) == steady.LLT
    assert lim.max_safe_speed(0.0, vehicle, high, 0.8, 1.0, 15.0) == 15.0  # straight: no limit


#: the vectors' cases the default tier keeps: a class change, and the rough slope (the bank
#: and the allowance); the slow tier runs the two others
DEFAULT_VECTORS = ("steps and a class change", "left-hand ramp on a rough slope")


@pytest.mark.heavy
@pytest.mark.parametrize("case", split(VECTORS["cases"], DEFAULT_VECTORS, lambda c: c["name"]))
def test_python_reference_reproduces_the_vectors(case):
    state, rows = lim.initial_state(PARAMS), []
    for v, d, vm, c, bank, r in case["inputs"]:
        state, out = lim.step(state, lim.LimiterInputs(v, d, vm, int(c), bank, r), case["dt"], PARAMS)
        rows.append([float(getattr(out, f)) for f in VECTORS["output_fields"]])
    close(rows, case["outputs"], case["name"])


@pytest.fixture(scope="module")
def controller_fmu(tmp_path_factory):
    return build_controller_fmu(tmp_path_factory.mktemp("ctl"), DATA / VECTORS["parameters"])


@pytest.mark.compiler
def test_controller_fmu_validates(controller_fmu):
    assert validate_fmu(str(controller_fmu)) == []


@pytest.mark.compiler
@pytest.mark.parametrize("case", VECTORS["cases"], ids=lambda c: c["name"])
def test_c_fmu_reproduces_the_vectors(controller_fmu, case):
    md = read_model_description(str(controller_fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(controller_fmu)),
        modelIdentifier="atvsim_controller",
        instanceName="ctl",
    )
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    rows = []
    for k, (v, d, vm, c, bank, r) in enumerate(case["inputs"]):
        s.setReal(
            [refs[n] for n in ("v_rider", "delta_rider", "v_measured", "bank_angle", "yaw_rate_measured")],
            [v, d, vm, bank, r],
        )
        s.setInteger([refs["selected_class"]], [int(c)])
        s.doStep(k * case["dt"], case["dt"])
        reals = s.getReal([refs[f] for f in VECTORS["output_fields"][:4]])
        rows.append([*reals, float(s.getBoolean([refs["intervening"]])[0])])
    s.terminate()
    s.freeInstance()
    close(rows, case["outputs"], f"FMU: {case['name']}")


@pytest.mark.compiler
def test_invalid_parameters_fail_initialisation(controller_fmu):
    """Values outside their declared range are refused by the master's validation,
    naming the range; values each in range but inconsistent together are refused by the
    FMU's own initialisation, with its log line."""
    from cosim import ComponentSpec, FmuCallError, InvalidSystemError, SimulationSpec, SystemSpec, simulate

    def spec(parameters):
        return SystemSpec(
            [ComponentSpec("c", controller_fmu, parameters=parameters)], SimulationSpec(step=0.02, stop=0.1)
        )

    with pytest.raises(InvalidSystemError) as refused:
        simulate(
            spec({"llt_limit": 1.5, "closing_time": 0.0, "class_margin": 2147483647, "v_search_max": 1e12})
        )
    text = str(refused.value)
    assert "parameters.v_search_max: 1000000000000.0 is outside the variable's range [0.1, 100]" in text
    assert "parameters.llt_limit: 1.5 is outside the variable's range [0.001, 0.999]" in text
    assert "parameters.closing_time: 0.0 is outside" in text and "class_margin: 2147483647 is outside" in text
    with pytest.raises(FmuCallError) as info:
        simulate(spec({"llt_limit": 0.5, "steer_margin": 0.6, "v_search_max": 1.0, "min_speed": 2.0}))
    log = "\n".join(info.value.log)
    assert "steer_margin = 0.6: must be in [0, llt_limit)" in log
    assert "need v_search_max > min_speed > 0" in log


@pytest.mark.exudyn
def test_open_loop_rolls_over_and_the_closed_loop_does_not():
    open_run = run_scenario(load_scenario(ROOT / "scenarios" / "paper" / "fig06_rollover_high_grip.toml"))
    closed_run = run_scenario(load_scenario(ROOT / "scenarios" / "control" / "fig06_closed_loop.toml"))
    assert open_run.status is RunStatus.TERMINATED and bool(open_run["plant.rollover"][-1])
    assert closed_run.status is RunStatus.COMPLETED and not np.any(closed_run["plant.rollover"])
    assert np.abs(closed_run["plant.LLT"]).max() <= 0.9
    assert np.any(closed_run["controller.intervening"])
    # it gave up speed only while needed: at the end it still drives above 5 m/s
    assert closed_run["plant.speed"][-1] > 5.0


#: three of the ten in the default tier: straight, a slippery S-bend, a slow slide (tests/tiering.py)
DEFAULT_BENIGN = (
    "straight, high grip, 7 m/s",
    "gentle S-bend 4 m/s +-4 deg, slippery",
    "low-speed turn on very slippery ground, 3 m/s 8 deg",
)
BENIGN = __import__("tomllib").loads((ROOT / "scenarios" / "benign" / "indicator_cases.toml").read_text())[
    "case"
]


@pytest.mark.exudyn
@pytest.mark.parametrize("case", split(BENIGN, DEFAULT_BENIGN, lambda c: c["name"]))
def test_the_controller_does_not_intervene_on_benign_manoeuvres(case):
    steer = case["steering_deg"]
    doc = {
        "system": "plant+wsm+controller",
        "stop": float(max(case["speed"]["times"][-1], steer["times"][-1])),
        "ground": {"mu": case["mu"]},
        "inputs": {
            "speed": {"kind": "table", **case["speed"]},
            "steering": {"kind": "table", "unit": "deg", **steer},
        },
        "outputs": {"variables": ["controller.*", "plant.LLT"]},
    }
    r = run_scenario(doc)
    assert r.status is RunStatus.COMPLETED
    assert not np.any(r["controller.intervening"]), (
        f"intervened at t = {r['time'][np.argmax(r['controller.intervening'])]:.2f} s"
    )
