"""Units by dimension, and finite parameters (issue 27 §4): a profile's or a file column's
unit must have the dimension of the input it drives, a file's time column is converted
to seconds (and refused when it is no time), and NaN or inf in any parameter (scenario,
system file, SSP inline or .ssv) is refused before the run, naming where."""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

from atvsim.scenario import parse_scenario, scenario_system
from cosim import ComponentSpec, RecordSpec, SimulationSpec, SystemSpec
from cosim.errors import InvalidSystemError
from cosim.ssp import load_ssp
from cosim.system import InputProfile, load_system
from cosim.validation import validate_system

from .test_ssp import SSD_PARTNER, SSV, _partner_ssp

ROOT = Path(__file__).resolve().parents[1]
FIG06 = ROOT / "scenarios" / "paper" / "fig06_rollover_high_grip.toml"


def _scenario(tmp_path: Path, csv: str, **profile) -> dict:
    """Fig. 6's scenario with its speed from the CSV ``csv``, as a file profile."""
    (tmp_path / "ride.csv").write_text(csv)
    doc = tomllib.loads(FIG06.read_text())
    doc["__source__"] = str(tmp_path / "s.toml")
    doc["inputs"]["speed"] = {"kind": "file", "path": "ride.csv", "column": "speed", **profile}
    return doc


def _problems(doc: dict) -> str:
    with pytest.raises(InvalidSystemError) as err:
        parse_scenario(doc)
    return str(err.value)


@pytest.mark.parametrize("unit", ["degC", "kg"])
def test_a_file_column_of_another_dimension_is_refused_naming_both(tmp_path, unit):
    # the probe: `speed [degC]` gave speed_ref 284.9 m/s, and [kg] was accepted
    msg = _problems(_scenario(tmp_path, f"time,speed [{unit}]\n0,10\n1,12\n"))
    assert "inputs.speed.column" in msg and "ride.csv" in msg
    assert f"column 'speed' is in {unit!r}" in msg and "plant.speed_ref is in 'm/s' (m.s-1)" in msg


@pytest.mark.compiler  # scenario_system names the standard FMUs: the plant's build compiles its shim
def test_a_file_column_of_the_inputs_dimension_is_converted(tmp_path):
    s = parse_scenario(_scenario(tmp_path, "time,speed [km/h]\n0,36\n1,72\n"))
    assert s.inputs["speed"].values == (10.0, 20.0)
    profile = next(p for p in scenario_system(s).inputs if p.target == "plant.speed_ref")
    assert profile.unit == "m/s"  # the values' unit, which the master checks against the plant's


@pytest.mark.parametrize("unit, factor", [("min", 60.0), ("ms", 1e-3), ("s", 1.0)])
def test_the_time_columns_unit_is_converted_to_seconds(tmp_path, unit, factor):
    s = parse_scenario(_scenario(tmp_path, f"time [{unit}],speed\n0,5\n2,6\n3,7\n"))
    assert s.inputs["speed"].times == (0.0, 2 * factor, 3 * factor)


@pytest.mark.parametrize("unit, why", [("furlong", "not a unit atvsim knows"), ("kg", "kg, not a time")])
def test_a_time_column_that_is_not_a_time_is_refused(tmp_path, unit, why):
    msg = _problems(_scenario(tmp_path, f"time [{unit}],speed\n0,5\n1,6\n"))
    assert (
        "inputs.speed.path" in msg
        and "ride.csv" in msg
        and f"the time column 'time' has the unit {unit!r}" in msg
    )
    assert why in msg and "'min'" in msg  # what would be valid


def test_a_table_profile_of_another_dimension_is_refused(tmp_path):
    doc = tomllib.loads(FIG06.read_text())
    doc["__source__"] = "fig06.toml"
    doc["inputs"]["steering"]["unit"] = "km/h"
    msg = _problems(doc)
    assert "inputs.steering.unit" in msg and "'km/h'" in msg and "'rad'" in msg


def _integrator_system(fmus, unit: str | None) -> SystemSpec:
    return SystemSpec(
        [ComponentSpec("i", fmus["integrator"])],
        SimulationSpec(step=0.1, stop=1.0),
        inputs=[InputProfile("i.u", (0.0, 1.0), (36.0, 72.0), unit=unit)],
        record=RecordSpec(("i.y",)),
    )


def test_the_master_refuses_a_profile_unit_of_another_dimension(fmus):
    # the integrator's u is in m/s
    with pytest.raises(InvalidSystemError, match=r"'degC' is K, but 'i.u' is in 'm/s', m.s-1"):
        validate_system(_integrator_system(fmus, "degC"))


def test_the_master_converts_a_profile_unit_of_the_targets_dimension(fmus):
    resolved = validate_system(_integrator_system(fmus, "km/h"))
    assert resolved.spec.inputs[0].values == (10.0, 20.0)
    same = validate_system(_integrator_system(fmus, "m/s"))
    assert same.spec.inputs[0].values == (36.0, 72.0)  # no conversion, the same bits


