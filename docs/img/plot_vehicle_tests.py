"""Steady-state circle (ISO 4138) and step steer (ISO 7401) of the four plant
configurations for docs/plant.md, with the tilt table's Ktt of each for the lift goal.

Usage, from the repository root (about 2 min on two cores)::

    .venv/bin/python docs/img/plot_vehicle_tests.py   # writes docs/img/steady_state_circle.png
                                                      # and docs/img/step_steer.png, prints the tables
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from plot_tilt_table import configurations

from atvsim.plotting import pyplot, save_png
from plant_exudyn.assembly import GRAVITY
from plant_exudyn.vehicle_tests import (
    SteadyStateResult,
    StepSteerResult,
    steady_state_circle,
    step_steer,
    tilt_table,
)

TARGETS = (0.3, 0.5)  # step-steer targets [g]
LIFT_GOAL = 0.9  # lift a_y / g >= 0.9 Ktt
OVERSHOOT_GOAL = 25.0  # LLT overshoot [%]


def _job(job: tuple[str, str]) -> tuple[tuple[str, str], object]:
    """One test of one configuration: ("tilt" | "circle" | "0.3" | "0.5", name)."""
    kind, name = job
    p = configurations()[name]
    if kind == "tilt":
        return job, tilt_table(p).ktt
    if kind == "circle":
        return job, steady_state_circle(p)
    return job, step_steer(p, target_ay=float(kind) * GRAVITY)


def _plot_circles(circles: dict[str, SteadyStateResult], ktt: dict[str, float]) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    for name, r in circles.items():
        x = np.array(r.lateral_acceleration) / GRAVITY
        line = axes[0].plot(x, r.llt, label=name)[0]
        colour = line.get_color()
        axes[0].plot([0.0, r.kst], [0.0, 1.0], ls=":", color=colour, lw=0.8)
        axes[1].plot(x, np.degrees(r.roll), color=colour)
        axes[2].plot(x, np.degrees(r.steering), color=colour)
        axes[0].plot(x[-1], r.llt[-1], "o", color=colour)
        axes[0].axvline(LIFT_GOAL * ktt[name], color=colour, ls="--", lw=0.8)
    axes[2].axhline(math.degrees(next(iter(circles.values())).ackermann_steer), color="k", ls=":", lw=0.8)
    for ax, label in zip(axes, ("LLT [1]", "roll [deg]", "steering [deg]"), strict=True):
        ax.set_xlabel("a_y / g [1]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].set_title("LLT (dotted: rigid, a_y / (g Kst); dashed: 0.9 Ktt; o: lift)", fontsize=9)
    axes[1].set_title("roll (> 0 outward)", fontsize=9)
    axes[2].set_title("steering (dotted: Ackermann, atan(L / R))", fontsize=9)
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle("Steady-state circle, R = 15 m, a_y rising at 0.1 m/s^3, mu 1.5 (ISO 4138)")
    fig.tight_layout()
    save_png(fig, Path(__file__).with_name("steady_state_circle.png"))


def _plot_steps(steps: dict[tuple[str, float], StepSteerResult]) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, len(TARGETS), figsize=(12, 7), sharex=True)
    names = list(dict.fromkeys(name for name, _ in steps))
    colours = {name: f"C{i}" for i, name in enumerate(names)}
    for (name, target), r in steps.items():
        col = TARGETS.index(target)
        c = colours[name]
        axes[0, col].plot(r.time, r.llt, color=c, label=name)
        axes[1, col].plot(r.time, np.degrees(r.roll), color=c)
        if r.rollover:
            axes[0, col].plot(r.time[-1], r.llt[-1], "x", color=c, ms=9)
            axes[1, col].plot(r.time[-1], math.degrees(r.roll[-1]), "x", color=c, ms=9)
        else:
            axes[0, col].axhline(r.steady_llt * (1 + OVERSHOOT_GOAL / 100), color=c, ls="--", lw=0.8)
    for col, target in enumerate(TARGETS):
        axes[0, col].set_title(
            f"step steer to {target} g at 8 m/s (x: rollover; dashed: 1.25 steady)", fontsize=9
        )
        axes[0, col].set_ylabel("LLT [1]")
        axes[1, col].set_ylabel("roll [deg]")
        axes[1, col].set_xlabel("time from 50 % steering [s]")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
            ax.set_xlim(-0.5, 3.0)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    fig.suptitle("Step steer, 0.1 s ramp, mu 1.5 (ISO 7401)")
    fig.tight_layout()
    save_png(fig, Path(__file__).with_name("step_steer.png"))


def _circle_table(circles: dict[str, SteadyStateResult], ktt: dict[str, float]) -> None:
    print(
        "| configuration | roll gradient [°/g] | understeer gradient [°/g] | LLT gradient [1/g] "
        "(rigid 1/Kst) | lift a_y/g (wheel) | Ktt | lift / Ktt (goal ≥ 0.9) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, r in circles.items():
        print(
            f"| {name} | {r.roll_gradient:.2f} | {r.understeer_gradient:+.3f} | {r.llt_gradient:.3f} "
            f"({1 / r.kst:.3f}) | {r.lift_ay:.3f} ({r.lifted_wheel}) | {ktt[name]:.3f} "
            f"| {r.lift_ratio(ktt[name]):.3f} |"
        )


def _step_table(steps: dict[tuple[str, float], StepSteerResult]) -> None:
    print(
        "| configuration | target | steering [°] | LLT overshoot [%] (goal ≤ 25) | roll overshoot [%] "
        "| T a_y [s] | T yaw rate [s] | T peak yaw rate [s] | roll ζ | roll f [Hz] |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for (name, target), r in steps.items():
        head = f"| {name} | {target} g | {math.degrees(r.steering_amplitude):.3f} "
        if r.rollover:
            print(
                head + f"| rollover at {r.rollover_time:.2f} s (peak roll {math.degrees(r.peak_roll):.1f}°) "
                "| | | | | | |"
            )
            continue
        print(
            head + f"| {r.llt_overshoot:.0f} | {r.roll_overshoot:.0f} | {r.ay_response_time:.3f} "
            f"| {r.yaw_rate_response_time:.3f} | {r.yaw_rate_peak_time:.2f} | {r.roll_damping:.3f} "
            f"| {r.roll_frequency:.2f} |"
        )


def main() -> None:
    names = list(configurations())
    # the slow ones first, so that the two workers finish together
    jobs = [(kind, name) for kind in ("tilt", "circle", *map(str, TARGETS)) for name in reversed(names)]
    with ProcessPoolExecutor(2) as pool:
        results = dict(pool.map(_job, jobs))
    ktt = {name: results["tilt", name] for name in names}
    circles = {name: results["circle", name] for name in names}
    steps = {(name, target): results[str(target), name] for name in names for target in TARGETS}
    _plot_circles(circles, ktt)
    _plot_steps(steps)
    _circle_table(circles, ktt)
    print()
    _step_table(steps)


if __name__ == "__main__":
    main()
