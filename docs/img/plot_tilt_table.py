"""Tilt-table tests of the four plant configurations for docs/plant.md.

Usage, from the repository root (about 30 s)::

    .venv/bin/python docs/img/plot_tilt_table.py   # writes docs/img/tilt_table.png, prints the table
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from atvsim.plotting import pyplot, save_png
from plant_exudyn.params import Morphology, QuadBikeParams, default_params
from plant_exudyn.vehicle_tests import TiltTableResult, tilt_table


def configurations() -> dict[str, QuadBikeParams]:
    """The configurations of docs/plant.md: bare ISM, the paper's ISM (both bars), with pilot, SISM."""
    bars = default_params(Morphology.ISM)  # the paper's ISM: both bars
    ism = replace(bars, suspension=replace(bars.suspension, front_arb_rate=0.0, rear_arb_rate=0.0))
    return {
        "ISM, no bars": ism,
        "ISM, both bars 8 kN/m": bars,
        "ISM, both bars, pilot": replace(bars, pilot=replace(bars.pilot, enabled=True)),
        "SISM": default_params(Morphology.SISM),
    }


def main() -> None:
    configs = configurations()
    with ProcessPoolExecutor(2) as pool:
        results: list[TiltTableResult] = list(pool.map(tilt_table, configs.values()))
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    print("| configuration | Kst | Ktt | Ktt / Kst | first wheel lifts at tan |")
    print("|---|---:|---:|---:|---:|")
    for (name, _), r in zip(configs.items(), results, strict=True):
        line = ax.plot(r.tan_angle, r.llt, label=f"{name}: Ktt/Kst = {r.ratio:.3f}")[0]
        ax.plot([0.0, r.kst], [0.0, 1.0], ls=":", color=line.get_color())
        print(f"| {name} | {r.kst:.3f} | {r.ktt:.3f} | {r.ratio:.3f} | {r.first_lift:.3f} |")
    ax.set_xlabel("tan(platform angle) [1]")
    ax.set_ylabel("LLT [1]")
    ax.set_title("Tilt table at 0.25 deg/s (dotted: rigid vehicle, tan / Kst)")
    ax.set_xlim(0.25, 0.72)
    ax.set_ylim(0.3, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    save_png(fig, Path(__file__).with_name("tilt_table.png"))


if __name__ == "__main__":
    main()
