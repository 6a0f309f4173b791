"""Measured inputs (issue 14 §2): a profile of kind "file" reads a column of a CSV or
Parquet file against its time column, with units from the file, and refuses bad data
naming the file, the row and the column. A logged ride made by the plant drives a
scenario with the real plant and WSM FMUs."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from atvsim.scenario import load_scenario, run_scenario, scenario_system
from cosim.errors import InvalidSystemError
from cosim.system import Interpolation

ROOT = Path(__file__).resolve().parents[1]
RIDE = ROOT / "scenarios" / "rides" / "logged_ride.toml"


def scenario(folder: Path, steering: str, extra: str = "") -> Path:
    path = folder / "s.toml"
    path.write_text(f'system = "plant+wsm"\nstop = 2.0\n{extra}[inputs.steering]\n{steering}\n')
    return path


def write_csv(path: Path, rows: list[list[str]]) -> Path:
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    return path


def steering_table(path: Path):
    sc = load_scenario(path)
    return sc.inputs["steering"].table(sc.stop, 0.01)


def test_a_csv_column_with_units_in_its_header_becomes_an_si_profile(tmp_path):
    write_csv(tmp_path / "log.csv", [["time [s]", "steer [deg]"], ["0", "0"], ["1", "2"], ["2.5", "-3"]])
    times, values, interp = steering_table(
        scenario(tmp_path, 'kind = "file"\npath = "log.csv"\ncolumn = "steer"\ninterpolation = "previous"')
    )
    assert times == (0.0, 1.0, 2.5) and interp is Interpolation.PREVIOUS
    assert values == pytest.approx((0.0, math.radians(2.0), math.radians(-3.0)), abs=1e-15)


def test_a_parquet_column_takes_its_unit_from_the_field_metadata(tmp_path):
    field = pa.field("steer", pa.float64(), metadata={"unit": "deg"})
    table = pa.table(
        {"t": [0.0, 1.0], "steer": [0.0, 4.0]}, schema=pa.schema([pa.field("t", pa.float64()), field])
    )
    pq.write_table(table, tmp_path / "log.parquet")
    times, values, interp = steering_table(
        scenario(tmp_path, 'kind = "file"\npath = "log.parquet"\ncolumn = "steer"\ntime = "t"')
    )
    assert times == (0.0, 1.0) and interp is Interpolation.LINEAR
    assert values[1] == pytest.approx(math.radians(4.0), rel=1e-15)


@pytest.mark.parametrize(
    "rows, column, message",
    [
        (
            [["time", "steer"], ["0", "0"], ["1", "1"], ["1", "2"]],
            "steer",
            "row 4, column 'time': time 1.0 does not increase",
        ),
        (
            [["time", "steer"], ["0", "0"], ["1", "nan"]],
            "steer",
            "row 3, column 'steer': nan is not a finite number",
        ),
        ([["time", "steer"], ["0", "0"], ["1", "x"]], "steer", "row 3, column 'steer': 'x' is not a number"),
        ([["time", "steer"], ["0", "0"]], "steering", "no column 'steering'; the file has: steer, time"),
        ([["time", "steer [furlong]"], ["0", "0"]], "steer", "has the unit 'furlong'; known units:"),
    ],
)
def test_bad_data_is_refused_naming_the_file_the_row_and_the_column(tmp_path, rows, column, message):
    log = write_csv(tmp_path / "log.csv", rows)
    path = scenario(tmp_path, f'kind = "file"\npath = "log.csv"\ncolumn = "{column}"')
    with pytest.raises(InvalidSystemError) as err:
        load_scenario(path)
    text = str(err.value)
    assert str(path) in text and "inputs.steering" in text and str(log) in text, text
    assert message in text, text


def test_a_missing_file_is_refused_before_anything_runs(tmp_path):
    path = scenario(tmp_path, 'kind = "file"\npath = "nowhere.csv"\ncolumn = "steer"')
    with pytest.raises(InvalidSystemError, match=r"nowhere\.csv: no such profile file"):
        load_scenario(path)


@pytest.mark.exudyn
def test_a_logged_ride_drives_the_plant(tmp_path):
    """The shipped ride (recorded from the plant's own Fig. 14 run, km/h and deg in its
    header) replayed: the plant's steering sensor reads the logged steering, its speed
    follows the logged speed, and the LLT passes 0.8 as in the recording."""
    log = np.genfromtxt(RIDE.with_suffix(".csv"), delimiter=",", names=True)
    t_log, v_log, d_log = log["time_s"], log["speed_kmh"] / 3.6, np.radians(log["steering_deg"])
    sc = load_scenario(RIDE)
    assert len(scenario_system(sc).inputs) >= 2
    r = run_scenario(sc, tmp_path)
    t = r["time"]
    # the steering sensor reads the steering of the step before: 0.01 s at most 1 deg/s
    assert np.abs(r["plant.steering_angle"] - np.interp(t, t_log, d_log)).max() < math.radians(1.0) * 0.0101
    late = t > 5.0
    assert np.abs(r["plant.speed"][late] - np.interp(t[late], t_log, v_log)).max() < 0.3
    assert r["plant.LLT"].max() > 0.8


@pytest.mark.compiler
def test_results_carry_their_units_and_replay_as_a_measured_input(tmp_path):
    """A run's results.parquet has each field's unit (the FMUs' declared ones) in its
    metadata, results.units.json the CSV's; a file profile reads results.csv back with
    those units (rad here, SI: unchanged; a column of another dimension, as the yaw rate's
    rad/s, is refused for the steering)."""
    import json

    from cosim import ComponentSpec, RecordSpec, SimulationSpec, SystemSpec, simulate
    from fmus.wsm.build import build_wsm_fmu

    fmu = build_wsm_fmu(tmp_path / "fmu")
    spec = SystemSpec(
        [ComponentSpec("wsm", fmu, start={"v": 5.0, "delta": 0.05})],
        SimulationSpec(step=0.02, stop=0.2),
        [],
        record=RecordSpec(("wsm.yaw_rate", "wsm.llt", "wsm.alarm", "wsm.delta"), 0.02),
    )
    simulate(spec, tmp_path / "run")
    schema = pq.read_schema(tmp_path / "run" / "results.parquet")
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}
    assert units == {
        "time": "s",
        "wsm.yaw_rate": "rad/s",
        "wsm.llt": "1",
        "wsm.alarm": "",
        "wsm.delta": "rad",
    }
    sidecar = json.loads((tmp_path / "run" / "results.units.json").read_text())
    assert sidecar == {
        "time": "s",
        "wsm.yaw_rate": "rad/s",
        "wsm.llt": "1",
        "wsm.alarm": None,
        "wsm.delta": "rad",
    }
    path = scenario(tmp_path, 'kind = "file"\npath = "run/results.csv"\ncolumn = "wsm.delta"')
    times, values, _ = steering_table(path)
    recorded = pq.read_table(tmp_path / "run" / "results.parquet")
    assert times == tuple(recorded.column("time").to_pylist())
    assert values == tuple(recorded.column("wsm.delta").to_pylist())
    yaw = scenario(tmp_path, 'kind = "file"\npath = "run/results.csv"\ncolumn = "wsm.yaw_rate"')
    with pytest.raises(
        InvalidSystemError, match=r"column 'wsm.yaw_rate' is in 'rad/s' \(s-1.rad\), not a unit"
    ):
        load_scenario(yaw)
