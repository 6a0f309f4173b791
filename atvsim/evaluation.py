"""The evaluation set: the indicator and the controller on manoeuvres they were not tuned on.

    atvsim evaluate [FOLDER] [-o OUT] [--only NAME ...] [--subset FILE] [--workers N] [--docs] [--check]
                    [--sensors PRESET [--seeds N|a,b,c] [--against DIR]]

``FOLDER`` (default ``scenarios/evaluation``) holds scenario files in ``hazardous/`` (runs
that reach |LLT| >= 0.8 open loop) and ``benign/`` (runs that stay below 0.5); its
``make_set.py`` writes them. Each file runs twice: open loop (``plant+wsm``) and closed
loop (``plant+wsm+controller``), through the campaign engine (Dask, one Parquet file per
run in ``OUT/runs``, resumable). Then, per scenario:

- **open loop** (the indicator): max |LLT| of the plant (a rollover counts 1); t1, when
  |LLT| first reaches 0.8; the first alarm and the lead t1 − t_alarm; the alarm episodes
  (rising edges of ``wsm.alarm``); the RMS of ``wsm.llt`` − ``plant.LLT`` up to t1 (the
  whole run without t1);
- **closed loop** (the controller): rollover, max |LLT|, whether and how long the
  controller intervened (``controller.intervening``: its command differs from the rider's).

**Terrain cases** (natural ground, ``terrain_*`` files, tagged in their header by a line
``# evaluation = {terrain = true, hazard = "build-up" | "impact" | "none", impact_time =
t}``, which ``make_set.py`` writes) are measured alike and reported in their own tables,
with their own goals (docs/indicator.md, "The evaluation set on natural ground"): a
hazard that builds over time (``build-up``) must alarm before t1 and must not roll over
closed loop; one met at an obstacle (``impact``, ``impact_time`` when the first wheel
meets it) is classified by when its first alarm came: before the impact, before |LLT|
0.8, before the rollover, or not at all (:func:`impact_class`); at most one benign
terrain run may alarm, and none may see the controller intervene.

The summary checks the goals of docs/indicator.md and docs/controller.md: no missed alarm
(a hazardous run whose alarm is not raised before t1), at most one false alarm (a benign
run with an alarm episode), a lead >= 2 s on ramps up to 1 deg/s and a median lead >=
1.5 s, an RMS <= 0.05 per vehicle; no closed-loop rollover and max |LLT| <= 0.9 on the
hazardous runs, no intervention on a benign one. A run that failed counts as a failure of
every goal it bears on and is listed. ``OUT/evaluation.md`` holds the tables,
``OUT/evaluation.json`` the numbers. Exit codes: 4 if a run failed; with ``--check``, 5
if a goal is not met; else 0.

**On a sensor grade** (``--sensors automotive --seeds 5``; issue 25 §4): the files state
``[sensors] preset = "ideal"``; this runs each case once per seed (``N``: 0 .. N−1, or
``a,b,c``) with the overrides ``sensors.preset`` and ``sensors.seed`` (the campaign
engine's :func:`~atvsim.campaign.spec.apply_override`: the runs are keyed by their
documents, so a resume runs only what is missing). The goals then count runs: a
hazardous case misses if any of its seeds misses (the tables say how many did); the false
alarms are at most GOAL_FALSE_ALARMS per as many benign runs as the set has benign cases
(1 per 44: 5 over 220 runs with 5 seeds; 1 per 24 on natural ground); the median lead is
over every run, and must be within GOAL_LEAD_DISTANCE of the ideal preset's (that of the
ideal evaluation in ``--against DIR``, or else of the ideal runs, made into ``OUT`` in
the same command); rollovers, max |LLT| and interventions are per run. The tables
(``--docs``: between the ``evaluation:ROLE-sensors`` markers) have a line per case over
its seeds.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from controllers.evaluation import indicator_metrics
from cosim.errors import SystemFileError

from .campaign.spec import RunSpec, apply_override, run_id
from .profiles import Ramp
from .scenario import Scenario, model_identity, parse_scenario, read_document

DEFAULT_FOLDER = Path("scenarios") / "evaluation"
CLASSES = ("hazardous", "benign")
OPEN, CLOSED = "plant+wsm", "plant+wsm+controller"
THRESHOLD = 0.8  #: |LLT| of a hazard (t1) and the alarm's threshold
#: the goals (docs/indicator.md, docs/controller.md)
GOAL_FALSE_ALARMS = 1
GOAL_SLOW_RAMP = 1.0  #: [deg/s] ramps up to this rate must lead by
GOAL_SLOW_LEAD = 2.0  #: [s]
GOAL_MEDIAN_LEAD = 1.5  #: [s]
GOAL_RMS = 0.05
GOAL_CLOSED_LLT = 0.9
GOAL_TERRAIN_FALSE_ALARMS = 1  #: benign runs on natural ground that may alarm
GOAL_LEAD_DISTANCE = 0.2  #: [s] a graded set's median lead from the ideal preset's, at most
#: A terrain file's tag line (``scenarios/evaluation/make_set.py`` TAG): a TOML table.
TAG = "# evaluation = "
HAZARDS = ("build-up", "impact", "none")
#: When an impact's first alarm came (:func:`impact_class`), best first.
IMPACT_CLASSES = ("before the impact", "before |LLT| 0.8", "before the rollover", "none")


@dataclass(frozen=True)
class Case:
    """One scenario of the set."""

    name: str  #: ``<class>/<file stem>``
    cls: str  #: "hazardous" or "benign"
    path: Path
    scenario: Scenario
    tag: dict[str, Any] = field(default_factory=dict)  #: the file's tag line (:func:`read_tag`)

    @property
    def terrain(self) -> bool:
        """A case on natural ground: tagged so, or else a ground with bumps or terrain."""
        return bool(self.tag.get("terrain", self.scenario.ground.natural))

    @property
    def hazard(self) -> str:
        """ "build-up", "impact" or "none" on natural ground ("" on flat ground)."""
        if not self.terrain:
            return ""
        return str(self.tag.get("hazard", "build-up" if self.cls == "hazardous" else "none"))

    @property
    def impact_time(self) -> float:
        """When the first wheel meets the first obstacle [s] (NaN if not tagged)."""
        return float(self.tag.get("impact_time", math.nan))

    @property
    def vehicle(self) -> str:
        v = self.scenario.vehicle
        return f"{v.morphology}{'+pilot' if v.pilot else ''}"

    @property
    def ramp_rate(self) -> float | None:
        """The steering ramp's rate [deg/s] if the steering is one ramp, else None."""
        prof = self.scenario.inputs.get("steering")
        if not isinstance(prof, Ramp) or prof.end <= prof.start:
            return None
        scale = 1.0 if prof.unit == "deg" else 180.0 / math.pi
        return abs(prof.high - prof.low) * scale / (prof.end - prof.start)


