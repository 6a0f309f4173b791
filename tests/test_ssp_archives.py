"""What an SSP archive may make atvsim load (issue 27, §6): a component's FMU and a
parameter file must lie inside the archive (inside the ``.ssd``'s folder for an
unpacked one); the system-level ``resources/parameters.ssv`` is applied, with system
bindings taking precedence over component bindings (SSP 1.0) and the same checks as
inline values; an FMU without a binary for this platform, or with one built for another
machine, is refused by ``validate`` and before a run instantiates it."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import (
    ComponentSpec,
    Connection,
    InvalidSystemError,
    RecordSpec,
    SimulationSpec,
    SystemSpec,
    simulate,
)
from cosim.errors import InvalidInputError
from cosim.fmu import check_fmu
from cosim.ssp import PARAMETERS_SSV, export_ssp, load_ssp

from .fmu_tools import rezip

ROOT = Path(__file__).resolve().parents[1]
SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  version="1.0" name="s">
 <ssd:System name="s">
  <ssd:Elements>
   <ssd:Component name="gain" source="{source}">
    <ssd:Connectors><ssd:Connector name="y" kind="output"/></ssd:Connectors>{bindings}
   </ssd:Component>
  </ssd:Elements>
 </ssd:System>
 <ssd:DefaultExperiment startTime="0" stopTime="0.1"/>
</ssd:SystemStructureDescription>
"""
SSV_HEAD = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'version="1.0" name="p"><ssv:Parameters>'
)
SSV_TAIL = "</ssv:Parameters></ssv:ParameterSet>\n"


def _ssv(entries) -> str:
    """An .ssv file of ``(name, kind, value)`` entries."""
    body = "".join(f'<ssv:Parameter name="{n}"><ssv:{k} value="{v}"/></ssv:Parameter>' for n, k, v in entries)
    return SSV_HEAD + body + SSV_TAIL


def _ssp(path: Path, source: str, fmu: Path | None = None, bindings: str = "", extra=()) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", SSD.format(source=source, bindings=bindings))
        if fmu is not None:
            zf.write(fmu, "resources/gain.fmu")
        for name, text in extra:
            zf.writestr(name, text)
    return path


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "atvsim.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=120
    )


# ------------------------------------------------------------------ sources inside the archive
def test_a_component_source_outside_the_archive_is_refused(fmus, tmp_path):
    outside = fmus["gain"].resolve()  # a real FMU, which atvsim used to load and run
    depth = len(tmp_path.resolve().parts)
    climbing = "../" * depth + str(outside).lstrip("/")
    for name, source in (("abs", str(outside)), ("up", climbing), ("url", f"file://{outside}")):
        ssp = _ssp(tmp_path / f"{name}.ssp", source)
        with pytest.raises(InvalidSystemError) as info:
            load_ssp(ssp, step=0.01)
        text = str(info.value)
        assert f"component 'gain': source {source!r}" in text, text
        assert "must lie inside the SSP archive" in text and "resources/" in text, text
    # an unpacked SSP: the .ssd's folder is the archive; a symlink out of it is refused
    folder = tmp_path / "unpacked"
    (folder / "resources").mkdir(parents=True)
    (folder / "SystemStructure.ssd").write_text(SSD.format(source="resources/gain.fmu", bindings=""))
    (folder / "resources" / "gain.fmu").symlink_to(outside)
    with pytest.raises(InvalidSystemError, match=r"source 'resources/gain\.fmu' .*resolves to .*outside"):
        load_ssp(folder / "SystemStructure.ssd", step=0.01)
    # a parameter file bound from outside is refused the same way
    ssv = tmp_path / "elsewhere.ssv"
    ssv.write_text(_ssv([("k", "Real", "2.0")]))
    bound = f'<ssd:ParameterBindings><ssd:ParameterBinding source="{ssv}"/></ssd:ParameterBindings>'
    ssp = _ssp(tmp_path / "ssv.ssp", "resources/gain.fmu", fmus["gain"], bound)
    with pytest.raises(
        InvalidSystemError, match=r"component 'gain': parameter file source '.*elsewhere\.ssv'"
    ):
        load_ssp(ssp, step=0.01)
    # the command line: exit 3, the component and the source named, no traceback
    done = _cli("validate", str(tmp_path / "abs.ssp"))
    assert done.returncode == 3, done.stderr
    assert "component 'gain': source" in done.stderr and "Traceback" not in done.stderr


# ------------------------------------------------------------------ the system's parameters.ssv
def _loop(fmus, k: float = -0.5) -> SystemSpec:
    return SystemSpec(
        [
            ComponentSpec("integ", fmus["integrator"], {"x0": 1.0}),
            ComponentSpec("gain", fmus["gain"], {"k": k}),
        ],
        SimulationSpec(step=0.01, stop=0.5),
        [Connection("integ.y", "gain.u"), Connection("gain.y", "integ.u")],
        record=RecordSpec(("integ.y",)),
    )


def _with_system_ssv(ssp: Path, dest: Path, text: str) -> Path:
    return rezip(ssp, dest, replace={PARAMETERS_SSV: text.encode()})


