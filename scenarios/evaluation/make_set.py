"""Writes the evaluation set of this folder: hazardous and benign manoeuvres on four vehicles.

Usage, from the repository root (about 10 minutes on two cores)::

    .venv/bin/python scenarios/evaluation/make_set.py [--jobs 2]

The set is for the indicator and the controller what the vehicle tests are for the plant:
manoeuvres they were not tuned on. Each of the :data:`HAZARDOUS` and :data:`BENIGN`
templates (a steering shape, a speed, a ground) is written for each of the four vehicles
(ISM and SISM, each with and without the pilot), turning left on some vehicles and right
on the others, so that the set covers

- steering ramps of 0.3-5 deg/s, near steps, sine steering and slaloms at 0.1-0.5 Hz,
  lane changes, a speed ramp in a turn;
- both turn directions, banks up to +-0.1 rad, grip that falls or rises past x = 40 m.

A file's class is its folder: ``hazardous/`` runs reach |LLT| >= 0.8 open loop (plant +
WSM), ``benign/`` ones stay below 0.5. The script makes sure of it on the current plant,
running each file open loop through the master. A hazard is the *least* steering of its
shape that gets there: from 40 % of the template's amplitude the steering grows by 15 %
a run (and, after eight runs, the speed by 0.5 m/s) until the run reaches 0.8, so that a
hazard builds up as a rider's would, rather than at the first instant of a violent
manoeuvre. A benign run that reaches 0.5 has its steering scaled by 0.7. The header of
each file records the runs. Only the open loop is run here: nothing of the indicator's
or the controller's outcome chooses a scenario.

``atvsim evaluate`` runs the set (docs/indicator.md, docs/controller.md).
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

FOLDER = Path(__file__).resolve().parent
VEHICLES = (("ISM", False), ("ISM", True), ("SISM", False), ("SISM", True))
HAZARD, BENIGN_MAX = 0.8, 0.5  # the classes' bounds on the open loop's max |LLT|
T0 = 5.0  # the manoeuvre starts here [s]; the rider reaches the speed before, from rest
OUTPUTS = (
    'variables = ["plant.LLT", "plant.rollover", "plant.speed", "plant.yaw_rate", '
    '"plant.steering_angle", "wsm.*", "controller.*"]\ninterval = 0.02'
)


@dataclass(frozen=True)
class Template:
    """One manoeuvre: ``shape`` with amplitude ``amp`` [deg] at ``speed`` [m/s].

    ``shape``: ``ramp`` (at ``rate`` deg/s to ``amp``), ``step`` (to ``amp`` in 0.3 s),
    ``sine`` (``amp`` sin 2 pi f t, ``cycles`` cycles), ``lane`` (a lane change: +amp,
    then -amp, in 1/f s), ``speedramp`` (hold ``amp``, speed from ``speed`` to
    ``speed2`` over 10 s), ``straight``. ``mu`` the grip, ``mu2`` past x = 40 m if given,
    ``bank`` [rad] (> 0 raises the left side).
    """

    name: str
    shape: str
    speed: float
    amp: float = 0.0
    rate: float = 1.0
    f: float = 0.2
    cycles: float = 3.0
    speed2: float = 0.0
    mu: float = 1.0
    mu2: float | None = None
    bank: float = 0.0

    def what(self, sign: float) -> str:
        side = "left" if sign > 0 else "right"
        shape = {
            "ramp": f"steering ramp at {self.rate:g} deg/s to {self.amp:.3g} deg ({side})",
            "step": f"near step (0.3 s) to {self.amp:.3g} deg ({side})",
            "sine": f"sine steering +-{self.amp:.3g} deg at {self.f:g} Hz ({side} first)",
            "lane": f"lane change +-{self.amp:.3g} deg in {1 / self.f:g} s ({side} first)",
            "speedramp": f"{self.amp:.3g} deg ({side}), speed {self.speed:g} to {self.speed2:g} m/s in 10 s",
            "straight": "straight",
        }[self.shape]
        ground = f"mu {self.mu:g}" + (f" -> {self.mu2:g} past 40 m" if self.mu2 is not None else "")
        bank = f", bank {self.bank:+g} rad" if self.bank else ""
        return f"{shape} at {self.speed:g} m/s, {ground}{bank}"


#: The hazardous manoeuvres (each on the four vehicles: 44 scenarios).
HAZARDOUS = (
    Template("ramp0.3", "ramp", 7.0, 14.0, rate=0.3, mu=1.0),
    Template("ramp0.5", "ramp", 7.5, 14.0, rate=0.5, mu=0.8, bank=0.05),
    Template("ramp1", "ramp", 7.0, 14.0, rate=1.0, mu=0.6),
    Template("ramp3", "ramp", 8.0, 14.0, rate=3.0, mu=0.9, bank=-0.1),
    Template("ramp5", "ramp", 8.0, 14.0, rate=5.0, mu=1.0),
    Template("step", "step", 7.0, 12.0, mu=0.8),
    Template("sine0.1", "sine", 7.5, 14.0, f=0.1, cycles=1.0, mu=1.0),
    Template("sine0.3", "sine", 8.0, 12.0, f=0.3, cycles=3.0, mu=0.9),
    Template("lane0.5", "lane", 9.0, 12.0, f=0.5, mu=1.0),
    Template("speedramp", "speedramp", 4.0, 10.0, speed2=10.0, mu=0.9),
    Template("gripdrop", "ramp", 8.0, 12.0, rate=1.5, mu=0.9, mu2=0.6, bank=0.1),
)
#: The benign manoeuvres (each on the four vehicles: 44 scenarios).
BENIGN = (
    Template("ramp0.3", "ramp", 6.0, 3.0, rate=0.3, mu=1.0),
    Template("ramp1", "ramp", 5.0, 4.0, rate=1.0, mu=0.6, bank=-0.05),
    Template("ramp3", "ramp", 4.0, 6.0, rate=3.0, mu=0.9),
    Template("step", "step", 4.0, 4.0, mu=1.0),
    Template("sine0.1", "sine", 6.0, 3.0, f=0.1, cycles=1.0, mu=0.8),
    Template("slalom0.2", "sine", 5.0, 3.0, f=0.2, cycles=4.0, mu=0.7),
    Template("slalom0.5", "sine", 5.0, 4.0, f=0.5, cycles=5.0, mu=1.0),
    Template("lane", "lane", 7.0, 2.0, f=0.25, mu=1.0),
    Template("speedramp", "speedramp", 3.0, 3.0, speed2=7.0, mu=0.9),
    Template("bank", "straight", 8.0, mu=1.0, bank=0.1),
    Template("gripchange", "ramp", 6.0, 3.0, rate=0.5, mu=0.9, mu2=0.4),
)


def _steering(t: Template, sign: float) -> tuple[str, float]:
    """The TOML of the steering profile [deg] and the time the manoeuvre ends [s]."""
    a = sign * t.amp

    def ramp(duration: float) -> str:
        end = T0 + duration
        return f'kind = "ramp"\nunit = "deg"\nstart = {T0}\nend = {end:.4g}\nfrom = 0.0\nto = {a:.4g}'

    if t.shape == "ramp":
        return ramp(t.amp / t.rate), T0 + t.amp / t.rate
    if t.shape == "step":
        return ramp(0.3), T0 + 4
    if t.shape in ("sine",):
        end = T0 + t.cycles / t.f
        times = [0.0, *np.round(np.arange(T0, end + 1e-9, 0.05), 3).tolist()]
        values = [0.0] + [round(a * math.sin(2 * math.pi * t.f * (x - T0)), 4) for x in times[1:]]
        values[-1] = 0.0
        return f'kind = "table"\nunit = "deg"\ntimes = {times}\nvalues = {values}', end
    if t.shape == "lane":
        p = 1.0 / t.f  # the lane change's period [s]
        times = [0.0, T0, T0 + p / 4, T0 + 3 * p / 4, T0 + p]
        values = [0.0, 0.0, round(a, 4), round(-a, 4), 0.0]
        return f'kind = "table"\nunit = "deg"\ntimes = {times}\nvalues = {values}', T0 + p
    if t.shape == "speedramp":
        return ramp(1.0), T0 + 12
    return 'kind = "constant"\nvalue = 0.0', T0 + 8


def scenario_text(t: Template, vehicle: tuple[str, bool], sign: float, header: str = "") -> str:
    morphology, pilot = vehicle
    steering, end = _steering(t, sign)
    if t.shape == "speedramp":
        speed = (
            f'kind = "table"\ntimes = [0.0, 4.0, {T0 + 1.0}, {T0 + 11.0}]\n'
            f"values = [0.0, {t.speed}, {t.speed}, {t.speed2}]"
        )
    else:
        speed = f'kind = "ramp"\nstart = 0.0\nend = 4.0\nfrom = 0.0\nto = {t.speed}'
    ground = f"[ground]\nmu = {t.mu}\nbank_angle = {t.bank}\n"
    if t.mu2 is not None:
        ground += f"\n[[ground.patch]]\nx_min = 40.0\nx_max = 1.0e9\nmu = {t.mu2}\n"
    lines = [
        "# GENERATED by `.venv/bin/python scenarios/evaluation/make_set.py`; do not edit by hand.",
        *(f"# {line}" for line in header.splitlines()),
        f'description = "{t.what(sign)}"',
        'system = "plant+wsm"',
        f"stop = {math.ceil((end + 3.0) * 10.0) / 10.0:g}",  # a multiple of the base step
        "",
        f'[vehicle]\nmorphology = "{morphology}"\npilot = {"true" if pilot else "false"}',
        "",
        ground,
        f"[inputs.speed]\n{speed}",
        "",
        f"[inputs.steering]\n{steering}",
        "",
        f"[outputs]\n{OUTPUTS}",
        "",
    ]
    return "\n".join(lines)


def max_llt(text: str) -> float:
    """The open loop's max |LLT| (a rollover counts 1), run through the master."""
    from atvsim.scenario import parse_scenario, run_scenario

    doc = tomllib.loads(text)
    doc["__source__"] = "<evaluation>"
    result = run_scenario(parse_scenario(doc))
    llt = np.abs(np.asarray(result.data["plant.LLT"], dtype=float))
    rolled = np.any(np.asarray(result.data["plant.rollover"], dtype=float) > 0.5)
    return 1.0 if rolled else float(llt.max())


