"""Nothing lost (issue 16, items 1 and 2): results stream to disk while a run goes, so a
SIGKILL keeps the rows up to the last flush and a summary saying "incomplete"; SIGINT
and SIGTERM stop a run after the step under way, write everything, and exit 130 and 143
with no traceback; the extraction folders of killed processes are removed by the next."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cosim.fmu import _remove_orphans

ROOT = Path(__file__).resolve().parents[1]
ATVSIM = [sys.executable, "-m", "atvsim.cli"]
CLOSED_LOOP = "scenarios/control/fig06_closed_loop.toml"  # 20 s of plant, WSM and controller


def _foreground() -> None:
    """In the child: SIGINT as in a terminal's foreground job. A background job (CI
    started with ``&``, ``nohup``) ignores SIGINT, and atvsim leaves an ignored signal
    ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _popen(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_foreground
    )


def _start(out: Path, target: str = CLOSED_LOOP) -> subprocess.Popen:
    return _popen([*ATVSIM, "run", target, "-o", str(out), "--no-progress"])


def _rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def _wait_for_rows(out: Path, proc: subprocess.Popen, n: int = 150, timeout: float = 120.0) -> None:
    """Until results.csv holds n rows: the run is stepping (and has flushed)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        csv_path = out / "results.csv"
        if csv_path.is_file() and len(_rows(csv_path)) > n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    raise AssertionError("the run wrote no rows in time")


@pytest.mark.exudyn
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_sigint_and_sigterm_stop_after_the_step_and_keep_everything(tmp_path, sig, code):
    out = tmp_path / "run"
    proc = _start(out)
    _wait_for_rows(out, proc)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, (stdout, stderr)
    name = signal.Signals(sig).name
    assert stdout.startswith(f"interrupted: interrupted by {name} at t = "), stdout
    assert "Traceback" not in stderr and "Fatal" not in stderr and "fmi2DoStep failed" not in stderr, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and 0 < summary["end_time"] < 20.0
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == len(_rows(out / "results.csv")) - 1 == summary["rows"] > 100
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert events[-1]["kind"] == "interrupted"


@pytest.mark.exudyn
def test_sigkill_keeps_the_rows_flushed_and_says_incomplete(tmp_path):
    out = tmp_path / "run"
    proc = _start(out)
    _wait_for_rows(out, proc, n=300)
    time.sleep(1.2)  # past one flush interval
    proc.kill()
    proc.communicate(timeout=60)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "incomplete" and "killed" in summary["reason"]
    rows = _rows(out / "results.csv")
    complete = [r for r in rows[1:] if len(r) == len(rows[0])]
    assert len(complete) > 300
    times = [float(r[0]) for r in complete]
    assert times == sorted(times) and times[0] == 0.0
    assert not (out / "results.parquet").exists()  # a Parquet file is written whole, at the end


@pytest.mark.compiler
def test_a_native_only_run_interrupted_keeps_its_steps(tmp_path):
    """Two native lags in a loop, on the C kernel, for far longer than the test waits:
    SIGINT gives exit 130, no traceback, and every step's row."""
    from fmus.native import build_bench_block

    block = build_bench_block(tmp_path)
    system = tmp_path / "long.toml"
    system.write_text(
        f"""
[simulation]
step = 0.001
stop = 100000.0
[components.a]
fmu = "{block}"
[components.b]
fmu = "{block}"
[[connections]]
from = "a.y"
to = "b.u"
[[connections]]
from = "b.y"
to = "a.u"
"""
    )
    out = tmp_path / "out"
    proc = _start(out, str(system))
    _wait_for_rows(out, proc, n=20000)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in stderr, (stdout, stderr)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["rows"] == summary["steps"] + 1 > 20000
    assert "C kernel" in summary["algorithm"], summary["algorithm"]


@pytest.mark.exudyn
def test_an_ignored_sigint_stays_ignored(tmp_path):
    """A background job ignores SIGINT (the shell's convention, and nohup's): the run goes
    on; SIGTERM still stops it."""
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [*ATVSIM, "run", CLOSED_LOOP, "-o", str(out), "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )  # fmt: skip
    _wait_for_rows(out, proc)
    proc.send_signal(signal.SIGINT)
    time.sleep(1.0)
    assert proc.poll() is None  # still running
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=120)
    assert proc.returncode == 143


