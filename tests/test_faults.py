"""Fault handling with real FMUs: errors name component, function, time and status,
carry the FMU's log, and the results up to the last completed step are on disk."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from cosim import (
    ComponentSpec,
    Connection,
    CouplingScheme,
    RunStatus,
    SimulationSpec,
    StepFailedError,
    SystemSpec,
    simulate,
)
from cosim.observers import EventKind


def failing_system(fmus, fail_times=(0.5,), algorithm=CouplingScheme.JACOBI) -> SystemSpec:
    comps = [ComponentSpec("counter", fmus["terminator"], parameters={"stop_time": 10.0})]
    comps += [
        ComponentSpec(f"bad{i}", fmus["fail"], parameters={"fail_time": ft})
        for i, ft in enumerate(fail_times)
    ]
    conns = [Connection("counter.time", f"bad{i}.u") for i in range(len(fail_times))]
    return SystemSpec(comps, SimulationSpec(step=0.1, stop=2.0, algorithm=algorithm), conns)


@pytest.mark.parametrize("algorithm", list(CouplingScheme))
def test_exception_inside_an_fmu_stops_the_run_with_partial_results(fmus, tmp_path, algorithm):
    with pytest.raises(StepFailedError) as info:
        simulate(failing_system(fmus, algorithm=algorithm), outdir=tmp_path)
    err = info.value
    (f,) = err.failures
    assert f.component == "bad0" and f.function == "fmi2DoStep"
    assert f.status == 4 and f.time == pytest.approx(0.5)
    assert any("deliberate failure" in line for line in f.log)
    msg = str(err)
    assert "component 'bad0'" in msg and "fmi2DoStep" in msg and "t = 0.5" in msg and "Fatal" in msg
    # Results up to the last completed step (t = 0.5) are on disk, in both formats.
    with open(tmp_path / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[-1]["time"]) == pytest.approx(0.5)
    assert float(rows[-1]["counter.time"]) == pytest.approx(0.5)
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "results.parquet")
    assert table.column("time").to_pylist()[-1] == pytest.approx(0.5)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["end_time"] == pytest.approx(0.5)
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert any(e["kind"] == "error" and e["component"] == "bad0" for e in events)
    assert err.result.status is RunStatus.FAILED and err.result.steps == 5


def test_every_failing_component_of_a_step_is_reported(fmus):
    with pytest.raises(StepFailedError) as info:
        simulate(failing_system(fmus, fail_times=(0.3, 0.3)))
    assert sorted(f.component for f in info.value.failures) == ["bad0", "bad1"]
    assert "2 components failed in the step at t = 0.3" in str(info.value)


def test_termination_request_is_a_clean_stop(fmus, tmp_path):
    spec = SystemSpec(
        [ComponentSpec("t", fmus["terminator"], parameters={"stop_time": 0.7, "warn_time": 0.3})],
        SimulationSpec(step=0.1, stop=5.0),
    )
    r = simulate(spec, outdir=tmp_path)
    assert r.status is RunStatus.TERMINATED
    assert r.end_time == pytest.approx(0.7) and r.steps == 7
    assert r["t.count"][-1] == 7 and bool(r["t.done"][-1]) is True
    kinds = [(e.kind, e.component) for e in r.events]
    assert (EventKind.TERMINATED, "t") in kinds
    warnings = [e for e in r.events if e.kind is EventKind.WARNING]
    # Logged during the step 0.2 -> 0.3: stamped with the point it reached, as its message
    # says and as the row recorded there (one time everywhere); the termination at 0.7 too.
    assert any("passed warn_time" in e.message and e.time == pytest.approx(0.3) for e in warnings)
    assert [e.time for e in r.events if e.kind is EventKind.TERMINATED] == [pytest.approx(0.7)]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "terminated"


def test_stop_condition_ends_the_run_after_the_step_it_holds(fmus):
    spec = SystemSpec(
        [ComponentSpec("t", fmus["terminator"], parameters={"stop_time": 10.0})],
        SimulationSpec(step=0.1, stop=5.0, stop_when=("t.count >= 4 and abs(t.time) > 0.35",)),
    )
    r = simulate(spec)
    assert r.status is RunStatus.STOPPED and r.steps == 4
    assert "t.count >= 4" in r.reason
    np.testing.assert_array_equal(r["t.count"], np.arange(5))


def test_failure_at_initialization_keeps_the_cause(fmus, tmp_path):
    # fail_time < 0: the very first step fails; nothing was completed, yet files exist.
    with pytest.raises(StepFailedError) as info:
        simulate(failing_system(fmus, fail_times=(-1.0,)), outdir=tmp_path)
    assert info.value.result.steps == 0
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "results.csv").is_file()


def test_progress_bar_hides_when_stderr_is_not_a_terminal(fmus, capsys):
    from cosim import Execution, validate_system
    from cosim.observers import Progress

    spec = SystemSpec(
        [ComponentSpec("t", fmus["terminator"], parameters={"stop_time": 10.0})],
        SimulationSpec(step=0.01, stop=2.0),
    )
    Execution(validate_system(spec), extra_observers=[Progress(after=0.0)]).run()
    err = capsys.readouterr().err
    assert "simulating" not in err and "200/200" not in err, err


def test_progress_bar_is_drawn_on_a_terminal(fmus):
    """The same run in a child whose stderr is a pseudo-terminal draws the bar."""
    import fcntl
    import os
    import pty
    import struct
    import subprocess
    import sys
    import termios

    script = (
        "import sys\n"
        "from cosim import ComponentSpec, Execution, SimulationSpec, SystemSpec, validate_system\n"
        "from cosim.observers import Progress\n"
        "spec = SystemSpec([ComponentSpec('t', sys.argv[1], parameters={'stop_time': 10.0})],"
        " SimulationSpec(step=0.01, stop=2.0))\n"
        "Execution(validate_system(spec), extra_observers=[Progress(after=0.0)]).run()\n"
    )
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a 100-column terminal
    child = subprocess.Popen([sys.executable, "-c", script, str(fmus["terminator"])], stderr=slave)
    os.close(slave)
    out = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        out += chunk
    assert child.wait(timeout=60) == 0
    os.close(master)
    text = out.decode(errors="replace")
    assert "simulating" in text and "200/200" in text, text
