"""SSP 1.0 export and import (cosim/ssp.py): our three standard systems round-trip
TOML -> SSP -> run with identical results; the SSD validates against the SSP 1.0 schema
and FMPy's SSP reader reads it; FMPy's own SSP simulation of the exported Fig. 6 archive,
driven by its signal-table component, rolls over at atvsim's time to within one step; a
partner-style SSP (no atvsim annotation, an .ssv parameter file, a linear
transformation) runs; bad SSP files are clear errors."""

from __future__ import annotations

import dataclasses
import io
import json
import subprocess
import sys
import zipfile
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, read_ssd, read_ssv

from atvsim.scenario import load_scenario, scenario_system
from cosim import (
    ComponentSpec,
    Connection,
    CouplingScheme,
    InputProfile,
    Interpolation,
    InvalidSystemError,
    RecordSpec,
    RunStatus,
    SimulationSpec,
    SystemFileError,
    SystemSpec,
    simulate,
)
from cosim.manipulators import ProfileDriver
from cosim.ssp import PARAMETERS_SSV, export_ssp, load_ssp
from fmus.signals import build_signals_fmu

ROOT = Path(__file__).resolve().parents[1]
STANDARD = {
    "plant": "scenarios/paper/fig06_rollover_high_grip.toml",
    "plant+wsm": "scenarios/paper/fig14_indicator_slippery.toml",
    "plant+wsm+controller": "scenarios/control/fig06_closed_loop.toml",
}


def _spec(path, stop=2.0):
    return scenario_system(replace(load_scenario(ROOT / path), stop=stop))


@pytest.mark.exudyn
@pytest.mark.parametrize("system", list(STANDARD))
def test_standard_system_round_trips_with_identical_results(system, tmp_path):
    spec = _spec(STANDARD[system])
    devices = {"sensors", "estimator"} if system != "plant" else set()  # between the plant and the devices
    assert {c.name for c in spec.components} == set(system.split("+")) | devices
    back = load_ssp(export_ssp(spec, tmp_path / "x.ssp", signals=build_signals_fmu))
    # the signal-table component is for other tools: atvsim replays the profiles themselves
    for a, b in zip(spec.components, back.components, strict=True):
        assert dataclasses.replace(a, fmu="") == dataclasses.replace(b, fmu="")
    assert list(spec.connections) == list(back.connections)
    assert spec.simulation == back.simulation and spec.record == back.record
    assert list(spec.inputs) == list(back.inputs)
    r1, r2 = simulate(spec), simulate(back)
    assert r1.steps == r2.steps == 200
    names = list(r1.data)
    assert len(names) > 3
    for n in names:
        np.testing.assert_array_equal(r1[n], r2[n], err_msg=n)


@pytest.mark.exudyn
def test_exported_ssd_is_read_by_fmpy(tmp_path):
    spec = _spec(STANDARD["plant+wsm+controller"], stop=0.1)
    ssp = export_ssp(spec, tmp_path / "closed.ssp", signals=build_signals_fmu)
    ssd = read_ssd(str(ssp), validate=True)  # validates against the SSP 1.0 schema
    elements = ["plant", "sensors", "estimator", "wsm", "controller", "inputs"]
    assert [c.name for c in ssd.system.elements] == elements
    assert len(ssd.system.connections) == len(spec.connections) + len(spec.inputs)
    with zipfile.ZipFile(ssp) as zf:
        members = set(zf.namelist())
    fmus = ("plant", "sensors", "estimator", "wsm", "controller", "signals")
    assert {f"resources/atvsim_{n}.fmu" for n in fmus} <= members
    # the sensors' preset travels as their parameters: the ideal grade of the scenario
    sensors = {
        p.name: p.value
        for p in read_ssv(str(ssp), PARAMETERS_SSV).parameters
        if p.name.startswith("sensors.")
    }
    assert (
        float(sensors["sensors.gyro_rate"]) == 1000.0 and float(sensors["sensors.gyro_noise_density"]) == 0.0
    )
    plant = ssd.system.elements[0]
    names = {
        p.name: p.value for b in plant.parameterBindings for s in b.parameterValues for p in s.parameters
    }
    assert float(names["mu"]) == spec.components[0].parameters["mu"]
    # the same values, qualified, in one parameter set for the whole system
    qualified = {p.name: p.value for p in read_ssv(str(ssp), PARAMETERS_SSV).parameters}
    assert float(qualified["plant.mu"]) == spec.components[0].parameters["mu"]
    # an input nothing drives has no connector (FMPy would set it to 0 every step)
    driven = {c.target for c in spec.connections} | {p.target for p in spec.inputs}
    inputs = {f"plant.{c.name}" for c in plant.connectors if c.kind == "input"}
    assert inputs and inputs <= driven


