"""The plant's coordinates as an Exudyn solution file, and Exudyn's viewer on it.

``SolutionRecorder`` collects the system's ODE2 coordinates and velocities at a fixed
interval while the plant steps; ``write`` saves them in Exudyn's own text format (the
header of ``SolveDynamic``'s coordinates file), so that ``exudyn.utilities.
LoadSolutionFile`` reads it and ``exudyn.interactive.SolutionViewer`` replays it on the
plant rebuilt from the same parameters, with the plant's own graphics::

    from plant_exudyn.solution import view
    view(params, "out/fig06/exudyn_solution.txt")      # opens Exudyn's OpenGL window

The coordinates are those of ``mbs.systemData`` (displacements against the reference
configuration, which ``build_quad_bike`` makes the same for the same parameters).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


class SolutionRecorder:
    """Rows of (time, ODE2 coordinates, ODE2 velocities) every ``interval`` [s]."""

    def __init__(self, interval: float) -> None:
        if not interval > 0.0:
            raise ValueError(f"solution interval {interval} s must be > 0")
        self.interval = interval
        self.rows: list[np.ndarray] = []
        self._next = -np.inf

    def record(self, model) -> None:
        """Keep the model's coordinates if an interval has passed since the last row."""
        t = model.time
        if t + 1e-9 * max(1.0, abs(t)) < self._next:
            return
        q, v = model.coordinates()
        self.rows.append(np.concatenate([[t], q, v]))
        self._next = t + self.interval

    def write(self, path: Path | str) -> Path:
        """Write the rows in Exudyn's solution file format, atomically."""
        path = Path(path)
        n = (len(self.rows[0]) - 1) // 2 if self.rows else 0
        header = (
            "#Exudyn implicit second order time integration solver solution file (atvsim plant)\n"
            "#simulation started=\n"
            "#columns contain: time, ODE2 displacements, ODE2 velocities\n"
            f"#number of system coordinates [nODE2, nODE1, nAlgebraic, nData] = [{n},0,0,0]\n"
            f"#number of written coordinates [nODE2, nVel2, nAcc2, nODE1, nVel1, nAlgebraic, nData] = "
            f"[{n},{n},0,0,0,0,0]\n"
            f"#total columns exported  (excl. time) = {2 * n}\n"
            f"#number of time steps (planned) = {len(self.rows)}\n"
            "#written by plant_exudyn.solution\n"
            "#\n"
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(header)
                for row in self.rows:
                    f.write(",".join(repr(float(x)) for x in row) + "\n")
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def rebuilt(params):
    """The plant of ``params`` as built (its reference configuration), for a viewer."""
    from .model import build_quad_bike

    return build_quad_bike(params)


def view(params, path: Path | str) -> None:
    """Open Exudyn's SolutionViewer on the solution file ``path`` of a plant of ``params``
    (needs OpenGL: not run in the tests)."""
    import exudyn as exu
    from exudyn.interactive import SolutionViewer
    from exudyn.utilities import LoadSolutionFile

    model = rebuilt(params)
    solution = LoadSolutionFile(str(path))
    exu.StartRenderer()
    SolutionViewer(model.mbs, solution)
