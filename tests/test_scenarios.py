"""Scenario files: validation, profiles, expectations, and the shipped paper scenarios
run as a test suite with ``atvsim check`` (real plant and WSM FMUs)."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from atvsim.expectations import evaluate, parse_expectations, to_junit
from atvsim.profiles import KINDS, Profile, parse_profile
from atvsim.scenario import load_scenario, scenario_system
from cosim import InvalidSystemError, SystemFileError
from cosim.errors import Problems
from cosim.system import Interpolation

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scenario.toml"
    p.write_text(text)
    return p


def test_every_problem_names_the_file_key_and_valid_range(tmp_path):
    path = write(
        tmp_path,
        """
system = "tricycle"
stop = -1.0
speed = 3
[vehicle]
morphology = "ATV"
lean = "in"
[ground]
mu = 7.0
[inputs.steering]
kind = "zigzag"
[inputs.throttle]
value = 1.0
""",
    )
    with pytest.raises(InvalidSystemError) as info:
        load_scenario(path)
    msgs = [str(p) for p in info.value.problems]
    assert all(str(path) in m for m in msgs)
    joined = "\n".join(msgs)
    for needle in (
        "system: 'tricycle' is not valid",
        "stop: must be a finite number in [0, inf]",
        "speed: unknown key",
        "vehicle.morphology: 'ATV' is not valid; valid values: 'ISM', 'SISM'",
        "vehicle.lean: a lean behaviour needs a pilot",
        "ground.mu: must be a finite number in [0.01, 2]",
        "inputs.steering.kind: 'zigzag' is not valid",
        "inputs.throttle: unknown input",
    ):
        assert needle in joined, needle


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(SystemFileError, match="no such scenario file"):
        load_scenario(tmp_path / "none.toml")
    with pytest.raises(SystemFileError, match="not valid TOML"):
        load_scenario(write(tmp_path, "stop = [1,"))


def profile_table(value, stop, dt):
    problems = Problems("test")
    profile = parse_profile(value, problems, "inputs.x")
    assert not problems.found, problems.found
    return profile.table(stop, dt)


def test_profiles_become_tables():
    assert profile_table({"kind": "ramp", "start": 1, "end": 3, "from": 0, "to": 6}, 10, 0.01)[:2] == (
        (0.0, 1.0, 3.0),
        (0, 0, 6),
    )
    t, v, interp = profile_table({"kind": "step", "time": 2, "from": 1, "to": 0, "unit": "deg"}, 10, 0.01)
    assert interp is Interpolation.PREVIOUS and v == pytest.approx((np.radians(1), 0.0))
    t, v, _ = profile_table({"kind": "sine", "amplitude": 2.0, "frequency": 0.5}, 2.0, 0.01)
    assert len(t) == 201 and v[50] == pytest.approx(2.0 * np.sin(np.pi * 0.5))
    assert profile_table(3.5, 10, 0.01)[1] == (3.5,)
    assert profile_table({"times": [0, 1], "values": [0, 2]}, 10, 0.01)[2] is Interpolation.LINEAR


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        ({"kind": "ramp", "start": 3, "end": 1, "from": 0, "to": 6}, "inputs.x.end: must be >= start (3)"),
        ({"kind": "ramp", "start": 1, "from": 0, "to": 6}, "inputs.x.end: missing; it is required"),
        ({"kind": "step", "time": 1, "from": 0, "to": 1, "offset": 2}, "inputs.x.offset: unknown key"),
        ({"kind": "sine", "amplitude": 1, "frequency": -1}, "inputs.x.frequency: must be a finite number in"),
        ({"kind": "table", "times": [0, 2, 1], "values": [0, 1, 2]}, "inputs.x.times: must not decrease"),
        ({"kind": "constant", "value": 1, "unit": "furlong"}, "inputs.x.unit: 'furlong' is not valid"),
        (
            "fast",
            "inputs.x: must be a number or a table with 'kind' (constant, table, ramp, step, sine, file)",
        ),
    ],
)
def test_a_wrong_profile_is_named_with_what_would_be_valid(value, needle):
    problems = Problems("s.toml")
    assert parse_profile(value, problems, "inputs.x") is None
    assert any(needle in str(p) for p in problems.found), problems.found


def test_every_profile_kind_is_one_record_registered_once():
    """Adding a kind is one class in atvsim/profiles.py (docs/ARCHITECTURE.md): each kind
    parses from its own keys and samples itself; the scenario module names none of them."""
    assert set(KINDS) == {"constant", "table", "ramp", "step", "sine", "file"}
    for kind, cls in KINDS.items():
        assert issubclass(cls, Profile) and kind == cls.KIND
    scenario_source = (ROOT / "atvsim" / "scenario.py").read_text(encoding="utf-8")
    for cls in KINDS.values():
        assert cls.__name__ not in scenario_source, cls
    for kind in ("ramp", "sine", "constant"):
        assert kind not in scenario_source, kind


def expectations(items):
    problems = Problems("test")
    records = parse_expectations(problems, items)
    assert not problems.found, problems.found
    return records


def test_an_expectation_without_the_keys_of_its_kind_is_a_problem():
    problems = Problems("s.toml")
    parse_expectations(problems, [{"kind": "max_abs_below", "variable": "plant.LLT"}, {"kind": "soon"}])
    joined = "\n".join(map(str, problems.found))
    assert "expect[0].below: missing; a max_abs_below expectation needs variable, below" in joined
    assert "expect[1].kind: 'soon' is not valid" in joined


@pytest.mark.exudyn
def test_a_scenario_becomes_a_system():
    doc = load_scenario(ROOT / "scenarios" / "paper" / "fig17_pilot.toml")
    spec = scenario_system(doc)
    plant = spec.component("plant")
    assert plant.parameters["pilot"] is True and plant.parameters["morphology"] == 0
    targets = {p.target for p in spec.inputs}
    assert {"plant.speed_ref", "plant.steering", "plant.lean_lateral"} <= targets
    lean = next(p for p in spec.inputs if p.target == "plant.lean_lateral")
    assert max(lean.values) == pytest.approx(1.5 * np.radians(6.0))  # leaning in follows the steering
    assert "plant.rollover >= 1" in spec.simulation.stop_when


def test_expectation_failures_say_the_value_and_the_time(tmp_path):
    t = np.linspace(0, 10, 101)
    data = {"time": t, "plant.LLT": 0.1 * t, "wsm.alarm": t > 6.0, "plant.rollover": t > 20}
    outcomes = evaluate(
        expectations(
            [
                {"kind": "max_abs_below", "variable": "plant.LLT", "below": 0.9},
                {"kind": "alarm_before", "variable": "wsm.alarm", "time": 5.0},
                {"kind": "band", "variable": "plant.LLT", "min": 0.0, "max": 0.5, "start": 2.0},
                {"kind": "no_rollover"},
            ]
        ),
        data,
    )
    assert [o.passed for o in outcomes] == [False, False, False, True]
    assert "max |plant.LLT| = 1 at t = 10.000 s (limit 0.9)" in outcomes[0].message
    assert outcomes[1].time == pytest.approx(6.1) and "required by 5 s" in outcomes[1].message
    assert "t = 5.100 s" in outcomes[2].message
    xml = ET.parse(
        to_junit({"s.toml": outcomes, "bad.toml": "run failed\nbecause"}, tmp_path / "j.xml")
    ).getroot()
    suites = {s.get("name"): s for s in xml}
    assert suites["s.toml"].get("failures") == "3" and suites["bad.toml"].get("errors") == "1"


def test_a_window_the_run_did_not_reach_fails(tmp_path):
    """A run stopped early (a rollover) must not pass the checks of the windows it skipped."""
    t = np.linspace(0, 4, 41)
    data = {"time": t, "plant.LLT": 0.0 * t}
    outcomes = evaluate(
        expectations(
            [
                {"kind": "band", "variable": "plant.LLT", "min": -0.1, "max": 0.1, "start": 9.0, "end": 11.0},
                {"kind": "max_abs_below", "variable": "plant.LLT", "below": 0.5, "start": 2.0, "end": 6.0},
                {"kind": "band", "variable": "plant.LLT", "min": -0.1, "max": 0.1, "start": 1.0, "end": 4.0},
            ]
        ),
        data,
    )
    assert [o.passed for o in outcomes] == [False, False, True]
    assert "holds no sample, the run ended at t = 4.000 s" in outcomes[0].message
    assert "the run ended at t = 4.000 s, inside the window (it ends at 6 s)" in outcomes[1].message


@pytest.mark.slow
@pytest.mark.exudyn
def test_shipped_paper_scenarios_pass_atvsim_check(tmp_path):
    junit = tmp_path / "junit.xml"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "atvsim.cli",
            "check",
            str(ROOT / "scenarios" / "paper"),
            "-o",
            str(tmp_path / "out"),
            "--junit",
            str(junit),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    root = ET.parse(junit).getroot()
    assert len(root) >= 8  # every paper experiment
    assert sum(int(s.get("failures")) + int(s.get("errors")) for s in root) == 0
    assert sum(int(s.get("tests")) for s in root) >= 15


@pytest.mark.exudyn
def test_a_failed_expectation_makes_check_exit_5(tmp_path):
    path = write(
        tmp_path,
        """