@pytest.mark.compiler
def test_signal_table_fmu_plays_profiles_as_the_master_does(tmp_path):
    """The signal-table FMU alone in our master: each output equals the master's own
    profile evaluation at every communication point, linear and previous, before the
    first and after the last point (1e-12: the FMU's t + h against the master's t0 + k h)."""
    profiles = [
        InputProfile("a.x", (1.0, 3.0, 7.5), (2.0, -1.0, 7.0)),
        InputProfile("a.mode", (0.0, 1.0, 1.0, 2.5), (1.0, 2.0, 5.0, 3.0), Interpolation.PREVIOUS),
        InputProfile("b.y", (0.0,), (4.0,)),
    ]
    fmu = build_signals_fmu(profiles, tmp_path, {"a.x": "m/s"})
    r = simulate(SystemSpec([ComponentSpec("sig", fmu)], SimulationSpec(step=0.01, stop=9.0)))
    assert r.status is RunStatus.COMPLETED
    for profile in profiles:
        expected = [ProfileDriver(profile).value(t) for t in r["time"]]
        np.testing.assert_allclose(r[f"sig.{profile.target}"], expected, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="no input profiles"):
        build_signals_fmu([], tmp_path)


@pytest.mark.exudyn
def test_fmpy_replays_the_exported_fig06_archive(tmp_path):
    """FMPy's own SSP simulation of the exported Fig. 6 archive rolls the ISM over at the
    time ``atvsim run`` finds, to within one step. FMPy knows nothing of atvsim's
    annotation: the signal-table component drives the speed and the steering, and the
    archive's system-wide parameter set gives the plant its parameters. The plant's
    request to stop at rollover (a Discard) makes FMPy's runner raise, so it is asked
    not to stop, and the rollover is read from its results."""
    ssp = tmp_path / "fig06.ssp"
    out = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "export-ssp", STANDARD["plant"], "-o", str(ssp)],
        capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    ours = simulate(load_ssp(ssp))
    assert ours.status is RunStatus.TERMINATED and 14.0 < ours.end_time < 15.5, ours.reason
    h = 0.01
    parameters = read_ssv(str(ssp), PARAMETERS_SSV)
    for par in parameters.parameters:  # FMPy 0.3 sets a Boolean from its text: "false" would be True
        if par.type == "Boolean":
            par.value = par.value in ("true", "1")
    parameters.parameters.append(Parameter(name="plant.stop_on_rollover", type="Boolean", value=False))
    theirs = simulate_ssp(str(ssp), stop_time=15.5, step_size=h, parameter_set=parameters)
    rolled = np.flatnonzero(theirs["plant.rollover"])
    assert rolled.size, f"FMPy's run did not roll over (max |LLT| {np.max(np.abs(theirs['plant.LLT'])):.3f})"
    # FMPy's row at time t holds the outputs after the step from t to t + h
    t_fmpy = theirs["time"][rolled[0]] + h
    assert abs(t_fmpy - ours.end_time) <= h + 1e-9, (t_fmpy, ours.end_time)


#: Fig. 14 in FMPy's plain simulate_ssp against atvsim's run of the scenario: the plant's
#: LLT and the WSM's predicted LLT (docs/exchange.md, "Plain FMPy"); FMPy couples Jacobi
#: (each FMU reads the others' outputs of the previous point: a step's delay per link of
#: plant -> sensors -> estimator -> WSM) where atvsim's standard systems couple
#: Gauss-Seidel. Measured 2026-12-20, the WSM sampling at its own 20 ms: 1.8e-4 and 7.3e-3.
PLAIN_FMPY_TOLERANCE = {"plant.LLT": 0.002, "wsm.llt_predicted": 0.015}
#: the first alarm within one WSM sample and one step per Jacobi link [s] (measured 0.02)
PLAIN_FMPY_ALARM = 0.03


