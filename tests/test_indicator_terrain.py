"""The indicator and the limiter on natural ground (controllers/indicator.py
``ground_filter`` and ``allowance``, docs/indicator.md "The indicator on natural ground"):
the WSM takes the bank input's low-pass as the ground's steady bank, a bump's short tilt is
not taken for one, and the ground's lasting roughness gives the alarm its allowance. The
Python reference only (the C twins are held to it by tests/data/*_vectors.json)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controllers import indicator as ind
from controllers import limiter as lim

PARAMS = ind.load_params(Path(__file__).resolve().parents[1] / "fmus" / "wsm" / "wsm_parameters.json")
DT = 0.02


def run(bank: np.ndarray, v: float = 6.0, delta: float = 0.0, params: ind.IndicatorParams = PARAMS):
    """(bank_steady, allowance, llt_predicted, alarm) per sample of the indicator driven
    straight (or at ``delta``) at ``v`` over the bank input ``bank``."""
    state, rows = ind.initial_state(params), []
    r = v * np.tan(delta) / (params.vehicle.a + params.vehicle.b)
    for b in bank:
        state, out = ind.step(state, v, delta, r, DT, params, float(b))
        rows.append((out.bank_steady, out.allowance, out.llt_predicted, out.alarm))
    return np.array(rows)


def pulse(t: np.ndarray, start: float, width: float, height: float) -> np.ndarray:
    """A cosine pulse of ``height`` [rad] over ``width`` [s] from ``start`` [s]: a bump's tilt."""
    u = (t - start) / width
    return np.where((u >= 0) & (u < 1), 0.5 * height * (1 - np.cos(2 * np.pi * u)), 0.0)


def test_a_constant_bank_passes_unchanged_and_leaves_no_allowance():
    t = np.arange(0, 4, DT)
    out = run(np.full(len(t), 0.1))
    assert np.all(out[:, 0] == 0.1) and np.all(out[:, 1] == 0.0)
    plain = replace(PARAMS, tau_bank=0.0, excitation_gain=0.0)  # the indicator before natural ground
    assert np.array_equal(out[:, 2], run(np.full(len(t), 0.1), params=plain)[:, 2])


def test_a_bump_is_not_taken_for_a_steady_bank():
    """A bump's tilt of 0.06 rad for 0.1 s on a 0.2 rad slope: taken as a bank, it moves the
    prediction by what a 0.26 rad slope gives; through the low-pass, by a quarter of that,
    and the roughness barely moves (the clip)."""
    t = np.arange(0, 8, DT)
    bank = 0.2 + pulse(t, 5.0, 0.1, 0.06)
    out = run(bank)
    raw = run(bank, params=replace(PARAMS, tau_bank=0.0))
    before = out[int(4.9 / DT), 2]
    assert raw[:, 2].max() - before > 0.05
    assert out[:, 2].max() - before < 0.25 * (raw[:, 2].max() - before)
    assert out[:, 1].max() < 0.1 and not out[:, 3].any()


@pytest.mark.heavy
def test_a_slope_entered_or_a_turning_bank_leaves_no_lasting_roughness():
    """A ramp of the input leaves no second-order high-pass: the cross slope of a bank
    turning with the heading leaves none; a slope entered over 2 s leaves the curvature of
    its entry (tau_excitation² times the input's second derivative), which decays over
    tau_rough once the slope is entered."""
    t = np.arange(0, 12, DT)
    u = np.clip((t - 2) / 2, 0, 1)
    entry = run(0.2 * u**3 * (10 - 15 * u + 6 * u**2))  # a slope of 0.2 rad entered over 2 s
    turning = run(0.1 * np.cos(0.4 * t))  # a bank of 0.1 rad under a vehicle turning at 0.4 rad/s
    assert turning[:, 1].max() < 0.05
    assert entry[:, 1].max() < 0.25 and entry[-1, 1] < 0.25 * entry[:, 1].max()


@pytest.mark.parametrize("sigma", [0.002, 0.004])
def test_lasting_roughness_gives_the_allowance_its_rms_times_the_gain(sigma):
    """White roughness of RMS sigma [rad] per sample: the excitation is about the input
    (its high-pass at 0.1 s passes most of a 20 ms sample's noise), and the allowance
    settles near excitation_gain x its RMS."""
    t = np.arange(0, 20, DT)
    bank = 0.1 + np.random.default_rng(1).normal(0.0, sigma, len(t))
    out = run(bank)
    settled = out[t > 12, 1].mean()
    assert settled == pytest.approx(PARAMS.excitation_gain * sigma, rel=0.35)
    assert np.abs(out[t > 12, 0] - 0.1).max() < 3 * sigma  # the steady bank is the slope's


@pytest.mark.heavy
def test_the_allowance_raises_the_alarm_where_the_ground_leaves_no_margin():
    """On a 0.3 rad slope (a predicted LLT near 0.5), smooth: no alarm; as rough as ISO
    8608 class D gives the plant (0.004 rad of excitation RMS): an alarm before any bump."""
    t = np.arange(0, 20, DT)
    smooth = run(np.full(len(t), 0.3))
    rough = run(0.3 + np.random.default_rng(2).normal(0.0, 0.004, len(t)))
    late = t > 3  # after the frames' start from rest on the slope
    assert 0.4 < smooth[-1, 2] < 0.8 and not smooth[late, 3].any()
    assert rough[t > 10, 3].all()
    noise = np.random.default_rng(2).normal(0.0, 0.004, len(t))
    no_gain = run(0.3 + noise, params=replace(PARAMS, excitation_gain=0.0))
    assert not no_gain[late, 3].any()


@pytest.mark.heavy
def test_the_limiter_lowers_its_admissible_speed_on_rough_ground():
    p = lim.LimiterParams(indicator=PARAMS)
    rng = np.random.default_rng(3)

    def v_max(sigma: float) -> float:
        state = lim.initial_state(p)
        for _ in range(int(2 * p.tau_rough / DT)):  # the roughness 86 % settled
            u = lim.LimiterInputs(8.0, 0.08, 8.0, 0, rng.normal(0.0, sigma) if sigma else 0.0, 0.5)
            state, out = lim.step(state, u, DT, p)
        return out.v_max

    smooth, rough, rougher = v_max(0.0), v_max(0.0015), v_max(0.004)
    assert smooth > rough > rougher and rougher < smooth - 0.5
