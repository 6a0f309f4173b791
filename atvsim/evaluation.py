"""The evaluation set: the indicator and the controller on manoeuvres they were not tuned on.

    atvsim evaluate [FOLDER] [-o OUT] [--only NAME ...] [--subset FILE] [--workers N] [--docs] [--check]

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
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from controllers.evaluation import indicator_metrics
from cosim.errors import SystemFileError

from .campaign.spec import RunSpec, run_id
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


@dataclass
class Evaluation:
    rows: list[Row]
    goals: list[Goal] = field(default_factory=list)
    failed_runs: list[str] = field(default_factory=list)
    outdir: Path | None = None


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


def _runs(cases: Sequence[Case]) -> list[RunSpec]:
    out = []
    for case in cases:
        for system in (OPEN, CLOSED):
            doc = dict(case.scenario.document)
            doc["system"] = system
            params = {"scenario": case.name, "class": case.cls, "system": system}
            models = model_identity(replace(case.scenario, system=system))  # the record: no second parse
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


def _goals(rows: Sequence[Row]) -> list[Goal]:
    """The goals of the flat set (``role: ...``), then those of the terrain cases
    (``role, terrain: ...``), each on its own rows."""
    flat = [r for r in rows if not r.terrain]
    terrain = [r for r in rows if r.terrain]
    return _flat_goals(flat) + (_terrain_goals(terrain) if terrain else [])


def _flat_goals(rows: Sequence[Row]) -> list[Goal]:
    haz = [r for r in rows if r.cls == "hazardous"]
    ben = [r for r in rows if r.cls == "benign"]
    goals = []
    missed = [r.name for r in haz if r.missed]
    goals.append(Goal("indicator: no missed alarm", not missed, f"{len(missed)} of {len(haz)} missed"))
    false = [r.name for r in ben if r.false_alarm]
    goals.append(
        Goal(
            f"indicator: at most {GOAL_FALSE_ALARMS} false alarm",
            len(false) <= GOAL_FALSE_ALARMS,
            f"{len(false)} of {len(ben)} benign runs alarmed",
        )
    )
    # a file's ramp times are written to 4 digits: a 1 deg/s ramp may read 1.0005
    slow = [r for r in haz if r.ramp_rate is not None and r.ramp_rate <= GOAL_SLOW_RAMP * 1.01]
    short = [r for r in slow if not r.lead >= GOAL_SLOW_LEAD]
    leads = [r.lead if not math.isnan(r.lead) else -math.inf for r in haz]
    goals.append(
        Goal(
            f"indicator: lead >= {GOAL_SLOW_LEAD:g} s on ramps up to {GOAL_SLOW_RAMP:g} deg/s",
            bool(slow) and not short,
            f"{len(slow) - len(short)} of {len(slow)}; shortest "
            f"{min((r.lead for r in slow), default=math.nan):.2f} s",
        )
    )
    median = float(np.median(leads)) if leads else math.nan
    goals.append(
        Goal(
            f"indicator: median lead >= {GOAL_MEDIAN_LEAD:g} s",
            median >= GOAL_MEDIAN_LEAD,
            f"{median:.2f} s over {len(haz)}",
        )
    )
    for vehicle in sorted({r.vehicle for r in haz}):
        mine = [r.rms for r in haz if r.vehicle == vehicle and not r.open_failed]
        pooled = float(np.sqrt(np.mean(np.square(mine)))) if mine else math.nan
        goals.append(
            Goal(
                f"indicator: RMS <= {GOAL_RMS:g}, {vehicle}",
                pooled <= GOAL_RMS,
                f"{pooled:.3f} (runs: max {max(mine, default=math.nan):.3f})",
            )
        )
    rolled = [r.name for r in haz if r.closed_rolled or r.closed_failed]
    goals.append(Goal("controller: no closed-loop rollover", not rolled, f"{len(rolled)} of {len(haz)}"))
    high = [r for r in haz if r.closed_failed or not r.closed_llt <= GOAL_CLOSED_LLT]
    largest = max((r.closed_llt for r in haz), default=math.nan)
    goals.append(
        Goal(
            f"controller: max |LLT| <= {GOAL_CLOSED_LLT:g}",
            not high,
            f"{len(high)} of {len(haz)} above; largest {largest:.3f}",
        )
    )
    meddled = [r.name for r in ben if r.intervened_s > 0 or r.closed_failed]
    goals.append(
        Goal("controller: no intervention on a benign run", not meddled, f"{len(meddled)} of {len(ben)}")
    )
    return goals


def _terrain_goals(rows: Sequence[Row]) -> list[Goal]:
    """The goals on natural ground: a build-up hazard alarms before t1 and does not roll
    over closed loop; an impact alarms before the impact; at most
    GOAL_TERRAIN_FALSE_ALARMS benign runs alarm, and the controller leaves them alone."""
    build = [r for r in rows if r.cls == "hazardous" and r.hazard != "impact"]
    impacts = [r for r in rows if r.cls == "hazardous" and r.hazard == "impact"]
    ben = [r for r in rows if r.cls == "benign"]
    missed = [r for r in build if r.missed]
    early = [r for r in impacts if r.impact == IMPACT_CLASSES[0]]
    counts = ", ".join(f"{c} {sum(r.impact == c for r in impacts)}" for c in IMPACT_CLASSES)
    false = [r for r in ben if r.false_alarm]
    rolled = [r for r in build if r.closed_rolled or r.closed_failed]
    meddled = [r for r in ben if r.intervened_s > 0 or r.closed_failed]
    return [
        Goal(
            "indicator, terrain: no missed alarm (build-up)",
            not missed,
            f"{len(missed)} of {len(build)} missed",
        ),
        Goal(
            "indicator, terrain: alarm before the impact",
            len(early) == len(impacts),
            f"{len(early)} of {len(impacts)} ({counts})",
        ),
        Goal(
            f"indicator, terrain: at most {GOAL_TERRAIN_FALSE_ALARMS} false alarm",
            len(false) <= GOAL_TERRAIN_FALSE_ALARMS,
            f"{len(false)} of {len(ben)} benign runs alarmed",
        ),
        Goal(
            "controller, terrain: no closed-loop rollover (build-up)",
            not rolled,
            f"{len(rolled)} of {len(build)}",
        ),
        Goal(
            "controller, terrain: no intervention on a benign run",
            not meddled,
            f"{len(meddled)} of {len(ben)}",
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
    lines = ["# Evaluation set", "", "| goal | met | measured |", "|---|---|---|"]
    lines += [f"| {g.name} | {'yes' if g.met else 'no'} | {_cell(g.measured)} |" for g in ev.goals]
    if ev.failed_runs:
        lines += ["", "Failed runs (each counted as a failure):", ""]
        lines += [f"- {f}" for f in ev.failed_runs]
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


def update_docs(ev: Evaluation, docs: Path | str = Path("docs")) -> list[Path]:
    """Put the indicator's and the controller's tables into ``docs/indicator.md`` and
    ``docs/controller.md``, between ``<!-- evaluation:ROLE -->`` and
    ``<!-- /evaluation:ROLE -->`` (the flat set), and between ``<!--
    evaluation:ROLE-terrain -->`` and ``<!-- /evaluation:ROLE-terrain -->`` (the terrain
    cases, where the set has any) (``atvsim evaluate --docs``)."""
    written = []
    terrain = any(r.terrain for r in ev.rows)
    for role, name in (("indicator", "indicator.md"), ("controller", "controller.md")):
        path = Path(docs) / name
        text = path.read_text(encoding="utf-8")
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
) -> Evaluation:
    """Run the set (what is not in ``outdir`` yet) and measure it; writes
    ``outdir/evaluation.md`` and ``outdir/evaluation.json``."""
    import pyarrow.parquet as pq

    from .campaign.runner import run_all
    from .campaign.store import CampaignStore

    cases = load_set(folder, only)
    outdir = Path(outdir) if outdir is not None else Path("out") / "evaluation"
    runs = _runs(cases)
    store = CampaignStore(outdir)
    store.plan(runs)
    summary = run_all("evaluation", runs, store, (), scheduler, workers, progress=progress)
    rows = {
        c.name: Row(c.name, c.cls, c.vehicle, c.scenario.description, c.ramp_rate, "", hazard=c.hazard)
        for c in cases
    }
    for c in cases:
        rows[c.name].t_impact = c.impact_time
    failed = []
    with CampaignStore(outdir) as done:
        status = {r["id"]: r for r in done.rows()}
    for run in runs:
        row, system = rows[run.parameters["scenario"]], run.parameters["system"]
        info = status.get(run.id, {})
        if info.get("status") != "done":
            why = summary.failures.get(run.id) or info.get("error") or info.get("status") or "not run"
            failed.append(f"{row.name} ({system}): {why.splitlines()[0] if why else 'failed'}")
            setattr(row, "open_failed" if system == OPEN else "closed_failed", why or "failed")
            continue
        data = pq.read_table(store.parquet_path(run.id)).to_pydict()
        _measure(row, system, {k: np.asarray(v) for k, v in data.items()})
    ev = Evaluation(list(rows.values()), failed_runs=failed, outdir=outdir)
    ev.goals = _goals(ev.rows)
    (outdir / "evaluation.md").write_text(report(ev), encoding="utf-8")
    doc: dict[str, Any] = {
        "goals": [asdict(g) for g in ev.goals],
        "failed_runs": failed,
        "rows": [
            {**asdict(r), "missed": r.missed, "false_alarm": r.false_alarm, "impact": r.impact}
            for r in ev.rows
        ],
    }
    (outdir / "evaluation.json").write_text(json.dumps(doc, indent=1, default=str) + "\n", encoding="utf-8")
    return ev