@dataclass
class Row:
    """The measures of one scenario; NaN where an event did not happen."""

    name: str
    cls: str
    vehicle: str
    description: str
    ramp_rate: float | None
    open_failed: str = ""  #: the open-loop run's error, "" if it completed
    open_llt: float = math.nan
    open_rolled: bool = False
    t1: float = math.nan
    t_alarm: float = math.nan
    lead: float = math.nan
    alarm_episodes: int = 0
    rms: float = math.nan
    closed_failed: str = ""
    closed_llt: float = math.nan
    closed_rolled: bool = False
    intervened_s: float = 0.0
    hazard: str = ""  #: "build-up", "impact", "none" on natural ground; "" on flat ground
    t_impact: float = math.nan  #: an impact's time (the tag's) [s]
    t_rolled: float = math.nan  #: the open loop's rollover [s]
    seed: int | None = None  #: the sensors' seed of a graded set's run (None: the file's own)

    @property
    def terrain(self) -> bool:
        return bool(self.hazard)

    @property
    def impact(self) -> str:
        """An impact's class (:func:`impact_class`); "" for any other run."""
        if self.hazard != "impact" or self.cls != "hazardous":
            return ""
        return impact_class(self.t_alarm, self.t_impact, self.t1, self.t_rolled, bool(self.open_failed))

    @property
    def missed(self) -> bool:
        """A hazardous run whose alarm was not raised by t1 (or that failed)."""
        return bool(self.open_failed) or not (self.t_alarm <= self.t1)

    @property
    def false_alarm(self) -> bool:
        return bool(self.open_failed) or self.alarm_episodes > 0


@dataclass
class Goal:
    name: str
    met: bool
    measured: str


@dataclass(frozen=True)
class Grade:
    """A sensor grade to run the set on (``--sensors``, ``--seeds``): every case once per
    seed, with ``sensors.preset`` and ``sensors.seed`` overridden."""

    preset: str  #: one of ``controllers.sensors.PRESETS``
    seeds: tuple[int, ...]  #: each in ``controllers.sensors.SEED``
    #: ``[sensors.parameters]`` over the preset, (name, value) pairs (``gyro_latency``, 0.02)
    parameters: tuple[tuple[str, float], ...] = ()

    @property
    def label(self) -> str:
        over = "".join(f", {k} = {v:g}" for k, v in self.parameters)
        return f"{self.preset}{over}, seeds {', '.join(map(str, self.seeds))}"


@dataclass
class Evaluation:
    rows: list[Row]  #: one per run of a case: one per seed on a graded set
    goals: list[Goal] = field(default_factory=list)
    failed_runs: list[str] = field(default_factory=list)
    outdir: Path | None = None
    grade: Grade | None = None  #: None: as the files state (``preset = "ideal"``)
    #: the ideal preset's median leads, "flat" and "terrain" (a graded set's reference)
    reference: dict[str, float] = field(default_factory=dict)


def impact_class(t_alarm: float, t_impact: float, t1: float, t_rolled: float, failed: bool = False) -> str:
    """When an impact's first alarm came [s]: "before the impact" (at or before the
    time the first wheel meets the obstacle), "before |LLT| 0.8" (by t1), "before the
    rollover" (before the open loop's rollover), or "none" (later, never, or a failed run).
    NaN times are events that did not happen."""
    if failed or math.isnan(t_alarm):
        return IMPACT_CLASSES[3]
    if t_alarm <= t_impact:
        return IMPACT_CLASSES[0]
    if t_alarm <= t1:
        return IMPACT_CLASSES[1]
    return IMPACT_CLASSES[2] if t_alarm < t_rolled else IMPACT_CLASSES[3]


