"""Campaigns, tier 1: sweep expansion, run ids, validation errors, metrics, the store.

No Dask and no FMU here; the real-cluster tests are in ``test_campaign_dask.py``.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from atvsim.campaign import (
    CampaignStore,
    MetricKind,
    MetricSpec,
    RunOutcome,
    RunTask,
    Status,
    apply_override,
    canonical_json,
    execute_run,
    load_campaign,
    resolve_runs,
    run_id,
)
from atvsim.campaign.spec import format_key, parse_key
from cosim.errors import InvalidSystemError, Problem, SystemFileError

BASE = {
    "system": "plant",
    "stop": 10.0,
    "vehicle": {"morphology": "ISM", "drive": "2WD"},
    "inputs": {"speed": {"kind": "constant", "value": 5.0}, "integ.u": {"kind": "constant", "value": 1.0}},
    "events": [{"time": 1.0, "set": {"steering": 0.1}}],
    "__source__": "/somewhere/base.toml",
}


def write_campaign(tmp_path: Path, body: str, name: str = "camp.toml") -> Path:
    (tmp_path / "base.toml").write_text('stop = 1.0\n[vehicle]\nmorphology = "ISM"\n')
    path = tmp_path / name
    path.write_text('base = "base.toml"\n' + body)
    return path


def problems_of(path: Path) -> list[str]:
    with pytest.raises(InvalidSystemError) as info:
        load_campaign(path)
    return [str(p) for p in info.value.problems]


# ------------------------------------------------------------------ expansion


def test_grid_is_the_cartesian_product_last_key_fastest(tmp_path):
    path = write_campaign(
        tmp_path,
        '[[sweep]]\nkind = "grid"\n"vehicle.morphology" = ["ISM", "SISM"]\n'
        '"inputs.speed.value" = [1, 2, 3]\n',
    )
    runs = resolve_runs(load_campaign(path), BASE)
    assert [tuple(r.parameters.values()) for r in runs] == [
        ("ISM", 1),
        ("ISM", 2),
        ("ISM", 3),
        ("SISM", 1),
        ("SISM", 2),
        ("SISM", 3),
    ]
    assert runs[4].scenario["vehicle"]["morphology"] == "SISM"
    assert runs[4].scenario["inputs"]["speed"]["value"] == 2
    assert BASE["vehicle"]["morphology"] == "ISM", "the base must not be modified"


def test_list_zips_and_sweeps_multiply(tmp_path):
    body = (
        '[[sweep]]\nkind = "list"\nstop = [5.0, 6.0, 7.0]\n"inputs.speed.value" = [1.0, 2.0, 3.0]\n'
        '[[sweep]]\nkind = "grid"\n"vehicle.drive" = ["2WD", "4WD"]\n'
    )
    runs = resolve_runs(load_campaign(write_campaign(tmp_path, body)), BASE)
    assert len(runs) == 6
    assert [(r.scenario["stop"], r.scenario["inputs"]["speed"]["value"]) for r in runs[::2]] == [
        (5.0, 1.0),
        (6.0, 2.0),
        (7.0, 3.0),
    ]
    assert [r.scenario["vehicle"]["drive"] for r in runs[:2]] == ["2WD", "4WD"]


def test_lhs_has_one_sample_per_stratum_and_is_reproducible(tmp_path):
    body = (
        '[[sweep]]\nkind = "lhs"\nsamples = 10\nseed = 7\n'
        '"inputs.speed.value" = { min = 1.0, max = 6.0 }\nstop = { min = 2.0, max = 4.0 }\n'
    )
    spec = load_campaign(write_campaign(tmp_path, body))
    runs = resolve_runs(spec, BASE)
    assert len(runs) == 10
    for key, (lo, hi) in {"inputs.speed.value": (1.0, 6.0), "stop": (2.0, 4.0)}.items():
        x = np.array([r.parameters[key] for r in runs])
        strata = np.floor((x - lo) / (hi - lo) * 10).astype(int)
        assert sorted(strata) == list(range(10)), key
    assert [r.id for r in resolve_runs(load_campaign(write_campaign(tmp_path, body)), BASE)] == [
        r.id for r in runs
    ]
    other = resolve_runs(load_campaign(write_campaign(tmp_path, body.replace("seed = 7", "seed = 8"))), BASE)
    assert {r.id for r in other}.isdisjoint(r.id for r in runs)


def test_nested_tables_and_quoted_segments_are_the_same_key(tmp_path):
    quoted = '[[sweep]]\nkind = "grid"\n\'inputs."integ.u".value\' = [2.0, 3.0]\n'
    nested = '[[sweep]]\nkind = "grid"\n[sweep.inputs."integ.u"]\nvalue = [2.0, 3.0]\n'
    a = resolve_runs(load_campaign(write_campaign(tmp_path, quoted, "a.toml")), BASE)
    b = resolve_runs(load_campaign(write_campaign(tmp_path, nested, "b.toml")), BASE)
    assert [r.id for r in a] == [r.id for r in b]
    assert a[1].scenario["inputs"]["integ.u"]["value"] == 3.0
    assert list(a[0].parameters) == ['inputs."integ.u".value']


def test_no_sweep_is_one_run_of_the_base_and_duplicates_merge(tmp_path):
    assert len(resolve_runs(load_campaign(write_campaign(tmp_path, "")), BASE)) == 1
    body = '[[sweep]]\nkind = "grid"\nstop = [1.0, 2.0, 1.0]\n'
    assert len(resolve_runs(load_campaign(write_campaign(tmp_path, body)), BASE)) == 2


def test_keys_parse_and_format():
    assert parse_key('inputs."integ.u".value') == ("inputs", "integ.u", "value")
    assert format_key(("inputs", "integ.u", "value")) == 'inputs."integ.u".value'
    assert parse_key("events.0.time") == ("events", "0", "time")
    for bad in ("a..b", 'a."b', ".a", ""):
        with pytest.raises(ValueError):
            parse_key(bad)


def test_apply_override_sets_lists_and_new_leaves_but_not_missing_tables():
    doc = json.loads(json.dumps(BASE))
    apply_override(doc, "events.0.time", 2.5)
    apply_override(doc, "vehicle.pilot", True)
    assert doc["events"][0]["time"] == 2.5 and doc["vehicle"]["pilot"] is True
    with pytest.raises(KeyError, match="'ground' is not in the base scenario"):
        apply_override(doc, "ground.mu", 0.3)
    with pytest.raises(KeyError, match="not an index"):
        apply_override(doc, "events.3.time", 1.0)
    with pytest.raises(KeyError, match="is a value"):
        apply_override(doc, "stop.x", 1.0)


# ------------------------------------------------------------------ identity


def test_run_id_is_sha256_of_sorted_canonical_json_without_metadata():
    a = {"b": 1, "a": {"y": [1, 2], "x": 0.1}, "__source__": "/one/place.toml"}
    b = {"a": {"x": 0.1, "y": [1, 2]}, "b": 1, "__source__": "/another/place.toml"}
    assert canonical_json(a) == '{"a":{"x":0.1,"y":[1,2]},"b":1}'
    assert run_id(a) == run_id(b) and len(run_id(a)) == 64
    assert run_id({"b": 1.0}) != run_id({"b": 1}), "1 and 1.0 are different TOML values"
    assert run_id({"b": 0.1 + 0.2}) != run_id({"b": 0.3})


# ------------------------------------------------------------------ validation


def test_every_problem_names_the_file_the_key_and_the_valid_range(tmp_path):
    body = (
        'colour = "red"\n'
        '[[sweep]]\nkind = "cube"\nstop = [1]\n'
        '[[sweep]]\nkind = "grid"\nstop = []\n'
        '[[sweep]]\nkind = "list"\na = [1, 2]\nb = [1]\n'
        '[[sweep]]\nkind = "lhs"\nsamples = 0\nc = { min = 2.0, max = 1.0 }\n'
        '[[sweep]]\nkind = "grid"\nsamples = 3\nd = [1]\n'
        '[[metric]]\nname = "m"\nkind = "mean_last"\nvariable = "plant.LLT"\n'
        '[[metric]]\nname = "m"\nkind = "median"\nvariable = "plant.LLT"\n'
        '[[metric]]\nname = "f"\nkind = "final"\nvariable = "plant.LLT"\nseconds = 1.0\n'
    )
    path = write_campaign(tmp_path, body)
    found = problems_of(path)
    expected = [
        "key 'colour': unknown key; valid: name, description, base, sweep, metric",
        "sweep[0] key 'kind': 'cube' is not one of grid, list, lhs",
        "sweep[1] key 'stop': []: a grid key takes a non-empty list",
        "sweep[2]: the lists of a list sweep must have one length; got 'a': 2, 'b': 1",
        "sweep[3] key 'samples': 0: required, an integer >= 1",
        "sweep[3] key 'c': {'min': 2.0, 'max': 1.0}: an lhs key takes {min = a, max = b}, a <= b finite",
        "sweep[4] key 'samples': only lhs sweeps take 'samples'",
        "metric[0] key 'seconds': 0.0: mean_last needs seconds > 0 [s]",
        "metric[1] key 'name': 'm' is already defined",
        "metric[1] key 'kind': 'median' is not one of mean_last, max_abs, final, max, min, mean",
        "metric[2] key 'seconds': only mean_last takes 'seconds'",
    ]
    for text in expected:
        assert any(p.startswith(str(path)) and p.endswith(text) for p in found), (text, found)
    assert len(found) == len(expected), found


def test_a_key_swept_twice_and_a_missing_base_are_reported(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(
        'base = "nope.toml"\n[[sweep]]\nkind = "grid"\nx = [1]\n[[sweep]]\nkind = "list"\nx = [2]\n'
    )
    found = problems_of(path)
    assert any("key 'base': base scenario 'nope.toml' not found" in p for p in found), found
    assert any("sweep[1] key 'x': already swept by sweep[0]" in p for p in found), found


def test_keys_that_do_not_fit_the_base_scenario_are_all_named(tmp_path):
    body = '[[sweep]]\nkind = "grid"\n"ground.mu" = [0.3]\n"vehicle.morphology" = ["SISM"]\n"stop.x" = [1]\n'
    spec = load_campaign(write_campaign(tmp_path, body))
    with pytest.raises(InvalidSystemError) as info:
        resolve_runs(spec, BASE)
    found = [str(p) for p in info.value.problems]
    assert len(found) == 2, found
    assert "sweep[0] key 'ground.mu': 'ground' is not in the base scenario (that level has:" in found[0]
    assert "sweep[0] key 'stop.x': 'stop' is a value, not a table" in found[1]


def test_unreadable_files_are_system_file_errors(tmp_path):
    with pytest.raises(SystemFileError, match="no such campaign file"):
        load_campaign(tmp_path / "absent.toml")
    (tmp_path / "bad.toml").write_text("base = ")
    with pytest.raises(SystemFileError, match="not valid TOML"):
        load_campaign(tmp_path / "bad.toml")


# ------------------------------------------------------------------ metrics


def test_metrics_on_a_known_series():
    t = np.arange(0.0, 10.0 + 1e-9, 0.5)
    data = {"time": t, "x": np.sin(t), "y": t - 7.0}
    assert MetricSpec("m", MetricKind.MEAN_LAST, "y", seconds=2.0).evaluate(data) == pytest.approx(2.0)
    assert MetricSpec("m", MetricKind.MAX_ABS, "y").evaluate(data) == 7.0
    assert MetricSpec("m", MetricKind.FINAL, "y").evaluate(data) == 3.0
    assert MetricSpec("m", MetricKind.MAX, "x").evaluate(data) == pytest.approx(np.sin(t).max())
    assert MetricSpec("m", MetricKind.MIN, "y").evaluate(data) == -7.0
    assert MetricSpec("m", MetricKind.MEAN, "y").evaluate(data) == pytest.approx(-2.0)
    long = MetricSpec("m", MetricKind.MEAN_LAST, "y", seconds=100.0)
    assert long.evaluate(data) == pytest.approx(-2.0), "a window longer than the run takes all of it"
    with pytest.raises(KeyError, match=r"'plant.LLT' was not recorded \(recorded: x, y\)"):
        MetricSpec("llt", MetricKind.FINAL, "plant.LLT").evaluate(data)
    assert math.isnan(MetricSpec("m", MetricKind.FINAL, "y").evaluate({"time": t[:0], "y": t[:0]}))


# ------------------------------------------------------------------ store


def outcome(rid: str, status: Status = Status.DONE, n: int = 50) -> RunOutcome:
    t = np.linspace(0.0, 1.0, n)
    return RunOutcome(
        rid, status, wall_s=0.1, metrics={"m": 1.5}, data={"time": t, "a.y": 2 * t}, sim_status="completed"
    )


def test_store_records_once_and_trusts_only_complete_files(tmp_path):
    rid = "ab" * 32
    with CampaignStore(tmp_path) as store:
        (store.runs_dir / f".{rid}.parquet.x.tmp").write_bytes(b"half")
        store.close()
        store = CampaignStore(tmp_path)
        assert not list(store.runs_dir.glob("*.tmp")), "stale temp files are removed on open"
        store.plan([])
        assert not store.is_complete(rid)
        store.record(outcome(rid), {"k": 1})
        store.record(outcome(rid), {"k": 1})
        assert store.is_complete(rid)
        table = pq.read_table(store.parquet_path(rid))
        assert table.column_names == ["time", "a.y"]
        assert json.loads(table.schema.metadata[b"atvsim.parameters"]) == {"k": 1}
        rows = store.rows()
        assert len(rows) == 1 and rows[0]["status"] == "done" and rows[0]["parameters"] == {"k": 1}
        assert store.metrics() == {rid: {"m": 1.5}}
        # a truncated file (as a killed non-atomic writer would leave) is not trusted
        path = store.parquet_path(rid)
        path.write_bytes(path.read_bytes()[:100])
        assert not store.is_complete(rid)
        path.unlink()
        assert not store.is_complete(rid)
    db = sqlite3.connect(tmp_path / "index.sqlite")
    assert db.execute("SELECT count(*) FROM metrics").fetchone() == (1,)


def test_a_failed_run_keeps_its_partial_data_but_is_not_complete(tmp_path):
    rid = "cd" * 32
    with CampaignStore(tmp_path) as store:
        bad = outcome(rid, Status.FAILED)
        bad.error = "FmuCallError: boom"
        store.record(bad, {})
        assert store.parquet_path(rid).exists()
        assert not store.is_complete(rid)
        assert store.rows()[0]["error"] == "FmuCallError: boom"


# ------------------------------------------------------------------ the task, in this process


@dataclass
class Result:
    data: dict
    status: str = "completed"
    reason: str = "stop time reached"
    end_time: float = 1.0
    events: list = field(default_factory=list)


def returns_series(doc: dict, outdir: Path | None) -> Result:
    t = np.linspace(0.0, doc["stop"], 11)
    return Result({"time": t, "a.y": 3 * t})


def raises(doc: dict, outdir: Path | None) -> Result:
    raise InvalidSystemError([Problem("base.toml: key 'stop'", "must be >= 0")], "base.toml")


def test_execute_run_returns_outcomes_and_never_raises():
    ok = execute_run(
        RunTask("1" * 64, {"stop": 2.0}, (MetricSpec("y", MetricKind.FINAL, "a.y"),), returns_series)
    )
    assert ok.status is Status.DONE and ok.metrics == {"y": 6.0} and ok.wall_s >= 0
    assert ok.peak_rss_mb > 10 and ok.worker.endswith(f":{os.getpid()}")
    missing = (MetricSpec("llt", MetricKind.MAX_ABS, "plant.LLT"),)
    bad_metric = execute_run(RunTask("2" * 64, {"stop": 2.0}, missing, returns_series))
    assert bad_metric.status is Status.FAILED and "'plant.LLT' was not recorded" in bad_metric.error
    assert list(bad_metric.data) == ["time", "a.y"], "the series is kept for a failed metric"
    failed = execute_run(RunTask("3" * 64, {}, (), raises))
    assert failed.status is Status.FAILED and failed.error.startswith("InvalidSystemError: invalid system")
    assert "key 'stop'" in failed.error and not failed.data


def test_the_proof_counts_a_failed_run_as_a_failure_and_names_it(tmp_path):
    """A scenario whose closed-loop run failed is neither dropped nor paired: the table
    counts it and it is listed (atvsim.proof)."""
    from atvsim.campaign.spec import RunSpec
    from atvsim.campaign.store import CampaignStore, RunOutcome, Status
    from atvsim.proof import pairs, summary_table

    base = {"stop": 1.0, "ground": {"mu": 1.0}, "inputs": {"speed": {"kind": "constant", "value": 5.0}}}
    t = np.linspace(0.0, 1.0, 11)
    runs = []
    for mu in (0.5, 0.7):
        for system in ("plant+wsm", "plant+wsm+controller"):
            params = {"ground.mu": mu, "system": system}
            runs.append(RunSpec(f"{mu}-{system}".replace("+", "_"), params, base))
    with CampaignStore(tmp_path) as store:
        store.plan(runs)
        for run in runs:
            failed = run.parameters == {"ground.mu": 0.7, "system": "plant+wsm+controller"}
            data = {"time": t, "controller.v_cmd": np.full(11, 4.0), "controller.intervening": t > 0.5}
            outcome = RunOutcome(
                run.id,
                Status.FAILED if failed else Status.DONE,
                error="plant diverged" if failed else "",
                sim_status="" if failed else "terminated",
                metrics={} if failed else {"llt_max": 1.0},
                data={} if failed else data,
            )
            store.record(outcome, run.parameters)
    paired, unpaired = pairs(tmp_path, base)
    assert [p.parameters for p in paired] == [{"ground.mu": 0.5}]
    assert [(u.parameters, u.why) for u in unpaired] == [({"ground.mu": 0.7}, "closed loop failed")]
    table = summary_table(paired, unpaired)
    assert "| scenarios | 2 | 2 |" in table
    assert "| scenarios with a failed run (counted as failures) | 1 | 1 |" in table