def test_a_system_files_input_gives_its_unit(fmus, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        f'[simulation]\nstep = 0.1\nstop = 1.0\n[components.i]\nfmu = "{fmus["integrator"].as_posix()}"\n'
        '[[inputs]]\ntarget = "i.u"\ntimes = [0.0]\nvalues = [1.0]\nunit = "kg"\n'
    )
    with pytest.raises(InvalidSystemError, match=r"inputs\[0\] 'i.u'.*'kg' is kg, but 'i.u' is in 'm/s'"):
        validate_system(load_system(path))


# ------------------------------------------------------------------ NaN and inf parameters


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_parameter_of_a_system_file_is_refused(fmus, tmp_path, value):
    path = tmp_path / "s.toml"
    path.write_text(
        f'[simulation]\nstep = 0.1\nstop = 1.0\n[components.g]\nfmu = "{fmus["gain"].as_posix()}"\n'
        f"parameters = {{ k = {value} }}\n"
    )
    with pytest.raises(
        InvalidSystemError, match=rf"s.toml: components.g.parameters.k: {value} is not a finite"
    ):
        load_system(path)


def test_validation_refuses_a_non_finite_parameter_whatever_built_the_system(fmus):
    spec = SystemSpec([ComponentSpec("g", fmus["gain"], {"k": math.nan})], SimulationSpec(step=0.1, stop=1.0))
    with pytest.raises(InvalidSystemError, match=r"component 'g', parameters.k: nan is not a finite number"):
        validate_system(spec)


@pytest.mark.parametrize("section", ["vehicle.parameters", "wsm.parameters"])
def test_a_non_finite_scenario_parameter_is_refused(section):
    doc = tomllib.loads(FIG06.read_text())
    doc["__source__"] = "fig06.toml"
    head, _ = section.split(".")
    name = "mass" if head == "vehicle" else "threshold"
    doc.setdefault(head, {}).setdefault("parameters", {})[name] = math.inf
    assert f"{section}.{name}: inf is not a finite number" in _problems(doc)


def _atvsim(*args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "atvsim.cli", *map(str, args)], capture_output=True, text=True, timeout=120
    )


INLINE_K = '<ssv:Real value="-0.5"/>'


@pytest.mark.heavy
@pytest.mark.parametrize(
    "value, what",
    [("NaN", "Real 'NaN' is not a finite number"), ("INF", "Real 'INF' is not a finite number")],
)
def test_an_inline_ssp_parameter_of_nan_is_refused_before_the_run(fmus, tmp_path, value, what):
    # the probe: an inline NaN ran to "completed", every result NaN, exit 0
    ssp = _partner_ssp(
        fmus, tmp_path / "n.ssp", SSD_PARTNER.replace(INLINE_K, f'<ssv:Real value="{value}"/>')
    )
    p = _atvsim("run", ssp, "--step", "0.01", "-o", tmp_path / "out", "--no-progress")
    assert p.returncode == 3, p.stderr
    assert "n.ssp" in p.stderr and "component 'gain', parameter 'k'" in p.stderr and what in p.stderr
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr
    assert not (tmp_path / "out" / "results.csv").exists()


def test_a_non_numeric_inline_ssp_parameter_is_a_clear_error(fmus, tmp_path):
    # the schema takes xs:double; a Real "fast" was a ValueError traceback (exit 1)
    ssd = SSD_PARTNER.replace(INLINE_K, '<ssv:Real value="fast"/>')
    ssp = tmp_path / "f.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:  # written without the schema's check: atvsim reads it
        zf.writestr("SystemStructure.ssd", ssd)
        zf.writestr("resources/integ.ssv", SSV)
        zf.write(fmus["integrator"], "resources/integrator.fmu")
        zf.write(fmus["gain"], "resources/gain.fmu")
    p = _atvsim("validate", ssp)
    assert p.returncode == 3 and "Traceback" not in p.stderr and "internal error" not in p.stderr
    assert "f.ssp" in p.stderr and "parameter 'k'" in p.stderr and "'fast'" in p.stderr, p.stderr


def test_a_nan_in_an_ssv_file_is_refused_naming_the_file(fmus, tmp_path):
    ssp = _partner_ssp(fmus, tmp_path / "v.ssp")
    with zipfile.ZipFile(ssp) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members["resources/integ.ssv"] = SSV.replace('value="1.0"', 'value="NaN"').encode()
    with zipfile.ZipFile(ssp, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    with pytest.raises(InvalidSystemError, match=r"component 'integ', resources/integ.ssv, parameter 'x0'"):
        load_ssp(ssp, step=0.01)


def test_finite_ssp_parameters_are_read_as_before(fmus, tmp_path):
    spec = load_ssp(_partner_ssp(fmus, tmp_path / "ok.ssp"), step=0.01)
    assert spec.component("gain").parameters == {"k": -0.5}
    assert np.isfinite(spec.component("integ").parameters["x0"])


def test_an_ssp_export_carries_a_profile_in_its_targets_unit(fmus, tmp_path):
    from cosim.ssp import export_ssp

    spec = _integrator_system(fmus, "km/h")
    back = load_ssp(export_ssp(spec, tmp_path / "s.ssp"))
    assert back.inputs[0].values == (10.0, 20.0)  # converted once, on export: it runs as it did
    assert validate_system(back).spec.inputs[0].values == (10.0, 20.0)