def read_tag(path: Path) -> dict[str, Any]:
    """The tag of a scenario file: the TOML table on its header's line that starts with
    :data:`TAG` ({} without one). Raises SystemFileError for a tag that is not a table of
    known values."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        if line.startswith(TAG):
            try:
                tag = tomllib.loads(f"tag = {line[len(TAG) :]}")["tag"]
            except tomllib.TOMLDecodeError as err:
                raise SystemFileError(f"{path}: its tag line is not a TOML table: {err}") from err
            if not isinstance(tag, dict) or tag.get("hazard", "none") not in HAZARDS:
                raise SystemFileError(f"{path}: its tag's hazard must be one of {', '.join(HAZARDS)}")
            return tag
    return {}


def load_set(folder: Path | str = DEFAULT_FOLDER, only: Sequence[str] = ()) -> list[Case]:
    """The scenarios of ``folder``'s ``hazardous/`` and ``benign/``; ``only``: keep these
    (``<class>/<file stem>``, or a stem for the files of that stem in both classes).

    Raises SystemFileError (no such folder, no scenario, an unknown name) or
    InvalidSystemError (a file that does not parse).
    """
    folder = Path(folder)
    cases = []
    for cls in CLASSES:
        for path in sorted((folder / cls).glob("*.toml")):
            scenario = parse_scenario(read_document(path))
            cases.append(Case(f"{cls}/{path.stem}", cls, path, scenario, read_tag(path)))
    if not cases:
        raise SystemFileError(
            f"{folder}: no evaluation set (expected scenario files in hazardous/ and benign/)"
        )
    if only:
        names = {n.removesuffix(".toml") for n in only}
        keep = [c for c in cases if c.name in names or c.path.stem in names]
        unknown = names - {c.name for c in keep} - {c.path.stem for c in keep}
        if unknown:
            raise SystemFileError(f"{folder}: no scenario named {', '.join(sorted(unknown))}")
        cases = keep
    return cases


def read_subset(path: Path | str) -> list[str]:
    """The scenario names of a subset file: one per line, ``#`` comments."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError as err:
        raise SystemFileError(f"{path}: cannot read the subset file: {err}") from err
    return [line.split("#")[0].strip() for line in lines if line.split("#")[0].strip()]


def parse_seeds(text: str) -> tuple[int, ...]:
    """``--seeds``: ``N`` is the seeds 0 .. N−1, ``a,b,c`` those seeds (``3,`` the seed 3
    alone). Raises ValueError on anything else, or a seed twice."""
    parts = [p.strip() for p in text.split(",")]
    try:
        if len(parts) == 1:
            n = int(parts[0])
            if n < 1:
                raise ValueError
            return tuple(range(n))
        seeds = tuple(int(p) for p in parts if p)
    except ValueError:
        raise ValueError(f"--seeds {text!r}: a count N >= 1 (seeds 0 .. N-1) or a list a,b,c") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"--seeds {text!r}: the seeds must be distinct integers >= 0")
    return seeds


def _runs(cases: Sequence[Case], grade: Grade | None = None) -> list[RunSpec]:
    """Each case open and closed loop; on a ``grade``, once per seed, its document's
    ``sensors.preset``, ``sensors.seed`` and the grade's ``sensors.parameters.NAME``
    overridden (the campaign engine's :func:`apply_override`), each in the run's
    parameters."""
    out = []
    for case in cases:
        for seed in grade.seeds if grade else (None,):
            for system in (OPEN, CLOSED):
                doc = copy.deepcopy(dict(case.scenario.document))
                doc["system"] = system
                params: dict[str, Any] = {"scenario": case.name, "class": case.cls, "system": system}
                if grade is not None:
                    doc.setdefault("sensors", {})
                    if grade.parameters:
                        doc["sensors"].setdefault("parameters", {})
                    over = [("sensors.preset", grade.preset), ("sensors.seed", seed)]
                    over += [(f"sensors.parameters.{k}", v) for k, v in grade.parameters]
                    for key, value in over:
                        apply_override(doc, key, value)
                        params[key] = value
                # the models are the same whatever the sensors' grade: the record, no second parse
                models = model_identity(replace(case.scenario, system=system))
                out.append(RunSpec(run_id(doc, models), params, doc))
    return out


def _measure(row: Row, system: str, data: dict[str, np.ndarray]) -> None:
    t = np.asarray(data["time"], dtype=float)
    llt = np.abs(np.asarray(data["plant.LLT"], dtype=float))
    rolled = bool(np.any(np.asarray(data.get("plant.rollover", [0.0]), dtype=float) > 0.5))
    peak = 1.0 if rolled else float(llt.max()) if len(llt) else math.nan
    if system == OPEN:
        row.open_llt, row.open_rolled = peak, rolled
        if rolled:
            row.t_rolled = float(t[np.argmax(np.asarray(data["plant.rollover"], dtype=float) > 0.5)])
        alarm = np.asarray(data["wsm.alarm"], dtype=float) > 0.5
        m = indicator_metrics(t, data["plant.LLT"], data["wsm.llt"], alarm, THRESHOLD)  # Fig. 15's measures
        row.t1, row.t_alarm, row.lead, row.rms = m.t1, m.t_alarm, m.lead, m.rms_until_t1
        row.alarm_episodes = int(alarm[0]) + int(np.sum(alarm[1:] & ~alarm[:-1]))
    else:
        row.closed_llt, row.closed_rolled = peak, rolled
        on = np.asarray(data.get("controller.intervening", [0.0]), dtype=float) > 0.5
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        row.intervened_s = float(np.sum(on) * dt)


def _seeded(rows: Sequence[Row]) -> bool:
    """Rows of a set run on a sensor grade, once per seed (:class:`Grade`)."""
    return any(r.seed is not None for r in rows)


def by_case(rows: Sequence[Row]) -> dict[str, list[Row]]:
    """``rows`` grouped by scenario, in their order: a case's runs, one per seed."""
    out: dict[str, list[Row]] = {}
    for r in rows:
        out.setdefault(r.name, []).append(r)
    return out


def median_lead(rows: Sequence[Row]) -> float:
    """The median lead over the hazardous ``rows`` [s]; a run without an alarm counts as
    −inf, so a median over runs that mostly never alarmed is −inf (NaN without rows)."""
    leads = [r.lead if not math.isnan(r.lead) else -math.inf for r in rows if r.cls == "hazardous"]
    return float(np.median(leads)) if leads else math.nan


