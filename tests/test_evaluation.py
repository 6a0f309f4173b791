"""The evaluation set (scenarios/evaluation/): its CI subset through ``atvsim evaluate``,
open and closed loop, with the real plant, WSM and controller FMUs."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from atvsim import evaluation as ev_mod
from atvsim.evaluation import CLASSES, load_set, read_subset
from atvsim.scenario import parse_scenario
from cosim import SystemFileError

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "scenarios" / "evaluation"
SUBSET = FOLDER / "ci_subset.txt"


def test_the_set_has_forty_scenarios_of_each_class_on_every_vehicle():
    cases = load_set(FOLDER)
    for cls in CLASSES:
        mine = [c for c in cases if c.cls == cls]
        assert len(mine) >= 40, cls
        assert {c.vehicle for c in mine} == {"ISM", "ISM+pilot", "SISM", "SISM+pilot"}, cls
        steer = [c.scenario.inputs["steering"] for c in mine]
        assert {type(s).__name__ for s in steer} >= {"Ramp", "Points"}, cls
    haz = [c for c in cases if c.cls == "hazardous"]
    rates = [c.ramp_rate for c in haz if c.ramp_rate is not None]
    assert min(rates) <= 0.3 + 1e-9 and max(rates) >= 5.0 - 1e-9
    assert {math.copysign(1, c.scenario.document["inputs"]["steering"].get("to", 1)) for c in haz} == {-1, 1}
    assert max(abs(c.scenario.ground.bank_angle or 0.0) for c in cases) == pytest.approx(0.1)
    assert any(c.scenario.ground.patch is not None for c in haz)


def test_a_subset_names_scenarios_that_exist():
    names = read_subset(SUBSET)
    assert len(load_set(FOLDER, names)) == len(names) == 8
    with pytest.raises(SystemFileError, match="no scenario named hazardous/nope"):
        load_set(FOLDER, ["hazardous/nope"])


@pytest.mark.slow
@pytest.mark.exudyn
def test_the_ci_subset_runs_open_and_closed_loop_and_reports_the_goals(tmp_path):
    out = tmp_path / "ev"
    proc = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "evaluate", str(FOLDER), "--subset", str(SUBSET), "-o", str(out),
         "--workers", "2", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads((out / "evaluation.json").read_text())
    assert not doc["failed_runs"]
    rows = doc["rows"]
    assert len(rows) == 8
    for r in rows:  # both loops ran and were measured
        assert r["open_llt"] == r["open_llt"] and r["closed_llt"] == r["closed_llt"], r["name"]
        # each scenario is still of its class on this plant (make_set.py checked it)
        assert (r["open_llt"] >= 0.8) if r["cls"] == "hazardous" else (r["open_llt"] < 0.5), r["name"]
    hazardous = [r for r in rows if r["cls"] == "hazardous"]
    assert not any(r["missed"] for r in hazardous)  # every hazard alarmed before |LLT| 0.8
    goals = {g["name"]: g for g in doc["goals"]}
    assert "controller: no closed-loop rollover" in goals and "indicator: no missed alarm" in goals
    md = (out / "evaluation.md").read_text()
    assert "| goal | met | measured |" in md and "hazardous/ramp1_ism_nopilot" in md
    assert "MET " in proc.stdout or "NOT " in proc.stdout
    # --check on the same folder: every run is found done (a resume), and the exit code
    # says whether every goal is met
    check = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "evaluate", str(FOLDER), "--subset", str(SUBSET), "-o", str(out),
         "--no-progress", "--check"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )  # fmt: skip
    assert check.returncode == (0 if all(g["met"] for g in doc["goals"]) else 5), check.stdout + check.stderr


# ------------------------------------------------------------------ natural ground

TERRAIN_SUBSET = FOLDER / "ci_subset_terrain.txt"


def test_the_set_has_terrain_cases_of_each_class_and_hazard_on_every_vehicle():
    """At least 16 hazardous and 16 benign cases on natural ground, on the four vehicles;
    the hazardous ones build up or are met at an obstacle, whose time each impact's tag
    gives; every file on natural ground is named and tagged as a terrain case."""
    cases = load_set(FOLDER)
    terrain = [c for c in cases if c.terrain]
    for cls in CLASSES:
        mine = [c for c in terrain if c.cls == cls]
        assert len(mine) >= 16, cls
        assert {c.vehicle for c in mine} == {"ISM", "ISM+pilot", "SISM", "SISM+pilot"}, cls
    haz = [c for c in terrain if c.cls == "hazardous"]
    assert {c.hazard for c in haz} == {"build-up", "impact"}
    assert all(c.impact_time > 0 for c in haz if c.hazard == "impact")
    assert {c.hazard for c in terrain if c.cls == "benign"} == {"none"}
    assert all(c.path.stem.startswith("terrain_") == c.terrain for c in cases)
    assert all(c.scenario.ground.natural for c in terrain)
    assert not any(c.terrain for c in cases if not c.path.stem.startswith("terrain_"))


def test_an_impacts_alarm_is_classed_by_the_first_event_it_came_before():
    cls = ev_mod.impact_class
    assert cls(7.0, 7.2, 7.4, 7.7) == "before the impact"
    assert cls(7.2, 7.2, 7.4, 7.7) == "before the impact"  # at the impact itself
    assert cls(7.3, 7.2, 7.4, 7.7) == "before |LLT| 0.8"
    assert cls(7.5, 7.2, 7.4, 7.7) == "before the rollover"
    assert cls(7.7, 7.2, 7.4, 7.7) == "none"  # at the rollover: too late
    assert cls(7.5, 7.2, 7.4, math.nan) == "none"  # after t1, and no rollover
    assert cls(math.nan, 7.2, 7.4, 7.7) == "none"
    assert cls(7.0, 7.2, 7.4, 7.7, failed=True) == "none"


def test_a_tag_line_is_read_from_the_header_and_a_bad_one_is_refused(tmp_path):
    good = tmp_path / "a.toml"
    tag = '{terrain = true, hazard = "impact", impact_time = 7.25}'
    good.write_text(f"# GENERATED\n# evaluation = {tag}\nstop = 1\n")
    assert ev_mod.read_tag(good) == {"terrain": True, "hazard": "impact", "impact_time": 7.25}
    late = tmp_path / "b.toml"
    late.write_text("stop = 1\n# evaluation = {terrain = true}\n")  # not in the header
    assert ev_mod.read_tag(late) == {}
    bad = tmp_path / "c.toml"
    bad.write_text('# evaluation = {terrain = true, hazard = "sudden"}\n')
    with pytest.raises(SystemFileError, match="hazard must be one of"):
        ev_mod.read_tag(bad)


def _row(name, cls, hazard="", **kw):
    return ev_mod.Row(name, cls, "ISM", "", None, hazard=hazard, **kw)


def test_terrain_rows_have_their_own_goals_and_leave_the_flat_ones_alone(tmp_path):
    flat = [
        _row("hazardous/a", "hazardous", open_llt=0.9, t1=5.0, t_alarm=4.0, lead=1.0, rms=0.01),
        _row("benign/b", "benign", open_llt=0.3, rms=0.01, closed_llt=0.3),
    ]
    terrain = [
        _row("hazardous/terrain_x", "hazardous", "build-up", t1=6.0, t_alarm=7.0, closed_llt=0.7),
        _row("hazardous/terrain_y", "hazardous", "impact", t1=8.1, t_alarm=8.05, t_impact=8.0, t_rolled=8.5),
        _row("hazardous/terrain_z", "hazardous", "impact", t1=8.1, t_alarm=7.0, t_impact=8.0),
        _row("benign/terrain_w", "benign", "none", alarm_episodes=2, intervened_s=0.4),
    ]
    alone = {g.name: g for g in ev_mod._goals(flat)}
    both = {g.name: g for g in ev_mod._goals(flat + terrain)}
    assert all(both[n] == g for n, g in alone.items())  # the flat goals see only the flat rows
    mine = {n.split(": ", 1)[1]: g for n, g in both.items() if ", terrain: " in n}
    assert mine["no missed alarm (build-up)"].measured == "1 of 1 missed"
    assert not mine["alarm before the impact"].met
    counts = mine["alarm before the impact"].measured
    assert counts.startswith("1 of 2 (before the impact 1, before |LLT| 0.8 1")
    assert mine["at most 1 false alarm"].met
    assert not mine["no intervention on a benign run"].met
    assert mine["no closed-loop rollover (build-up)"].met
    docs = tmp_path / "docs"
    docs.mkdir()
    for name, role in (("indicator.md", "indicator"), ("controller.md", "controller")):
        markers = "".join(
            f"<!-- evaluation:{m} -->\nold\n<!-- /evaluation:{m} -->\n" for m in (role, f"{role}-terrain")
        )
        (docs / name).write_text(f"# head\n{markers}tail\n")
    ev = ev_mod.Evaluation(flat + terrain, ev_mod._goals(flat + terrain))
    ev_mod.update_docs(ev, docs)
    text = (docs / "indicator.md").read_text()
    flat_table, terrain_table = text.split("<!-- evaluation:indicator-terrain -->")
    assert "terrain_x" not in flat_table and "| hazardous/a |" not in flat_table and "| a |" in flat_table
    assert "| terrain_y |" in terrain_table and "before \\|LLT\\| 0.8" in terrain_table and "old" not in text
    assert "alarm before the impact | **no** | 1 of 2" in terrain_table
    assert "no intervention on a benign run | **no** | 1 of 1" in (docs / "controller.md").read_text()


def test_the_terrain_subset_names_terrain_scenarios():
    names = read_subset(TERRAIN_SUBSET)
    cases = load_set(FOLDER, names)
    assert len(cases) == len(names) == 4 and all(c.terrain for c in cases)
    assert {c.hazard for c in cases} == {"build-up", "impact", "none"}


@pytest.mark.slow
@pytest.mark.exudyn
def test_the_terrain_subset_runs_and_reports_its_own_goals(tmp_path):
    out = tmp_path / "ev"
    proc = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "evaluate", str(FOLDER), "--subset", str(TERRAIN_SUBSET), "-o",
         str(out), "--workers", "2", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads((out / "evaluation.json").read_text())
    assert not doc["failed_runs"]
    for r in doc["rows"]:
        assert (r["open_llt"] >= 0.8) if r["cls"] == "hazardous" else (r["open_llt"] < 0.5), r["name"]
        assert r["hazard"] in ("build-up", "impact", "none")
        if r["hazard"] == "impact":
            assert r["impact"] in ev_mod.IMPACT_CLASSES and r["t_impact"] > 0
    goals = {g["name"] for g in doc["goals"]}
    assert "indicator, terrain: alarm before the impact" in goals
    assert "controller, terrain: no intervention on a benign run" in goals
    md = (out / "evaluation.md").read_text()
    assert "## terrain, hazardous" in md and "impact's alarm" in md


# ------------------------------------------------------------------ on a sensor grade, over seeds


def _runs_of(name, cls, seeds, hazard="", **per_seed):
    """One row per seed; ``per_seed``: field -> list of values, one a seed."""
    return [
        _row(name, cls, hazard, seed=s, **{k: v[i] for k, v in per_seed.items()}) for i, s in enumerate(seeds)
    ]


def test_a_graded_set_counts_runs_and_a_case_misses_if_any_seed_misses(tmp_path):
    seeds = (0, 1, 2)
    haz = {"t1": [5.0] * 3, "open_llt": [0.9] * 3, "rms": [0.01] * 3, "closed_llt": [0.7, 0.95, 0.7]}
    rows = [
        *_runs_of("hazardous/a", "hazardous", seeds, t_alarm=[3.0, 5.5, 3.2], lead=[2.0, -0.5, 1.8], **haz),
        *_runs_of("hazardous/b", "hazardous", seeds, t_alarm=[4.0, 4.1, 4.0], lead=[1.0, 0.9, 1.0], **haz),
        *_runs_of("benign/c", "benign", seeds, alarm_episodes=[0, 2, 0], intervened_s=[0.0, 0.0, 0.3]),
        *_runs_of("benign/d", "benign", seeds, alarm_episodes=[0, 0, 0]),
        *_runs_of("hazardous/terrain_x", "hazardous", seeds, "build-up", t1=[6.0] * 3, t_alarm=[4.0] * 3,
                  lead=[2.0] * 3),
        *_runs_of("benign/terrain_w", "benign", seeds, "none", alarm_episodes=[1, 1, 0]),
    ]  # fmt: skip
    goals = {g.name: g for g in ev_mod._goals(rows, {"flat": 1.25, "terrain": 2.5})}
    missed = goals["indicator: no missed alarm"]
    assert not missed.met and missed.measured == "1 of 2 cases missed on some seed (1 of 6 runs)"
    false = goals["indicator: at most 1 false alarm per 2 benign runs"]  # 3 over 6 runs of 2 cases
    assert false.met and false.measured.startswith("1 of 6 benign runs alarmed (at most 3)")
    # the median over the 6 runs: (1.0 + 1.0) / 2, 0.25 from the ideal's 1.25: outside 0.2 s
    near = goals["indicator: median lead within 0.2 s of the ideal preset's"]
    assert not near.met and "1.00 s against the ideal preset's 1.25 s (-0.25 s)" in near.measured
    assert goals["indicator: median lead >= 1.5 s"].measured == "1.00 s over 6 runs"
    assert goals["controller: no closed-loop rollover"].met
    high = goals["controller: max |LLT| <= 0.9"]  # seed 1 of a and of b
    assert high.measured == "2 of 6 runs above; largest 0.950"
    assert goals["controller: no intervention on a benign run"].measured == "1 of 6 runs"
    # the terrain's one benign case: 1 false alarm per run of its 1 case, 3 over its 3 runs
    terrain_false = goals["indicator, terrain: at most 1 false alarm per 1 benign runs"]
    assert terrain_false.met and terrain_false.measured.startswith("2 of 3 benign runs alarmed (at most 3)")
    build_up = goals["indicator, terrain: median lead (build-up) within 0.2 s of the ideal preset's"]
    assert not build_up.met  # 2.0 s against 2.5 s
    # the tables: a line per case over its runs
    ev = ev_mod.Evaluation(rows, list(goals.values()), grade=ev_mod.Grade("automotive", seeds))
    ind = ev_mod._graded_table(ev, "indicator", terrain=False)
    assert "| a | " in ind and "| -0.50 / 1.80 / 2.00 | 1 of 3 |" in ind
    assert "| c | " in ind and "| d | " not in ind
    assert "The other cases (1): no alarm on any run." in ind
    ctl = ev_mod._graded_table(ev, "controller", terrain=False)
    assert "| c | " in ctl and "| 1 of 3 | 0.0 / 0.0 / 0.3 |" in ctl
    md = ev_mod.report(ev)
    assert "## terrain, benign (1 cases)" in md and "| terrain_w |" in md


def test_the_ideal_reference_is_read_from_an_ideal_evaluation_only(tmp_path):
    cases = load_set(
        FOLDER, ["hazardous/ramp1_ism_nopilot", "hazardous/step_sism_pilot", "benign/lane_ism_nopilot"]
    )
    rows = [{"name": c.name, "cls": c.cls, "vehicle": c.vehicle, "description": "", "ramp_rate": None,
             "lead": lead} for c, lead in zip(cases, (2.0, float("nan"), 0.0), strict=True)]  # fmt: skip
    (tmp_path / "evaluation.json").write_text(json.dumps({"sensors": None, "rows": rows}))
    assert ev_mod.read_reference(tmp_path, cases) == {"flat": -math.inf}  # no alarm counts as -inf
    assert ev_mod.read_reference(tmp_path, cases[:1]) == {"flat": 2.0}
    (tmp_path / "evaluation.json").write_text(json.dumps({"sensors": {"preset": "consumer"}, "rows": rows}))
    with pytest.raises(SystemFileError, match="consumer preset, not the ideal"):
        ev_mod.read_reference(tmp_path, cases)
    (tmp_path / "evaluation.json").write_text(json.dumps({"sensors": None, "rows": rows[1:]}))
    with pytest.raises(SystemFileError, match="no run of hazardous/ramp1_ism_nopilot"):
        ev_mod.read_reference(tmp_path, cases)


def test_a_grade_runs_each_case_once_per_seed_through_the_overrides():
    cases = load_set(FOLDER, ["hazardous/ramp1_ism_nopilot"])
    ideal = ev_mod._runs(cases)
    graded = ev_mod._runs(cases, ev_mod.Grade("automotive", (0, 3)))
    assert len(ideal) == 2 and len(graded) == 4 and len({r.id for r in graded + ideal}) == 6
    assert [(r.parameters["sensors.seed"], r.parameters["system"]) for r in graded] == [
        (0, ev_mod.OPEN), (0, ev_mod.CLOSED), (3, ev_mod.OPEN), (3, ev_mod.CLOSED)]  # fmt: skip
    assert all(r.scenario["sensors"]["preset"] == "automotive" for r in graded)
    assert cases[0].scenario.document["sensors"] == {"preset": "ideal"}  # the case itself untouched
    slow = ev_mod._runs(cases, ev_mod.Grade("automotive", (0,), (("gyro_latency", 0.02),)))
    assert slow[0].scenario["sensors"]["parameters"] == {"gyro_latency": 0.02}
    assert slow[0].parameters["sensors.parameters.gyro_latency"] == 0.02 and slow[0].id != graded[0].id
    assert parse_scenario(slow[0].scenario).settings["sensors"].parameters["gyro_latency"] == 0.02
    assert ev_mod.parse_seeds("3") == (0, 1, 2) and ev_mod.parse_seeds("0,3,7") == (0, 3, 7)
    assert ev_mod.parse_seeds("4,") == (4,)
    for bad in ("0", "a", "1,1", "-1,2"):
        with pytest.raises(ValueError, match="--seeds"):
            ev_mod.parse_seeds(bad)
    from atvsim.cli import main

    assert main(["evaluate", "--seeds", "3"]) == 2  # --seeds without --sensors: a usage error


@pytest.mark.slow
@pytest.mark.exudyn
def test_two_cases_on_two_seeds_of_the_automotive_grade_run_and_count_their_runs(tmp_path):
    out = tmp_path / "ev"
    names = ["hazardous/ramp5_ism_nopilot", "benign/ramp3_ism_nopilot"]
    proc = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "evaluate", str(FOLDER), "--only", *names, "-o", str(out),
         "--sensors", "automotive", "--seeds", "0,1", "--workers", "2", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    doc = json.loads((out / "evaluation.json").read_text())
    assert not doc["failed_runs"] and doc["sensors"] == {
        "preset": "automotive",
        "seeds": [0, 1],
        "parameters": [],
    }
    rows = doc["rows"]
    assert sorted((r["name"], r["seed"]) for r in rows) == sorted((n, s) for n in names for s in (0, 1))
    haz = [r for r in rows if r["cls"] == "hazardous"]
    # the open loop's plant does not see the devices: t1 is the seeds' and the ideal's
    assert haz[0]["t1"] == haz[1]["t1"] and haz[0]["rms"] != haz[1]["rms"]
    assert "flat" in doc["reference"]  # the ideal runs, made in the same command
    goals = {g["name"]: g for g in doc["goals"]}
    assert goals["indicator: at most 1 false alarm per 1 benign runs"]["measured"].startswith("0 of 2")
    assert (
        "against the ideal preset's"
        in goals["indicator: median lead within 0.2 s of the ideal preset's"]["measured"]
    )
    # 4 runs of the grade and 2 ideal ones, each open and closed loop, in one resumable store
    from atvsim.campaign.store import CampaignStore

    with CampaignStore(out) as store:
        assert len(store.rows()) == 12 and all(r["status"] == "done" for r in store.rows())
    md = (out / "evaluation.md").read_text()
    assert "Sensors: automotive, seeds 0, 1" in md and "| ramp5_ism_nopilot |" in md
