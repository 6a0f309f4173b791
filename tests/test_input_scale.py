"""Profiles and validation that scale (issue 27 §5): a table or file profile costs O(1) per
step and gives numpy.interp's bits; no profile kind holds more than MAX_SAMPLES points
(a file refused before it is read whole); validation of 200 000 outputs is linear."""

from __future__ import annotations

import bisect
import subprocess
import sys
import tomllib
import tracemalloc
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import atvsim.profiles
from atvsim.profiles import MAX_SAMPLES
from atvsim.scenario import parse_scenario
from cosim import ComponentSpec, RecordSpec, SimulationSpec, SystemSpec
from cosim.errors import InvalidSystemError
from cosim.manipulators import ProfileDriver
from cosim.system import InputProfile, Interpolation
from cosim.validation import validate_system

from .fmu_tools import many_outputs_fmu

ROOT = Path(__file__).resolve().parents[1]
FIG06 = ROOT / "scenarios" / "paper" / "fig06_rollover_high_grip.toml"


def _before(p: InputProfile):
    """The evaluation before issue 27: numpy.interp over the whole table, or bisect."""
    times, values = list(p.times), np.asarray(p.values, dtype=float)
    if p.interpolation is Interpolation.PREVIOUS:
        return lambda t: float(values[max(bisect.bisect_right(times, t + 1e-12) - 1, 0)])
    xp = np.asarray(times)  # what numpy.interp made of the list, once
    return lambda t: float(np.interp(t, xp, values))


def _tables(rng: np.random.Generator):
    for n in (1, 2, 3, 17, 400):
        times = np.cumsum(rng.choice([0.0, 0.01, 0.1, 0.37], size=n))  # equal times too: steps
        times += rng.uniform(-1.0, 1.0)
        values = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, size=n)
        yield tuple(times), tuple(values)
    dense = np.cumsum(rng.choice([0.0, 1e-4, 3e-3], size=3000))  # many points a step: searched
    yield tuple(dense), tuple(rng.normal(size=3000))


@pytest.mark.parametrize("interpolation", list(Interpolation))
def test_the_driver_gives_numpy_interps_bits_at_every_time(interpolation):
    rng = np.random.default_rng(27)
    for times, values in _tables(rng):
        lo, hi = times[0] - 0.5, times[-1] + 0.5
        at = np.concatenate([np.arange(lo, hi, 0.01), times, np.nextafter(times, -np.inf), [lo, hi]])
        profile = InputProfile("c.u", times, values, interpolation)
        driver, before = ProfileDriver(profile), _before(profile)
        forward = [driver.value(float(t)) for t in np.sort(at)]  # as a run asks: time advances
        assert forward == [before(float(t)) for t in np.sort(at)]
        shuffled = rng.permutation(at)  # and when time goes back
        assert [driver.value(float(t)) for t in shuffled] == [before(float(t)) for t in shuffled]


def test_a_step_of_a_long_table_costs_no_copy_of_it():
    # the probe: a 1e6-point steering table took 9.3 s for 200 steps, np.interp converting the
    # table (8 MB) at every step; the driver now touches two points a step
    n = 1_000_000
    t, v = np.arange(n) * 1e-3, np.sin(np.arange(n) * 1e-3)
    driver = ProfileDriver(InputProfile("c.u", tuple(t), tuple(v), Interpolation.LINEAR))
    tracemalloc.start()
    try:
        values = [driver.value(k * 0.01) for k in range(200)]
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 100_000, f"{peak} bytes allocated over 200 steps"
    assert values == [float(np.interp(k * 0.01, t, v)) for k in range(200)]


def _doc(tmp_path: Path, profile: dict) -> dict:
    doc = tomllib.loads(FIG06.read_text())
    doc["__source__"] = str(tmp_path / "s.toml")
    doc["inputs"]["speed"] = profile
    return doc


def _problems(doc: dict) -> str:
    with pytest.raises(InvalidSystemError) as err:
        parse_scenario(doc)
    return str(err.value)


