"""Outputs that cannot be mixed up, and a fault's own exit code and sentence (issue 27,
sections 2 and 3): a held output folder or campaign store refuses a second writer (exit 3,
naming it); an earlier run's files are moved aside; an input inside the output folder is
refused; an output that cannot be written (a full disk, a file too large, a name too
long, a read-only folder) exits 6 naming the file, with results.csv cut back to its last
whole row; a corrupt index, deep TOML and a non-numeric SSP value exit 3 naming the file
and key; a second SIGINT exits 130 as the first. No traceback, no "internal error"."""

from __future__ import annotations

import csv
import errno
import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from atvsim.campaign.store import CampaignStore
from cosim import simulate
from cosim.errors import OutputFolderError, OutputFolderInUseError, OutputWriteError, SystemFileError
from cosim.observers import Recorder

from .test_cli import system_file

ROOT = Path(__file__).resolve().parents[1]
ATVSIM = [sys.executable, "-m", "atvsim.cli"]


def _atvsim(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*ATVSIM, *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=120, **kw
    )


def _clean(done: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr, done.stderr


def _long_system(tmp_path: Path, fmus, stop: float = 1e5, step: float = 0.1) -> Path:
    path = system_file(tmp_path, fmus)
    text = path.read_text().replace("step = 0.1\nstop = 1.0", f"step = {step}\nstop = {stop}")
    path.write_text(text)
    return path


def _csv_rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def _whole_rows(path: Path) -> list[list[str]]:
    """The CSV's rows, after checking that it ends with a whole row (the terminator) and
    that every row has the header's number of fields."""
    data = path.read_bytes()
    assert data.endswith(b"\r\n"), data[-80:]
    rows = _csv_rows(path)
    assert {len(r) for r in rows} == {len(rows[0])}, {len(r) for r in rows}
    return rows


def _foreground() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # as a terminal's foreground job


def _start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_foreground
    )


def _wait_for(path: Path, proc: subprocess.Popen, rows: int = 2, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.is_file() and len(_csv_rows(path)) > rows:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f"{path} got no rows in time")


# --------------------------------------------------------------------------- section 2


@pytest.mark.heavy
def test_a_second_run_into_a_held_folder_is_refused_naming_the_holder(fmus, tmp_path):
    out = tmp_path / "out"
    first = _start([*ATVSIM, "run", str(_long_system(tmp_path, fmus)), "-o", str(out), "--no-progress"])
    try:
        _wait_for(out / "results.csv", first)
        (tmp_path / "b").mkdir()
        t0 = time.monotonic()
        second = _atvsim("run", system_file(tmp_path / "b", fmus), "-o", out)
        assert second.returncode == 3, second.stderr
        assert time.monotonic() - t0 < 30  # at once: not after waiting for the first
        assert f"is in use by process {first.pid} (" in second.stderr and str(out) in second.stderr
        _clean(second)
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert first.returncode == 130
    rows = _whole_rows(out / "results.csv")  # one run's rows only
    times = [float(r[0]) for r in rows[1:]]
    assert times == sorted(times) and len(set(times)) == len(times)


