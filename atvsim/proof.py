"""The corrective controller's proof over a campaign (issue 6 §4): open against closed loop.

Reads a finished campaign whose runs sweep ``system`` over ``plant+wsm`` (open loop) and
``plant+wsm+controller`` (closed loop) and pairs them by their other parameters. For each
loop it gives the rollovers and the maximum |LLT|; for the closed loop also the speed given
up (the rider's reference minus the commanded speed: mean and maximum) and the time the
controller intervened. It plots two representative pairs.

    .venv/bin/python -m atvsim.proof scenarios/campaigns/hazard.toml out/campaigns/hazard [-o DIR]
"""

from __future__ import annotations

import argparse
import copy
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

OPEN, CLOSED = "plant+wsm", "plant+wsm+controller"


@dataclass(frozen=True)
class Pair:
    parameters: dict  #: the scenario parameters but the system
    open_rolled: bool
    closed_rolled: bool
    open_llt: float  #: max |LLT| of the open loop
    closed_llt: float
    speed_loss_mean: float  #: mean of v_rider − v_cmd over the closed-loop run [m/s]
    speed_loss_max: float
    intervened_s: float  #: time the controller intervened [s]
    open_id: str
    closed_id: str


def _rider_speed(base: dict, parameters: dict, t: np.ndarray) -> np.ndarray:
    from atvsim.campaign.spec import apply_override
    from atvsim.scenario import parse_scenario

    doc = copy.deepcopy(base)
    for key, value in parameters.items():
        apply_override(doc, key, value)
    scenario = parse_scenario(doc)
    times, values, _ = scenario.inputs["speed"].table(scenario.stop, scenario.step)
    return np.interp(t, times, values)


@dataclass(frozen=True)
class Unpaired:
    """A scenario whose open or closed run failed or is missing: a failure of the proof."""

    parameters: dict
    why: str  #: e.g. "closed loop failed", "open loop missing"

    def __str__(self) -> str:
        return f"{self.why}: {self.parameters}"


def pairs(root: Path, base: dict) -> tuple[list[Pair], list[Unpaired]]:
    """Pair the campaign's open and closed runs by their other parameters.

    A scenario whose run failed (or never ran) is not silently left out: it is returned
    in the second list, and :func:`summary_table` counts it as a failure.
    """
    from atvsim.report import read_campaign

    by_key: dict[str, dict[str, object]] = {}
    for r in read_campaign(root):
        rest = {k: v for k, v in r.parameters.items() if k != "system"}
        by_key.setdefault(json.dumps(rest, sort_keys=True), {})[r.parameters.get("system")] = r
    out, unpaired = [], []
    for key, pair in sorted(by_key.items()):
        why = [
            f"{label} {'missing' if loop not in pair else 'failed'}"
            for loop, label in ((OPEN, "open loop"), (CLOSED, "closed loop"))
            if loop not in pair or pair[loop].status != "done"
        ]
        if why:
            unpaired.append(Unpaired(json.loads(key), ", ".join(why)))
            continue
        o, c = pair[OPEN], pair[CLOSED]
        table = pq.read_table(root / "runs" / f"{c.id}.parquet").to_pydict()
        t = np.asarray(table["time"])
        loss = _rider_speed(base, json.loads(key), t) - np.asarray(table["controller.v_cmd"])
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        out.append(
            Pair(
                json.loads(key),
                o.sim_status == "terminated",
                c.sim_status == "terminated",
                o.metrics.get("llt_max", math.nan),
                c.metrics.get("llt_max", math.nan),
                float(np.mean(np.maximum(loss, 0.0))),
                float(np.max(np.maximum(loss, 0.0))),
                float(np.sum(np.asarray(table["controller.intervening"], dtype=bool)) * dt),
                o.id,
                c.id,
            )
        )
    return out, unpaired


