"""Benchmark of the campaign machinery: throughput, parallel efficiency, overhead, memory.

Usage (about 2 minutes on 2 cores)::

    .venv/bin/python benchmarks/bench_campaign.py [--runs 8] [--stop 20] [--repeat 2] [--out FILE]

The run: the paper's Fig. 16 base scenario (``scenarios/paper/fig16_morphology.toml``,
the ISM plant FMU on a steady circle) with its stop time set to ``--stop`` seconds, a
grid over speed x steering chosen so that no run rolls over (every run simulates the
full stop time, so runs cost about the same). Measured, each on a fresh campaign
directory:

1. **direct**: each resolved scenario through ``atvsim.scenario.run_scenario`` in this
   process, one after the other (after one untimed warm-up run): the baseline.
2. **campaign, 1 worker** and **2 workers**: ``run_campaign`` on an embedded
   ``LocalCluster``. *busy* time = wall time minus the cluster start-up; *throughput*
   = runs per hour of busy time.

The three cases are taken in turn ``--repeat`` times and the best of each is kept: on a
shared or virtual machine a neighbour's load only ever slows a case down. CPU times
(``process_time`` of the run in its process) are reported beside wall times; a CPU time
well below the wall time means the run waited for a core.

Reported: parallel efficiency on 2 workers = throughput(2) / (2 x throughput(1)) (goal
>= 85 %); per-run overhead = busy time(1 worker) / direct time - 1 (goal <= 5 %), and
the same including the cluster start-up; peak resident memory of each worker process
(``getrusage`` in the worker after its last run).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sqlite3
import sys
import tempfile
import time
from pathlib import Path

import dask
import distributed

from atvsim.campaign import load_campaign, resolve_runs, run_campaign
from atvsim.scenario import read_document, run_scenario

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "scenarios" / "paper" / "fig16_morphology.toml"
SPEEDS = [3.0, 4.0]  # [m/s]
STEERING = [3.0, 4.0, 5.0, 6.0, 7.0, 8.0]  # [deg]


def write_campaign(folder: Path, runs: int, stop: float) -> Path:
    """A grid of ``runs`` points (speed-major) over the Fig. 16 base, stop time ``stop`` [s]."""
    points = [(v, d) for v in SPEEDS for d in STEERING][:runs]
    path = folder / "bench_campaign.toml"
    path.write_text(
        f'name = "bench"\nbase = {json.dumps(str(BASE))}\n'
        f'[[sweep]]\nkind = "list"\n"inputs.speed.to" = {[p[0] for p in points]}\n'
        f'"inputs.steering.to" = {[p[1] for p in points]}\n'
        f'[[sweep]]\nkind = "grid"\nstop = [{stop}]\n'
        '[[metric]]\nname = "llt_ss"\nkind = "mean_last"\nvariable = "plant.LLT"\nseconds = 2.0\n'
    )
    return path


def direct(campaign: Path) -> dict:
    """Wall and CPU time [s] of every run done directly, one after the other; statuses."""
    runs = resolve_runs(load_campaign(campaign), read_document(BASE))
    run_scenario(runs[0].scenario)  # warm-up: FMU extraction, imports
    t0, c0 = time.perf_counter(), time.process_time()
    statuses = [str(run_scenario(r.scenario).status) for r in runs]
    wall = time.perf_counter() - t0
    return {"wall": wall, "busy": wall, "cpu": time.process_time() - c0, "sim": sorted(set(statuses))}


def campaign(campaign_file: Path, outdir: Path, workers: int) -> dict:
    summary = run_campaign(campaign_file, outdir, workers=workers, progress=False)
    assert summary.done == summary.total and summary.failed == 0, summary.failures
    db = sqlite3.connect(outdir / "index.sqlite")
    per_worker = dict(db.execute("SELECT worker, max(peak_rss_mb) FROM runs GROUP BY worker").fetchall())
    run_wall, run_cpu = db.execute("SELECT sum(wall_s), sum(cpu_s) FROM runs").fetchone()
    sim = sorted({s for (s,) in db.execute("SELECT sim_status FROM runs")})
    db.close()
    busy = summary.wall_s - summary.startup_s
    return {
        "wall": summary.wall_s,
        "startup": summary.startup_s,
        "busy": busy,
        "per_hour": summary.runs_per_hour,
        "rss": per_worker,
        "run_wall": run_wall,
        "cpu": run_cpu,
        "sim": sim,
    }


def best(results: list[dict]) -> dict:
    return min(results, key=lambda r: r["busy"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs per campaign (<= 12)")
    parser.add_argument("--stop", type=float, default=20.0, help="simulated time per run [s]")
    parser.add_argument("--repeat", type=int, default=2, help="rounds of the three cases")
    parser.add_argument("--out", type=Path, help="also write the Markdown table here")
    args = parser.parse_args()
    cases: dict[str, list[dict]] = {"direct": [], "w1": [], "w2": []}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = write_campaign(folder, args.runs, args.stop)
        for i in range(args.repeat):
            cases["direct"].append(direct(path))
            cases["w1"].append(campaign(path, folder / f"w1_{i}", 1))
            cases["w2"].append(campaign(path, folder / f"w2_{i}", 2))
    d, one, two = best(cases["direct"]), best(cases["w1"]), best(cases["w2"])
    text = report(args, d, one, two)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0


def report(args: argparse.Namespace, d: dict, one: dict, two: dict) -> str:
    n = args.runs
    one["per_hour"] = n * 3600 / one["busy"]
    two["per_hour"] = n * 3600 / two["busy"]
    efficiency = two["per_hour"] / (2 * one["per_hour"])
    rss = sorted(two["rss"].values()) + sorted(one["rss"].values())
    lines = [
        f"{n} runs of the Fig. 16 ISM circle, {args.stop:g} s simulated each (statuses: "
        f"{', '.join(d['sim'])}); best of {args.repeat}; {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, dask {dask.__version__}, distributed {distributed.__version__}.",
        "",
        "| case | wall s | start-up s | busy s | busy s/run | CPU s/run | runs/hour (busy) |",
        "|---|---:|---:|---:|---:|---:|---:|",
        f"| direct (one process) | {d['wall']:.1f} | - | {d['wall']:.1f} | {d['wall'] / n:.2f} | "
        f"{d['cpu'] / n:.2f} | {n * 3600 / d['wall']:.0f} |",
    ]
    for label, r in (("campaign, 1 worker", one), ("campaign, 2 workers", two)):
        lines.append(
            f"| {label} | {r['wall']:.1f} | {r['startup']:.1f} | {r['busy']:.1f} | {r['busy'] / n:.2f} | "
            f"{r['cpu'] / n:.2f} | {r['per_hour']:.0f} |"
        )
    lines += [
        "",
        f"- parallel efficiency on 2 workers: **{efficiency:.1%}** (goal >= 85 %)",
        f"- per-run overhead of the campaign machinery (1 worker, busy time vs direct): "
        f"**{one['busy'] / d['wall'] - 1:+.1%}** (goal <= 5 %); including the cluster start-up: "
        f"{one['wall'] / d['wall'] - 1:+.1%}; in CPU time per run: {one['cpu'] / d['cpu'] - 1:+.1%}",
        f"- the runs' own wall time in the worker (1 worker), summed: {one['run_wall']:.1f} s "
        f"(the rest of the busy time is the campaign machinery)",
        f"- peak resident memory per worker process: {', '.join(f'{m:.0f}' for m in rss)} MiB",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
