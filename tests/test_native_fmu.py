"""A C FMU built by fmus/native.py (tier 3): it validates, runs under our master and
matches its analytic recurrence, in a chain and at several rates."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosim import ComponentSpec, Connection, RecordSpec, SimulationSpec, SystemSpec, simulate
from fmus.native import NativeBuildError, build_bench_block, build_c_fmu


@pytest.fixture(scope="module")
def block(tmp_path_factory):
    return build_bench_block(tmp_path_factory.mktemp("cfmu"))


@pytest.mark.compiler
def test_c_fmu_validates_and_carries_its_sources(block):
    import zipfile

    assert validate_fmu(str(block)) == []
    names = zipfile.ZipFile(block).namelist()
    assert "binaries/linux64/atvsim_bench_block.so" in names
    assert any(n.startswith("sources/") and n.endswith("model.c") for n in names)


@pytest.mark.compiler
def test_chain_of_two_lags_matches_the_recurrence(block):
    h, n = 0.01, 300
    spec = SystemSpec(
        [ComponentSpec("a", block, parameters={"T": 0.5}), ComponentSpec("b", block)],
        SimulationSpec(step=h, stop=n * h),
        [Connection("a.y", "b.u")],
        record=RecordSpec(("a.y", "b.y")),
    )
    r = simulate(spec)
    a = np.zeros(n + 1)
    b = np.zeros(n + 1)
    for i in range(n):  # Jacobi: b steps with a's output at the start of the step
        a[i + 1] = a[i] + h * (1.0 - a[i]) / 0.5
        b[i + 1] = b[i] + h * (a[i] - b[i]) / 1.0
    np.testing.assert_allclose(r["a.y"], a, rtol=0, atol=1e-13)
    np.testing.assert_allclose(r["b.y"], b, rtol=0, atol=1e-13)


def test_a_compile_error_is_reported_with_the_compiler_output(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("this is not C;\n")
    xml = (
        '<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="2.0" modelName="bad" '
        'guid="{0}"><CoSimulation modelIdentifier="bad"/><ModelVariables/><ModelStructure/>'
        "</fmiModelDescription>"
    )
    with pytest.raises(NativeBuildError) as info:
        build_c_fmu("bad", [bad], xml, tmp_path)
    assert "bad.c" in str(info.value)
    assert not (tmp_path / "bad.fmu").exists()


@pytest.mark.compiler
def test_an_error_status_stops_the_run_with_the_fmus_log(block, tmp_path):
    """The FMU refuses T = -1 itself; its description's min is removed, so that the
    master's validation (which reads min and max) lets the value through to the FMU."""
    from cosim import FmuCallError, RunStatus

    from .fmu_tools import edit_model_description

    unbounded = edit_model_description(
        block, tmp_path / "atvsim_bench_block.fmu", lambda xml: xml.replace(' min="1e-12"', "")
    )
    spec = SystemSpec(
        [ComponentSpec("lag", unbounded, parameters={"T": -1.0})], SimulationSpec(step=0.1, stop=1.0)
    )
    with pytest.raises(FmuCallError) as info:
        simulate(spec, outdir=tmp_path / "out")
    err = info.value
    assert err.component == "lag" and err.function == "fmi2SetReal" and err.status == 3
    assert "Error" in str(err) and err.log, "the FMU's own log lines are carried"
    assert err.result.status is RunStatus.FAILED and (tmp_path / "out" / "summary.json").is_file()