@pytest.mark.exudyn
def test_plain_fmpy_simulate_ssp_reproduces_the_scenario(tmp_path):
    """``simulate_ssp(archive, stop_time, step_size)`` called plainly, with no parameter
    set: the exported FMUs carry their components' parameters as start values, so FMPy
    runs the scenario's vehicle, ground, sensors and learnt WSM parameters. Fig. 14 to
    10 s: the alarm (at 9.70 s in atvsim) falls inside."""
    ssp, stop, h = tmp_path / "fig14.ssp", 10.0, 0.01
    out = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "export-ssp", STANDARD["plant+wsm"], "-o", str(ssp)],
        capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    spec = _spec(STANDARD["plant+wsm"], stop=stop)
    with zipfile.ZipFile(ssp) as archive:  # the WSM's learnt parameters are its defaults
        wsm_fmu = zipfile.ZipFile(io.BytesIO(archive.read("resources/wsm.fmu")))
        md = ET.fromstring(wsm_fmu.read("modelDescription.xml"))
    starts = {v.get("name"): v[0].get("start") for v in md.iter("ScalarVariable")}
    wsm = spec.component("wsm").parameters
    assert wsm and all(float(starts[k]) == pytest.approx(float(v), rel=1e-15) for k, v in wsm.items())
    theirs = simulate_ssp(str(ssp), stop_time=stop, step_size=h)
    ours = simulate(spec)
    t = theirs["time"] + h  # FMPy's row at t holds the outputs after the step from t to t + h
    keep = t <= ours["time"][-1] + 1e-9
    for name, tol in PLAIN_FMPY_TOLERANCE.items():
        diff = np.abs(theirs[name][keep] - np.interp(t[keep], ours["time"], ours[name]))
        assert diff.max() <= tol, f"{name}: {diff.max():.3g} at t = {t[keep][diff.argmax()]:.2f} s"
    first = lambda time, alarm: time[np.flatnonzero(alarm)[0]]  # noqa: E731
    late = first(t, theirs["wsm.alarm"]) - first(ours["time"], ours["wsm.alarm"])
    assert abs(late) <= PLAIN_FMPY_ALARM + 1e-9, late


SSD_PARTNER = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="loop">
 <ssd:System name="loop">
  <ssd:Elements>
   <ssd:Component name="integ" source="resources/integrator.fmu">
    <ssd:Connectors><ssd:Connector name="u" kind="input"/><ssd:Connector name="y" kind="output"/>
     <ssd:Connector name="x0" kind="parameter"/></ssd:Connectors>
    <ssd:ParameterBindings><ssd:ParameterBinding source="resources/integ.ssv"/></ssd:ParameterBindings>
   </ssd:Component>
   <ssd:Component name="gain" source="resources/gain.fmu">
    <ssd:Connectors><ssd:Connector name="u" kind="input"/><ssd:Connector name="y" kind="output"/>
     <ssd:Connector name="k" kind="parameter"/></ssd:Connectors>
    <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
     <ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0"
       name="p"><ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="-0.5"/></ssv:Parameter>
     </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
   </ssd:Component>
  </ssd:Elements>
  <ssd:Connections>
   <ssd:Connection startElement="integ" startConnector="y" endElement="gain" endConnector="u">
    <ssc:LinearTransformation factor="2.0" offset="0.0"/></ssd:Connection>
   <ssd:Connection startElement="gain" startConnector="y" endElement="integ" endConnector="u"/>
  </ssd:Connections>
 </ssd:System>
 <ssd:DefaultExperiment startTime="0" stopTime="2"/>
</ssd:SystemStructureDescription>
"""
SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
  version="1.0" name="i">
 <ssv:Parameters><ssv:Parameter name="x0"><ssv:Real value="1.0"/></ssv:Parameter></ssv:Parameters>
</ssv:ParameterSet>
"""


def _partner_ssp(fmus, path, ssd=SSD_PARTNER):
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.writestr("resources/integ.ssv", SSV)
        zf.write(fmus["integrator"], "resources/integrator.fmu")
        zf.write(fmus["gain"], "resources/gain.fmu")
    return path


