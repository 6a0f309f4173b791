"""Every load-time validation error: each test fails if its check goes away."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cosim import (
    ComponentSpec,
    Connection,
    CouplingScheme,
    InvalidSystemError,
    RecordSpec,
    SimulationSpec,
    SystemFileError,
    SystemSpec,
    load_system,
    simulate,
    validate_system,
)
from cosim.fmu import check_fmu

from .fmu_tools import edit_model_description, rezip


def problems_of(spec: SystemSpec) -> list[str]:
    with pytest.raises(InvalidSystemError) as info:
        validate_system(spec)
    return [str(p) for p in info.value.problems]


def one(fmu: Path, **kw) -> SystemSpec:
    return SystemSpec([ComponentSpec("c", fmu, **kw)], SimulationSpec(step=0.1, stop=1.0))


def fmu_problems(path: Path) -> list[str]:
    package, problems = check_fmu(path)
    assert package is None
    return [str(p) for p in problems]


# ------------------------------------------------------------------ the archive


def test_missing_fmu_file(tmp_path):
    (msg,) = problems_of(one(tmp_path / "nowhere.fmu"))
    assert "component 'c'" in msg and "nowhere.fmu" in msg and "does not exist" in msg


def test_not_a_zip(tmp_path):
    bad = tmp_path / "text.fmu"
    bad.write_text("this is not an FMU")
    (msg,) = fmu_problems(bad)
    assert "not a zip archive" in msg and "text.fmu" in msg


def test_zip_slip_is_refused_and_nothing_is_extracted(fmus, tmp_path):
    evil = rezip(
        fmus["gain"],
        tmp_path / "evil.fmu",
        add=[("../escaped.txt", b"x"), ("/tmp/absolute-escape.txt", b"y")],
    )
    (msg,) = fmu_problems(evil)
    assert "escape the extraction folder" in msg and "../escaped.txt" in msg
    assert not (tmp_path / "escaped.txt").exists()
    assert not Path("/tmp/absolute-escape.txt").exists()


def test_truncated_fmu(fmus, tmp_path):
    data = fmus["gain"].read_bytes()
    cut = tmp_path / "cut.fmu"
    cut.write_bytes(data[: len(data) // 2])
    (msg,) = fmu_problems(cut)
    assert "cut.fmu" in msg and ("not a zip" in msg or "truncated" in msg)


def test_corrupt_member_is_found(fmus, tmp_path):
    data = bytearray(fmus["gain"].read_bytes())
    # Flip bytes inside the first member's data (past its local header) to break its CRC.
    data[200:210] = bytes(b ^ 0xFF for b in data[200:210])
    bad = tmp_path / "crc.fmu"
    bad.write_bytes(bytes(data))
    (msg,) = fmu_problems(bad)
    assert "crc.fmu" in msg and ("CRC" in msg or "damaged" in msg)


def test_missing_model_description(fmus, tmp_path):
    bad = rezip(fmus["gain"], tmp_path / "nomd.fmu", drop=lambda n: n == "modelDescription.xml")
    (msg,) = fmu_problems(bad)
    assert "no modelDescription.xml" in msg


def test_malformed_model_description(fmus, tmp_path):
    bad = rezip(fmus["gain"], tmp_path / "garbage.fmu", replace={"modelDescription.xml": b"<fmiModel"})
    (msg,) = fmu_problems(bad)
    assert "not well-formed XML" in msg


def test_schema_invalid_model_description(fmus, tmp_path):
    bad = edit_model_description(
        fmus["gain"],
        tmp_path / "schema.fmu",
        lambda x: x.replace('causality="input"', 'causality="sideways"'),
    )
    msgs = fmu_problems(bad)
    assert any("invalid modelDescription.xml" in m for m in msgs)


def test_unsupported_fmi_version(fmus, tmp_path):
    bad = edit_model_description(
        fmus["gain"], tmp_path / "v1.fmu", lambda x: x.replace('fmiVersion="2.0"', 'fmiVersion="1.0"')
    )
    (msg,) = fmu_problems(bad)
    assert "FMI version '1.0' is not supported" in msg


def test_no_interface(fmus, tmp_path):
    bad = edit_model_description(
        fmus["gain"], tmp_path / "none.fmu", lambda x: re.sub(r"<CoSimulation [^>]*/>", "", x)
    )
    (msg,) = fmu_problems(bad)
    assert "neither a co-simulation nor a model-exchange interface" in msg


def test_co_simulation_attributes_on_a_model_exchange_interface(fmus, tmp_path):
    """Model exchange is supported (cosim/me.py), but its description is checked too."""

    def to_me(xml: str) -> str:
        xml = re.sub(r"<CoSimulation ", "<ModelExchange ", xml)
        return xml.replace("</CoSimulation>", "</ModelExchange>")

    bad = edit_model_description(fmus["gain"], tmp_path / "me.fmu", to_me)
    problems = fmu_problems(bad)
    assert any("'canHandleVariableCommunicationStepSize' is not allowed" in m for m in problems), problems


def test_no_binary_for_this_platform(fmus, tmp_path):
    bad = rezip(fmus["gain"], tmp_path / "nobin.fmu", drop=lambda n: n.startswith("binaries/linux64"))
    (msg,) = fmu_problems(bad)
    assert "no binary for this platform" in msg and "binaries/linux64/atvsim_gain.so" in msg


# ------------------------------------------------------------------ start values


def test_start_value_problems(fmus):
    spec = one(
        fmus["integrator"], parameters={"nope": 1.0, "x0": "one", "y": 2.0}, start={"y": 0.5, "u": True}
    )
    msgs = problems_of(spec)
    assert len(msgs) == 5, msgs
    assert any("parameters.nope" in m and "no variable 'nope'" in m for m in msgs)
    assert any("parameters.x0" in m and "does not fit the variable's type Real" in m for m in msgs)
    assert any("parameters.y" in m and "causality 'output', not 'parameter'" in m for m in msgs)
    assert any("start.y" in m and "cannot be given a start value" in m for m in msgs)
    assert any("start.u" in m and "type Real" in m for m in msgs)


# ------------------------------------------------------------------ connections


def two(fmus, connections, **sim) -> SystemSpec:
    return SystemSpec(
        [
            ComponentSpec("a", fmus["integrator"]),
            ComponentSpec("b", fmus["integrator"]),
            ComponentSpec("g", fmus["gain"]),
            ComponentSpec("t", fmus["terminator"]),
        ],
        SimulationSpec(**({"step": 0.1, "stop": 1.0} | sim)),
        connections,
    )


def test_connection_endpoints_must_exist(fmus):
    msgs = problems_of(
        two(fmus, [Connection("zz.y", "g.u"), Connection("a.nope", "g.u"), Connection("a.y", "g.nope")])
    )
    assert any("component 'zz' does not exist" in m for m in msgs)
    assert any("no variable 'nope'" in m and "connections[1]" in m for m in msgs)
    assert any("no variable 'nope'" in m and "connections[2]" in m for m in msgs)


def test_connection_causalities(fmus):
    msgs = problems_of(two(fmus, [Connection("a.u", "g.u"), Connection("a.y", "b.y", gain=1.0)]))
    assert any("source 'a.u' has causality 'input'" in m for m in msgs)
    assert any("target 'b.y' has causality 'output'" in m for m in msgs)


def test_connection_type_mismatch(fmus):
    msgs = problems_of(two(fmus, [Connection("t.count", "g.u")]))
    assert any("type mismatch: Integer -> Real" in m and "t.count -> g.u" in m for m in msgs)
    # A gain converts Integer to Real explicitly: accepted.
    validate_system(two(fmus, [Connection("t.count", "g.u", gain=1.0)]))
    msgs = problems_of(two(fmus, [Connection("t.done", "g.u", gain=2.0)]))
    assert any("needs a numeric source" in m for m in msgs)


def test_connection_unit_mismatch_unless_transformed(fmus):
    msgs = problems_of(two(fmus, [Connection("a.y", "b.u")]))
    assert any("unit mismatch: 'm' -> 'm/s'" in m for m in msgs)
    validate_system(two(fmus, [Connection("a.y", "b.u", gain=2.0)]))


def test_an_input_with_two_sources(fmus):
    msgs = problems_of(two(fmus, [Connection("a.y", "g.u", gain=1.0), Connection("b.y", "g.u", gain=1.0)]))
    assert any("input 'g.u'" in m and "has 2 sources" in m for m in msgs)


def test_steps_must_be_multiples_of_the_base_step(fmus):
    spec = SystemSpec(
        [ComponentSpec("a", fmus["integrator"], step=0.25)], SimulationSpec(step=0.1, stop=1.05)
    )
    msgs = problems_of(spec)
    assert any(
        "component 'a'" in m and "0.25 s is not an integer multiple of the base step 0.1" in m for m in msgs
    )
    assert any("simulation.stop" in m and "not an integer multiple" in m for m in msgs)


def test_algebraic_loop_is_refused_under_gauss_seidel_named_with_its_remedies(fmus, tmp_path):
    comps = [
        ComponentSpec("p", fmus["gain"], parameters={"k": 0.5}),
        ComponentSpec("q", fmus["gain"], parameters={"k": 0.5}),
    ]
    gs = SimulationSpec(step=0.1, stop=1.0, algorithm=CouplingScheme.GAUSS_SEIDEL)
    loop = [Connection("p.y", "q.u"), Connection("q.y", "p.u")]
    msgs = problems_of(SystemSpec(comps, gs, loop))
    (msg,) = [m for m in msgs if "algebraic loop" in m]
    assert "p.u -> p.y -> q.u -> q.y -> p.u" in msg and "Gauss-Seidel cannot order it" in msg
    assert "--algorithm jacobi" in msg and "delay = true" in msg
    broken = [Connection("p.y", "q.u"), Connection("q.y", "p.u", delay=True)]
    assert validate_system(SystemSpec(comps, gs, broken)).loops == []


def test_algebraic_loop_runs_under_jacobi_one_step_late(fmus):
    """Jacobi reads every connection at the previous communication point, so a loop of
    feedthrough is stepped (as libcosim does), and the run's notes name it."""
    comps = [
        ComponentSpec("p", fmus["gain"], parameters={"k": 0.5}, start={"u": 1.0}),
        ComponentSpec("q", fmus["gain"], parameters={"k": 0.5}),
    ]
    loop = [Connection("p.y", "q.u"), Connection("q.y", "p.u")]
    spec = SystemSpec(comps, SimulationSpec(step=0.1, stop=0.5), loop, record=RecordSpec(("p.y", "q.y")))
    resolved = validate_system(spec)
    assert resolved.loops == [["p.u", "p.y", "q.u", "q.y", "p.u"]]
    r = simulate(spec)
    assert any("algebraic loop p.u -> p.y -> q.u -> q.y -> p.u: Jacobi" in n for n in r.notes)
    # the same loop with one connection delayed explicitly gives the same run
    delayed = [Connection("p.y", "q.u"), Connection("q.y", "p.u", delay=True)]
    same = simulate(SystemSpec(comps, spec.simulation, delayed, record=spec.record))
    for name in ("p.y", "q.y"):
        np.testing.assert_array_equal(r[name], same[name])


