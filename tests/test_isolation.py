"""FMUs cannot take the run down with them (issue 27, item 1): a third-party FMU whose
fmi2Instantiate or fmi2DoStep calls exit(), abort() or segfaults ends ``atvsim run`` with
exit 4, a sentence naming the component, the call and the time, every row computed
before on disk (whole rows) and summary.json "failed" with the cause (``atvsim.supervise``,
``cosim.blackbox``). Each probe runs the real command as a subprocess."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fmus.native import build_c_fmu

pytestmark = pytest.mark.compiler

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).parent / "fmus3p"
ATVSIM = [sys.executable, "-m", "atvsim.cli"]
GUID = "{7a8b9c0d-1e2f-4a3b-c4d5-e6f7a8b9c0d1}"
MODEL_DESCRIPTION = (
    '<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="2.0" modelName="crasher" '
    f'guid="{GUID}" generationTool="tests/fmus3p"><CoSimulation modelIdentifier="crasher"/><ModelVariables>'
    '<ScalarVariable name="y" valueReference="0" causality="output"><Real/></ScalarVariable>'
    '<ScalarVariable name="mode" valueReference="0" causality="parameter" variability="fixed" '
    'initial="exact"><Integer start="0"/></ScalarVariable>'
    '<ScalarVariable name="after" valueReference="1" causality="parameter" variability="fixed" '
    'initial="exact"><Integer start="29"/></ScalarVariable>'
    '</ModelVariables><ModelStructure><Outputs><Unknown index="1"/></Outputs>'
    '<InitialUnknowns><Unknown index="1"/></InitialUnknowns></ModelStructure></fmiModelDescription>'
)


@pytest.fixture(scope="module")
def crashers(tmp_path_factory) -> dict[str, Path]:
    dest = tmp_path_factory.mktemp("crashers")
    flags = ["-std=c99", "-Wall"]
    built = {}
    for kind, extra in (("step", []), ("instantiate", ["-DEXIT_IN_INSTANTIATE"])):
        (dest / kind).mkdir()
        built[kind] = build_c_fmu(
            "crasher",
            [HERE / "crasher.c"],
            MODEL_DESCRIPTION,
            dest / kind,
            [HERE],
            extra_cflags=[*flags, *extra],
        )
    return built


def _run(
    tmp_path: Path, fmu: Path, mode: int, env: dict | None = None
) -> tuple[subprocess.CompletedProcess, Path]:
    system = tmp_path / "crash.toml"
    system.write_text(
        f'[simulation]\nstep = 0.01\nstop = 1.0\n[components.crasher]\nfmu = "{fmu}"\n'
        f'parameters = {{ mode = {mode}, after = 29 }}\n[record]\nvariables = ["crasher.y"]\n'
    )
    out = tmp_path / "out"
    done = subprocess.run(
        [*ATVSIM, "run", str(system), "-o", str(out), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=120, env={**os.environ, **(env or {})},
    )  # fmt: skip
    return done, out


def _rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


@pytest.mark.parametrize(
    "mode, cause, env",
    [
        (0, "exit(0)", {}),
        (7, "exit(7)", {}),
        (1, "abort() (SIGABRT)", {}),
        (2, "a segmentation fault (SIGSEGV)", {}),
        (2, "a segmentation fault (SIGSEGV)", {"ATVSIM_KERNEL": "0"}),  # the Python algorithm
    ],
)
def test_an_fmu_ending_the_process_in_do_step_is_a_failed_run(crashers, tmp_path, mode, cause, env):
    done, out = _run(tmp_path, crashers["step"], mode, env)
    assert done.returncode == 4, (done.returncode, done.stdout, done.stderr)
    sentence = f"component 'crasher' (crasher.fmu) ended the process in fmi2DoStep at t = 0.29 s with {cause}"
    assert sentence in done.stderr and "after 29 steps" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
    rows = _rows(out / "results.csv")
    assert rows[0] == ["time", "crasher.y"]
    assert [float(r[0]) for r in rows[1:]] == pytest.approx([k / 100 for k in range(30)])  # t = 0 ... 0.29
    assert (out / "results.csv").read_bytes().endswith(b"\n")  # whole rows
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and sentence in summary["reason"]
    assert summary["rows"] == 30 and summary["end_time"] == pytest.approx(0.29) and summary["steps"] == 29
    assert summary["provenance"]["fmus"][0]["component"] == "crasher"
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert events[-1] == {"time": 0.29, "kind": "error", "component": "crasher", "message": sentence}


def test_an_fmu_calling_exit_in_instantiate_is_a_failed_run(crashers, tmp_path):
    done, out = _run(tmp_path, crashers["instantiate"], 0)
    assert done.returncode == 4, (done.returncode, done.stdout, done.stderr)
    sentence = (
        "component 'crasher' (crasher.fmu) ended the process in fmi2Instantiate at t = 0 s with exit(0)"
    )
    assert sentence in done.stderr, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and sentence in summary["reason"] and summary["rows"] == 0
    assert not (out / "results.csv").exists()  # no row was computed


def test_in_process_the_fmu_takes_the_run_down(crashers, tmp_path):
    """The control, ``--in-process``: what happens without the supervisor (the probe)."""
    system = tmp_path / "crash.toml"
    system.write_text(
        f'[simulation]\nstep = 0.01\nstop = 1.0\n[components.crasher]\nfmu = "{crashers["step"]}"\n'
        "parameters = { mode = 7, after = 29 }\n"
    )
    done = subprocess.run(
        [*ATVSIM, "run", str(system), "-o", str(tmp_path / "out"), "--no-progress", "--in-process"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 7 and "crasher" not in done.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "incomplete"
