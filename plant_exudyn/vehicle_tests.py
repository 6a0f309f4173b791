"""Standard vehicle tests run on the plant through its stepping API.

- :func:`tilt_table`: SAE J2180 / ISO 16231-2. The platform (the ground) tilts slowly
  until the uphill wheels lift; the tilt ratio Ktt = tan(angle at lift-off) is compared
  with the static stability factor Kst = c / (2 h) of the model's own CG and track.

The same tests are scenario files in ``scenarios/vehicle_tests/`` (``atvsim check``);
results and plots are in ``docs/plant.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from plant_exudyn.model import build_quad_bike
from plant_exudyn.outputs import PlantInputs
from plant_exudyn.params import QuadBikeParams

H = 0.01  # communication step [s]


@dataclass(frozen=True)
class TiltTableResult:
    """Result of one tilt-table test.

    Attributes:
        ktt: tilt table ratio, tan of the platform angle at which both uphill wheels have
            lifted [1].
        kst: static stability factor c / (2 h) of the model's mass-weighted CG [1].
        first_lift: tan of the platform angle at which the first uphill wheel lifted [1].
        tan_angle, llt: the platform's tan(angle) [1] and the LLT [1] over the test.
    """

    ktt: float
    kst: float
    first_lift: float
    tan_angle: tuple[float, ...]
    llt: tuple[float, ...]

    @property
    def ratio(self) -> float:
        """Ktt / Kst [1]."""
        return self.ktt / self.kst


def tilt_table(
    params: QuadBikeParams, start: float = 0.30, rate: float = math.radians(0.25), mu: float = 1.5
) -> TiltTableResult:
    """Tilt the ground from ``start`` [rad] (where the plant starts in equilibrium) at
    ``rate`` [rad/s] until two wheels of one side have lifted; the vehicle is parked (no
    drive, no brake) on ground of friction ``mu`` [1] (a tilt table's high-grip deck).

    Raises ``ValueError`` if the vehicle has not lifted by 60 degrees.
    """
    p = replace(params, ground=replace(params.ground, bank_angle=start), tire=replace(params.tire, mu=mu))
    model = build_quad_bike(p)
    model.initialize()
    kst = model.static_stability_factor
    tans, llts, first = [], [], math.nan
    k = 0
    while start + rate * k * H < math.radians(60.0):
        t = k * H
        model.set_inputs(PlantInputs(ground_tilt=rate * t))
        o = model.step(t, H)
        k += 1
        tan = math.tan(start + rate * k * H)
        tans.append(tan)
        llts.append(o.llt)
        if math.isnan(first) and any(o.wheel_lifted):
            first = tan
        if o.rollover:
            model.close()
            return TiltTableResult(tan, kst, first, tuple(tans), tuple(llts))
    model.close()
    raise ValueError(f"no lift-off up to 60 degrees (LLT {llts[-1]:.3f})")