def test_the_extraction_folders_of_killed_processes_are_removed(tmp_path):
    gone = subprocess.Popen(["true"])
    gone.wait()
    orphan = tmp_path / f"atvsim_fmus_{gone.pid}_abc"
    (orphan / "x").mkdir(parents=True)
    mine = tmp_path / f"atvsim_fmus_{os.getpid()}_def"
    mine.mkdir()
    _remove_orphans(tmp_path)
    assert not orphan.exists() and mine.exists()


@pytest.mark.slow
@pytest.mark.exudyn
def test_an_interrupted_campaign_exits_130_without_a_traceback(tmp_path):
    """SIGINT during a campaign: the runs under way are cancelled, the finished ones are
    in the store (a rerun resumes from them), exit 130 and one line, no traceback."""
    import sqlite3

    out = tmp_path / "campaign"
    proc = _popen([*ATVSIM, "campaign", "run", "scenarios/campaigns/fig16_morphology.toml", "-o", str(out)])
    t0 = time.monotonic()
    while time.monotonic() - t0 < 180:
        index = out / "index.sqlite"
        if index.is_file():
            with sqlite3.connect(index) as db:
                if db.execute("select count(*) from runs where status = 'done'").fetchone()[0] >= 2:
                    break
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (stdout, stderr[-2000:])
    assert "interrupted (SIGINT)" in stderr and "resumes" in stderr, stderr[-3000:]
    assert "Traceback" not in stderr, stderr[-3000:]
    with sqlite3.connect(out / "index.sqlite") as db:
        done = db.execute("select count(*) from runs where status = 'done'").fetchone()[0]
    assert 2 <= done < 60


def _run_hanging(tmp_path, out, parameters: str) -> subprocess.CompletedProcess:
    """``atvsim run --step-timeout 0.5`` of one component whose step never returns
    (``tests/fmus_py/atvsim_test_hang.py`` with ``parameters``), into ``out``."""
    from fmus.build import build_python_fmu

    fmu = build_python_fmu(ROOT / "tests" / "fmus_py" / "atvsim_test_hang.py", tmp_path / "fmus")
    system = tmp_path / "hang.toml"
    system.write_text(
        f'[simulation]\nstep = 0.01\nstop = 10.0\n[components.stuck]\nfmu = "{fmu}"\n'
        f"parameters = {{ {parameters} }}\n"
    )
    return subprocess.run(
        [*ATVSIM, "run", str(system), "-o", str(out), "--no-progress", "--step-timeout", "0.5"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


@pytest.mark.heavy
def test_a_step_past_the_step_timeout_fails_the_run_and_keeps_the_rows(tmp_path):
    """A component whose step never returns: ``--step-timeout 0.5`` ends the run 0.5 s into
    that step, exit 4, naming the step's time and the components, with the rows before."""
    out = tmp_path / "out"
    t0 = time.monotonic()
    done = _run_hanging(tmp_path, out, "hang_at = 0.5")
    assert done.returncode == 4, (done.stdout, done.stderr)
    assert 0.5 <= time.monotonic() - t0 < 60
    assert (
        "the step from t = 0.5 s of 'stuck' has run" in done.stderr
        and "past --step-timeout 0.5 s" in done.stderr
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "--step-timeout" in summary["reason"]
    rows = _rows(out / "results.csv")
    assert float(rows[-1][0]) == pytest.approx(0.5) and len(rows) == 52  # header, t = 0 ... 0.5


@pytest.mark.heavy
def test_a_step_holding_the_interpreter_past_the_step_timeout_is_ended_by_the_supervisor(tmp_path):
    """The step hangs in C with the Python interpreter held, so that the run's own watchdog
    cannot run: the supervisor of ``atvsim run`` ends it (issue 27, item 1), exit 4, with
    the step's time, the component and the call, and the rows before."""
    from atvsim.supervise import backstop

    out = tmp_path / "out"
    t0 = time.monotonic()
    done = _run_hanging(tmp_path, out, "hang_at = 0.5, hold_gil = true")
    assert done.returncode == 4, (done.stdout, done.stderr)
    assert backstop(0.5) <= time.monotonic() - t0 < 60
    assert "the step from t = 0.5 s of 'stuck' has run" in done.stderr, done.stderr
    assert "past --step-timeout 0.5 s (in fmi2DoStep" in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "--step-timeout" in summary["reason"]
    rows = _rows(out / "results.csv")
    assert float(rows[-1][0]) == pytest.approx(0.5) and len(rows) == 52  # header, t = 0 ... 0.5
