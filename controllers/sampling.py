"""A device's own sample period, and the vehicle set it is told to take (issue 26 §1).

The WSM and the controller are sampled devices: each takes one sample every
``sample_period`` T [s], whatever step a master gives it. This module is the Python
reference of the sample-and-hold that their FMUs' wrappers (``fmus/wsm/model.c``,
``fmus/controller/model.c`` on ``fmus/c/common/sample_hold.h``) implement, and the one
place the two FMU-level parameters' ranges are written (``controllers/ranges.py``).

Semantics (the master's own decimation, ``cosim/algorithm.py``, made the FMU's):

- samples at the instants ``t0 + n*T`` (``n`` = 0, 1, 2, ... an integer counter; ``t0``
  the start time), never at an accumulated sum;
- sample ``n`` is taken in the communication step ``[t, t + h)`` that contains its
  instant (within ``TOLERANCE * T``), with the inputs as set for that step (a zero-order
  hold), and advances the model by T;
- its outputs are shown from ``t0 + (n + 1)*T`` on (a device's one-sample computation
  delay), and held until the next sample's are: a step longer than T takes several
  samples and ends showing the last one due; a step that does not divide T works alike.

A master stepping the device at h = T (atvsim's decimation) sees exactly what it saw when
the device advanced by the master's step: one sample per step, shown at the step's end.

Pure functions of integers and times, as the C twin: :func:`samples_in` (which samples a
step takes) and :func:`shown_at` (which sample's outputs a time shows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .ranges import Range, range_problems

#: The standard systems' sample period of the WSM and the controller [s]: two base steps
#: of 10 ms (``atvsim.scenario``: a device not stepped at the base step).
SAMPLE_PERIOD = 0.02
#: The relative tolerance of the instant test: an instant within TOLERANCE * T of a
#: step's end belongs to the next step (a master's times, counted in integer ticks or as
#: t0 + k*h, differ from t0 + n*T in the last bits).
TOLERANCE = 1e-9
#: The learnt vehicle sets the WSM and controller FMUs carry (``fmus/wsm/vehicles/<name>.json``),
#: chosen by ``vehicle_set`` = 1, 2, 3, 4 in this order; 0 keeps the parameters as set.
VEHICLE_SETS = ("ISM_nopilot", "ISM_pilot", "SISM_nopilot", "SISM_pilot")

RANGES: dict[str, Range] = {
    # 0.1 ms: ten times finer than any sensor of controllers.sensors samples; 1 s: a
    # rollover indicator sampled slower than 1 Hz cannot follow a turn-in (~0.5 s)
    "sample_period": Range(1e-4, 1.0, "s"),
    "vehicle_set": Range(0, len(VEHICLE_SETS), integer=True),
}


@dataclass(frozen=True)
class Sampling:
    """The FMU-level parameters of a sampled device.

    Attributes:
        sample_period: T [s], the time between two samples.
        vehicle_set: 0 keeps the vehicle and class parameters as set; k in 1..4 replaces
            them at initialisation by the learnt set ``VEHICLE_SETS[k - 1]``.
    """

    sample_period: float = SAMPLE_PERIOD
    vehicle_set: int = 0

    def problems(self) -> list[str]:
        """Every value outside its range (:data:`RANGES`), named with what is valid."""
        return range_problems(self, RANGES)


def instant(t0: float, period: float, n: int) -> float:
    """The instant [s] of sample ``n``: ``t0 + n*T``, from the counter."""
    return t0 + n * period


def samples_in(t0: float, period: float, first: int, t: float, h: float) -> range:
    """The samples a communication step from ``t`` by ``h`` [s] takes, ``first`` being the
    next one not yet taken: every ``n >= first`` whose instant is before ``t + h`` (less
    the tolerance). Empty when none is due."""
    end = t + h - TOLERANCE * period
    last = first
    while instant(t0, period, last) < end:
        last += 1
    return range(first, last)


def shown_at(t0: float, period: float, time: float) -> int | None:
    """The sample whose outputs a device shows at ``time`` [s] (its step having ended
    there): the last ``n`` with ``t0 + (n + 1)*T <= time`` (within the tolerance), None
    before the first is shown (the initial outputs)."""
    n = math.floor((time - t0) / period + TOLERANCE) - 1
    return n if n >= 0 else None
