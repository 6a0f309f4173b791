"""The indicator and the controller on real sensors: a scenario run with each sensor grade
and seeds, measured as docs/indicator.md and docs/controller.md measure them.

Each run is the scenario with its ``[sensors]`` preset and seed replaced (the ``ideal``
grade once: it draws nothing). For the open loop (a ``plant+wsm`` scenario): t1 (the
plant's |LLT| first at 0.8), the first alarm and the lead t1 - alarm, the RMS of WSM LLT -
plant LLT up to t1, the largest allowance, and the estimator's errors up to t1 (bank
against the plant's cross slope, speed, yaw rate, RMS). For the closed loop
(``plant+wsm+controller``): the max |LLT|, a rollover, the first intervention.

    .venv/bin/python benchmarks/sensor_grades.py scenarios/paper/fig14_indicator_slippery.toml \\
        [--grades ideal automotive consumer] [--seeds 0 1 2 3 4] [--out build/bench/grades.md]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from atvsim.scenario import parse_scenario, read_document, run_scenario  # noqa: E402

RECORD = ["plant.LLT", "plant.rollover", "plant.speed", "plant.yaw_rate", "plant.cross_slope", "wsm.*"]
RECORD += ["estimator.*", "controller.intervening"]


def run(path: Path, grade: str, seed: int) -> dict[str, np.ndarray]:
    doc = read_document(path)
    doc["sensors"] = {**doc.get("sensors", {}), "preset": grade, "seed": seed}
    doc["outputs"] = {**doc.get("outputs", {}), "variables": RECORD}
    doc.pop("expect", None)
    scenario = parse_scenario(doc)
    if scenario.system == "plant+wsm":
        doc["outputs"]["variables"] = [v for v in RECORD if not v.startswith("controller.")]
        scenario = parse_scenario(doc)
    result = run_scenario(scenario)
    return {k: np.asarray(result[k], dtype=float) for k in result.data}


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def measures(r: dict[str, np.ndarray]) -> dict[str, float | None]:
    t, llt = r["time"], r["plant.LLT"]
    hit = np.abs(llt) >= 0.8
    t1 = float(t[np.argmax(hit)]) if hit.any() else None
    upto = t <= (t1 if t1 is not None else t[-1])
    alarm = r["wsm.alarm"] > 0.5
    ta = float(t[np.argmax(alarm)]) if alarm.any() else None
    out: dict[str, float | None] = {
        "max |LLT|": float(np.max(np.abs(llt))),
        "rollover": float(r["plant.rollover"].max() > 0.5),
        "t1": t1,
        "alarm": ta,
        "lead": t1 - ta if t1 is not None and ta is not None else None,
        "RMS": _rms(r["wsm.llt"][upto] - llt[upto]),
        "allowance": float(np.max(r["wsm.allowance"][upto])),
        "bank RMS": _rms(r["estimator.bank_angle"][upto] - r["plant.cross_slope"][upto]),
        "speed RMS": _rms(r["estimator.speed"][upto] - r["plant.speed"][upto]),
        "yaw RMS": _rms(r["estimator.yaw_rate"][upto] - r["plant.yaw_rate"][upto]),
    }
    if "controller.intervening" in r:
        iv = r["controller.intervening"] > 0.5
        out["intervenes"] = float(t[np.argmax(iv)]) if iv.any() else None
    return out


def _cell(x: float | None, name: str) -> str:
    if x is None:
        return ""
    digits = {"RMS": 4, "bank RMS": 4, "yaw RMS": 4, "speed RMS": 3, "max |LLT|": 3, "allowance": 3}
    return f"{x:.{digits.get(name, 2)}f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario", type=Path)
    ap.add_argument("--grades", nargs="+", default=["ideal", "automotive"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    rows = []
    for grade in args.grades:
        for seed in [0] if grade == "ideal" else args.seeds:
            m = measures(run(args.scenario, grade, seed))
            rows.append((grade, seed, m))
            print(grade, seed, {k: _cell(v, k) for k, v in m.items()}, flush=True)
    names = list(rows[0][2])
    lines = [f"| grade | seed | {' | '.join(names)} |", "|---|---:|" + "---:|" * len(names)]
    lines += [f"| {g} | {s} | {' | '.join(_cell(m[n], n) for n in names)} |" for g, s, m in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
