"""The WSM and the controller keep their own sample period whatever the master's step,
and the WSM and controller FMUs carry the four learnt vehicle sets (issue 26 §1).

Real FMUs through real FMPy (``fmpy.simulate_fmu`` and ``FMU2Slave``): the same input
signals at communication steps of 1, 5, 10 and 20 ms give the same outputs at the sample
instants, equal to atvsim's master stepping the device at its sample period (its
decimation); an output changes only at n*T + T; a step that does not divide T and a step
longer than T sample alike; FMU states and reset keep the sampler. ``vehicle_set`` = k
equals setting that set's parameters one by one; out of range it is refused, named.
The semantics: ``controllers/sampling.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers import sampling
from cosim.execution import simulate
from cosim.system import ComponentSpec, InputProfile, RecordSpec, SimulationSpec, SystemSpec
from fmus.catalog import standard_fmu
from fmus.wsm.build import vehicle_sets

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

T = sampling.SAMPLE_PERIOD
STEPS = (0.001, 0.005, 0.01, 0.02)
STOP = 3.0

#: a turn-in at rising speed: every input moves at every step
TIMES = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)
SIGNALS = {
    "wsm": {
        "v": (0.0, 3.0, 6.0, 8.0, 8.0, 7.0),
        "delta": (0.0, 0.0, 0.08, 0.2, 0.25, 0.1),
        "yaw_rate_measured": (0.0, 0.0, 0.35, 1.1, 1.5, 0.6),
        "bank_angle": (0.0, 0.01, 0.0, -0.02, 0.03, 0.0),
    },
    "controller": {
        "v_rider": (0.0, 4.0, 8.0, 10.0, 10.0, 9.0),
        "delta_rider": (0.0, 0.0, 0.1, 0.3, 0.35, 0.2),
        "v_measured": (0.0, 3.5, 7.0, 9.0, 9.0, 8.5),
        "bank_angle": (0.0, 0.0, 0.02, 0.0, -0.02, 0.0),
        "yaw_rate_measured": (0.0, 0.0, 0.5, 1.8, 2.2, 1.2),
    },
}
OUTPUTS = {
    "wsm": ["llt", "llt_predicted", "alarm", "selected_class", "C", "yaw_rate", "beta", "v_dot", "delta_dot"],
    "controller": ["v_cmd", "brake", "delta_cmd", "v_max", "intervening"],
}
#: the outputs that must move in the ride, so that a held output is a test
MOVING = {"wsm": "llt", "controller": "v_max"}


def _signals(device: str, constant: bool = False) -> np.ndarray:
    names = list(SIGNALS[device])
    rows = [
        (t, *(SIGNALS[device][n][min(i, 3) if constant else i] for n in names)) for i, t in enumerate(TIMES)
    ]
    if constant:  # the values of 1.5 s held throughout: a step's inputs are every sample's
        rows = [(t, *rows[3][1:]) for t, *_ in rows]
    return np.array(rows, dtype=[("time", float), *[(n, float) for n in names]])


def _fmpy(device: str, h: float, signals: np.ndarray, start: dict | None = None) -> np.ndarray:
    return fmpy.simulate_fmu(
        str(standard_fmu(device)),
        stop_time=STOP,
        output_interval=h,
        input=signals,
        output=OUTPUTS[device],
        start_values=start or {},
    )


def _atvsim(device: str, signals: np.ndarray, base: float = 0.001) -> dict[str, np.ndarray]:
    """atvsim's master: the device stepped at T over a base step of 1 ms (decimation 20)."""
    spec = SystemSpec(
        [ComponentSpec(device, str(standard_fmu(device)), step=T, parameters={"sample_period": T})],
        SimulationSpec(step=base, stop=STOP),
        inputs=[
            InputProfile(f"{device}.{n}", tuple(signals["time"]), tuple(signals[n]))
            for n in signals.dtype.names[1:]
        ],
        record=RecordSpec(tuple(f"{device}.{n}" for n in OUTPUTS[device]), interval=T),
    )
    r = simulate(spec)
    return {"time": r["time"], **{n: r[f"{device}.{n}"] for n in OUTPUTS[device]}}


def _at_instants(run, names: list[str], times: np.ndarray) -> np.ndarray:
    """The ``names`` of ``run`` (FMPy's structured array or atvsim's result) in its rows at
    ``times`` (found to 1e-9 s)."""
    index = [int(np.argmin(np.abs(run["time"] - t))) for t in times]
    assert np.allclose(run["time"][index], times, rtol=0, atol=1e-9)
    return np.array([[float(run[n][i]) for n in names] for i in index])


