"""``atvsim.terrain_study``: the bump-on-a-slope thresholds from a campaign store (a tiny
synthetic one), and a run on past the plant's rollover flag (the plant, slow)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from atvsim.scenario import read_document
from atvsim.terrain_study import (
    HEIGHT,
    LENGTH,
    FollowThrough,
    follow_table,
    plot_study,
    read_points,
    reference_speed,
    threshold_table,
    thresholds,
)

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "terrain" / "bump_on_slope.toml"


def _store(root: Path, runs: list[tuple[dict, dict | None]]) -> None:
    """A campaign store of ``runs``: (overrides, metrics), metrics None for a failed run."""
    from atvsim.campaign.spec import RunSpec
    from atvsim.campaign.store import CampaignStore, RunOutcome, Status

    root.mkdir(parents=True)
    (root / "base.toml").write_text(BASE.read_text())
    specs = [RunSpec(f"{i:064x}", p, {}) for i, (p, _) in enumerate(runs)]
    with CampaignStore(root) as store:
        store.plan(specs)
        for spec, (_, metrics) in zip(specs, runs, strict=True):
            if metrics is None:
                store.record(RunOutcome(spec.id, Status.FAILED, error="plant diverged"), spec.parameters)
                continue
            out = RunOutcome(spec.id, Status.DONE, metrics=metrics)
            out.data = {"time": np.arange(3.0), "plant.LLT": np.full(3, metrics["llt_max"])}
            store.record(out, spec.parameters)


def _run(morphology: str, pilot: bool, length: float, height: float, rolled: bool, speed: float = 5.6):
    params = {"vehicle.morphology": morphology, "vehicle.pilot": pilot, LENGTH: length, HEIGHT: height}
    llt = 1.0 if rolled else 0.4 + 2.0 * height
    return params, {"rolled": float(rolled), "llt_max": llt, "roll_max": 0.02 + height, "speed_max": speed}


def test_thresholds_name_the_smallest_rollover_and_every_doubt(tmp_path):
    """The smallest height rolled over per vehicle and length; a failed run, a run with a
    non-physical impulse (speed past 1.5 x the reference) and a height above the
    threshold that did not roll over are named, not hidden."""
    runs = [_run("ISM", False, 0.2, h, h >= 0.1) for h in (0.0, 0.05, 0.1, 0.15)]
    runs += [(_run("ISM", False, 0.4, 0.05, False)[0], None)]  # failed
    runs += [_run("ISM", False, 0.4, 0.1, True, speed=18.6)]  # an impulse: no result
    runs += [_run("ISM", False, 0.4, h, r) for h, r in ((0.15, True), (0.2, False), (0.25, True))]
    runs += [_run("SISM", True, 0.2, h, False) for h in (0.0, 0.25)]
    _store(tmp_path / "c", runs)
    points = read_points([tmp_path / "c"])
    assert [p.vehicle for p in points][-1] == "SISM + pilot"
    speed = reference_speed(read_document(BASE))
    assert speed == pytest.approx(5.56)
    ts = {(t.vehicle, t.length): t for t in thresholds(points, speed)}
    ism = ts[("ISM", 0.2)]
    assert (ism.height, ism.below, ism.not_rolled_above, ism.failed) == (0.1, 0.05, (), ())
    doubt = ts[("ISM", 0.4)]
    assert (doubt.height, doubt.below, doubt.not_rolled_above) == (0.15, None, (0.2,))
    assert doubt.failed == (0.05, 0.1)
    none = ts[("SISM + pilot", 0.2)]
    assert none.height is None and none.max_height == 0.25
    table = threshold_table(list(ts.values()))
    assert "| ISM | 0.2 | 100 | 50 | - | - |" in table
    assert "| ISM | 0.4 | 150 | - | 200 | 50, 100 |" in table
    assert "| SISM + pilot | 0.2 | none up to 250 | 250 | - | - |" in table
    png = plot_study(points, tmp_path / "study.png", speed)
    assert png.read_bytes()[:4] == b"\x89PNG"
    follows = {
        ("ISM", 0.2): [FollowThrough(0.1, 8.1, None, 0.1, 11.0), FollowThrough(0.15, 8.1, 8.6, 0.61, 8.6)]
    }
    png = plot_study(points, tmp_path / "follow.png", speed, follows=follows, tipping_roll=0.596)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_a_vehicle_and_length_without_any_result_says_so(tmp_path):
    _store(tmp_path / "c", [(_run("SISM", False, 0.8, h, False)[0], None) for h in (0.1, 0.2)])
    (t,) = thresholds(read_points([tmp_path / "c"]), 5.56)
    assert t.height is None and t.max_height is None and t.failed == (0.1, 0.2)
    assert "| SISM | 0.8 | no result | - | - | 100, 200 |" in threshold_table([t])


def test_the_table_of_runs_run_on():
    runs = {
        ("ISM", 0.4): [
            FollowThrough(0.1, 8.13, None, 0.11, 11.0),
            FollowThrough(0.15, 8.1, 8.4, math.radians(35.0), 8.4),
        ]
    }
    table = follow_table(runs)
    assert "| ISM | 0.4 | 100 | 8.13 | no | 6.3 |" in table
    assert "| ISM | 0.4 | 150 | 8.10 | 8.40 | 35.0 |" in table


@pytest.mark.slow
@pytest.mark.exudyn
def test_a_run_on_past_the_flag_declares_as_the_campaign_and_tips_on_a_high_bump():
    """The plant alone, run on past its rollover flag: a 250 mm bump tips the ISM (its roll
    against the ground passes the tipping angle) soon after the plant's declaration."""
    from atvsim.terrain_study import follow_through

    doc = read_document(BASE)
    f = follow_through(doc, {HEIGHT: 0.25, LENGTH: 0.4})
    assert f.error == "" and f.declared is not None and f.tipped is not None
    assert 7.5 < f.declared <= f.tipped < 9.0 and f.roll_max > 0.59
