"""Which sensor grade is enough (issue 25 §4): a part of the evaluation set on the
automotive preset with its IMU's errors scaled and its latency changed.

    .venv/bin/python benchmarks/grade_sweep.py [--subset scenarios/evaluation/ci_subset.txt]
        [--scales 1,3,10,30] [--latencies 0.005,0.02,0.05] [--seeds 3] [--against out/evaluation]
        [--out out/grade_sweep] [--plot docs/img/sensor_grade_sweep.png] [--workers 2]

Each point of the grid is the preset with the gyro's and the accelerometer's noise
densities, turn-on biases and bias instabilities times ``scale``, and both parts'
latency ``latency`` [s] (the preset's is 0.005 s); the wheels, the steering sensor and the
GNSS are the preset's. Each point runs the subset's cases once per seed, open and closed
loop, through ``atvsim.evaluation.evaluate`` (a ``Grade`` with ``[sensors.parameters]``
overrides; one resumable store per point under ``--out``), and is measured against the
evaluation's goals, counted per run; the median lead against the ideal preset's median
over the same cases, from the ideal evaluation in ``--against``. Writes
``OUT/grade_sweep.md``, ``OUT/grade_sweep.json`` and the plot.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from atvsim.evaluation import (  # noqa: E402
    DEFAULT_FOLDER,
    GOAL_CLOSED_LLT,
    GOAL_FALSE_ALARMS,
    GOAL_LEAD_DISTANCE,
    GOAL_RMS,
    Grade,
    Row,
    by_case,
    evaluate,
    median_lead,
    parse_seeds,
    read_subset,
)

#: the IMU's error amplitudes the scale multiplies (both parts)
SCALED = ("noise_density", "bias_turn_on", "bias_instability")
PARTS = ("gyro", "accel")


@dataclass(frozen=True)
class Point:
    """One grade of the sweep and what the subset's runs gave on it."""

    scale: float
    latency: float  #: [s]
    runs: int
    missed_cases: int  #: hazardous cases with a missed alarm on some seed
    missed_runs: int
    false_alarms: int  #: benign runs with an alarm
    benign_runs: int
    median_lead: float  #: [s], over the hazardous runs
    lead_distance: float  #: median lead − the ideal preset's [s]
    rms: float  #: the largest per-vehicle pooled RMS of WSM LLT − plant LLT
    rolled: int  #: closed-loop rollovers (hazardous runs)
    above: int  #: hazardous runs whose closed-loop max |LLT| passed GOAL_CLOSED_LLT
    interventions: int  #: benign runs on which the controller intervened
    failed: int  #: runs that failed
    allowed_false: float  #: GOAL_FALSE_ALARMS per as many benign runs as benign cases

    @property
    def met(self) -> dict[str, bool]:
        """Each goal of the graded set at this point."""
        return {
            "no missed alarm": self.missed_cases == 0,
            "false alarms": self.false_alarms <= self.allowed_false,
            f"median lead within {GOAL_LEAD_DISTANCE:g} s": abs(self.lead_distance) <= GOAL_LEAD_DISTANCE,
            f"RMS <= {GOAL_RMS:g}": self.rms <= GOAL_RMS,
            "no closed-loop rollover": self.rolled == 0,
            f"max |LLT| <= {GOAL_CLOSED_LLT:g}": self.above == 0,
            "no intervention on a benign run": self.interventions == 0,
        }


def measure(rows: list[Row], reference: float, scale: float, latency: float, failed: int) -> Point:
    haz = [r for r in rows if r.cls == "hazardous"]
    ben = [r for r in rows if r.cls == "benign"]
    cases = by_case(haz)
    pooled = []
    for vehicle in sorted({r.vehicle for r in haz}):
        mine = [r.rms for r in haz if r.vehicle == vehicle and not r.open_failed]
        pooled.append(float(np.sqrt(np.mean(np.square(mine)))) if mine else math.nan)
    median = median_lead(haz)
    n_benign_cases = len(by_case(ben))
    return Point(
        scale=scale,
        latency=latency,
        runs=len(rows),
        missed_cases=sum(any(r.missed for r in rs) for rs in cases.values()),
        missed_runs=sum(r.missed for r in haz),
        false_alarms=sum(r.false_alarm for r in ben),
        benign_runs=len(ben),
        median_lead=median,
        lead_distance=median - reference,
        rms=max(pooled, default=math.nan),
        rolled=sum(r.closed_rolled or bool(r.closed_failed) for r in haz),
        above=sum(bool(r.closed_failed) or not r.closed_llt <= GOAL_CLOSED_LLT for r in haz),
        interventions=sum(r.intervened_s > 0 or bool(r.closed_failed) for r in ben),
        failed=failed,
        allowed_false=GOAL_FALSE_ALARMS * len(ben) / n_benign_cases if n_benign_cases else 0.0,
    )


def grade(scale: float, latency: float, seeds: tuple[int, ...]) -> Grade:
    """The automotive preset with its IMU's errors times ``scale`` and its latency."""
    from controllers.sensors import AUTOMOTIVE

    over = [
        (f"{part}_{name}", getattr(getattr(AUTOMOTIVE, part), name) * scale)
        for part in PARTS
        for name in SCALED
    ]
    over += [(f"{part}_latency", latency) for part in PARTS]
    return Grade("automotive", seeds, tuple(over))


