"""``atvsim report`` on a real (small) campaign of the plant: heat maps, time plots, Table 3."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.exudyn
def test_report_of_a_small_morphology_campaign(tmp_path):
    campaign = tmp_path / "mini.toml"
    campaign.write_text(f"""
name = "mini"
base = "{(ROOT / "scenarios" / "paper" / "fig16_morphology.toml").as_posix()}"
[[sweep]]
kind = "grid"
"vehicle.morphology" = ["ISM", "SISM"]
"inputs.speed.to" = [3.0, 5.0]
"inputs.steering.to" = [6.0, 8.0]
"stop" = [7.0]
[[metric]]
name = "llt_ss"
kind = "mean_last"
variable = "plant.LLT"
seconds = 1.0
""")
    out = tmp_path / "camp"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "atvsim.cli",
            "campaign",
            "run",
            str(campaign),
            "-o",
            str(out),
            "--workers",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    rep = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "report", str(out)], capture_output=True, text=True, timeout=120
    )
    assert rep.returncode == 0, rep.stderr
    md = (out / "report" / "report.md").read_text()
    assert "8 runs: 8 done, 0 failed" in md
    assert "| morphology=ISM |" in md and "| morphology=SISM |" in md
    assert (out / "base.toml").read_text() == (
        ROOT / "scenarios" / "paper" / "fig16_morphology.toml"
    ).read_text()
    for png in ("camp_llt_ss.png", "camp_time.png"):
        assert (out / "report" / png).read_bytes()[:4] == b"\x89PNG"


def _store(root: Path, points: list[dict], metric) -> None:
    """A campaign store of finished runs at ``points`` (their overrides), each with the
    metric ``llt_ss = metric(point)``, and the campaign file the store keeps."""
    import numpy as np

    from atvsim.campaign.spec import RunSpec
    from atvsim.campaign.store import CampaignStore, RunOutcome, Status

    base = ROOT / "scenarios" / "paper" / "fig16_morphology.toml"
    root.mkdir(parents=True)
    (root / "campaign.toml").write_text(f'name = "x"\nbase = "{base.as_posix()}"\n')
    (root / "base.toml").write_text(base.read_text())  # as the runner copies it
    store = CampaignStore(root)
    runs = [RunSpec(f"{i:064x}", p, {}) for i, p in enumerate(points)]
    store.plan(runs)
    for r in runs:
        out = RunOutcome(r.id, Status.DONE, metrics={"llt_ss": metric(r.parameters)})
        out.data = {"time": np.arange(3.0), "plant.LLT": np.full(3, metric(r.parameters))}
        out.data["plant.roll"] = np.zeros(3)
        out.units = {"time": "s", "plant.LLT": "1", "plant.roll": "rad"}
        store.record(out, r.parameters)


@pytest.mark.heavy
def test_a_grip_by_steering_sweep_gets_a_heat_map_with_units_and_no_none(tmp_path):
    from atvsim.report import write_report

    pts = [{"ground.mu": mu, "inputs.steering.to": d} for mu in (0.5, 0.8) for d in (4.0, 8.0)]
    _store(tmp_path / "c", pts, lambda p: 0.05 * p["inputs.steering.to"] * p["ground.mu"] + 0.3)
    md = write_report(tmp_path / "c").read_text()
    assert "None" not in md, md
    assert "## llt_ss over steering to [deg] × μ [1]" in md, md  # fig16's steering is in degrees
    # one configuration: no table of configurations against the nominal one
    assert "Improvement against the nominal" not in md, md
    assert (tmp_path / "c" / "report" / "c_llt_ss.png").read_bytes()[:4] == b"\x89PNG"


def test_one_swept_key_gets_a_line_plot(tmp_path):
    from atvsim.report import write_report

    _store(tmp_path / "c", [{"ground.mu": mu} for mu in (0.4, 0.6, 0.8)], lambda p: p["ground.mu"])
    md = write_report(tmp_path / "c").read_text()
    assert "None" not in md and "## llt_ss against μ [1]" in md, md
    assert "Improvement against the nominal" not in md, md
    assert (tmp_path / "c" / "report" / "c_llt_ss.png").read_bytes()[:4] == b"\x89PNG"


def test_axis_labels_carry_units():
    from atvsim.report import axis_label

    assert axis_label("inputs.speed.to") == "speed to [m/s]"
    assert axis_label("inputs.steering.to", {"inputs": {"steering": {"unit": "deg"}}}) == "steering to [deg]"
    assert axis_label("inputs.steering.to", {"inputs": {"steering": {}}}) == "steering to [rad]"
    assert axis_label("inputs.steering.end") == "steering end [s]"
    assert axis_label("ground.patch.0.mu") == "μ (patch.0) [1]"
    assert axis_label("vehicle.pilot") == "vehicle.pilot"


def test_the_metric_is_the_campaigns_own_and_an_unknown_one_is_refused_naming_them(tmp_path):
    from atvsim.report import ReportError, write_report

    pts = [{"ground.mu": mu, "vehicle.morphology": m} for mu in (0.4, 0.8) for m in ("ISM", "SISM")]
    _store(
        tmp_path / "c", pts, lambda p: p["ground.mu"] + (0.1 if p["vehicle.morphology"] == "SISM" else 0.0)
    )
    with (tmp_path / "c" / "campaign.toml").open("a") as f:
        f.write('[[metric]]\nname = "llt_ss"\nkind = "mean_last"\nvariable = "plant.LLT"\nseconds = 2.0\n')
    md = write_report(tmp_path / "c").read_text()  # no --metric: the campaign's first
    assert "## llt_ss against μ [1]" in md, md
    # two configurations: the comparison is there, the SISM's 0.1 above at the nominal grip
    assert "Improvement against the nominal" in md and "| morphology=SISM |" in md, md
    with pytest.raises(ReportError) as err:
        write_report(tmp_path / "c", metric="nope")
    assert "no metric 'nope'; its metrics: llt_ss" in str(err.value)


def test_every_run_is_a_row_of_runs_csv_with_its_parameters_metrics_and_outcome(tmp_path):
    import csv

    from atvsim.report import write_report

    pts = [{"ground.mu": mu} for mu in (0.4, 0.6, 0.8)]
    _store(tmp_path / "c", pts, lambda p: 2 * p["ground.mu"])
    write_report(tmp_path / "c")
    rows = list(csv.DictReader((tmp_path / "c" / "report" / "runs.csv").open()))
    assert [float(r["ground.mu"]) for r in sorted(rows, key=lambda r: float(r["ground.mu"]))] == [
        0.4,
        0.6,
        0.8,
    ]
    assert {r["status"] for r in rows} == {"done"} and {r["rollover"] for r in rows} == {"0"}
    assert all(float(r["llt_ss"]) == pytest.approx(2 * float(r["ground.mu"])) for r in rows)


def test_a_runs_parquet_keeps_each_columns_unit_for_the_time_plots(tmp_path):
    """Time plots have units on every axis: the store writes the FMU's unit into each
    column's Parquet field, and the report's y label reads it."""
    import pyarrow.parquet as pq

    from atvsim.report import column_unit

    _store(tmp_path / "c", [{"ground.mu": 0.5}], lambda p: 0.4)
    (run,) = (tmp_path / "c" / "runs").glob("*.parquet")
    schema = pq.read_schema(run)
    assert [column_unit(schema, n) for n in ("time", "plant.LLT", "plant.roll")] == ["s", "1", "rad"]


@pytest.mark.heavy
def test_a_run_whose_results_file_is_cut_short_is_reported_damaged_with_exit_3(tmp_path):
    """Issue 27's probe: a truncated run Parquet in a store made `atvsim report` exit 0
    and count it done. It is counted apart, left out of the plots, named, and the command
    exits 3 (a resume redoes it: the store's is_complete reads the same footer)."""
    from atvsim.campaign.store import CampaignStore

    root = tmp_path / "c"
    _store(root, [{"ground.mu": mu} for mu in (0.4, 0.6, 0.8)], lambda p: p["ground.mu"])
    cut = sorted((root / "runs").glob("*.parquet"))[0]
    cut.write_bytes(cut.read_bytes()[:100])
    rep = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "report", str(root)], capture_output=True, text=True, timeout=120
    )
    assert rep.returncode == 3, rep.stderr
    assert "1 run(s) of" in rep.stderr and cut.name in rep.stderr and "campaign run" in rep.stderr
    md = (root / "report" / "report.md").read_text()
    assert "3 runs: 2 done, 0 failed" in md and "1 run(s) damaged" in md and cut.name in md
    with CampaignStore(root) as store:
        assert not store.is_complete(cut.stem)  # a resume runs it again
