"""Reconstructed input profiles of the paper's manoeuvres, as functions of time.

The paper gives the events but not the curves (Fig. 6): start at 3 s, constant speed from
7.5 s, steering increased near 9, 12 and 14 s, rollover at 14.2 s. The reconstruction
(documented in ``docs/plant.md``) is:

- reference speed: 0 until 3 s, a linear ramp to ``speed`` [m/s] at 7.5 s, then constant;
- steering: 0 until 9 s, then three 0.5 s ramps starting at 9, 12 and 14 s, each adding
  its increment of ``steps_deg`` (default 3, 2 and 3 degrees: 3, 5, 8 degrees, left).

With the default ISM this lifts the inner (left) wheels during the last increase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant_exudyn.outputs import PlantInputs


@dataclass(frozen=True)
class Fig6Profile:
    """Speed and steering profile of the Fig. 6-8 manoeuvre; call it with t [s].

    Attributes:
        speed: constant reference speed after the start ramp [m/s].
        steps_deg: steering increments [deg], > 0 to the left.
        step_times: start of each increment [s].
        ramp: duration of each increment [s].
        start: start of the speed ramp [s].
        reach: end of the speed ramp [s].
    """

    speed: float = 7.0
    steps_deg: tuple[float, ...] = (3.0, 2.0, 3.0)
    step_times: tuple[float, ...] = (9.0, 12.0, 14.0)
    ramp: float = 0.5
    start: float = 3.0
    reach: float = 7.5

    def steering(self, t: float) -> float:
        """Steering angle [rad] at time t [s]."""
        deg = sum(
            d * min(1.0, max(0.0, (t - t0) / self.ramp))
            for d, t0 in zip(self.steps_deg, self.step_times, strict=True)
        )
        return math.radians(deg)

    def speed_ref(self, t: float) -> float:
        """Reference speed [m/s] at time t [s]."""
        return self.speed * min(1.0, max(0.0, (t - self.start) / (self.reach - self.start)))

    def __call__(self, t: float) -> PlantInputs:
        return PlantInputs(steering=self.steering(t), speed_ref=self.speed_ref(t))