def table(points: list[Point]) -> str:
    lines = [
        "| scale | IMU latency [ms] | missed (cases, runs) | false alarms | median lead [s] (− ideal) "
        "| RMS (worst vehicle) | closed-loop rollovers | runs above 0.9 | benign interventions "
        "| goals not met |",
        "|---:|---:|---|---|---|---:|---:|---:|---:|---|",
    ]
    for p in points:
        missing = [name for name, ok in p.met.items() if not ok]
        lines.append(
            f"| {p.scale:g} | {p.latency * 1e3:g} | {p.missed_cases}, {p.missed_runs} "
            f"| {p.false_alarms} of {p.benign_runs} | {p.median_lead:.2f} ({p.lead_distance:+.2f}) "
            f"| {p.rms:.3f} "
            f"| {p.rolled} | {p.above} | {p.interventions} | {', '.join(missing) or 'none'} |"
        )
    return "\n".join(lines) + "\n"


def plot(points: list[Point], path: Path, subset: str, seeds: tuple[int, ...]) -> None:
    """One panel per goal over the grid (scale × latency): green where it holds, red where
    not, each cell annotated with its measure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    scales = sorted({p.scale for p in points})
    lats = sorted({p.latency for p in points})
    at = {(p.scale, p.latency): p for p in points}
    notes = {
        "no missed alarm": lambda p: f"{p.missed_runs}",
        "false alarms": lambda p: f"{p.false_alarms}",
        f"median lead within {GOAL_LEAD_DISTANCE:g} s": lambda p: f"{p.lead_distance:+.2f}",
        f"RMS <= {GOAL_RMS:g}": lambda p: f"{p.rms:.3f}",
        "no closed-loop rollover": lambda p: f"{p.rolled}",
        f"max |LLT| <= {GOAL_CLOSED_LLT:g}": lambda p: f"{p.above}",
        "no intervention on a benign run": lambda p: f"{p.interventions}",
    }
    units = {
        "no missed alarm": "runs missed",
        "false alarms": "benign runs alarmed",
        f"median lead within {GOAL_LEAD_DISTANCE:g} s": "median lead − ideal [s]",
        f"RMS <= {GOAL_RMS:g}": "worst vehicle's RMS",
        "no closed-loop rollover": "runs rolled",
        f"max |LLT| <= {GOAL_CLOSED_LLT:g}": "runs above 0.9",
        "no intervention on a benign run": "benign runs intervened",
    }
    fig, axes = plt.subplots(2, 4, figsize=(14, 6.4), constrained_layout=True)
    cmap = ListedColormap(["#e8a0a0", "#a8d8a8", "#dddddd"])
    for ax, goal in zip(axes.flat, notes, strict=False):
        grid = np.full((len(lats), len(scales)), 2.0)
        for i, lat in enumerate(lats):
            for j, sc in enumerate(scales):
                p = at.get((sc, lat))
                if p is None:
                    continue
                grid[i, j] = 1.0 if p.met[goal] else 0.0
                ax.text(j, i, notes[goal](p), ha="center", va="center", fontsize=9)
        ax.imshow(grid, cmap=cmap, vmin=0, vmax=2, origin="lower", aspect="auto")
        ax.set_xticks(range(len(scales)), [f"×{s:g}" for s in scales])
        ax.set_yticks(range(len(lats)), [f"{lat * 1e3:g}" for lat in lats])
        ax.set_title(f"{goal}\n({units[goal]})", fontsize=9)
        ax.set_xlabel("IMU noise and biases, × automotive", fontsize=8)
        ax.set_ylabel("IMU latency [ms]", fontsize=8)
    axes.flat[-1].axis("off")
    axes.flat[-1].text(
        0.0,
        0.5,
        f"cases: {subset}\nseeds {', '.join(map(str, seeds))}, open and closed loop\n"
        "green: the goal holds; red: it does not\n(counted over the runs of each grade)",
        fontsize=9,
        va="center",
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subset", default=str(DEFAULT_FOLDER / "ci_subset.txt"))
    ap.add_argument("--scales", default="1,3,10,30")
    ap.add_argument("--latencies", default="0.005,0.02,0.05", help="[s]")
    ap.add_argument("--seeds", default="3", help="N (seeds 0..N-1) or a,b,c")
    ap.add_argument("--against", default=str(Path("out") / "evaluation"), help="the ideal evaluation")
    ap.add_argument("--out", default=str(Path("out") / "grade_sweep"))
    ap.add_argument("--plot", default=str(REPO / "docs" / "img" / "sensor_grade_sweep.png"))
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    names = read_subset(args.subset)
    out = Path(args.out)
    points = []
    for latency in _floats(args.latencies):
        for scale in _floats(args.scales):
            g = grade(scale, latency, seeds)
            here = out / f"x{scale:g}_{latency * 1e3:g}ms"
            ev = evaluate(DEFAULT_FOLDER, here, names, workers=args.workers, progress=False, grade=g,
                          against=args.against)  # fmt: skip
            p = measure(ev.rows, ev.reference.get("flat", math.nan), scale, latency, len(ev.failed_runs))
            points.append(p)
            print(f"x{scale:g}, {latency * 1e3:g} ms: not met: "
                  f"{', '.join(k for k, ok in p.met.items() if not ok) or 'none'}", flush=True)  # fmt: skip
    subset = Path(args.subset).name
    text = f"Cases: {subset} ({len(names)}); seeds {', '.join(map(str, seeds))}.\n\n" + table(points)
    (out / "grade_sweep.md").write_text(text, encoding="utf-8")
    payload = [asdict(p) | {"met": p.met} for p in points]
    (out / "grade_sweep.json").write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")
    plot(points, Path(args.plot), subset, seeds)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