def summary_table(ps: list[Pair], unpaired: list[Unpaired] = ()) -> str:
    """The table of the proof; a scenario with a failed run counts as a closed-loop
    failure (and is listed by :func:`main`)."""
    n = len(ps) + len(unpaired)
    hazardous = sum(p.open_rolled for p in ps)
    closed_rolled = sum(p.closed_rolled for p in ps)
    open_max, closed_max = max(p.open_llt for p in ps), max(p.closed_llt for p in ps)
    loss_mean = np.mean([p.speed_loss_mean for p in ps])
    rows = [
        "| measure | open loop | closed loop |",
        "|---|---:|---:|",
        f"| scenarios | {n} | {n} |",
        f"| scenarios with a failed run (counted as failures) | {len(unpaired)} | {len(unpaired)} |",
        f"| rollovers | {hazardous} ({100 * hazardous / max(n, 1):.0f} %) | {closed_rolled} |",
        f"| max \\|LLT\\| over the set | {open_max:.3f} | {closed_max:.3f} |",
        f"| mean of the runs' max \\|LLT\\| | {np.mean([p.open_llt for p in ps]):.3f} | "
        f"{np.mean([p.closed_llt for p in ps]):.3f} |",
        f"| speed given up: mean over runs of the mean [m/s] | | {loss_mean:.2f} |",
        f"| speed given up: largest [m/s] | | {max(p.speed_loss_max for p in ps):.2f} |",
        f"| time intervening: mean per run [s] | | {np.mean([p.intervened_s for p in ps]):.2f} |",
    ]
    return "\n".join(rows) + "\n"


def plot_pair(root: Path, pair: Pair, path: Path, title: str) -> Path:
    from atvsim.plotting import pyplot, save_png

    plt = pyplot()

    o = pq.read_table(root / "runs" / f"{pair.open_id}.parquet").to_pydict()
    c = pq.read_table(root / "runs" / f"{pair.closed_id}.parquet").to_pydict()
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
    a1.plot(o["time"], o["plant.LLT"], "r-", label="open loop: plant LLT")
    a1.plot(c["time"], c["plant.LLT"], "b-", label="closed loop: plant LLT")
    a1.plot(c["time"], c["wsm.llt_predicted"], "b:", lw=0.8, label="closed loop: predicted LLT (H = 2 s)")
    a1.axhline(0.9, color="grey", ls="--", lw=0.8)
    a1.set_ylabel("LLT")
    a1.legend(fontsize=7)
    a1.grid(alpha=0.3)
    a2.plot(o["time"], o["plant.speed"], "r-", label="open loop: speed")
    a2.plot(c["time"], c["plant.speed"], "b-", label="closed loop: speed")
    a2.plot(c["time"], c["controller.v_cmd"], "b--", lw=0.8, label="closed loop: commanded")
    a2.plot(c["time"], c["controller.v_max"], "g:", lw=0.8, label="admissible v_max")
    a2.set_ylim(0, 1.3 * max(o["plant.speed"]))
    a2.set_ylabel("speed [m/s]")
    a2.set_xlabel("time [s]")
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_png(fig, path, dpi=100)


def main() -> None:
    ap = argparse.ArgumentParser(description="open vs closed loop over a campaign")
    ap.add_argument("file", type=Path, help="the campaign file")
    ap.add_argument("campaign", type=Path, help="the campaign's output folder")
    ap.add_argument(
        "-o", "--output", type=Path, default=None, help="folder for the plots (default: CAMPAIGN/proof)"
    )
    args = ap.parse_args()
    from atvsim.campaign.spec import load_campaign
    from atvsim.scenario import load_scenario

    base = dict(load_scenario(load_campaign(args.file).base).document)
    ps, unpaired = pairs(args.campaign, base)
    out = args.output or args.campaign / "proof"
    out.mkdir(parents=True, exist_ok=True)
    print(summary_table(ps, unpaired))
    for u in unpaired:
        print(f"failed run: {u}")
    saved = sorted((p for p in ps if p.open_rolled and not p.closed_rolled), key=lambda p: p.open_llt)
    if saved:
        slow = max(saved, key=lambda p: p.parameters.get("inputs.steering.end", 0))
        fast = min(saved, key=lambda p: p.parameters.get("inputs.steering.end", 0))
        for name, p in (("proof_slow_ramp", slow), ("proof_fast_ramp", fast)):
            label = ", ".join(
                f"{k.split('.')[-1]}={v:.3g}" if isinstance(v, float) else f"{k.split('.')[-1]}={v}"
                for k, v in sorted(p.parameters.items())
            )
            print(plot_pair(args.campaign, p, out / f"{name}.png", label))
    failures = [p for p in ps if p.closed_rolled or p.closed_llt > 0.9]
    for p in failures:
        print(f"closed-loop failure: rolled={p.closed_rolled} max LLT {p.closed_llt:.3f}: {p.parameters}")


if __name__ == "__main__":
    main()