@pytest.mark.compiler
@pytest.mark.parametrize("device", ["wsm", "controller"])
def test_any_step_gives_the_same_samples_as_atvsims_decimation(device):
    signals = _signals(device)
    instants = np.arange(0, round(STOP / T) + 1) * T
    names = OUTPUTS[device]
    ours = _at_instants(_atvsim(device, signals), names, instants)
    moving = ours[:, OUTPUTS[device].index(MOVING[device])]
    assert np.ptp(moving) > 0.05 and len(np.unique(moving)) > 50  # the ride moves it
    for h in STEPS:
        theirs = _at_instants(_fmpy(device, h, signals), names, instants)
        np.testing.assert_allclose(theirs, ours, rtol=1e-12, atol=1e-12, err_msg=f"{device} at h = {h}")


@pytest.mark.compiler
@pytest.mark.parametrize("device", ["wsm", "controller"])
@pytest.mark.parametrize("h", [0.007, 0.04, 0.05])
def test_a_step_that_does_not_divide_t_or_is_longer_takes_the_samples_due(device, h):
    """Under inputs held constant, a step of 7 ms (not dividing T) or of 40 and 50 ms (two
    and two and a half samples per step) shows at each of its ends the last sample shown by
    then: sample n's outputs from the first end at or after (n + 1)*T."""
    signals = _signals(device, constant=True)
    ref = _fmpy(device, T, signals)  # one sample per step: row n + 1 shows sample n
    run = _fmpy(device, h, signals)
    names = OUTPUTS[device]
    assert np.ptp(ref[MOVING[device]]) > 0.01
    for row in run[1:]:
        n = sampling.shown_at(0.0, T, row["time"])
        expected = ref[n + 1] if n is not None else ref[0]
        assert [row[k] for k in names] == [expected[k] for k in names], (h, row["time"], n)


@pytest.mark.compiler
def test_an_output_changes_only_one_period_after_its_sample():
    """Stepping at 1 ms with inputs that change at every step: each output changes only at
    the ends n*T + T, and there at almost every one (the hold and the one-sample delay)."""
    signals = _signals("wsm")
    run = _fmpy("wsm", 0.001, signals)
    changed = np.zeros(len(run) - 1, dtype=bool)
    for n in OUTPUTS["wsm"]:
        changed |= np.diff(run[n].astype(float)) != 0
    times = run["time"][1:][changed]
    periods = times / T
    assert np.allclose(periods, np.round(periods), rtol=0, atol=1e-6), times[:10]
    assert times.min() >= T - 1e-9  # the first sample, taken at 0, is shown at T
    assert len(times) >= 0.9 * STOP / T


def _slave(device: str) -> tuple[FMU2Slave, dict]:
    path = str(standard_fmu(device))
    md = read_model_description(path)
    s = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=device,
    )
    s.instantiate()
    return s, {v.name: v.valueReference for v in md.modelVariables}


def _wsm_steps(s: FMU2Slave, refs: dict, k0: int, k1: int, h: float) -> list[float]:
    out = []
    for k in range(k0, k1):
        t = k * h
        s.setReal([refs["v"], refs["delta"]], [5.0 + t, 0.1 * t])
        s.doStep(t, h)
        out.append(s.getReal([refs["llt"]])[0])
    return out


@pytest.mark.compiler
def test_fmu_state_and_reset_keep_the_sampler():
    """A state saved between a sample and its showing restores the pending sample and the
    counter; after fmi2Reset the run starts again from sample 0."""
    s, refs = _slave("wsm")
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        h = 0.001
        first = _wsm_steps(s, refs, 0, 205, h)  # 5 ms into the 11th period: a sample pending
        state = s.getFMUstate()
        on = _wsm_steps(s, refs, 205, 400, h)
        s.setFMUstate(state)
        assert _wsm_steps(s, refs, 205, 400, h) == on
        s.freeFMUstate(state)
        s.reset()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        assert _wsm_steps(s, refs, 0, 400, h) == first + on
        assert len(set(on)) > 5
    finally:
        s.terminate()
        s.freeInstance()


# ------------------------------------------------------------------ vehicle sets