def test_every_problem_is_reported_at_once(fmus, tmp_path):
    spec = SystemSpec(
        [
            ComponentSpec("a", fmus["integrator"], parameters={"bogus": 1.0}),
            ComponentSpec("m", tmp_path / "missing.fmu"),
        ],
        SimulationSpec(step=0.1, stop=1.0, stop_when=("a.nothing > 1",)),
        [Connection("a.y", "a.zz", gain=1.0)],
    )
    msgs = problems_of(spec)
    assert len(msgs) >= 4, msgs
    joined = "\n".join(msgs)
    for needle in ("bogus", "missing.fmu", "a.zz", "a.nothing"):
        assert needle in joined


# ------------------------------------------------------------------ files


def write(tmp_path: Path, text: str, name: str = "system.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_missing_system_file(tmp_path):
    with pytest.raises(SystemFileError, match="no such system file"):
        load_system(tmp_path / "absent.toml")


def test_toml_syntax_error_names_the_file(tmp_path):
    path = write(tmp_path, "[simulation\nstep = 1")
    with pytest.raises(SystemFileError, match=r"system\.toml: not valid TOML"):
        load_system(path)


def test_malformed_system_file_lists_every_problem(tmp_path):
    path = write(
        tmp_path,
        """
[simulation]
stpe = 0.1
stop = "later"
algorithm = "newton"

[components.a]
parameters = { x0 = [1, 2] }
""",
    )
    with pytest.raises(InvalidSystemError) as info:
        load_system(path)
    msgs = [str(p) for p in info.value.problems]
    assert all(str(path) in m for m in msgs)
    joined = "\n".join(msgs)
    assert "simulation.stpe: unknown key" in joined
    assert "simulation.stop: must be a finite number" in joined
    assert "'newton' is not valid; valid values: 'jacobi', 'gauss-seidel'" in joined
    assert "components.a.fmu: missing" in joined
    assert "components.a.parameters.x0" in joined


def test_system_file_with_an_input_profile_runs(fmus, tmp_path):
    path = write(
        tmp_path,
        f"""
[simulation]
step = 0.1
stop = 0.3

[components.g]
fmu = "{fmus["gain"].as_posix()}"

[[inputs]]
target = "g.u"
times = [0.0, 1.0]
values = [0.0, 1.0]
""",
    )
    r = simulate(path)
    assert r["g.y"][-1] == pytest.approx(0.2)
