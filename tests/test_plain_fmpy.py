"""Partners' plain calls (issue 26 §1): every standard FMU through ``fmpy.simulate_fmu`` with
its defaults and with communication steps of 1, 5, 10 and 20 ms, none failing; the plant,
whose internal step is 2 ms, takes a step that is not a multiple of it (5 ms: two and a
half of its steps) as n equal internal steps ending on the communication point, and its
results agree across the steps and with atvsim's own master. Real FMPy, real FMUs."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.catalog import REGISTRY, standard_fmu

fmpy = pytest.importorskip("fmpy")

STEPS = (0.001, 0.005, 0.01, 0.02)
DEVICES = [n for n in REGISTRY if n != "plant"]


@pytest.mark.compiler
@pytest.mark.parametrize("name", DEVICES)
def test_each_native_fmu_runs_in_fmpy_with_its_defaults_and_any_step(name):
    fmu = str(standard_fmu(name))
    plain = fmpy.simulate_fmu(fmu)  # nothing given: its defaults
    assert len(plain) > 1 and all(np.all(np.isfinite(plain[c])) for c in plain.dtype.names)
    for h in STEPS:
        r = fmpy.simulate_fmu(fmu, stop_time=2.0, output_interval=h)
        assert r["time"][-1] == pytest.approx(2.0) and len(r) == round(2.0 / h) + 1, (name, h)


#: the ride: 3 m/s in 1 s, then 0.1 rad of steering from 1 s to 2 s, held to 4 s
RIDE = np.array(
    [(0.0, 0.0, 0.0), (1.0, 3.0, 0.0), (2.0, 3.0, 0.1), (4.0, 3.0, 0.1)],
    dtype=[("time", float), ("speed_ref", float), ("steering", float)],
)
OUTPUTS = ["speed", "LLT", "yaw_rate"]
#: the largest difference against the 1 ms run, per 10 ms of communication step: the inputs
#: and the driver are sampled once per step (measured 2026-12-20: at 20 ms, 0.013 m/s,
#: 0.0049 of LLT, 0.0044 rad/s)
PER_10_MS = {"speed": 0.01, "LLT": 0.004, "yaw_rate": 0.004}


@pytest.mark.exudyn
def test_the_plant_takes_any_step_in_fmpy_and_agrees_across_steps_and_with_atvsim(tmp_path):
    from cosim.execution import simulate
    from cosim.system import ComponentSpec, InputProfile, RecordSpec, SimulationSpec, SystemSpec

    fmu = standard_fmu("plant")
    plain = fmpy.simulate_fmu(str(fmu))  # its defaults: at rest
    assert np.all(np.abs(plain["speed"]) < 1e-3)
    runs = {
        h: fmpy.simulate_fmu(str(fmu), stop_time=4.0, output_interval=h, input=RIDE, output=OUTPUTS)
        for h in STEPS
    }
    ref = runs[0.001]
    for h, r in runs.items():
        assert r["time"][-1] == pytest.approx(4.0) and len(r) == round(4.0 / h) + 1, h
        for k in OUTPUTS:
            error = float(np.max(np.abs(np.interp(ref["time"], r["time"], r[k]) - ref[k])))
            assert error <= PER_10_MS[k] * max(h, 0.01) / 0.01, (h, k, error)
    assert runs[0.01]["yaw_rate"][-1] > 0.1  # it turned
    spec = SystemSpec(
        [ComponentSpec("plant", str(fmu))],
        SimulationSpec(step=0.01, stop=4.0),
        inputs=[
            InputProfile(f"plant.{n}", tuple(RIDE["time"]), tuple(RIDE[n])) for n in ("speed_ref", "steering")
        ],
        record=RecordSpec(tuple(f"plant.{k}" for k in OUTPUTS)),
    )
    ours = simulate(spec, tmp_path)
    for k in OUTPUTS:  # the same FMU, the same inputs at the same points: the same run
        assert np.max(np.abs(ours[f"plant.{k}"] - runs[0.01][k])) < 1e-9, k


@pytest.mark.exudyn
def test_every_plant_variable_says_what_it_is_and_the_fmu_has_a_default_experiment():
    from fmpy import read_model_description

    md = read_model_description(str(standard_fmu("plant")))
    assert [v.name for v in md.modelVariables if not v.description] == []
    by_name = {v.name: v for v in md.modelVariables}
    assert "> 0 loads the right" in by_name["LLT"].description  # its sign convention
    assert "> 0 turns left" in by_name["steering"].description
    assert (by_name["LLT"].min, by_name["LLT"].max) == ("-1.0", "1.0")
    assert (by_name["brake"].min, by_name["brake"].max) == ("0.0", "1.0")
    d = md.defaultExperiment
    assert (d.startTime, d.stopTime, d.stepSize) == ("0.0", "10.0", "0.01")


@pytest.mark.compiler
@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
def test_every_variable_of_every_standard_fmu_says_what_it_is(fmi_version):
    """Issue 26 §1: every variable of every FMU has a description and every Real a unit,
    and every FMU a DefaultExperiment, in both FMI versions."""
    from fmpy import read_model_description

    from fmus.catalog import STANDARD, standard_fmu

    for name in STANDARD:
        md = read_model_description(str(standard_fmu(name, fmi_version)))
        assert md.defaultExperiment is not None and md.defaultExperiment.stepSize, name
        assert [v.name for v in md.modelVariables if not v.description] == [], name
        reals = [v for v in md.modelVariables if v.type in ("Real", "Float64") and v.name != "time"]
        assert [v.name for v in reals if not v.unit] == [], name