def test_the_system_parameter_file_is_applied_over_component_bindings(fmus, tmp_path):
    ssp = export_ssp(_loop(fmus), tmp_path / "loop.ssp")
    with zipfile.ZipFile(ssp) as zf:
        written = zf.read(PARAMETERS_SSV).decode()
    assert 'name="gain.k"' in written and 'value="-0.5"' in written
    # another tool edits the system-level file only; the inline component binding still says -0.5
    edited = _with_system_ssv(ssp, tmp_path / "edited.ssp", written.replace('value="-0.5"', 'value="-2.0"'))
    spec = load_ssp(edited)
    assert spec.component("gain").parameters == {"k": -2.0}
    assert spec.component("integ").parameters == {"x0": 1.0}
    ran, same = simulate(spec), simulate(_loop(fmus, k=-2.0))
    np.testing.assert_array_equal(ran["integ.y"], same["integ.y"])
    assert ran["integ.y"][-1] != simulate(_loop(fmus))["integ.y"][-1]
    # a qualified start value for a variable no component binding names goes to its start values
    start = written.replace("</ssv:Parameters>", '<ssv:Parameter name="integ.u"><ssv:Real value="0.25"/>'
                            "</ssv:Parameter></ssv:Parameters>")  # fmt: skip
    spec = load_ssp(_with_system_ssv(ssp, tmp_path / "start.ssp", start))
    assert spec.component("integ").start == {"u": 0.25}


BAD_SYSTEM_SSV = [
    ([("gain.k", "Real", "NaN")], r"parameters\.ssv: parameter 'gain\.k': Real 'NaN' is not a finite number"),
    ([("gain.k", "Real", "-INF")], r"parameter 'gain\.k': Real '-INF' is not a finite number"),
    ([("gain.k", "Real", "fast")], r"(?s)parameters\.ssv is not a valid SSP parameter set.*'fast'"),
    ([("gain.k", "String", "fast")], r"parameter 'gain\.k': 'fast' does not fit the variable's type Real"),
    ([("gain.y", "Real", "1.0")], r"parameter 'gain\.y': 'y' has causality 'output'"),
    ([("gain.nope", "Real", "1.0")], r"parameter 'gain\.nope': component 'gain' has no variable 'nope'"),
    ([("brake.k", "Real", "1.0")], r"parameter 'brake\.k': no component 'brake' \(components: gain, integ\)"),
    ([("k", "Real", "1.0")], r"parameter 'k': not a qualified name 'component\.variable'"),
]


@pytest.mark.parametrize(
    "entries, message", BAD_SYSTEM_SSV, ids=[e[0][0] + e[0][2] for e, _ in BAD_SYSTEM_SSV]
)
def test_a_bad_system_parameter_is_refused_by_name(fmus, tmp_path, entries, message):
    ssp = export_ssp(_loop(fmus), tmp_path / "loop.ssp")
    bad = _with_system_ssv(ssp, tmp_path / "bad.ssp", _ssv(entries))
    with pytest.raises(InvalidInputError, match=message):  # the schema refuses 'fast' as a double
        load_ssp(bad)


@pytest.mark.heavy
def test_many_bogus_system_parameters_are_refused_in_a_short_list(fmus, tmp_path):
    ssp = export_ssp(_loop(fmus), tmp_path / "loop.ssp")
    n = 200_000
    bogus = _ssv((f"gain.bogus{i}" if i % 2 else f"ghost{i}.k", "Real", "1.0") for i in range(n))
    bad = _with_system_ssv(ssp, tmp_path / "bogus.ssp", bogus)
    with pytest.raises(InvalidSystemError) as info:
        load_ssp(bad)
    assert len(info.value.problems) <= 25
    text = str(info.value)
    assert "gain.bogus1" in text and "ghost0.k" in text
    assert f"and {n - 20} more unknown names" in text, text[-500:]
    done = _cli("validate", str(bad))
    assert done.returncode == 3 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert done.stderr.count("\n") < 40


# ------------------------------------------------------------------ binaries for this platform
@pytest.mark.heavy
def test_an_fmu_without_a_binary_for_this_platform_is_refused(fmus, tmp_path):
    if not sys.platform.startswith("linux") or os.uname().machine != "x86_64":
        pytest.skip("the FMUs are rewritten for another machine than x86_64 Linux")
    win_only = rezip(
        fmus["gain"], tmp_path / "win_only.fmu", drop=lambda n: n.startswith("binaries/linux64/")
    )
    _, problems = check_fmu(win_only)
    (problem,) = problems
    assert "win_only.fmu" in str(problem), problem
    assert "no binary for this platform (linux64, x86_64-linux)" in str(problem), problem
    assert "it has binaries for: win64" in str(problem), problem
    # the binary is in linux64/, but built for another machine (an aarch64 ELF)
    with zipfile.ZipFile(fmus["gain"]) as zf:
        elf = bytearray(zf.read("binaries/linux64/atvsim_gain.so"))
    assert elf[:4] == b"\x7fELF" and int.from_bytes(elf[18:20], "little") == 62  # x86_64
    elf[18:20] = (183).to_bytes(2, "little")  # EM_AARCH64
    arm = rezip(fmus["gain"], tmp_path / "arm.fmu", replace={"binaries/linux64/atvsim_gain.so": bytes(elf)})
    _, problems = check_fmu(arm)
    (problem,) = problems
    assert "binaries/linux64/atvsim_gain.so is built for aarch64, not for this machine (x86_64)" in str(
        problem
    )
    assert "it has binaries for: linux64 (aarch64), win64" in str(problem), problem
    # validate and run: exit 3, no FMU instantiated, no traceback
    done = _cli("validate", str(arm))
    assert done.returncode == 3 and "aarch64" in done.stderr and "Traceback" not in done.stderr, done.stderr
    system = tmp_path / "system.toml"
    system.write_text(f'[simulation]\nstep = 0.01\nstop = 0.1\n\n[components.g]\nfmu = "{arm.name}"\n')
    done = _cli("run", str(system), "-o", str(tmp_path / "out"), "--no-progress")
    assert done.returncode == 3, done.stderr
    assert "component 'g'" in done.stderr and "aarch64" in done.stderr
    assert "cannot open shared object" not in done.stderr and "Traceback" not in done.stderr