system = "plant"
stop = 1.0
[inputs.speed]
value = 2.0
[[expect]]
kind = "final_above"
variable = "plant.speed"
above = 100.0
""",
    )
    p = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "check", str(path), "-o", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 5 and "FAIL" in p.stdout and "final plant.speed" in p.stdout


def _long_ride_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("long_ride", ROOT / "benchmarks" / "long_ride.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("long_ride", module)  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.exudyn
def test_the_ten_minute_ride_is_what_its_programme_writes():
    """The committed ride scenario is generated (``benchmarks/long_ride.py --write-scenario``)
    and stays a ride: 600 s, inside 0.2 g, over a programme of every kind of segment."""
    ride = _long_ride_module()
    p = ride.programme()
    written = ride.SCENARIO.read_text(encoding="utf-8")
    assert written == ride.scenario_text(p), "run: python benchmarks/long_ride.py --write-scenario"
    doc = load_scenario(ride.SCENARIO)
    assert doc.stop == 600.0 and p.peak_ay < 0.2 * 9.81
    kinds = " ".join(s.what for s in p.segments)
    for needle in ("straight at 1 m/s", "straight at 10 m/s", "circle", "slalom", "bank"):
        assert needle in kinds, needle
    assert {1, 2, 4, 6, 8, 10} <= {v for _, v in p.speed}
    rates = [abs(b[1] - a[1]) / (b[0] - a[0]) for a, b in itertools.pairwise(p.tilt) if b[0] > a[0]]
    assert max(rates) <= 0.5  # deg/s: a slow bank
    spec = scenario_system(doc)
    assert {"plant.speed_ref", "plant.steering", "plant.ground_tilt"} <= {i.target for i in spec.inputs}
    from atvsim.campaign import load_campaign, resolve_runs

    campaign = load_campaign(ROOT / "scenarios" / "campaigns" / "ten_minute_ride.toml")
    runs = resolve_runs(campaign, doc.document)
    assert sorted((r.scenario["vehicle"]["morphology"], r.scenario["vehicle"]["pilot"]) for r in runs) == [
        ("ISM", False),
        ("ISM", True),
        ("SISM", False),
        ("SISM", True),
    ]


def test_the_ride_through_the_device_is_the_ride_on_its_seed_and_counts_alarms_per_hour():
    """``long_ride.py --device``: the ride's scenario through plant+wsm+controller on a
    preset and seed, recorded at the WSM's rate; its report counts episodes per hour."""
    import dataclasses

    from atvsim.scenario import parse_scenario, read_document

    ride = _long_ride_module()
    doc = ride._device(read_document(ride.SCENARIO), "automotive", 3)
    scenario = parse_scenario(doc)
    assert scenario.system == "plant+wsm+controller" and scenario.sensors.seed == 3
    assert scenario.sensors.preset == "automotive" and doc["outputs"]["interval"] == 0.02
    assert {"wsm.alarm", "controller.intervening"} <= set(doc["outputs"]["variables"])
    assert ride.ride_folder(doc) == "ISM_seed3"
    assert ride._episodes([0, 1, 1, 0, 1, 0]) == 2 and ride._episodes([1, 0]) == 1
    base = ride.RideResult.broken("ISM", "")
    rides = [
        dataclasses.replace(base, end_time=600.0, completed=True, seed=s, alarm_episodes=a, interventions=i)
        for s, a, i in ((0, 0, 0), (1, 2, 1))
    ]
    text = "\n".join(ride.device_report(rides))
    assert "| ISM | 2 | 0.333 | 2 | 6.0 | 1 | 3.0 |" in text  # 1200 s: 2 episodes are 6 an hour
    assert rides[0].ok and not rides[1].ok


@pytest.mark.exudyn
def test_a_broken_learnt_parameter_file_is_invalid_input_exit_3(tmp_path, monkeypatch, capsys):
    """A learnt-parameter file that does not parse is the user's input, named with what to
    do, not an internal error (exit 3, not 1)."""
    import fmus.wsm.build as wsm_build
    from atvsim.cli import main

    monkeypatch.setattr(wsm_build, "VEHICLE_DIR", tmp_path)
    (tmp_path / "ISM_nopilot.json").write_text('{"format": "atvsim-wsm-parameters", "vehicle": {}}')
    scenario = tmp_path / "s.toml"
    scenario.write_text('system = "plant+wsm"\nstop = 0.1\n[vehicle]\nmorphology = "ISM"\n')
    with pytest.raises(SystemFileError, match=r"ISM_nopilot\.json: not a valid WSM parameter file"):
        scenario_system(load_scenario(scenario))
    assert main(["validate", str(scenario)]) == 3
    err = capsys.readouterr().err
    assert "ISM_nopilot.json" in err and "atvsim.learn --all" in err