def test_partner_ssp_with_ssv_and_linear_transformation(fmus, tmp_path):
    ssp = _partner_ssp(fmus, tmp_path / "loop.ssp")
    with pytest.raises(InvalidSystemError, match=r"communication step: the archive gives none"):
        load_ssp(ssp)
    spec = load_ssp(ssp, step=0.001)
    # another tool's archive: the run is told what was chosen, and from where
    (note,) = spec.notes
    assert "loop.ssp: coupling jacobi, the archive names no algorithm" in note
    assert "step 0.001 s from step= (CLI: --step); stop time 2 s from ssd:DefaultExperiment stopTime" in note
    assert spec.components[0].parameters == {"x0": 1.0} and spec.components[1].parameters == {"k": -0.5}
    assert spec.connections[0].gain == 2.0
    r = simulate(spec)
    same = SystemSpec(
        [
            ComponentSpec("integ", fmus["integrator"], {"x0": 1.0}),
            ComponentSpec("gain", fmus["gain"], {"k": -0.5}),
        ],
        SimulationSpec(step=0.001, stop=2.0),
        [Connection("integ.y", "gain.u", gain=2.0, offset=0.0), Connection("gain.y", "integ.u")],
        record=RecordSpec(),
    )
    ref = simulate(same)
    np.testing.assert_array_equal(r["integ.y"], ref["integ.y"])
    # an unpacked SSP: the .ssd file with its resources beside it
    unpacked = tmp_path / "unpacked"
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(unpacked)
    from_ssd = simulate(load_ssp(unpacked / "SystemStructure.ssd", step=0.001))
    np.testing.assert_array_equal(from_ssd["integ.y"], ref["integ.y"])
    # dx/dt = k * 2 * x = -x: x(2) = exp(-2), to the explicit scheme's first-order error
    assert r["integ.y"][-1] == pytest.approx(np.exp(-2.0), rel=5e-3)


def test_bad_ssp_files_are_clear_errors(fmus, tmp_path):
    bad_schema = _partner_ssp(
        fmus, tmp_path / "a.ssp", SSD_PARTNER.replace('kind="input"', 'kind="sideways"', 1)
    )
    schema_error = r"(?s)a\.ssp: not valid against the SSP 1.0 schema.*line 7.*'sideways'"
    with pytest.raises(SystemFileError, match=schema_error):
        load_ssp(bad_schema, step=0.01)
    missing = _partner_ssp(
        fmus, tmp_path / "b.ssp", SSD_PARTNER.replace("resources/gain.fmu", "resources/nope.fmu")
    )
    with pytest.raises(
        InvalidSystemError, match=r"component 'gain': FMU 'resources/nope.fmu' is not in the SSP"
    ):
        load_ssp(missing, step=0.01)
    mapped = _partner_ssp(
        fmus, tmp_path / "m.ssp",
        SSD_PARTNER.replace('<ssd:ParameterBinding source="resources/integ.ssv"/>',
                            '<ssd:ParameterBinding source="resources/integ.ssv">'
                            '<ssd:ParameterMapping source="resources/map.ssm"/></ssd:ParameterBinding>'),
    )  # fmt: skip
    with pytest.raises(InvalidSystemError, match=r"component .integ.: parameter mappings \(\.ssm\) are not"):
        load_ssp(mapped, step=0.01)
    # every problem at once: a missing FMU, a mapping, no step and no stop time
    several = _partner_ssp(
        fmus, tmp_path / "e.ssp",
        SSD_PARTNER.replace("resources/gain.fmu", "resources/nope.fmu")
        .replace('<ssd:ParameterBinding source="resources/integ.ssv"/>',
                 '<ssd:ParameterBinding source="resources/integ.ssv">'
                 '<ssd:ParameterMapping source="resources/map.ssm"/></ssd:ParameterBinding>')
        .replace(' stopTime="2"', ""),
    )  # fmt: skip
    with pytest.raises(InvalidSystemError) as info:
        load_ssp(several)
    found = "\n".join(map(str, info.value.problems))
    assert len(info.value.problems) == 4, found
    for needle in ("nope.fmu", "parameter mappings", "communication step", "no stopTime"):
        assert needle in found, needle
    broken_ssv = tmp_path / "s.ssp"
    with zipfile.ZipFile(broken_ssv, "w") as zf:
        zf.writestr("SystemStructure.ssd", SSD_PARTNER)
        zf.writestr("resources/integ.ssv", "<broken")
        zf.write(fmus["integrator"], "resources/integrator.fmu")
        zf.write(fmus["gain"], "resources/gain.fmu")
    with pytest.raises(SystemFileError, match=r"s\.ssp: integ\.ssv is not well-formed XML"):
        load_ssp(broken_ssv, step=0.01)
    slipping = tmp_path / "z.ssp"
    with zipfile.ZipFile(slipping, "w") as zf:
        zf.writestr("SystemStructure.ssd", SSD_PARTNER)
        zf.writestr("../outside.txt", "x")
    escape = r"z\.ssp: .*escape the extraction folder \('\.\./outside\.txt'\)"
    with pytest.raises(SystemFileError, match=escape):
        load_ssp(slipping, step=0.01)
    assert not (tmp_path / "outside.txt").exists()
    (tmp_path / "c.ssp").write_text("not a zip")
    with pytest.raises(SystemFileError, match=r"c\.ssp: not an SSP archive"):
        load_ssp(tmp_path / "c.ssp")
    with pytest.raises(SystemFileError, match="no such SSP file"):
        load_ssp(tmp_path / "d.ssp")