def _goals(rows: Sequence[Row], reference: Mapping[str, float] | None = None) -> list[Goal]:
    """The goals of the flat set (``role: ...``), then those of the terrain cases
    (``role, terrain: ...``), each on its own rows. ``rows`` may hold several runs of a
    case (one per seed): a case misses if any of its runs misses, every other goal counts
    runs. ``reference``: the ideal preset's median leads, ``"flat"`` and ``"terrain"``
    (:func:`reference_medians`), for the graded set's goal of a median lead within
    GOAL_LEAD_DISTANCE of the ideal's."""
    flat = [r for r in rows if not r.terrain]
    terrain = [r for r in rows if r.terrain]
    ref = reference or {}
    return _flat_goals(flat, ref.get("flat")) + (
        _terrain_goals(terrain, ref.get("terrain")) if terrain else []
    )


def _missed_goal(name: str, rows: Sequence[Row]) -> Goal:
    """No missed alarm over hazardous ``rows``: a case misses if any of its runs does."""
    cases = by_case(rows)
    missed = {n: sum(r.missed for r in rs) for n, rs in cases.items() if any(r.missed for r in rs)}
    measured = f"{len(missed)} of {len(cases)} missed"
    if _seeded(rows):
        runs = sum(missed.values())
        measured = f"{len(missed)} of {len(cases)} cases missed on some seed ({runs} of {len(rows)} runs)"
    return Goal(name, not missed, measured)


def _false_alarm_goal(prefix: str, rows: Sequence[Row], allowed: int) -> Goal:
    """At most ``allowed`` false alarms over the benign ``rows`` of a set run once: with
    several runs a case, ``allowed`` per as many runs as the set has benign cases."""
    false = [r for r in rows if r.false_alarm]
    if not _seeded(rows):
        return Goal(
            f"{prefix}: at most {allowed} false alarm",
            len(false) <= allowed,
            f"{len(false)} of {len(rows)} benign runs alarmed",
        )
    n_cases = len(by_case(rows))
    most = allowed * len(rows) / n_cases if n_cases else 0.0
    return Goal(
        f"{prefix}: at most {allowed} false alarm per {n_cases} benign runs",
        len(false) <= most,
        f"{len(false)} of {len(rows)} benign runs alarmed (at most {most:g}), "
        f"on {len({r.name for r in false})} cases",
    )


def _distance_goal(name: str, rows: Sequence[Row], ideal: float | None) -> Goal:
    """The median lead of the hazardous ``rows`` within GOAL_LEAD_DISTANCE of ``ideal``."""
    median = median_lead(rows)
    if ideal is None or math.isnan(ideal):
        return Goal(name, False, f"{median:.2f} s; no ideal run to compare it with")
    return Goal(
        name,
        abs(median - ideal) <= GOAL_LEAD_DISTANCE,
        f"{median:.2f} s against the ideal preset's {ideal:.2f} s ({median - ideal:+.2f} s)",
    )


def _flat_goals(rows: Sequence[Row], ideal_median: float | None = None) -> list[Goal]:
    haz = [r for r in rows if r.cls == "hazardous"]
    ben = [r for r in rows if r.cls == "benign"]
    seeded = _seeded(rows)
    runs = " runs" if seeded else ""
    goals = [_missed_goal("indicator: no missed alarm", haz)]
    goals.append(_false_alarm_goal("indicator", ben, GOAL_FALSE_ALARMS))
    # a file's ramp times are written to 4 digits: a 1 deg/s ramp may read 1.0005
    slow = [r for r in haz if r.ramp_rate is not None and r.ramp_rate <= GOAL_SLOW_RAMP * 1.01]
    short = [r for r in slow if not r.lead >= GOAL_SLOW_LEAD]
    goals.append(
        Goal(
            f"indicator: lead >= {GOAL_SLOW_LEAD:g} s on ramps up to {GOAL_SLOW_RAMP:g} deg/s",
            bool(slow) and not short,
            f"{len(slow) - len(short)} of {len(slow)}{runs}; shortest "
            f"{min((r.lead for r in slow), default=math.nan):.2f} s",
        )
    )
    median = median_lead(haz)
    goals.append(
        Goal(
            f"indicator: median lead >= {GOAL_MEDIAN_LEAD:g} s",
            median >= GOAL_MEDIAN_LEAD,
            f"{median:.2f} s over {len(haz)}{runs}",
        )
    )
    if seeded:
        name = f"indicator: median lead within {GOAL_LEAD_DISTANCE:g} s of the ideal preset's"
        goals.append(_distance_goal(name, haz, ideal_median))
    for vehicle in sorted({r.vehicle for r in haz}):
        mine = [r.rms for r in haz if r.vehicle == vehicle and not r.open_failed]
        pooled = float(np.sqrt(np.mean(np.square(mine)))) if mine else math.nan
        goals.append(
            Goal(
                f"indicator: RMS <= {GOAL_RMS:g}, {vehicle}",
                pooled <= GOAL_RMS,
                f"{pooled:.3f} ({runs.strip() or 'runs'}: max {max(mine, default=math.nan):.3f})",
            )
        )
    rolled = [r.name for r in haz if r.closed_rolled or r.closed_failed]
    goals.append(
        Goal("controller: no closed-loop rollover", not rolled, f"{len(rolled)} of {len(haz)}{runs}")
    )
    high = [r for r in haz if r.closed_failed or not r.closed_llt <= GOAL_CLOSED_LLT]
    largest = max((r.closed_llt for r in haz), default=math.nan)
    goals.append(
        Goal(
            f"controller: max |LLT| <= {GOAL_CLOSED_LLT:g}",
            not high,
            f"{len(high)} of {len(haz)}{runs} above; largest {largest:.3f}",
        )
    )
    meddled = [r.name for r in ben if r.intervened_s > 0 or r.closed_failed]
    goals.append(
        Goal(
            "controller: no intervention on a benign run", not meddled, f"{len(meddled)} of {len(ben)}{runs}"
        )
    )
    return goals


