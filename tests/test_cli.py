"""The CLI's commands and documented exit codes, run as a user would (a subprocess)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from .fmu_tools import rezip


def atvsim(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "atvsim.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


def system_file(tmp_path: Path, fmus, fail_time: float | None = None, extra: str = "") -> Path:
    text = f"""
[simulation]
algorithm = "gauss-seidel"
step = 0.1
stop = 1.0
{extra}
[components.integrator]
fmu = "{fmus["integrator"].as_posix()}"
parameters = {{ x0 = 1.0 }}

[components.gain]
fmu = "{fmus["gain"].as_posix()}"
parameters = {{ k = -1.0 }}

connections = ["integrator.y -> gain.u", "gain.y -> integrator.u"]
"""
    if fail_time is not None:
        text += f"""
[components.bad]
fmu = "{fmus["fail"].as_posix()}"
parameters = {{ fail_time = {fail_time} }}
"""
    # connections must be a top-level key: move it before the tables
    lines = text.splitlines()
    conn = [ln for ln in lines if ln.startswith("connections")]
    text = "\n".join(conn + [ln for ln in lines if not ln.startswith("connections")])
    path = tmp_path / "system.toml"
    path.write_text(text)
    return path


@pytest.mark.heavy
def test_run_succeeds_and_writes_results(fmus, tmp_path):
    out = tmp_path / "out"
    p = atvsim("run", system_file(tmp_path, fmus), "-o", out)
    assert p.returncode == 0, p.stderr
    assert "completed" in p.stdout
    for name in ("results.csv", "results.parquet", "events.jsonl", "summary.json"):
        assert (out / name).is_file()


@pytest.mark.heavy
def test_invalid_system_exits_3_without_traceback(fmus, tmp_path):
    p = atvsim("run", system_file(tmp_path, fmus, extra='stop_when = ["gain.nope > 1"]'))
    assert p.returncode == 3
    assert "no variable 'nope'" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.heavy
def test_missing_file_exits_3(tmp_path):
    p = atvsim("run", tmp_path / "absent.toml")
    assert p.returncode == 3 and "no such system file" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.heavy
def test_failed_run_exits_4_with_partial_results(fmus, tmp_path):
    out = tmp_path / "out"
    p = atvsim("run", system_file(tmp_path, fmus, fail_time=0.45), "-o", out)
    assert p.returncode == 4
    assert "component 'bad'" in p.stderr and "fmi2DoStep" in p.stderr and "Traceback" not in p.stderr
    assert (out / "results.csv").read_text().strip().splitlines()[-1].startswith("0.4")


@pytest.mark.heavy
def test_debug_shows_the_traceback(tmp_path):
    p = atvsim("--debug", "run", tmp_path / "absent.toml")
    assert p.returncode != 0 and "Traceback" in p.stderr


@pytest.mark.heavy
def test_usage_error_exits_2():
    assert atvsim("frobnicate").returncode == 2
    assert atvsim().returncode == 2


@pytest.mark.heavy
def test_validate_fmu_and_system(fmus, tmp_path):
    ok = atvsim("validate", fmus["gain"], system_file(tmp_path, fmus))
    assert ok.returncode == 0 and ok.stdout.count("OK") == 2
    evil = rezip(fmus["gain"], tmp_path / "evil.fmu", add=[("../x.txt", b"x")])
    bad = atvsim("validate", evil)
    assert bad.returncode == 3 and "escape the extraction folder" in bad.stderr


def test_info_lists_variables_and_capabilities(fmus):
    p = atvsim("info", fmus["integrator"])
    assert p.returncode == 0, p.stderr
    assert "FMI 2.0" in p.stdout and "canGetAndSetFMUstate" in p.stdout
    assert "x0" in p.stdout and "parameter" in p.stdout and "m/s" in p.stdout
    assert "y <- (none)" in p.stdout


@pytest.mark.parametrize("args", [("info", "nowhere.fmu"), ("validate", "nowhere.fmu")])
def test_missing_fmu_exits_3(args, tmp_path):
    p = atvsim(*args, cwd=tmp_path)
    assert p.returncode == 3 and "does not exist" in p.stderr


@pytest.mark.heavy
def test_run_writes_a_plot_of_recorded_variables(fmus, tmp_path):
    out = tmp_path / "out"
    p = atvsim("run", system_file(tmp_path, fmus), "-o", out, "--plot", "integrator.y", "--plot", "gain.y")
    assert p.returncode == 0, p.stderr
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = atvsim("run", system_file(tmp_path, fmus), "-o", out, "--plot", "integrator.nope")
    assert bad.returncode == 3 and "not recorded: integrator.nope" in bad.stderr


@pytest.mark.compiler
def test_the_debug_log_names_the_algorithm_and_why(fmus, tmp_path):
    """The factory says which algorithm runs a system, and why not the C kernel."""
    import json
    import os

    system = system_file(tmp_path, fmus)
    fast = atvsim("--debug", "run", system, "-o", tmp_path / "fast", "--no-progress")
    assert fast.returncode == 0, fast.stderr
    assert "algorithm: Gauss-Seidel fixed step (C kernel)" in fast.stderr, fast.stderr
    summary = json.loads((tmp_path / "fast" / "summary.json").read_text())
    assert summary["algorithm"] == "Gauss-Seidel fixed step (C kernel)"
    off = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "--debug", "run", str(system), "-o", str(tmp_path / "off")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "ATVSIM_KERNEL": "0"},
    )
    assert off.returncode == 0, off.stderr
    assert "algorithm: Gauss-Seidel fixed step (Python), because ATVSIM_KERNEL=0" in off.stderr
    # without a compiler: one warning line, shown without --debug, and the same results
    nocc = subprocess.run(
        [
            sys.executable,
            "-m",
            "atvsim.cli",
            "run",
            str(system),
            "-o",
            str(tmp_path / "nocc"),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "CC": str(tmp_path / "no-such-cc"), "XDG_CACHE_HOME": str(tmp_path / "cache")},
    )
    assert nocc.returncode == 0, nocc.stderr
    warnings = [line for line in nocc.stderr.splitlines() if "C kernel could not be built" in line]
    assert len(warnings) == 1 and "the Python algorithms run" in warnings[0], nocc.stderr
    same = [(tmp_path / d / "results.csv").read_text() for d in ("fast", "off", "nocc")]
    assert same[0] == same[1] == same[2]
