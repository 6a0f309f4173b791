"""The WSM and controller FMUs in their FMI 3.0 variant (fmus/c/common/fmi3_cs.c, the same
model code as FMI 2.0): each validates, reproduces the shared test vectors through FMPy's
own FMU3Slave (rtol 1e-9, the vectors' tolerance), and runs in one system with the FMI 2.0
plant under our master with results bit for bit equal to the all-FMI 2.0 system."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from atvsim.scenario import load_scenario, scenario_system
from cosim import simulate
from fmus.controller.build import build_controller_fmu
from fmus.wsm.build import build_wsm_fmu

pytestmark = [pytest.mark.compiler, pytest.mark.exudyn]

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parents[1]
WSM = json.loads((DATA / "wsm_vectors.json").read_text())
CTL = json.loads((DATA / "controller_vectors.json").read_text())


def close(actual, expected, what):
    np.testing.assert_allclose(
        np.asarray(actual, float), np.asarray(expected, float), rtol=1e-9, atol=1e-12, err_msg=what
    )


@pytest.fixture(scope="module")
def fmi3(tmp_path_factory):
    dest = tmp_path_factory.mktemp("fmi3")
    return {
        "wsm": build_wsm_fmu(dest, DATA / WSM["parameters"], fmi_version="3.0"),
        "controller": build_controller_fmu(dest, DATA / CTL["parameters"], fmi_version="3.0"),
    }


class Slave:
    """FMPy's FMU3Slave with variables by name."""

    def __init__(self, fmu: Path, identifier: str, start: dict | None = None):
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0"
        self.vars = {v.name: v for v in md.modelVariables}
        self.s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=identifier,
                           instanceName="x")  # fmt: skip
        self.s.instantiate()
        for name, value in (start or {}).items():  # parameters, before initialization
            self.set(name, value)
        self.s.enterInitializationMode(startTime=0.0)
        self.s.exitInitializationMode()

    def set(self, name, value):
        v = self.vars[name]
        fn = {"Float64": self.s.setFloat64, "Int32": self.s.setInt32, "Boolean": self.s.setBoolean}[v.type]
        fn([v.valueReference], [value])

    def get(self, name) -> float:
        v = self.vars[name]
        fn = {"Float64": self.s.getFloat64, "Int32": self.s.getInt32, "Boolean": self.s.getBoolean}[v.type]
        return float(fn([v.valueReference])[0])

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


@pytest.mark.parametrize("name", ["wsm", "controller"])
def test_fmi3_variant_validates(fmi3, name):
    assert validate_fmu(str(fmi3[name])) == []


@pytest.mark.parametrize("case", WSM["indicator"], ids=lambda c: c["name"])
def test_fmi3_wsm_reproduces_the_shared_vectors(fmi3, case):
    start = {"sample_period": case["dt"], **case.get("vehicle", {})}  # one sample per step
    s, rows, dt = Slave(fmi3["wsm"], "atvsim_wsm", start), [], case["dt"]
    names = {"selected": "selected_class"}
    for k, u in enumerate(case["inputs"]):
        for n, x in zip(WSM["input_fields"], u, strict=True):
            s.set(n, x)
        s.s.doStep(k * dt, dt)
        rows.append([s.get(names.get(f, f)) for f in WSM["output_fields"]])
    s.close()
    close(rows, case["outputs"], f"FMI 3.0 WSM: {case['name']}")


@pytest.mark.parametrize("case", CTL["cases"], ids=lambda c: c["name"])
def test_fmi3_controller_reproduces_the_shared_vectors(fmi3, case):
    s, rows, dt = Slave(fmi3["controller"], "atvsim_controller"), [], case["dt"]
    for k, (v, d, vm, c, bank, r) in enumerate(case["inputs"]):
        s.set("v_rider", v), s.set("delta_rider", d), s.set("v_measured", vm), s.set("selected_class", int(c))
        s.set("bank_angle", bank), s.set("yaw_rate_measured", r)
        s.s.doStep(k * dt, dt)
        rows.append([s.get(f) for f in CTL["output_fields"]])
    s.close()
    close(rows, case["outputs"], f"FMI 3.0 controller: {case['name']}")


def test_fmi3_indicator_and_controller_with_the_fmi2_plant(fmi3, tmp_path):
    """Fig. 6 closed loop: FMI 3.0 WSM and controller next to the FMI 2.0 plant, sensors and
    estimator."""
    doc = load_scenario(ROOT / "scenarios/control/fig06_closed_loop.toml")
    spec2 = scenario_system(doc)
    wsm_params = read_model_description(str(fmi3["wsm"]))  # same variables, other FMI version
    assert {v.name for v in wsm_params.modelVariables} - {"time"} == {
        v.name
        for v in read_model_description(
            str(next(c.fmu for c in spec2.components if c.name == "wsm"))
        ).modelVariables
    }
    comps = [dataclasses.replace(c, fmu=fmi3[c.name]) if c.name in fmi3 else c for c in spec2.components]
    spec3 = dataclasses.replace(spec2, components=comps)
    r2, r3 = simulate(spec2), simulate(spec3)
    assert r2.steps == r3.steps == 2000 and r3.status.value == "completed"  # no rollover
    for n in r2.data:
        np.testing.assert_array_equal(r2[n], r3[n], err_msg=n)
    assert np.max(np.abs(r3["wsm.llt_predicted"])) > 0.5  # the indicator saw the hazard
    assert np.any(r3["controller.intervening"])  # and the controller acted