def _terrain_goals(rows: Sequence[Row], ideal_median: float | None = None) -> list[Goal]:
    """The goals on natural ground: a build-up hazard alarms before t1 and does not roll
    over closed loop; an impact alarms before the impact; at most
    GOAL_TERRAIN_FALSE_ALARMS benign runs alarm, and the controller leaves them alone.
    On a graded set (several runs a case): a build-up case misses if any of its runs
    does, the other goals count runs, and the build-ups' median lead is held within
    GOAL_LEAD_DISTANCE of the ideal preset's."""
    build = [r for r in rows if r.cls == "hazardous" and r.hazard != "impact"]
    impacts = [r for r in rows if r.cls == "hazardous" and r.hazard == "impact"]
    ben = [r for r in rows if r.cls == "benign"]
    seeded = _seeded(rows)
    runs = " runs" if seeded else ""
    early = [r for r in impacts if r.impact == IMPACT_CLASSES[0]]
    counts = ", ".join(f"{c} {sum(r.impact == c for r in impacts)}" for c in IMPACT_CLASSES)
    rolled = [r for r in build if r.closed_rolled or r.closed_failed]
    meddled = [r for r in ben if r.intervened_s > 0 or r.closed_failed]
    goals = [
        _missed_goal("indicator, terrain: no missed alarm (build-up)", build),
        Goal(
            "indicator, terrain: alarm before the impact",
            len(early) == len(impacts),
            f"{len(early)} of {len(impacts)}{runs} ({counts})",
        ),
        _false_alarm_goal("indicator, terrain", ben, GOAL_TERRAIN_FALSE_ALARMS),
    ]
    if seeded:
        name = (
            f"indicator, terrain: median lead (build-up) within {GOAL_LEAD_DISTANCE:g} s "
            "of the ideal preset's"
        )
        goals.append(_distance_goal(name, build, ideal_median))
    return [
        *goals,
        Goal(
            "controller, terrain: no closed-loop rollover (build-up)",
            not rolled,
            f"{len(rolled)} of {len(build)}{runs}",
        ),
        Goal(
            "controller, terrain: no intervention on a benign run",
            not meddled,
            f"{len(meddled)} of {len(ben)}{runs}",
        ),
    ]


def _cell(text: str) -> str:
    """``text`` in a Markdown table's cell: its ``|`` escaped."""
    return text.replace("|", "\\|")


def _f(x: float, fmt: str = ".2f") -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def report(ev: Evaluation) -> str:
    """The Markdown of an evaluation: the goals, then a table per class, the flat set's
    and then the terrain cases'."""
    lines = ["# Evaluation set", ""]
    if ev.grade is not None:
        lines += [f"Sensors: {ev.grade.label}; each case once per seed, the goals over the runs.", ""]
    lines += ["| goal | met | measured |", "|---|---|---|"]
    lines += [f"| {g.name} | {'yes' if g.met else 'no'} | {_cell(g.measured)} |" for g in ev.goals]
    if ev.failed_runs:
        lines += ["", "Failed runs (each counted as a failure):", ""]
        lines += [f"- {f}" for f in ev.failed_runs]
    if ev.grade is not None:
        for terrain in (False, True):
            for cls in CLASSES:
                rows = [r for r in ev.rows if r.cls == cls and r.terrain == terrain]
                if rows:
                    title = f"terrain, {cls}" if terrain else cls
                    lines += ["", f"## {title} ({len(by_case(rows))} cases)", "", *_graded_rows(rows, "all")]
        return "\n".join(lines) + "\n"
    for cls in CLASSES:
        rows = [r for r in ev.rows if r.cls == cls and not r.terrain]
        if not rows:
            continue
        lines += [
            "",
            f"## {cls} ({len(rows)})",
            "",
            "| scenario | vehicle | open max \\|LLT\\| | t1 [s] | alarm [s] | lead [s] | episodes | RMS "
            "| closed max \\|LLT\\| | closed rolled | intervening [s] |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|",
        ]
        for r in rows:
            lines.append(
                f"| {r.name} | {r.vehicle} | {_f(r.open_llt, '.3f')}{' (rolled)' if r.open_rolled else ''} "
                f"| {_f(r.t1)} | {_f(r.t_alarm)} | {_f(r.lead)} | {r.alarm_episodes} | {_f(r.rms, '.3f')} "
                f"| {_f(r.closed_llt, '.3f')} | {'yes' if r.closed_rolled else ''} "
                f"| {_f(r.intervened_s, '.1f')} |"
            )
    for cls in CLASSES:
        rows = [r for r in ev.rows if r.cls == cls and r.terrain]
        if rows:
            lines += ["", f"## terrain, {cls} ({len(rows)})", "", *_terrain_rows(rows, "all")]
    return "\n".join(lines) + "\n"


def _terrain_rows(rows: Sequence[Row], role: str) -> list[str]:
    """The table of terrain ``rows`` for ``role`` ("indicator", "controller" or "all")."""
    ind = [
        ("hazard", lambda r: r.hazard),
        ("max \\|LLT\\|", lambda r: _f(r.open_llt, ".3f")),
        ("impact [s]", lambda r: _f(r.t_impact)),
        ("t1 [s]", lambda r: _f(r.t1)),
        ("rollover [s]", lambda r: _f(r.t_rolled)),
        ("alarm [s]", lambda r: _f(r.t_alarm)),
        ("lead [s]", lambda r: _f(r.lead)),
        ("impact's alarm", lambda r: _cell(r.impact)),
        ("episodes", lambda r: str(r.alarm_episodes)),
    ]
    ctl = [
        ("hazard", lambda r: r.hazard),
        ("open max \\|LLT\\|", lambda r: _f(r.open_llt, ".3f")),
        ("closed max \\|LLT\\|", lambda r: _f(r.closed_llt, ".3f")),
        ("closed rolled", lambda r: "yes" if r.closed_rolled else ""),
        ("intervening [s]", lambda r: _f(r.intervened_s, ".1f")),
    ]
    cols = {"indicator": ind, "controller": ctl, "all": ind + ctl[1:]}[role]
    text = {"hazard", "impact's alarm", "closed rolled"}
    head = "| scenario | manoeuvre | " + " | ".join(c for c, _ in cols) + " |"
    rule = "|---|---|" + "|".join("---" if c in text else "---:" for c, _ in cols) + "|"
    body = [
        f"| {r.name.split('/')[1]} | {r.description} | " + " | ".join(get(r) for _, get in cols) + " |"
        for r in rows
    ]
    return [head, rule, *body]


