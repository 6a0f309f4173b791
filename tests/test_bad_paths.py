"""Paths that cannot serve (issue 16, items 7 and 8): the output folder is checked before
the first step, and every path message says what the path is."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim import ComponentSpec, InvalidSystemError, SimulationSpec, SystemSpec, simulate
from cosim.errors import OutputFolderError

ROOT = Path(__file__).resolve().parents[1]
FIG06 = "scenarios/paper/fig06_rollover_high_grip.toml"


def _run(out: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "atvsim.cli", "run", FIG06, "-o", out, "--no-progress"]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)


@pytest.mark.exudyn
@pytest.mark.parametrize(
    "make, expected",
    [
        (lambda tmp: (tmp / "f").write_text("x") and tmp / "f", "it is a file, not a folder"),
        (
            lambda tmp: (tmp / "f").write_text("x") and tmp / "f" / "sub",
            "is a file, so no folder can be made",
        ),
        (lambda tmp: Path("/proc/atvsim-out"), "it cannot be made or written"),
    ],
)
def test_an_output_folder_that_cannot_be_written_is_refused_before_the_run(tmp_path, make, expected):
    out = make(tmp_path)
    done = _run(str(out))
    assert done.returncode == 3 and expected in done.stderr and str(out) in done.stderr, done.stderr
    assert "internal error" not in done.stderr and "terminated" not in done.stdout  # nothing ran


@pytest.mark.skipif(
    os.geteuid() == 0, reason="root writes into read-only folders: no permission check to test"
)
def test_an_unwritable_folder_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    done = _run(str(locked / "out"))
    assert done.returncode == 3 and "permission denied" in done.stderr


def test_the_output_check_runs_before_anything(fmus, tmp_path):
    (tmp_path / "f").write_text("x")
    spec = SystemSpec([ComponentSpec("g", fmus["gain"])], SimulationSpec(step=0.1, stop=1.0))
    with pytest.raises(OutputFolderError, match="it is a file"):
        simulate(spec, tmp_path / "f")


@pytest.mark.parametrize(
    "path, expected",
    [
        ("dir", "is a folder, not an FMU file"),
        ("/dev/null", "is a character device, not a regular file"),
        ("nowhere.fmu", "does not exist"),
    ],
)
def test_fmu_paths_say_what_they_are(tmp_path, path, expected):
    fmu = tmp_path / path if path != "/dev/null" else Path(path)
    if path == "dir":
        fmu.mkdir()
    spec = SystemSpec([ComponentSpec("c", fmu)], SimulationSpec(step=0.1, stop=1.0))
    with pytest.raises(InvalidSystemError, match=expected):
        simulate(spec)