def calibrate(job: tuple[str, Template, tuple[str, bool], float]) -> tuple[str, str | None, list[float]]:
    """The file's text with its class met, or None (then it is left out of the set)."""
    cls, t, vehicle, sign = job
    tries = []
    if cls == "hazardous":
        t = replace(t, amp=0.4 * t.amp)
    for i in range(16 if cls == "hazardous" else 6):
        llt = max_llt(scenario_text(t, vehicle, sign))
        tries.append(llt)
        if (llt >= HAZARD) if cls == "hazardous" else (llt < BENIGN_MAX):
            break
        if cls == "hazardous":
            t = replace(t, amp=t.amp * 1.15, speed=t.speed + (0.5 if i >= 7 else 0.0))
        else:
            t = replace(t, amp=t.amp * 0.7)
    else:
        return cls, None, tries
    ok = f"open loop (plant + WSM): max |LLT| = {tries[-1]:.3f}"
    if len(tries) > 1:
        before = ", ".join(f"{x:.3f}" for x in tries[:-1])
        ok += f"\nafter {len(tries) - 1} run(s) of less steering, max |LLT| {before}"
    return cls, scenario_text(t, vehicle, sign, f"{cls}: {ok}"), tries


def jobs() -> list[tuple[str, str, tuple[str, Template, tuple[str, bool], float]]]:
    out = []
    for cls, templates in (("hazardous", HAZARDOUS), ("benign", BENIGN)):
        for i, t in enumerate(templates):
            for j, vehicle in enumerate(VEHICLES):
                sign = 1.0 if (i + j) % 2 == 0 else -1.0
                name = f"{t.name}_{vehicle[0].lower()}_{'pilot' if vehicle[1] else 'nopilot'}"
                out.append((cls, name, (cls, t, vehicle, sign)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="parallel runs (default 2)")
    args = ap.parse_args()
    todo = jobs()
    with ProcessPoolExecutor(args.jobs) as pool:
        done = list(pool.map(calibrate, [j for _, _, j in todo]))
    for (cls, name, _), (_, text, tries) in zip(todo, done, strict=True):
        folder = FOLDER / cls
        folder.mkdir(exist_ok=True)
        (folder / f"{name}.toml").unlink(missing_ok=True)
        if text is None:
            print(f"{cls:9s} {name:28s} LEFT OUT: class not met ({', '.join(f'{x:.3f}' for x in tries)})")
            continue
        (folder / f"{name}.toml").write_text(text)
        print(f"{cls:9s} {name:28s} max |LLT| {tries[-1]:.3f} ({len(tries)} run(s))")


if __name__ == "__main__":
    main()
