"""Front-view kinematics of a McPherson strut suspension.

Pure geometry, no Exudyn. The knuckle turns about its instant centre (IC): the
intersection of the lower arm's line (its ball joint moves perpendicular to the arm) with
the perpendicular to the strut through the top mount (the knuckle slides along the strut
there). The plant moves each independently suspended wheel along the direction in which
the IC moves its contact point at the static ride height. That straight slide has the
strut's roll centre (the line from the contact point through the IC, where it crosses
the vehicle's centre line) and its lateral force path; it leaves out the camber change and
the migration of the roll centre with travel, both second order for the roll of a quad
bike within its travel.

Coordinates: the front view of one side of the vehicle, ``y`` outward from the centre
line, ``z`` up from the ground [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant_exudyn.params import StrutGeometry


@dataclass(frozen=True)
class SwingKinematics:
    """The front-view motion of one wheel at its static ride height.

    Attributes:
        instant_centre: (y, z) of the IC [m]; ``None`` when the lower arm is perpendicular
            to the strut (the IC at infinity along the arm).
        roll_centre_height: height of the roll centre above ground [m] (on the centre line,
            for a symmetric left and right suspension).
        travel_angle: angle of the wheel's travel from the vertical [rad], > 0 when the
            wheel moves outward as it rises (the track widens in bump).
        swing_arm_length: lateral distance from the contact point to the IC [m]
            (``inf`` with the IC at infinity).
    """

    instant_centre: tuple[float, float] | None
    roll_centre_height: float
    travel_angle: float
    swing_arm_length: float


def _intersection(
    p1: tuple[float, float], p2: tuple[float, float], q1: tuple[float, float], q2: tuple[float, float]
) -> tuple[float, float] | None:
    """Intersection of the line through p1, p2 with the line through q1, q2 (None if parallel)."""
    dx1, dz1 = p2[0] - p1[0], p2[1] - p1[1]
    dx2, dz2 = q2[0] - q1[0], q2[1] - q1[1]
    det = dx1 * dz2 - dz1 * dx2
    if abs(det) < 1e-12 * max(1.0, math.hypot(dx1, dz1) * math.hypot(dx2, dz2)):
        return None
    s = ((q1[0] - p1[0]) * dz2 - (q1[1] - p1[1]) * dx2) / det
    return (p1[0] + s * dx1, p1[1] + s * dz1)


def swing_kinematics(strut: StrutGeometry, half_track: float) -> SwingKinematics:
    """IC, roll centre and travel direction of one side's strut, the contact point at
    ``y = half_track``, ``z = 0`` [m].

    Raises ``ValueError`` if the geometry does not define a motion (coincident points) or
    puts the instant centre on the contact point.
    """
    for name, (p, q) in {
        "lower arm": (strut.arm_inner, strut.arm_outer),
        "strut": (strut.strut_top, strut.strut_bottom),
    }.items():
        if math.hypot(q[0] - p[0], q[1] - p[1]) < 1e-6:
            raise ValueError(f"strut geometry: the {name}'s two points coincide ({p})")
    top, axis = (
        strut.strut_top,
        (strut.strut_top[0] - strut.strut_bottom[0], strut.strut_top[1] - strut.strut_bottom[1]),
    )
    normal_end = (top[0] + axis[1], top[1] - axis[0])  # the perpendicular to the strut at the top
    ic = _intersection(strut.arm_inner, strut.arm_outer, top, normal_end)
    if ic is None:  # the arm is perpendicular to the strut: the IC is at infinity along the arm
        dy, dz = strut.arm_outer[0] - strut.arm_inner[0], strut.arm_outer[1] - strut.arm_inner[1]
        if abs(dy) < 1e-9:
            raise ValueError("strut geometry: a vertical lower arm does not guide the wheel vertically")
        swing = math.inf
    else:  # the line from the contact point to the IC
        dy, dz = ic[0] - half_track, ic[1]
        if math.hypot(dy, dz) < 1e-6:
            raise ValueError(f"strut geometry: the instant centre {ic} lies on the contact point")
        swing = abs(dy)
    # the roll centre: that line through the contact point, at the centre line y = 0
    rc = dz * (0.0 - half_track) / dy + 0.0 if abs(dy) > 1e-12 else math.inf
    # the contact point moves perpendicular to that line: its upward normal
    ty, tz = (dz, -dy) if dy < 0.0 else (-dz, dy)
    return SwingKinematics(ic, rc, math.atan2(ty, tz) + 0.0, swing)
