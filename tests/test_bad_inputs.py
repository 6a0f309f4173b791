"""Bad scenario inputs that used to pass the checks (issue 16, item 8): each is refused
before anything runs, with exit 3 and the file, the key (and the index) named."""

from __future__ import annotations

import copy
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from atvsim.scenario import MAX_SAMPLES, load_scenario, parse_scenario, scenario_system
from cosim.errors import InvalidInputError

ROOT = Path(__file__).resolve().parents[1]
FIG06 = ROOT / "scenarios" / "paper" / "fig06_rollover_high_grip.toml"


def _doc() -> dict:
    doc = tomllib.loads(FIG06.read_text())
    doc["__source__"] = "fig06.toml"
    return doc


def _set(path: str, value):
    def edit(doc):
        *head, last = path.split(".")
        node = doc
        for part in head:
            node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value

    return edit


CASES = [
    (_set("inputs.steering.values.2", float("nan")), "inputs.steering.values[2]: nan is not a finite number"),
    (_set("inputs.steering.values.3", float("inf")), "inputs.steering.values[3]: inf is not a finite number"),
    (_set("inputs.steering.times.1", float("-inf")), "inputs.steering.times[1]: -inf is not a finite number"),
    (
        _set("events", [{"time": 1.0, "set": {"speed": "fast"}}]),
        "events[0].set.speed: must be a finite number",
    ),
    (_set("wsm", "x"), "wsm: must be a table"),
    (_set("wsm", {"step": "x"}), "wsm.step: must be a finite number, got 'x'"),
    (_set("vehicle.parameters", "x"), "vehicle.parameters: must be a table of name = value"),
    (_set("expect", [1, 2]), "expect[0]: must be a table with 'kind'"),
    (_set("outputs.variables", 5), "outputs.variables: must be a list of strings"),
]


@pytest.mark.parametrize("edit, message", CASES, ids=[m.split(":")[0] for _, m in CASES])
def test_a_bad_value_names_its_key(edit, message):
    doc = _doc()
    edit(doc)
    with pytest.raises(InvalidInputError) as err:
        scenario_system(parse_scenario(doc))
    assert f"fig06.toml: {message}" in str(err.value)


def test_a_sampled_profile_too_long_to_hold_is_refused():
    """A sine over 1e9 s at 10 ms would be 1e11 points (745 GiB): refused, not a MemoryError."""
    doc = _doc()
    doc["stop"] = 1e9
    doc["inputs"]["speed"] = {"kind": "sine", "amplitude": 1.0, "frequency": 0.5}
    with pytest.raises(
        InvalidInputError, match=r"stop: 1e\+09 s at the step 0\.01 s samples inputs\.speed \(sine\)"
    ):
        parse_scenario(doc)
    doc["stop"] = 0.9 * MAX_SAMPLES * 0.01  # within the limit: accepted
    assert parse_scenario(doc).stop == doc["stop"]


def test_stop_when_takes_one_string_or_a_list():
    doc = _doc()
    doc["stop_when"] = "abs(plant.LLT) > 1"
    assert parse_scenario(doc).stop_when == ("abs(plant.LLT) > 1",)
    doc["stop_when"] = ["plant.x > 50", "abs(plant.LLT) > 1"]
    assert len(parse_scenario(doc).stop_when) == 2


@pytest.mark.heavy
def test_a_file_that_is_not_utf8_is_refused_with_exit_3(tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'stop = 1.0\ndescription = "\xff\xfe"\n')
    with pytest.raises(InvalidInputError, match="cannot be read: 'utf-8' codec"):
        load_scenario(bad)
    done = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "run", str(bad)], capture_output=True, text=True, cwd=ROOT
    )
    assert done.returncode == 3 and "latin1.toml" in done.stderr and "internal error" not in done.stderr


@pytest.mark.heavy
def test_nan_in_a_table_fails_on_the_terminal_before_the_run(tmp_path):
    doc = FIG06.read_text().replace("values = [0.0, 0.0, 3.0", "values = [0.0, nan, 3.0")
    scenario = tmp_path / "nan.toml"
    scenario.write_text(doc)
    assert copy.copy(doc) != FIG06.read_text()
    cmd = [sys.executable, "-m", "atvsim.cli", "run", str(scenario), "-o", str(tmp_path / "out")]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 3 and "inputs.steering.values[1]: nan is not a finite number" in done.stderr
    assert not (tmp_path / "out").exists()