def _table(ev: Evaluation, role: str) -> str:
    """The goals of ``role`` ("indicator" or "controller") and its columns, per scenario."""
    lines = ["| goal | met | measured |", "|---|---|---|"]
    lines += [f"| {g.name.split(': ', 1)[1]} | {'yes' if g.met else '**no**'} | {g.measured} |"
              for g in ev.goals if g.name.startswith(f"{role}: ")]  # fmt: skip
    if ev.failed_runs:
        lines += ["", *(f"- failed run (counted as a failure): {f}" for f in ev.failed_runs)]
    for cls in CLASSES:
        rows = [r for r in ev.rows if r.cls == cls and not r.terrain]
        lines += ["", f"{cls.capitalize()} runs ({len(rows)}):", ""]
        if role == "indicator":
            lines += [
                "| scenario | manoeuvre | max \\|LLT\\| | t1 [s] | alarm [s] | lead [s] | episodes | RMS |",
                "|---|---|---:|---:|---:|---:|---:|---:|",
            ]
            lines += [
                f"| {r.name.split('/')[1]} | {r.description} | {_f(r.open_llt, '.3f')} | {_f(r.t1)} "
                f"| {_f(r.t_alarm)} | {_f(r.lead)} | {r.alarm_episodes} | {_f(r.rms, '.3f')} |"
                for r in rows
            ]
        else:
            lines += [
                "| scenario | manoeuvre | open max \\|LLT\\| | closed max \\|LLT\\| | closed rolled "
                "| intervening [s] |",
                "|---|---|---:|---:|---|---:|",
            ]
            lines += [
                f"| {r.name.split('/')[1]} | {r.description} | {_f(r.open_llt, '.3f')} "
                f"| {_f(r.closed_llt, '.3f')} | {'yes' if r.closed_rolled else ''} "
                f"| {_f(r.intervened_s, '.1f')} |"
                for r in rows
            ]
    return "\n".join(lines) + "\n"


def _terrain_table(ev: Evaluation, role: str) -> str:
    """The terrain goals of ``role`` and its columns, per terrain scenario."""
    lines = ["| goal | met | measured |", "|---|---|---|"]
    lines += [f"| {g.name.split(': ', 1)[1]} | {'yes' if g.met else '**no**'} | {_cell(g.measured)} |"
              for g in ev.goals if g.name.startswith(f"{role}, terrain: ")]  # fmt: skip
    for cls in CLASSES:
        rows = [r for r in ev.rows if r.cls == cls and r.terrain]
        lines += ["", f"{cls.capitalize()} runs on natural ground ({len(rows)}):", ""]
        lines += _terrain_rows(rows, role)
    return "\n".join(lines) + "\n"


def _count(rows: Sequence[Row], hit: Any) -> str:
    """``k of n``: the runs of ``rows`` for which ``hit(row)`` holds."""
    return f"{sum(bool(hit(r)) for r in rows)} of {len(rows)}"


def _span(values: Sequence[float], fmt: str = ".2f") -> str:
    """``min / median / max`` of the finite ``values`` (one value if they are all equal)."""
    xs = sorted(x for x in values if not math.isnan(x))
    if not xs:
        return ""
    parts = [format(x, fmt) for x in (xs[0], float(np.median(xs)), xs[-1])]
    return parts[0] if parts[0] == parts[2] else " / ".join(parts)


def _most(values: Sequence[float], fmt: str = ".3f") -> str:
    return _f(max((x for x in values if not math.isnan(x)), default=math.nan), fmt)


def _impacts(rows: Sequence[Row]) -> str:
    """The impact classes of a case's runs, with their counts, best first."""
    return ", ".join(f"{c} {n}" for c in IMPACT_CLASSES if (n := sum(r.impact == c for r in rows)))


#: a graded set's columns, per role: (heading, the cell of one case's runs, numeric)
_GRADED_COLUMNS: dict[str, list[tuple[str, Any, bool]]] = {
    "indicator": [
        ("max \\|LLT\\|", lambda rs: _most([r.open_llt for r in rs]), True),
        ("t1 [s]", lambda rs: _f(rs[0].t1), True),
        ("lead min / median / max [s]", lambda rs: _span([r.lead for r in rs]), True),
        ("runs missed", lambda rs: _count(rs, lambda r: r.missed) if rs[0].cls == "hazardous" else "", True),
        ("runs alarmed", lambda rs: _count(rs, lambda r: r.alarm_episodes > 0 or r.open_failed), True),
        ("episodes (max)", lambda rs: str(max(r.alarm_episodes for r in rs)), True),
        ("RMS (max)", lambda rs: _most([r.rms for r in rs]), True),
    ],
    "controller": [
        ("open max \\|LLT\\|", lambda rs: _most([r.open_llt for r in rs]), True),
        ("closed max \\|LLT\\| (max)", lambda rs: _most([r.closed_llt for r in rs]), True),
        ("runs rolled", lambda rs: _count(rs, lambda r: r.closed_rolled or r.closed_failed), True),
        ("runs intervening", lambda rs: _count(rs, lambda r: r.intervened_s > 0 or r.closed_failed), True),
        ("intervening [s]", lambda rs: _span([r.intervened_s for r in rs], ".1f"), True),
    ],
}
_GRADED_TERRAIN = [
    ("hazard", lambda rs: rs[0].hazard, False),
    ("impact [s]", lambda rs: _f(rs[0].t_impact), True),
    ("impact's alarm", lambda rs: _cell(_impacts(rs)), False),
]


