"""Plot of the Fig. 6-8 manoeuvre for docs/plant.md, from the demo's results.

Usage, from the repository root::

    python3 dev.py demo                       # writes out/fig06/results.csv
    .venv/bin/python docs/img/plot_fig06.py   # writes docs/img/fig06_rollover.png
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def main(results: Path, png: Path) -> None:
    with results.open() as f:
        rows = list(csv.DictReader(f))

    def col(name: str) -> np.ndarray:
        return np.array([float(r[name]) for r in rows])

    t = col("time")
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    steering = "plant.steering_angle" if "plant.steering_angle" in rows[0] else "plant.steering"
    ax[0].plot(t, np.degrees(col(steering)), label="steering [deg]")
    ax[0].plot(t, col("plant.speed"), label="speed [m/s]")
    ax[0].legend(loc="upper left")
    ax[0].set_title("Fig. 6-8 manoeuvre, ISM on high grip (mu = 1), plant FMU through the master")
    for w in ("FL", "FR", "RL", "RR"):
        ax[1].plot(t, col(f"plant.Fn_{w}"), label=f"Fn_{w}")
    ax[1].set_ylabel("normal force [N]")
    ax[1].legend(loc="upper left", ncol=4)
    ax[2].plot(t, col("plant.LLT"), color="k")
    ax[2].axhline(0.8, ls="--", color="r", lw=0.8)
    ax[2].set_ylabel("LLT (eq. 4)")
    ax[2].set_ylim(-0.1, 1.05)
    ax[2].annotate(
        f"rollover at {t[-1]:.2f} s", (t[-1], 1.0), xytext=(t[-1] - 5, 0.9), arrowprops={"arrowstyle": "->"}
    )
    ax[3].plot(t, np.degrees(col("plant.roll")), label="roll [deg]")
    ax[3].plot(t, np.degrees(col("plant.pitch")), label="pitch [deg] (> 0 nose down)")
    ax[3].legend(loc="upper left")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=90)


if __name__ == "__main__":
    args = sys.argv[1:]
    main(
        Path(args[0]) if args else ROOT / "out/fig06/results.csv",
        Path(args[1]) if len(args) > 1 else ROOT / "docs/img/fig06_rollover.png",
    )
