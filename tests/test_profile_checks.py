"""A scenario's input profiles checked against physics before the run: a named input's
unit must be of its kind, its values within a quad bike's limits (with a hint at the unit
meant), any unit of cosim.units on any profile, and a file profile that ends early or
whose unit contradicts its file said so."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from atvsim.scenario import parse_scenario
from cosim.errors import InvalidSystemError


def _doc(inputs: str, stop: float = 5.0, source: str = "s.toml") -> dict:
    return {**tomllib.loads(f'system = "plant"\nstop = {stop}\n{inputs}'), "__source__": source}


RAMP = 'kind = "ramp"\nstart = 1.0\nend = 2.0\nfrom = 0.0\nto = {to}\n'


def _refused(inputs: str) -> str:
    with pytest.raises(InvalidSystemError) as err:
        parse_scenario(_doc(inputs))
    return str(err.value)


def test_steering_in_radians_written_as_degrees_is_refused_with_the_hint():
    text = _refused("[inputs.steering]\n" + RAMP.format(to=4.0))
    assert "inputs.steering: steering reaches 4 rad (229.2 deg), past a quad bike's 45 deg" in text
    assert 'did you mean unit = "deg"? (then it reaches 4 deg)' in text


def test_a_speed_past_a_quad_bikes_top_speed_hints_at_km_per_h():
    text = _refused("[inputs.speed]\n" + RAMP.format(to=40.0))
    assert "speed reaches 40 m/s" in text and 'did you mean unit = "km/h"?' in text


def test_speed_in_km_per_h_is_converted_to_si():
    s = parse_scenario(_doc("[inputs.speed]\n" + RAMP.format(to=36.0) + 'unit = "km/h"\n'))
    _, values, _ = s.inputs["speed"].table(5.0, 0.01)
    assert max(values) == pytest.approx(10.0, rel=1e-12)  # 36 km/h


def test_a_unit_of_another_kind_is_refused_naming_what_is_valid():
    text = _refused("[inputs.speed]\n" + RAMP.format(to=1.0) + 'unit = "deg"\n')
    assert "inputs.speed.unit: 'deg' is not a unit of speed; give m/s or a unit of its kind" in text
    text = _refused("[inputs.steering]\n" + RAMP.format(to=1.0) + 'unit = "furlong"\n')
    assert "inputs.steering.unit" in text and "'km/h'" in text  # the valid units are listed


def test_degrees_within_the_lock_pass_and_past_it_are_refused_in_their_own_unit():
    s = parse_scenario(_doc("[inputs.steering]\n" + RAMP.format(to=30.0) + 'unit = "deg"\n'))
    assert max(s.inputs["steering"].table(5.0, 0.01)[1]) == pytest.approx(math.radians(30.0))
    text = _refused("[inputs.steering]\n" + RAMP.format(to=60.0) + 'unit = "deg"\n')
    assert "steering reaches 60 deg, past a quad bike's 45 deg" in text and "did you mean" not in text


def test_a_file_profile_that_ends_before_stop_is_noted_and_a_contradicting_unit_refused(tmp_path):
    csv = tmp_path / "ride.csv"
    t = np.arange(0.0, 2.001, 0.5)
    csv.write_text("time,steering [deg]\n" + "\n".join(f"{a:g},{2 * a:g}" for a in t) + "\n")
    scenario = tmp_path / "s.toml"
    doc = _doc(
        '[inputs.steering]\nkind = "file"\npath = "ride.csv"\ncolumn = "steering"\n', source=str(scenario)
    )
    s = parse_scenario(doc)
    assert s.notes == (
        "inputs.steering: ride.csv ends at t = 2 s, before stop = 5 s: its last value is held to the end",
    )
    with pytest.raises(InvalidSystemError) as err:
        parse_scenario(
            _doc(
                '[inputs.steering]\nkind = "file"\npath = "ride.csv"\ncolumn = "steering"\nunit = "rad"\n',
                source=str(scenario),
            )
        )
    assert "inputs.steering.unit: 'rad', but" in str(err.value) and "says 'deg'" in str(err.value)
    same = parse_scenario(
        _doc(
            '[inputs.steering]\nkind = "file"\npath = "ride.csv"\ncolumn = "steering"\nunit = "deg"\n',
            2.0,
            str(scenario),
        )
    )
    assert same.notes == () and max(same.inputs["steering"].table(2.0, 0.01)[1]) == pytest.approx(
        math.radians(4.0)
    )
