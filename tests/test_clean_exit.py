"""A clean exit (issue 16, item 3): pythonfmu 0.7.0's FMU wrapper reads freed memory in
``finalizePythonInterpreter`` at the exit of every process that loaded the plant FMU.
The ``atvsim`` command exits without running the libraries' destructors
(``atvsim.cli.entry``); under valgrind, a short plant scenario run by the command has no
invalid read or write at exit, nor has a worker-like process that installed
``atvsim.exit.at_exit_skip_destructors`` (what campaign workers do), while the same run
through ``main`` and a normal interpreter exit shows the fault (so the check can fail)."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.exudyn]

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = """description = "a short plant run for valgrind"
system = "plant"
stop = 0.1
[inputs]
speed = 2.0
[outputs]
variables = ["plant.LLT"]
"""


def _errors(log: str) -> list[str]:
    """valgrind's invalid reads, writes and frees, but the dynamic loader's own strncmp
    (glibc's word-wise string compare past a string's end: a known false positive)."""
    blocks = re.split(r"==\d+== \n", log)
    found = []
    for block in blocks:
        if not re.search(r"Invalid (read|write|free)", block):
            continue
        frames = re.findall(r"(?:at|by) 0x[0-9A-F]+: (.*)", block)
        if frames and "strncmp" in frames[0] and any("dl-load.c" in f for f in frames[:3]):
            continue
        found.append(block.strip())
    return found


def _valgrind(code: str, tmp_path: Path) -> str:
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed (.ci/run installs it): the exit check cannot run")
    (tmp_path / "short.toml").write_text(SCENARIO)
    # the command runs its run in a child process (atvsim.supervise): valgrind follows it
    cmd = [
        "valgrind",
        "--trace-children=yes",
        "--leak-check=no",
        "--error-exitcode=0",
        sys.executable,
        "-c",
        code,
    ]
    done = subprocess.run(
        cmd, capture_output=True, text=True, cwd=ROOT, timeout=900, env={"PYTHONMALLOC": "malloc", **_env()}
    )
    assert "completed: reached the stop time" in done.stdout, (done.stdout, done.stderr[-3000:])
    return done.stderr


def _env() -> dict:
    import os

    return {k: v for k, v in os.environ.items() if k != "PYTHONMALLOC"}


def test_the_command_exits_without_invalid_memory_access(tmp_path):
    out = tmp_path / "out"
    code = f"import sys; sys.argv = ['atvsim', 'run', {str(tmp_path / 'short.toml')!r}, '-o', {str(out)!r}, "
    code += "'--no-progress']; from atvsim.cli import entry; entry()"
    log = _valgrind(code, tmp_path)
    assert "finalizePythonInterpreter" not in log
    assert _errors(log) == []
    assert (out / "results.parquet").is_file()  # the exit handlers and the writes all ran


def test_a_worker_like_process_exits_clean_through_its_handler(tmp_path):
    """A process that ends by itself (a Dask worker): ``at_exit_skip_destructors`` makes
    its normal exit run the handlers and leave before the libraries' destructors."""
    code = "import sys; from atvsim.exit import at_exit_skip_destructors; at_exit_skip_destructors(); "
    code += f"from atvsim.cli import main; main(['run', {str(tmp_path / 'short.toml')!r}, "
    code += f"'-o', {str(tmp_path / 'out3')!r}, '--no-progress']); sys.exit(0)"
    log = _valgrind(code, tmp_path)
    assert "finalizePythonInterpreter" not in log and _errors(log) == []
    assert (tmp_path / "out3" / "summary.json").is_file()


def test_a_normal_interpreter_exit_shows_the_fault(tmp_path):
    """The control: the same run, leaving through the interpreter's normal exit."""
    code = (
        f"import sys; from atvsim.cli import main; sys.exit(main(['run', {str(tmp_path / 'short.toml')!r}, "
    )
    code += f"'-o', {str(tmp_path / 'out2')!r}, '--no-progress']))"
    log = _valgrind(code, tmp_path)
    assert any("finalizePythonInterpreter" in e for e in _errors(log)), log[-3000:]
