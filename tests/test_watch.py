"""Watched variables (``[simulation] watch``): what a run reports of them whether they are
recorded or not. A Boolean's or an Integer's every change is an event at the
communication point where it is first seen, one time everywhere (the event, its message,
the recorded row); a Real's largest magnitude is kept with its time. Real FMUs (the
example terminator, through FMPy)."""

from __future__ import annotations

import json

import pytest

from cosim.errors import InvalidSystemError
from cosim.execution import simulate
from cosim.observers import EventKind
from cosim.system import ComponentSpec, RecordSpec, SimulationSpec, SystemSpec, load_system


def _spec(fmus, watch, stop_time=0.7):
    return SystemSpec(
        [ComponentSpec("t", fmus["terminator"], parameters={"stop_time": stop_time})],
        SimulationSpec(step=0.1, stop=1.0, watch=watch),
        record=RecordSpec(("t.count",)),  # t.done and t.time are not recorded
    )


def test_a_watched_boolean_changes_once_at_the_point_it_is_seen_and_a_real_keeps_its_peak(fmus, tmp_path):
    r = simulate(_spec(fmus, ("t.done", "t.time", "t.count")), tmp_path)
    changes = [e for e in r.events if e.kind is EventKind.CHANGE]
    done = [e for e in changes if e.message.startswith("done:")]
    assert [(e.time, e.component, e.message) for e in done] == [
        (pytest.approx(0.7), "t", "done: false -> true")
    ]
    # the termination the FMU requested in that step carries the same time
    assert [e.time for e in r.events if e.kind is EventKind.TERMINATED] == [pytest.approx(0.7)]
    counts = [e for e in changes if e.message.startswith("count:")]
    assert [round(e.time, 9) for e in counts] == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
    assert counts[0].message == "count: 0 -> 1"
    assert [round(t, 9) for t in r["time"]] == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
    assert list(r["t.count"]) == [0, 1, 2, 3, 4, 5, 6, 7]  # the rows agree with the events
    summary = json.loads((tmp_path / "summary.json").read_text())
    watch = summary["watch"]
    assert watch["t.done"] == {
        "initial": False,
        "final": True,
        "changes": 1,
        "first_change": pytest.approx(0.7),
    }
    assert watch["t.count"]["changes"] == 7 and watch["t.count"]["final"] == 7
    assert watch["t.time"]["peak_abs"] == pytest.approx(0.7) and watch["t.time"][
        "peak_time"
    ] == pytest.approx(0.7)
    lines = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert {
        "time": pytest.approx(0.7),
        "kind": "change",
        "component": "t",
        "message": "done: false -> true",
    } in lines


def test_a_watched_variable_that_does_not_change_has_no_event(fmus, tmp_path):
    r = simulate(_spec(fmus, ("t.done",), stop_time=10.0), tmp_path)
    assert not [e for e in r.events if e.kind is EventKind.CHANGE]
    assert r.watch["t.done"] == {"initial": False, "final": False, "changes": 0, "first_change": None}


def test_an_unknown_watched_variable_is_refused_before_the_run_naming_the_key(fmus):
    with pytest.raises(InvalidSystemError) as err:
        simulate(_spec(fmus, ("t.dne",)))
    text = str(err.value)
    assert "simulation.watch[0] 't.dne'" in text and "done" in text  # what would be valid


def test_the_system_file_takes_watch(fmus, tmp_path):
    path = tmp_path / "system.toml"
    path.write_text(
        '[simulation]\nstep = 0.1\nstop = 1.0\nwatch = ["t.done"]\n'
        f'[components.t]\nfmu = "{fmus["terminator"]}"\nparameters = {{ stop_time = 0.5 }}\n'
    )
    spec = load_system(path)
    assert spec.simulation.watch == ("t.done",)
    r = simulate(spec)
    assert r.watch["t.done"]["first_change"] == pytest.approx(0.5)


def test_the_csv_header_carries_the_units_when_asked_and_a_file_profile_reads_them_back(fmus, tmp_path):
    import csv

    from atvsim.profiles import read_measured

    spec = _spec(fmus, ())
    spec = SystemSpec(
        spec.components, spec.simulation, record=RecordSpec(("t.time", "t.count"), header_units=True)
    )
    simulate(spec, tmp_path)
    header = next(csv.reader((tmp_path / "results.csv").open()))
    assert header[:2] == ["time [s]", "t.time [s]"]  # t.count has no unit: its name alone
    assert header[2] == "t.count"
    _, v, unit = read_measured(tmp_path / "results.csv", "time", "t.time")
    assert unit == "s" and v[-1] == pytest.approx(0.7)
    plain = tmp_path / "plain"
    simulate(_spec(fmus, ()), plain)
    assert next(csv.reader((plain / "results.csv").open())) == ["time", "t.count"]  # FMPy's plain names