def _graded_rows(rows: Sequence[Row], role: str, quiet: bool = False) -> list[str]:
    """The table of a graded set's ``rows``, a line per case over its runs, for ``role``
    ("indicator", "controller" or "all"); ``quiet``: leave out the benign cases on which
    nothing happened (no alarm for the indicator, no intervention for the controller) and
    say how many."""
    cols = (
        [*_GRADED_COLUMNS["indicator"], *_GRADED_COLUMNS["controller"][1:]]
        if role == "all"
        else _GRADED_COLUMNS[role]
    )
    if any(r.terrain for r in rows):
        cols = [*_GRADED_TERRAIN, *cols]
        if not any(r.hazard == "impact" for r in rows):
            cols = [c for c in cols if c[0] not in ("impact [s]", "impact's alarm")]
    cases = by_case(rows)
    if all(r.cls == "hazardous" for r in rows):
        cols = [c for c in cols if c[0] != "runs alarmed"]
    else:
        cols = [c for c in cols if c[0] not in ("runs missed", "lead min / median / max [s]", "t1 [s]")]
    shown = cases
    if quiet:
        busy = {
            "indicator": lambda r: r.false_alarm,
            "controller": lambda r: r.intervened_s > 0 or r.closed_failed,
        }
        shown = {n: rs for n, rs in cases.items() if rs[0].cls == "hazardous" or any(map(busy[role], rs))}
    head = "| scenario | manoeuvre | " + " | ".join(c for c, _, _ in cols) + " |"
    rule = "|---|---|" + "|".join("---:" if numeric else "---" for _, _, numeric in cols) + "|"
    body = [f"| {n.split('/')[1]} | {rs[0].description} | " + " | ".join(get(rs) for _, get, _ in cols) + " |"
            for n, rs in shown.items()]  # fmt: skip
    lines = [head, rule, *body] if shown else []
    if len(shown) < len(cases):
        what = "alarm" if role == "indicator" else "intervention"
        lines += ["", f"The other cases ({len(cases) - len(shown)}): no {what} on any run."]
    return lines


def _graded_table(ev: Evaluation, role: str, terrain: bool) -> str:
    """A graded set's goals of ``role`` and its cases, the flat set's or the terrain's."""
    prefix = f"{role}, terrain: " if terrain else f"{role}: "
    n_seeds = len(ev.grade.seeds) if ev.grade else 1
    lines = [f"Sensors: {ev.grade.label if ev.grade else 'as the files state'} ({n_seeds} runs a case).", ""]
    lines += ["| goal | met | measured |", "|---|---|---|"]
    lines += [f"| {g.name.split(': ', 1)[1]} | {'yes' if g.met else '**no**'} | {_cell(g.measured)} |"
              for g in ev.goals if g.name.startswith(prefix)]  # fmt: skip
    if ev.failed_runs:
        lines += ["", *(f"- failed run (counted as a failure): {f}" for f in ev.failed_runs)]
    for cls in CLASSES:
        rows = [r for r in ev.rows if r.cls == cls and r.terrain == terrain]
        where = " on natural ground" if terrain else ""
        lines += ["", f"{cls.capitalize()} cases{where} ({len(by_case(rows))}):", ""]
        lines += _graded_rows(rows, role, quiet=True)
    return "\n".join(lines) + "\n"


