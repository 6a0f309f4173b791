"""Plots of recorded results (matplotlib, no display needed).

Call: ``plot_results(data, names, path, units=result.units, angle_unit="deg")`` with
``data`` as in ``RunResult.data``; one panel per name, against time, each y axis labelled
with its unit, angles shown in ``angle_unit`` (the unit the scenario was written in). The
PNG is written atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cosim.observers import atomic_write
from cosim.units import display


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed), imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig, path: Path | str, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` as PNG, atomically, and close it."""
    path = Path(path)
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format="png", dpi=dpi)
    pyplot().close(fig)
    return path


def shown_as(name: str, units: Mapping[str, str | None] | None, angle_unit: str | None) -> tuple[str, float]:
    """The y label of ``name`` with the unit it is shown in, and the factor from its
    recorded unit: ``("plant.roll [deg]", 57.29...)`` with ``angle_unit="deg"``; a
    dimensionless or undeclared quantity is ``"plant.LLT [-]"``."""
    unit, factor = display((units or {}).get(name), angle_unit)
    return f"{name} [{'-' if unit in (None, '', '1') else unit}]", factor


def plot_results(
    data: Mapping[str, np.ndarray],
    names: Sequence[str],
    path: Path | str,
    title: str = "",
    units: Mapping[str, str | None] | None = None,
    angle_unit: str | None = None,
) -> Path:
    """Write a PNG with one panel per recorded name (``component.variable``) against time.

    ``units`` maps names to their units (``RunResult.units``); with ``angle_unit``
    (``"deg"``), values in rad, rad/s and rad/s2 are shown in deg, deg/s and deg/s2.
    Raises KeyError naming the variables that were not recorded, and the ones that were.
    """
    missing = [n for n in names if n not in data]
    if missing:
        raise KeyError(f"not recorded: {', '.join(missing)}; recorded: {', '.join(sorted(data))}")
    plt = pyplot()

    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.8 + 1.6 * len(names)), squeeze=False)
    t = np.asarray(data["time"], dtype=float)
    for ax, name in zip(axes[:, 0], names, strict=True):
        label, factor = shown_as(name, units, angle_unit)
        ax.plot(t, factor * np.asarray(data[name], dtype=float), lw=1.2)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_png(fig, path)


def plot_overlay(
    data: Mapping[str, np.ndarray],
    curves: Sequence[tuple[str, str, str]],
    path: Path | str,
    title: str = "",
    ylabel: str = "",
    hlines: Sequence[tuple[float, str]] = (),
    vlines: Sequence[tuple[float, str]] = (),
) -> Path:
    """One panel with several recorded curves against time, as the paper's figures.

    ``curves``: (name, matplotlib style, legend label). ``hlines``/``vlines``: (value,
    label) reference lines (a threshold, an event time). Written atomically as PNG.
    """
    missing = [n for n, _, _ in curves if n not in data]
    if missing:
        raise KeyError(f"not recorded: {', '.join(missing)}; recorded: {', '.join(sorted(data))}")
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(8, 4.2))
    t = np.asarray(data["time"], dtype=float)
    for name, style, label in curves:
        ax.plot(t, np.asarray(data[name], dtype=float), style, lw=1.4, label=label)
    for y, label in hlines:
        ax.axhline(y, color="grey", lw=0.8, ls="--")
        ax.annotate(label, (t[0], y), xytext=(2, 2), textcoords="offset points", fontsize=8, color="grey")
    for x, label in vlines:
        ax.axvline(x, color="grey", lw=0.8, ls=":")
        ax.annotate(label, (x, ax.get_ylim()[1]), xytext=(2, -10), textcoords="offset points", fontsize=8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return save_png(fig, path)