@pytest.mark.compiler
@pytest.mark.parametrize("device", ["wsm", "controller"])
def test_vehicle_set_k_equals_its_parameters_set_one_by_one(device):
    signals = _signals(device)
    runs = {}
    for k, (name, values) in enumerate(vehicle_sets(), start=1):
        chosen = _fmpy(device, T, signals, {"vehicle_set": k})
        one_by_one = _fmpy(device, T, signals, values)
        for n in OUTPUTS[device]:
            assert np.array_equal(chosen[n], one_by_one[n]), (device, name, n)
        runs[name] = chosen[MOVING[device]]
    default = _fmpy(device, T, signals)[MOVING[device]]
    assert np.array_equal(runs["ISM_nopilot"], default)  # the defaults are the ISM without pilot's
    assert not np.array_equal(runs["SISM_pilot"], default)  # another vehicle, another result


def test_the_four_sets_differ_only_in_what_vehicle_set_replaces():
    """The learnt files' indicator settings are one and the same (vehicle_set replaces the
    vehicle and the classes only, docs/exchange.md), and their vehicles differ."""
    from controllers.indicator import load_params
    from fmus.wsm.build import VEHICLE_DIR

    params = [load_params(VEHICLE_DIR / f"{name}.json") for name in sampling.VEHICLE_SETS]
    settings = [{k: v for k, v in vars(p).items() if k not in ("vehicle", "classes")} for p in params]
    assert all(s == settings[0] for s in settings)
    assert len({p.vehicle for p in params}) == 4


@pytest.mark.compiler
@pytest.mark.parametrize("device", ["wsm", "controller"])
@pytest.mark.parametrize(("name", "value", "needle"), [
    ("vehicle_set", 5, "vehicle_set = 5: must be an integer in [0, 4]"),
    ("vehicle_set", -1, "vehicle_set = -1: must be an integer in [0, 4]"),
    ("sample_period", 0.0, "sample_period = 0: must be in [0.0001, 1] s"),
])  # fmt: skip
def test_an_out_of_range_value_is_refused_naming_the_range(device, name, value, needle):
    log: list[str] = []
    with pytest.raises(FMICallException):
        fmpy.simulate_fmu(
            str(standard_fmu(device)),
            stop_time=0.1,
            start_values={name: value},
            validate=False,  # FMPy's own check would refuse it first; the FMU's is tested
            logger=lambda *args: log.append(args[-1].decode() if isinstance(args[-1], bytes) else args[-1]),
        )
    assert any(needle in m for m in log), log


# ------------------------------------------------------------------ atvsim's systems


def test_a_scenarios_step_sets_sample_period_and_a_given_one_is_refused():
    from atvsim.scenario import parse_scenario, sample_period
    from cosim.errors import InvalidSystemError

    doc = {"stop": 1.0, "system": "plant+wsm+controller", "step": 0.005, "wsm": {"step": 0.04}}
    scenario = parse_scenario(doc)
    assert sample_period(scenario, "wsm") == 8 * 0.005 and sample_period(scenario, "controller") == 2 * 0.005
    with pytest.raises(InvalidSystemError) as err:
        parse_scenario({**doc, "wsm": {"parameters": {"sample_period": 0.04}}})
    assert "wsm.parameters.sample_period" in str(err.value) and "set [wsm] step" in str(err.value)
    with pytest.raises(InvalidSystemError) as err:
        parse_scenario({**doc, "controller": {"step": 2.0}})
    assert "controller.step" in str(err.value) and "[0.0001, 1] s" in str(err.value)


@pytest.mark.compiler
def test_the_standard_systems_and_their_ssp_archives_carry_sample_period(tmp_path):
    """What a plain master (FMPy's ``simulate_ssp``, libcosim) stepping every FMU at the
    base step needs: the devices' sample_period among the archive's parameters."""
    from atvsim.scenario import parse_scenario, scenario_system
    from cosim.ssp import system_parameters

    doc = {"stop": 1.0, "system": "plant+wsm+controller", "step": 0.005, "wsm": {"step": 0.04}}
    spec = scenario_system(parse_scenario(doc))
    steps = {c.name: c.step for c in spec.components}
    assert steps["wsm"] == 0.04 and steps["controller"] == 2 * 0.005
    values = system_parameters(spec)
    assert values["wsm.sample_period"] == 8 * 0.005 and values["controller.sample_period"] == 2 * 0.005