@pytest.mark.exudyn
def test_cli_export_then_run(tmp_path):
    ssp = tmp_path / "fig06.ssp"
    cmd = [sys.executable, "-m", "atvsim.cli"]
    fig06 = "scenarios/paper/fig06_rollover_high_grip.toml"
    out = subprocess.run([*cmd, "export-ssp", fig06, "-o", str(ssp)],
                         capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert out.returncode == 0, out.stderr
    check = subprocess.run([*cmd, "validate", str(ssp)], capture_output=True, text=True, cwd=ROOT)
    assert check.returncode == 0 and check.stdout.strip().endswith("OK"), check.stderr
    run = subprocess.run([*cmd, "run", str(ssp), "-o", str(tmp_path / "out"), "--no-progress"],
                         capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert run.returncode == 0, run.stderr
    # Fig. 6: the ISM rolls over (paper: near 14 s); the plant requests termination
    assert run.stdout.startswith("terminated: termination requested by plant at t = 14."), run.stdout


#: libcosim's way of giving the step: an OSP FixedStepAlgorithm annotation in the
#: DefaultExperiment (its demo archive's), here with no stop time of the SSP's own
SSD_OSP = SSD_PARTNER.replace(
    ' <ssd:DefaultExperiment startTime="0" stopTime="2"/>',
    ' <ssd:DefaultExperiment startTime="0"><ssd:Annotations>'
    '<ssc:Annotation type="com.opensimulationplatform">'
    '<osp:SimulationInformation xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
    '<osp:FixedStepAlgorithm baseStepSize="1e-3"/></osp:SimulationInformation>'
    "</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>",
)


@pytest.mark.heavy
def test_another_tools_step_annotation_is_read_and_stop_and_algorithm_are_given(fmus, tmp_path):
    ssp = _partner_ssp(fmus, tmp_path / "osp.ssp", SSD_OSP)
    with pytest.raises(InvalidSystemError, match=r"no stopTime .*pass stop= \(CLI: --stop\)"):
        load_ssp(ssp)  # the step is found; the stop time is missing, and said so
    spec = load_ssp(ssp, stop=2.0)
    assert spec.simulation.step == 1e-3 and spec.simulation.stop == 2.0
    assert "coupling jacobi, as libcosim's fixed-step algorithm, which the archive's OSP" in spec.notes[0]
    assert spec.simulation.algorithm is CouplingScheme.JACOBI  # libcosim's fixed-step coupling
    r = simulate(spec)
    assert r["integ.y"][-1] == pytest.approx(np.exp(-2.0), rel=5e-3)
    gs = load_ssp(ssp, stop=2.0, algorithm="gauss-seidel")
    assert gs.simulation.algorithm is CouplingScheme.GAUSS_SEIDEL
    with pytest.raises(InvalidSystemError, match=r"--algorithm"):
        load_ssp(ssp, stop=2.0, algorithm="runge-kutta")
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "run", str(ssp), "--stop", "0.5", "-o", str(out),
         "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "summary.json").read_text())["end_time"] == pytest.approx(0.5)


def test_an_exported_fmus_start_values_are_checked():
    """The start values an export bakes into a native FMU (``fmus.ctable.with_starts``)
    are refused by name and type before anything is compiled."""
    from fmus.ctable import with_starts
    from fmus.wsm.build import MODEL, _default_starts

    base = _default_starts()
    assert with_starts(MODEL, base, {"threshold": 0.7})["threshold"] == 0.7
    with pytest.raises(ValueError, match="nope: the atvsim_wsm FMU has no parameter 'nope'"):
        with_starts(MODEL, base, {"nope": 1.0})
    with pytest.raises(ValueError, match=r"substeps: 1\.5 is not an Integer"):
        with_starts(MODEL, base, {"substeps": 1.5})
