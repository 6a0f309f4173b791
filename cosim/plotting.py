"""Plots of recorded results (matplotlib, no display needed).

Call: ``plot_results(data, names, path)`` with ``data`` as in ``RunResult.data``; one
panel per name, against time. The PNG is written atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .observers import atomic_write


def plot_results(
    data: Mapping[str, np.ndarray], names: Sequence[str], path: Path | str, title: str = ""
) -> Path:
    """Write a PNG with one panel per recorded name (``component.variable``) against time.

    Raises KeyError naming the variables that were not recorded, and the ones that were.
    """
    missing = [n for n in names if n not in data]
    if missing:
        raise KeyError(f"not recorded: {', '.join(missing)}; recorded: {', '.join(sorted(data))}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.8 + 1.6 * len(names)), squeeze=False)
    t = np.asarray(data["time"], dtype=float)
    for ax, name in zip(axes[:, 0], names, strict=True):
        ax.plot(t, np.asarray(data[name], dtype=float), lw=1.2)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)
    return path