def update_docs(ev: Evaluation, docs: Path | str = Path("docs")) -> list[Path]:
    """Put the indicator's and the controller's tables into ``docs/indicator.md`` and
    ``docs/controller.md``, between ``<!-- evaluation:ROLE -->`` and
    ``<!-- /evaluation:ROLE -->`` (the flat set), and between ``<!--
    evaluation:ROLE-terrain -->`` and ``<!-- /evaluation:ROLE-terrain -->`` (the terrain
    cases, where the set has any) (``atvsim evaluate --docs``). A graded set's
    (``--sensors``) go between ``<!-- evaluation:ROLE-sensors -->`` and
    ``<!-- evaluation:ROLE-sensors-terrain -->`` markers instead."""
    written = []
    terrain = any(r.terrain for r in ev.rows)
    for role, name in (("indicator", "indicator.md"), ("controller", "controller.md")):
        path = Path(docs) / name
        text = path.read_text(encoding="utf-8")
        if ev.grade is not None:
            tables = [(f"{role}-sensors", _graded_table(ev, role, False))]
            if terrain:
                tables.append((f"{role}-sensors-terrain", _graded_table(ev, role, True)))
        else:
            tables = [(role, _table(ev, role))]
            if terrain:
                tables.append((f"{role}-terrain", _terrain_table(ev, role)))
        for marker, table in tables:
            start, end = f"<!-- evaluation:{marker} -->", f"<!-- /evaluation:{marker} -->"
            if start not in text or end not in text:
                raise SystemFileError(f"{path}: no {start} ... {end} markers for the evaluation tables")
            head, rest = text.split(start, 1)
            _, tail = rest.split(end, 1)
            text = f"{head}{start}\n{table}{end}{tail}"
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def evaluate(
    folder: Path | str = DEFAULT_FOLDER,
    outdir: Path | str | None = None,
    only: Sequence[str] = (),
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    grade: Grade | None = None,
    against: Path | str | None = None,
) -> Evaluation:
    """Run the set (what is not in ``outdir`` yet) and measure it; writes
    ``outdir/evaluation.md`` and ``outdir/evaluation.json``.

    ``grade``: run each case once per seed on that sensor preset; the goals then count
    runs, and the median lead is set against the ideal preset's: that of ``against`` (the
    folder of an ideal evaluation, its ``evaluation.json``) or, without it, of the ideal
    runs made in the same command (the set as its files state it, into ``outdir`` too).

    Raises SystemFileError: ``against`` holds no evaluation, one on another grade, or
    one without a case of this set.
    """
    from .campaign.runner import run_all
    from .campaign.store import CampaignStore

    cases = load_set(folder, only)
    outdir = Path(outdir) if outdir is not None else Path("out") / "evaluation"
    runs = _runs(cases, grade)
    ideal = _runs(cases) if grade is not None and against is None else []
    reference = read_reference(against, cases) if grade is not None and against is not None else {}
    store = CampaignStore(outdir)
    store.plan([*runs, *ideal])
    summary = run_all("evaluation", [*runs, *ideal], store, (), scheduler, workers, progress=progress)
    rows, failed = _collect(cases, runs, outdir, summary.failures)
    if ideal:
        ideal_rows, ideal_failed = _collect(cases, ideal, outdir, summary.failures)
        reference = reference_medians(ideal_rows)
        failed += [f"ideal reference: {f}" for f in ideal_failed]
    ev = Evaluation(rows, failed_runs=failed, outdir=outdir, grade=grade, reference=reference)
    ev.goals = _goals(ev.rows, reference)
    (outdir / "evaluation.md").write_text(report(ev), encoding="utf-8")
    doc: dict[str, Any] = {
        "sensors": asdict(grade) if grade else None,
        "reference": reference,
        "goals": [asdict(g) for g in ev.goals],
        "failed_runs": failed,
        "rows": [
            {**asdict(r), "missed": r.missed, "false_alarm": r.false_alarm, "impact": r.impact}
            for r in ev.rows
        ],
    }
    (outdir / "evaluation.json").write_text(json.dumps(doc, indent=1, default=str) + "\n", encoding="utf-8")
    return ev


def _collect(
    cases: Sequence[Case], runs: Sequence[RunSpec], outdir: Path, failures: Mapping[str, str]
) -> tuple[list[Row], list[str]]:
    """The rows of ``runs`` (one per case and seed, in the runs' order) measured from
    ``outdir``'s store, and the runs that failed (``failures``: the runner's errors)."""
    import pyarrow.parquet as pq

    from .campaign.store import CampaignStore

    by_name = {c.name: c for c in cases}
    rows: dict[tuple[str, int | None], Row] = {}
    failed = []
    with CampaignStore(outdir) as done:
        status = {r["id"]: r for r in done.rows()}
        for run in runs:
            c, seed, system = (
                by_name[run.parameters["scenario"]],
                run.parameters.get("sensors.seed"),
                run.parameters["system"],
            )
            row = rows.get((c.name, seed))
            if row is None:
                row = Row(c.name, c.cls, c.vehicle, c.scenario.description, c.ramp_rate, "", hazard=c.hazard)
                row.t_impact, row.seed = c.impact_time, seed
                rows[(c.name, seed)] = row
            info = status.get(run.id, {})
            if info.get("status") != "done":
                why = failures.get(run.id) or info.get("error") or info.get("status") or "not run"
                where = system if seed is None else f"{system}, seed {seed}"
                failed.append(f"{row.name} ({where}): {why.splitlines()[0] if why else 'failed'}")
                setattr(row, "open_failed" if system == OPEN else "closed_failed", why or "failed")
                continue
            data = pq.read_table(done.parquet_path(run.id)).to_pydict()
            _measure(row, system, {k: np.asarray(v) for k, v in data.items()})
    return list(rows.values()), failed


def reference_medians(rows: Sequence[Row]) -> dict[str, float]:
    """The median leads a graded set is held to: over the flat set's hazardous ``rows``
    (``"flat"``) and over the terrain build-ups (``"terrain"``), where there are any."""
    flat = [r for r in rows if not r.terrain]
    build = [r for r in rows if r.terrain and r.hazard != "impact"]
    out = {"flat": median_lead(flat)} if any(r.cls == "hazardous" for r in flat) else {}
    if any(r.cls == "hazardous" for r in build):
        out["terrain"] = median_lead(build)
    return out


def read_reference(against: Path | str, cases: Sequence[Case]) -> dict[str, float]:
    """The ideal preset's median leads from the evaluation in ``against``
    (``evaluation.json``), over the hazardous cases of ``cases`` only.

    Raises SystemFileError: no evaluation there, one on a grade other than ideal (a set
    its files state, ``preset = "ideal"``, or ``--sensors ideal``), or one that lacks a
    hazardous case of ``cases``.
    """
    path = Path(against) / "evaluation.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise SystemFileError(f"{path}: no evaluation to compare with: {err}") from err
    preset = (doc.get("sensors") or {}).get("preset", "ideal")
    if preset != "ideal":
        raise SystemFileError(f"{path}: an evaluation on the {preset} preset, not the ideal one")
    names = {c.name for c in cases if c.cls == "hazardous"}
    keep = {f.name for f in fields(Row)}
    rows = [
        Row(**{k: v for k, v in r.items() if k in keep})
        for r in doc.get("rows", [])
        if r.get("name") in names
    ]
    missing = names - {r.name for r in rows}
    if missing:
        raise SystemFileError(f"{path}: the evaluation has no run of {', '.join(sorted(missing))}")
    return reference_medians(rows)
