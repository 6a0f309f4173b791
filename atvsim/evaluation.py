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


@dataclass(frozen=True)
class Case:
    """One scenario of the set."""

    name: str  #: ``<class>/<file stem>``
    cls: str  #: "hazardous" or "benign"
    path: Path
    scenario: Scenario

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
            cases.append(Case(f"{cls}/{path.stem}", cls, path, parse_scenario(read_document(path))))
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


def _f(x: float, fmt: str = ".2f") -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def report(ev: Evaluation) -> str:
    """The Markdown of an evaluation: the goals, then a table per class."""
    lines = ["# Evaluation set", "", "| goal | met | measured |", "|---|---|---|"]
    lines += [f"| {g.name} | {'yes' if g.met else 'no'} | {g.measured} |" for g in ev.goals]
    if ev.failed_runs:
        lines += ["", "Failed runs (each counted as a failure):", ""]
        lines += [f"- {f}" for f in ev.failed_runs]
    for cls in CLASSES:
        rows = [r for r in ev.rows if r.cls == cls]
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
    return "\n".join(lines) + "\n"


def _table(ev: Evaluation, role: str) -> str:
    """The goals of ``role`` ("indicator" or "controller") and its columns, per scenario."""
    lines = ["| goal | met | measured |", "|---|---|---|"]
    lines += [f"| {g.name.split(': ', 1)[1]} | {'yes' if g.met else '**no**'} | {g.measured} |"
              for g in ev.goals if g.name.startswith(role)]  # fmt: skip
    if ev.failed_runs:
        lines += ["", *(f"- failed run (counted as a failure): {f}" for f in ev.failed_runs)]
    for cls in CLASSES:
        rows = [r for r in ev.rows if r.cls == cls]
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


def update_docs(ev: Evaluation, docs: Path | str = Path("docs")) -> list[Path]:
    """Put the indicator's and the controller's tables into ``docs/indicator.md`` and
    ``docs/controller.md``, between ``<!-- evaluation:ROLE -->`` and
    ``<!-- /evaluation:ROLE -->`` (``atvsim evaluate --docs``)."""
    written = []
    for role, name in (("indicator", "indicator.md"), ("controller", "controller.md")):
        path = Path(docs) / name
        text = path.read_text(encoding="utf-8")
        start, end = f"<!-- evaluation:{role} -->", f"<!-- /evaluation:{role} -->"
        if start not in text or end not in text:
            raise SystemFileError(f"{path}: no {start} ... {end} markers for the evaluation tables")
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        path.write_text(f"{head}{start}\n{_table(ev, role)}{end}{tail}", encoding="utf-8")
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
    rows = {c.name: Row(c.name, c.cls, c.vehicle, c.scenario.description, c.ramp_rate) for c in cases}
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
        "rows": [{**asdict(r), "missed": r.missed, "false_alarm": r.false_alarm} for r in ev.rows],
    }
    (outdir / "evaluation.json").write_text(json.dumps(doc, indent=1, default=str) + "\n", encoding="utf-8")
    return ev
