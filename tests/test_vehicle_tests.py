"""Standard vehicle tests on the plant (real Exudyn runs): the tilt table.

Goal of the plant-realism issue: Ktt / Kst >= 0.85 for every configuration (real ATVs:
Kst overstates the measured Ktt by 10-15 %). Configurations that do not meet it yet are
strict xfails that record the measured distance (docs/plant.md, "Tilt table").
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from plant_exudyn.params import Morphology, default_params
from plant_exudyn.vehicle_tests import tilt_table

GOAL = 0.85


def _bare(p):
    return replace(p, suspension=replace(p.suspension, front_arb_rate=0.0, rear_arb_rate=0.0))


def test_tilt_table_paper_ism_meets_the_goal_and_agrees_with_the_rigid_vehicle_at_start() -> None:
    """The paper's ISM (both bars): Ktt / Kst >= 0.85 (measured 0.880); at the start, on a
    0.30 rad deck, its LLT exceeds the rigid vehicle's tan / Kst (compliance adds: measured
    0.498 against 0.455, +9 %), by less than 15 %."""
    r = tilt_table(default_params(Morphology.ISM))
    assert r.kst == pytest.approx(0.95 / (2 * 0.699), rel=1e-3)
    assert r.ratio >= GOAL
    rigid = r.tan_angle[0] / r.kst
    assert rigid < r.llt[0] < 1.15 * rigid
    assert r.first_lift <= r.ktt and r.llt[-1] > 0.99
    assert all(b >= a - 1e-3 for a, b in zip(r.llt, r.llt[1:], strict=False))  # quasi-static


@pytest.mark.xfail(strict=True, reason="Ktt/Kst 0.797: the springs' roll compliance without bars")
def test_tilt_table_bare_ism() -> None:
    assert tilt_table(_bare(default_params(Morphology.ISM))).ratio >= GOAL


@pytest.mark.xfail(strict=True, reason="Ktt/Kst 0.837: the pilot's 78 kg high above the roll axis")
def test_tilt_table_paper_ism_with_pilot() -> None:
    p = default_params(Morphology.ISM)
    assert tilt_table(replace(p, pilot=replace(p.pilot, enabled=True))).ratio >= GOAL


@pytest.mark.xfail(strict=True, reason="Ktt/Kst 0.791: the rigid rear axle takes the roll moment")
def test_tilt_table_sism() -> None:
    assert tilt_table(default_params(Morphology.SISM)).ratio >= GOAL


def test_tilt_table_lifts_below_the_rigid_tipping_angle() -> None:
    """The deck's angle at lift is where the plant reports rollover, below the static
    tipping angle of a rigid vehicle (compliance can only lower it)."""
    r = tilt_table(_bare(default_params(Morphology.ISM)), start=0.40)
    assert math.atan(r.ktt) < math.atan(r.kst)