def test_a_parquet_profile_past_the_limit_is_refused_on_its_footer(tmp_path):
    # the probe: a file profile of 5 million rows took 2.2 GB and 73 s for a 2 s run
    n = MAX_SAMPLES + 1
    t = np.arange(n) * 0.01
    pq.write_table(pa.table({"time": t, "speed": np.full(n, 5.0)}), tmp_path / "ride.parquet")
    msg = _problems(_doc(tmp_path, {"kind": "file", "path": "ride.parquet", "column": "speed"}))
    assert "inputs.speed.path" in msg and "ride.parquet" in msg
    assert f"{n} rows, more than the limit of 2e+06 points of a profile (MAX_SAMPLES)" in msg


def test_a_csv_profile_past_the_limit_is_refused_before_its_rows_are_parsed(tmp_path, monkeypatch):
    monkeypatch.setattr(atvsim.profiles, "MAX_SAMPLES", 100)  # the limit, made small to write
    rows = "".join(f"{k * 0.01},5\n" for k in range(150)) + "not,numbers\n"  # never parsed
    (tmp_path / "ride.csv").write_text("time,speed\n" + rows)
    msg = _problems(_doc(tmp_path, {"kind": "file", "path": "ride.csv", "column": "speed"}))
    assert "ride.csv: more than 100 rows, more than the limit of 1e+02 points" in msg
    # at the limit, read
    (tmp_path / "ride.csv").write_text("time,speed\n" + "".join(f"{k * 0.01},5\n" for k in range(100)))
    assert len(parse_scenario(_doc(tmp_path, {"kind": "file", "path": "ride.csv", "column": "speed"}))
               .inputs["speed"].times) == 100  # fmt: skip


def test_a_table_profile_past_the_limit_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(atvsim.profiles, "MAX_SAMPLES", 100)
    table = {"kind": "table", "times": [k * 0.1 for k in range(101)], "values": [1.0] * 101}
    msg = _problems(_doc(tmp_path, table))
    assert "inputs.speed.times: 101 points, more than the limit of 1e+02 points of a profile" in msg


def test_a_csv_profile_keeps_only_its_two_columns(tmp_path):
    (tmp_path / "ride.csv").write_text("time,a,speed,b\n0,x,1,y\n1,x,2,y\n")  # other columns unread
    s = parse_scenario(_doc(tmp_path, {"kind": "file", "path": "ride.csv", "column": "speed"}))
    assert s.inputs["speed"].times == (0.0, 1.0) and s.inputs["speed"].values == (1.0, 2.0)


def _many(fmu: Path, patterns: tuple[str, ...]) -> SystemSpec:
    return SystemSpec(
        [ComponentSpec("c", fmu)], SimulationSpec(step=0.1, stop=1.0), record=RecordSpec(patterns)
    )


def test_recorded_names_are_each_once_in_the_order_first_matched(tmp_path):
    fmu = many_outputs_fmu(tmp_path / "many.fmu", 30)
    resolved = validate_system(_many(fmu, ("c.y2*", "*", "c.y1", "c.u")))
    expected = ["c.y2", *(f"c.y{i}" for i in range(20, 30))]
    expected += [f"c.y{i}" for i in range(30) if f"c.y{i}" not in expected] + ["c.u"]
    assert resolved.recorded == expected


@pytest.mark.slow
def test_a_system_of_200000_outputs_validates(tmp_path):
    # the probe: 200 000 outputs recorded with ["*"] were still validating after 120 s
    # (a list search per name, quadratic: 66 s at 60 000); linear now, about 30 s on a
    # loaded machine, most of it FMPy reading the model description. The timeout is the
    # probe's hang guard, not a timing.
    fmu = many_outputs_fmu(tmp_path / "many.fmu", 200_000)
    code = (
        "import sys; from pathlib import Path; from tests.test_input_scale import _many; "
        "from cosim.validation import validate_system; "
        "r = validate_system(_many(Path(sys.argv[1]), ('*',))); print(len(r.recorded))"
    )
    p = subprocess.run(
        [sys.executable, "-c", code, str(fmu)], capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert p.returncode == 0 and p.stdout.split() == ["200000"], p.stderr
