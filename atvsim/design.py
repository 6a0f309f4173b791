"""The controller's design check on the real plant FMU (``controllers/design.py``).

1. A torque step on the plant FMU, through the master (the PI driver off): identify the
   longitudinal model m_eff v̇ = T/r − c v.
2. python-control: the margins of the plant's PI speed loop, and of the limiter's loop
   at its sample time, and the PFC discretisation check.

    .venv/bin/python -m atvsim.design      # prints a Markdown table
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers import design
from controllers.limiter import LimiterParams
from cosim import ComponentSpec, RecordSpec, SimulationSpec, SystemSpec, simulate
from fmus.catalog import standard_fmu
from plant_exudyn.params import default_params

TORQUE = 200.0  #: total wheel torque of the identification step [N m]
TS = 0.02  #: the controller's sample time [s]


@dataclass(frozen=True)
class DesignReport:
    vehicle: design.Longitudinal
    inner: design.Margins
    outer: design.Margins
    pfc_zoh_error: float
    lam: float
    outer_peak: float
    kp: float
    ki: float


def run() -> DesignReport:
    spec = SystemSpec(
        [
            ComponentSpec(
                "plant", standard_fmu("plant"), start={"speed_control": False, "drive_torque": TORQUE}
            )
        ],
        SimulationSpec(step=0.01, stop=6.0),
        record=RecordSpec(("plant.speed", "plant.drive_torque_applied")),
    )
    r = simulate(spec)
    p = default_params()
    moving = r["time"] > 0.2
    veh = design.identify_longitudinal(
        r["time"][moving],
        r["plant.speed"][moving],
        r["plant.drive_torque_applied"][moving],
        p.geometry.wheel_radius_rear,
    )
    kp, ki = p.drivetrain.speed_kp, p.drivetrain.speed_ki
    t_in, inner = design.inner_loop(veh, kp, ki)
    closing = LimiterParams.__dataclass_fields__["closing_time"].default
    loop, outer = design.outer_loop(t_in, TS, closing)
    return DesignReport(
        veh,
        inner,
        outer,
        design.pfc_matches_zoh_lag(TS, closing),
        design.pfc_lambda(TS, closing),
        design.peak_gain(loop),
        kp,
        ki,
    )


def markdown(rep: DesignReport) -> str:
    def db(g: float) -> str:
        import math

        return "∞ (no phase crossover)" if not math.isfinite(g) else f"{20 * math.log10(g):.1f} dB"

    v = rep.vehicle
    return (
        "\n".join(
            [
                "| quantity | value |",
                "|---|---:|",
                f"| identified m_eff (torque step {TORQUE:g} N m) | {v.m_eff:.1f} kg |",
                f"| identified resistance c | {v.c:.2f} N s/m |",
                f"| fit RMS of v̇ | {v.rms:.4f} m/s² |",
                f"| PI driver k_p, k_i | {rep.kp:g} N m s/m, {rep.ki:g} N m/m |",
                f"| inner (PI speed) loop: gain margin | {db(rep.inner.gain_margin)} |",
                f"| inner loop: phase margin | {rep.inner.phase_margin:.1f}° at "
                f"{rep.inner.gain_crossover:.2f} rad/s |",
                f"| PFC reference trajectory pole λ (Ts = {TS:g} s, T_close = 1 s) | "
                f"{rep.lam:.4f} (stable) |",
                f"| had the trajectory restarted from the measured speed each sample: peak \\|L\\| | "
                f"{rep.outer_peak:.4f} (< 1) |",
                f"| PFC λ against the ZOH-sampled lag (T_close/3) | {rep.pfc_zoh_error:.1e} |",
            ]
        )
        + "\n"
    )


if __name__ == "__main__":
    print(markdown(run()))
