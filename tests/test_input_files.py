"""Only regular files of bounded size are read as input (issue 27 §5): a scenario, system
file, SSP, FMU or profile file that is a device (or a symlink to one), a FIFO or past its
size limit is refused at once, saying what it is. The command-line cases run under a
memory limit and a timeout, so that the reading (until MemoryError) or the blocking (a
FIFO) of the probes fails the test instead of the machine."""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import threading
import tomllib
from pathlib import Path

import pytest

from atvsim.scenario import parse_scenario
from cosim import ComponentSpec, SimulationSpec, SystemSpec
from cosim.errors import InvalidSystemError, SystemFileError
from cosim.files import MAX_TEXT_BYTES, file_problem
from cosim.ssp import load_ssp
from cosim.system import load_system
from cosim.validation import validate_system

ROOT = Path(__file__).resolve().parents[1]
FIG06 = ROOT / "scenarios" / "paper" / "fig06_rollover_high_grip.toml"
ZERO = Path("/dev/zero")
pytestmark = pytest.mark.skipif(not ZERO.is_char_device() or not hasattr(os, "mkfifo"), reason="POSIX only")


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))  # the probe read 3.4 GB


def atvsim(*args, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "atvsim.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limited,
    )


def _refused(p: subprocess.CompletedProcess, *words: str) -> None:
    assert p.returncode == 3, p.stderr
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr
    for w in words:
        assert w in p.stderr, p.stderr


@pytest.mark.heavy
@pytest.mark.parametrize("command", ["run", "validate"])
def test_a_scenario_that_is_a_symlink_to_dev_zero_is_refused_at_once(tmp_path, command):
    # the probe: read until MemoryError (3.4 GB)
    link = tmp_path / "ride.toml"
    link.symlink_to(ZERO)
    p = atvsim(command, link, *(["-o", tmp_path / "out"] if command == "run" else []))
    _refused(p, "ride.toml", "is a character device (/dev/zero), not a regular file")


@pytest.mark.heavy
@pytest.mark.parametrize("command", ["run", "validate"])
def test_a_scenario_that_is_a_fifo_is_refused_at_once(tmp_path, command):
    # the probe: blocked forever (here: until the timeout, which fails the test)
    fifo = tmp_path / "ride.toml"
    os.mkfifo(fifo)
    p = atvsim(command, fifo, *(["-o", tmp_path / "out"] if command == "run" else []), timeout=30)
    _refused(p, "ride.toml", "is a FIFO (named pipe), not a regular file")


def test_an_ssp_that_is_a_symlink_to_dev_zero_says_what_it_is(tmp_path):
    # the probe: refused as "no such SSP file" although the file exists
    link = tmp_path / "system.ssp"
    link.symlink_to(ZERO)
    with pytest.raises(
        SystemFileError, match=r"system.ssp: is a character device \(/dev/zero\), not a regular"
    ):
        load_ssp(link)
    _refused(atvsim("validate", link), "system.ssp: is a character device")
    with pytest.raises(SystemFileError, match=r"nowhere.ssp: no such SSP file"):
        load_ssp(tmp_path / "nowhere.ssp")


def test_an_ssp_that_is_a_fifo_is_refused(tmp_path):
    fifo = tmp_path / "system.ssp"
    os.mkfifo(fifo)
    _refused(atvsim("validate", fifo, timeout=30), "system.ssp: is a FIFO (named pipe)")


def test_an_fmu_that_is_a_symlink_to_dev_zero_or_a_fifo_is_refused(tmp_path):
    (tmp_path / "zero.fmu").symlink_to(ZERO)
    os.mkfifo(tmp_path / "pipe.fmu")
    spec = SystemSpec(
        [ComponentSpec("a", tmp_path / "zero.fmu"), ComponentSpec("b", tmp_path / "pipe.fmu")],
        SimulationSpec(step=0.1, stop=1.0),
    )
    with pytest.raises(InvalidSystemError) as err:
        validate_system(spec)
    msg = str(err.value)
    assert "component 'a'" in msg and "is a character device (/dev/zero), not a regular file" in msg
    assert "component 'b'" in msg and "is a FIFO (named pipe), not a regular file" in msg


def _at_once(call) -> BaseException | None:
    """What ``call()`` raised, within 10 s (a thread: a blocked open fails the test, not the run)."""
    raised: list[BaseException | None] = []

    def target() -> None:
        try:
            call()
            raised.append(None)
        except BaseException as err:  # handed to the test
            raised.append(err)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(10.0)
    assert raised, "blocked: still opening the FIFO after 10 s"
    return raised[0]


def test_a_system_file_that_is_a_fifo_is_refused(tmp_path):
    fifo = tmp_path / "system.toml"
    os.mkfifo(fifo)
    err = _at_once(lambda: load_system(fifo))  # opened without blocking: no writer is needed
    assert isinstance(err, SystemFileError)
    assert "system.toml: is a FIFO (named pipe), not a regular file" in str(err)


def test_a_text_file_past_its_limit_is_refused_before_it_is_read(tmp_path):
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:  # sparse: no disk is used
        f.truncate(MAX_TEXT_BYTES + 1)
    with pytest.raises(SystemFileError, match=r"big.toml: is 64.0 MiB, more than the limit of 64.0 MiB"):
        load_system(big)
    _refused(atvsim("validate", big), "big.toml: is 64.0 MiB, more than the limit of 64.0 MiB")


def test_a_file_profile_that_is_a_fifo_is_refused(tmp_path):
    os.mkfifo(tmp_path / "ride.csv")
    doc = tomllib.loads(FIG06.read_text())
    doc["__source__"] = str(tmp_path / "s.toml")
    doc["inputs"]["speed"] = {"kind": "file", "path": "ride.csv", "column": "speed"}
    err = _at_once(lambda: parse_scenario(doc))
    assert isinstance(err, InvalidSystemError)
    assert re.search(r"inputs.speed.path: .*ride.csv: is a FIFO \(named pipe\)", str(err)), str(err)


def test_a_regular_file_has_no_problem_and_a_missing_one_says_so(tmp_path):
    (tmp_path / "a.toml").write_text("x = 1\n")
    assert file_problem(tmp_path / "a.toml", "system") is None
    assert file_problem(tmp_path / "b.toml", "system") == "no such system file"
    (tmp_path / "c.toml").symlink_to(tmp_path / "b.toml")
    assert file_problem(tmp_path / "c.toml", "system") == "no such system file (a symlink to a missing file)"
    assert file_problem(tmp_path, "system") == "is a folder, not a regular file; nothing was read"