def test_a_second_campaign_driver_is_refused_and_runs_nothing(tmp_path):
    store_dir = tmp_path / "store"
    holder = _start(
        [
            sys.executable,
            "-c",
            "import sys, time; from atvsim.campaign.store import CampaignStore\n"
            f"s = CampaignStore({str(store_dir)!r}); print('held', flush=True); time.sleep(60)",
        ]
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(
            OutputFolderInUseError, match=rf"campaign store .* is in use by process {holder.pid} "
        ):
            CampaignStore(store_dir)
    finally:
        holder.kill()
        holder.communicate()
    CampaignStore(store_dir).close()  # the OS released the dead holder's lock


def test_one_process_may_hold_a_folder_twice_and_the_lock_is_released(fmus, tmp_path):
    from cosim.outputs import hold_folder

    with hold_folder(tmp_path / "o") as a, hold_folder(tmp_path / "o") as b:
        assert a is b and a.depth == 2
    with hold_folder(tmp_path / "o") as c:
        assert c.depth == 1


@pytest.mark.heavy
def test_an_earlier_runs_files_are_moved_aside_and_the_summary_says_so(fmus, tmp_path):
    out = tmp_path / "out"
    ok = _atvsim("run", system_file(tmp_path, fmus), "-o", out, "--plot", "gain.y")
    assert ok.returncode == 0, ok.stderr
    old_csv = (out / "results.csv").read_bytes()
    (tmp_path / "f").mkdir()
    failing = _atvsim("run", system_file(tmp_path / "f", fmus, fail_time=0.5), "-o", out)
    assert failing.returncode == 4, failing.stderr
    _clean(failing)
    assert "were moved to previous/" in failing.stderr
    assert not (out / "plot.png").exists()
    import pyarrow.parquet as pq

    assert pq.read_table(out / "results.parquet").column("time").to_pylist()[-1] <= 0.5  # the new run's
    assert (out / "previous" / "plot.png").is_file() and (
        out / "previous" / "results.csv"
    ).read_bytes() == old_csv
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert any("plot.png" in n and "previous/" in n for n in summary["notes"]), summary["notes"]
    assert float(_csv_rows(out / "results.csv")[-1][0]) <= 0.5  # the new run's rows only
    # a third run: previous/ holds the second run's files only, never a mix
    assert _atvsim("run", system_file(tmp_path, fmus), "-o", out).returncode == 0
    assert not (out / "previous" / "plot.png").exists()
    assert json.loads((out / "previous" / "summary.json").read_text())["status"] == "failed"


@pytest.mark.heavy
def test_a_run_whose_input_lies_in_its_output_folder_is_refused(fmus, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    system = system_file(out, fmus)
    before = system.read_bytes()
    done = _atvsim("run", system, "-o", out)
    assert done.returncode == 3 and "holds this run's input" in done.stderr and "system.toml" in done.stderr
    _clean(done)
    assert system.read_bytes() == before and not (out / "results.csv").exists()


def test_a_file_profile_reading_the_output_folders_results_is_refused(fmus, tmp_path):
    """The probe: a profile reads o/results.csv while the run would write -o o."""
    out = tmp_path / "o"
    assert simulate(system_file(tmp_path, fmus), out).status.value == "completed"
    before = (out / "results.csv").read_bytes()
    with pytest.raises(OutputFolderError, match=r"holds this run's input .*results\.csv"):
        simulate(system_file(tmp_path, fmus), out, inputs=[out / "results.csv"])
    assert (out / "results.csv").read_bytes() == before and not (out / "previous").exists()


@pytest.mark.heavy
def test_a_scenario_file_profile_in_the_output_folder_is_refused_by_the_command(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "results.csv").write_text("time,speed\n0,1.0\n10,1.0\n")
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        'stop = 1.0\n[inputs]\nspeed = { kind = "file", path = "o/results.csv", column = "speed" }\n'
    )
    done = _atvsim("run", scenario, "-o", out)
    assert done.returncode == 3 and "holds this run's input" in done.stderr and "results.csv" in done.stderr
    _clean(done)
    assert (out / "results.csv").read_text() == "time,speed\n0,1.0\n10,1.0\n"


# --------------------------------------------------------------------------- section 3: I/O


def _enospc_after(monkeypatch, fd_name: str, budget: int) -> None:
    """os.write, as the OS does it on a disk that fills: ``budget`` bytes of the file named
    ``fd_name`` are written, then a short write, then ENOSPC."""
    real = os.write
    left = {"n": budget}

    def write(fd: int, data) -> int:
        if not os.readlink(f"/proc/self/fd/{fd}").endswith(fd_name):
            return real(fd, data)
        if left["n"] <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = real(fd, bytes(data[: left["n"]]))
        left["n"] -= n
        return n

    monkeypatch.setattr("cosim.observers.os.write", write)


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc to name an fd's file")
def test_a_full_disk_fails_the_run_with_whole_rows_events_and_summary(fmus, tmp_path, monkeypatch):
    monkeypatch.setattr(Recorder, "FLUSH_SECONDS", 0.0)  # every row goes to the OS at once
    _enospc_after(monkeypatch, "results.csv", 1500)
    out = tmp_path / "out"
    with pytest.raises(OutputWriteError) as caught:
        simulate(_long_system(tmp_path, fmus, stop=5.0), out)
    err = caught.value
    assert err.exit_code == 6 and err.errno == errno.ENOSPC and err.path == str(out / "results.csv")
    assert str(err).startswith("disk full at t = ") and "whole row(s)" in str(err)
    rows = _whole_rows(out / "results.csv")
    assert len(rows) > 2 and len((out / "results.csv").read_bytes()) <= 1500
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["reason"].startswith("disk full at t = ")
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert events[-1]["kind"] == "error" and "disk full" in events[-1]["message"]
    import pyarrow.parquet as pq

    assert pq.read_table(out / "results.parquet").num_rows > len(rows) - 1  # every row recorded


SET_LIMIT = textwrap.dedent(
    """
    import resource, signal, sys
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit: EFBIG, not a kill
    resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[1]), int(sys.argv[1])))
    from atvsim.cli import main
    sys.exit(main(sys.argv[2:]))
    """
)


@pytest.mark.heavy
def test_a_file_past_the_process_size_limit_exits_6_with_whole_rows(fmus, tmp_path):
    """A real OS error, no injection: RLIMIT_FSIZE stops results.csv mid-write (EFBIG)."""
    out = tmp_path / "out"
    system = _long_system(tmp_path, fmus, stop=20.0, step=0.001)
    limit = 400_000  # over the FMUs' largest file (extracted by the run), under the CSV
    done = subprocess.run(
        [sys.executable, "-c", SET_LIMIT, str(limit), "run", str(system), "-o", str(out), "--no-progress"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert done.returncode == 6, done.stderr
    _clean(done)
    assert "atvsim: failed: file too large at t = " in done.stderr and "results.csv" in done.stderr
    rows = _whole_rows(out / "results.csv")
    assert len(rows) > 1000 and (out / "results.csv").stat().st_size <= limit
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["reason"].startswith("file too large at t = ")
    assert (out / "events.jsonl").is_file()


def test_a_folder_that_turns_read_only_mid_run_exits_6_naming_the_file(fmus, tmp_path, monkeypatch):
    """The folder's new files fail (EROFS, as a remount read-only gives) once the run has
    started: the streamed CSV keeps its rows, the error names the first file refused."""
    import tempfile

    out = tmp_path / "out"
    real = tempfile.mkstemp
    started = {"on": False}

    def mkstemp(*args, **kw):
        if started["on"] and Path(kw.get("dir", "")) == out:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        return real(*args, **kw)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    original = Recorder.after_step

    def after_step(self, k, t):
        original(self, k, t)
        started["on"] = True  # from the first step on

    monkeypatch.setattr(Recorder, "after_step", after_step)
    with pytest.raises(
        OutputWriteError, match=r"read-only file system at t = 1 s: cannot write '.*results\.parquet'"
    ):
        simulate(system_file(tmp_path, fmus), out)
    assert len(_whole_rows(out / "results.csv")) == 12  # header, t = 0 ... 1


@pytest.mark.heavy
def test_an_output_name_too_long_exits_6_naming_it(fmus, tmp_path):
    out = tmp_path / ("o" * 300)
    done = _atvsim("run", system_file(tmp_path, fmus), "-o", out)
    assert done.returncode == 6 and "name too long" in done.stderr and "o" * 300 in done.stderr, done.stderr
    _clean(done)


def test_a_full_disk_under_a_campaign_store_names_the_file_and_keeps_the_run_pending(tmp_path, monkeypatch):
    import numpy as np

    from atvsim.campaign.spec import RunSpec
    from atvsim.campaign.store import RunOutcome, Status

    class FullFile:
        """A file on a full disk: its writes fail as the OS's do."""

        def __init__(self, f):
            self.f = f

        def write(self, data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __getattr__(self, name):
            return getattr(self.f, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

    with CampaignStore(tmp_path / "store") as store:
        store.plan([RunSpec("a" * 64, {}, {"x": 1})])
        real = os.fdopen
        monkeypatch.setattr("cosim.observers.os.fdopen", lambda *a, **k: FullFile(real(*a, **k)))
        outcome = RunOutcome("a" * 64, Status.DONE, data={"time": np.arange(3.0)})
        with pytest.raises(OutputWriteError, match=r"disk full: cannot write '.*runs/a+\.parquet'") as caught:
            store.record(outcome, {"x": 1})
        assert caught.value.exit_code == 6
        monkeypatch.undo()
        assert [r["status"] for r in store.rows()] == ["pending"] and not store.is_complete("a" * 64)
    assert not list((tmp_path / "store" / "runs").iterdir())  # no temporary file left


# --------------------------------------------------------------------------- section 3: bad input


def test_a_corrupt_store_index_exits_3_naming_it(tmp_path):
    store = tmp_path / "store"
    store.mkdir()
    (store / "index.sqlite").write_bytes(b"this is not a database" * 100)
    with pytest.raises(SystemFileError, match=r"index\.sqlite: the campaign index cannot be read"):
        CampaignStore(store)
    done = _atvsim("report", store)
    assert done.returncode == 3 and str(store / "index.sqlite") in done.stderr, done.stderr
    _clean(done)
    CampaignStore(store / "other").close()  # the refused open left no lock held
    with pytest.raises(SystemFileError):
        CampaignStore(store)


@pytest.mark.heavy
def test_deeply_nested_toml_exits_3_naming_the_file(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 50_000 + "]" * 50_000 + "\n")
    for command in ("run", "validate"):
        done = _atvsim(command, deep, *(["-o", tmp_path / "o"] if command == "run" else []))
        assert done.returncode == 3 and str(deep) in done.stderr and "nested too deeply" in done.stderr
        _clean(done)


def test_a_non_numeric_ssp_parameter_exits_3_naming_the_file_and_key(fmus, tmp_path):
    from .test_ssp import SSD_PARTNER, _partner_ssp

    ssp = _partner_ssp(fmus, tmp_path / "loop.ssp", SSD_PARTNER.replace('value="-0.5"', 'value="abc"'))
    done = _atvsim("run", ssp, "--step", "0.01", "-o", tmp_path / "o")
    assert done.returncode == 3, done.stderr
    assert f"{ssp}: component 'gain', parameter 'k': Real 'abc' is not a number" in done.stderr
    _clean(done)


# --------------------------------------------------------------------------- section 3: SIGINT


@pytest.mark.slow  # ten real runs: about 25 s
def test_two_sigints_in_quick_succession_exit_130_every_time(fmus, tmp_path):
    """The probe gave exit 130 in 13 of 17 tries; the others exit 4 (a Python FMU's
    KeyboardInterrupt as its fault) or 1. Ten tries, the second signal at once or soon."""
    system = _long_system(tmp_path, fmus, step=0.001)
    codes = []
    for i in range(10):
        out = tmp_path / f"run{i}"
        proc = _start([*ATVSIM, "run", str(system), "-o", str(out), "--no-progress"])
        _wait_for(out / "results.csv", proc)
        proc.send_signal(signal.SIGINT)
        time.sleep(0.002 * i)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
        codes.append(proc.returncode)
        assert proc.returncode == 130, (i, proc.returncode, stdout, stderr)
        assert "Traceback" not in stderr and "internal error" not in stderr and "Fatal" not in stderr, stderr
        assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert codes == [130] * 10


def test_sqlite_is_what_the_index_is(tmp_path):
    """The store's index stays a plain SQLite file others can read (the lock is a file of its own)."""
    with CampaignStore(tmp_path / "s"):
        pass
    assert sqlite3.connect(tmp_path / "s" / "index.sqlite").execute(
        "select count(*) from runs"
    ).fetchone() == (0,)
    assert (tmp_path / "s" / ".atvsim.lock").is_file()
