"""The master's numbers against analytic solutions (tier 2, real pythonfmu FMUs).

x' = -x is split across two FMUs: an integrator (state, no feedthrough) and a gain
k = -1 (pure feedthrough). The co-simulation is then a known recurrence:

- Gauss-Seidel (integrator first, then gain sees the fresh state):
  x[n+1] = (1 - h) x[n], explicit Euler;
- Jacobi (every input one communication point old):
  x[n+1] = x[n] - h x[n-1], with x[-1] = x[0] (the initial propagation).

Both converge to exp(-t) at first order in h.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from cosim import (
    ComponentSpec,
    Connection,
    CouplingScheme,
    Extrapolation,
    RecordSpec,
    SimulationSpec,
    SystemSpec,
    simulate,
)


def decay_system(fmus, h: float, algorithm: CouplingScheme, stop: float = 1.0) -> SystemSpec:
    return SystemSpec(
        components=[
            ComponentSpec("integ", fmus["integrator"], parameters={"x0": 1.0}),
            ComponentSpec("gain", fmus["gain"], parameters={"k": -1.0}),
        ],
        connections=[
            Connection("integ.y", "gain.u", gain=1.0, offset=0.0),
            Connection("gain.y", "integ.u"),
        ],
        simulation=SimulationSpec(step=h, stop=stop, algorithm=algorithm),
        record=RecordSpec(("integ.y",)),
    )


def expected_recurrence(h: float, n: int, algorithm: CouplingScheme) -> np.ndarray:
    x = np.empty(n + 1)
    x[0] = 1.0
    prev = 1.0
    for i in range(n):
        if algorithm is CouplingScheme.GAUSS_SEIDEL:
            x[i + 1] = (1 - h) * x[i]
        else:
            x[i + 1] = x[i] - h * prev
        prev = x[i]
    return x


@pytest.mark.parametrize("algorithm", list(CouplingScheme))
def test_decay_matches_its_recurrence_exactly(fmus, algorithm):
    h, stop = 0.05, 2.0
    r = simulate(decay_system(fmus, h, algorithm, stop))
    n = round(stop / h)
    np.testing.assert_allclose(r["integ.y"], expected_recurrence(h, n, algorithm), rtol=0, atol=1e-12)


@pytest.mark.parametrize("algorithm", list(CouplingScheme))
def test_decay_converges_at_first_order(fmus, algorithm):
    steps = [0.1, 0.05, 0.025, 0.0125]
    errors = [abs(simulate(decay_system(fmus, h, algorithm))["integ.y"][-1] - math.exp(-1.0)) for h in steps]
    orders = [math.log2(a / b) for a, b in itertools.pairwise(errors)]
    # First order: halving h halves the error; the last ratio is the asymptotic one.
    assert all(0.85 < p < 1.15 for p in orders), (errors, orders)
    assert errors[-1] < 0.02


def test_jacobi_and_gauss_seidel_differ_by_the_delay(fmus):
    h = 0.05
    gs = simulate(decay_system(fmus, h, CouplingScheme.GAUSS_SEIDEL))["integ.y"]
    jac = simulate(decay_system(fmus, h, CouplingScheme.JACOBI))["integ.y"]
    # Identical first step (the initial propagation gives both u = -x0), then the
    # Jacobi delay feeds back the older, larger state, so it decays faster than
    # explicit Euler.
    assert gs[1] == pytest.approx(jac[1], abs=1e-15)
    assert np.all(jac[2:] < gs[2:])
    assert jac[-1] - gs[-1] == pytest.approx(
        expected_recurrence(h, 20, CouplingScheme.JACOBI)[-1] - (1 - h) ** 20, abs=1e-12
    )


def test_time_comes_from_the_step_counter(fmus):
    h, t0, n = 0.1, 0.3, 2000
    spec = decay_system(fmus, h, CouplingScheme.JACOBI)
    spec = SystemSpec(
        spec.components,
        SimulationSpec(step=h, start=t0, stop=t0 + n * h),
        spec.connections,
        record=spec.record,
    )
    times = simulate(spec)["time"]
    # t0 + k h, rounded to 1e-12 s (the step's time: 0.35, not 0.35000000000000003)
    np.testing.assert_array_equal(times, [round(t0 + k * h, 12) for k in range(n + 1)])
    accumulated = t0 + np.cumsum(np.full(n, h))  # what t += h would have given
    assert np.any(accumulated != times[1:])


def multirate_system(fmus, extrapolation: Extrapolation) -> SystemSpec:
    """A slow integrator (4 base steps) with u = 1 feeds a fast gain k = 1."""
    return SystemSpec(
        components=[
            ComponentSpec("integ", fmus["integrator"], start={"u": 1.0}, step=0.4),
            ComponentSpec("gain", fmus["gain"], parameters={"k": 1.0}),
        ],
        connections=[Connection("integ.y", "gain.u", gain=1.0)],
        simulation=SimulationSpec(step=0.1, stop=2.0, extrapolation=extrapolation),
        record=RecordSpec(("gain.y", "integ.y")),
    )


def test_multirate_zero_order_hold(fmus):
    r = simulate(multirate_system(fmus, Extrapolation.HOLD))
    k = np.arange(len(r["time"]))
    # The gain's value after step k is the integrator's output published at k,
    # i.e. the state at the last multiple of 4 base steps: a staircase.
    expected = np.concatenate([[0.0], 0.4 * (np.arange(len(k) - 1) // 4)])
    np.testing.assert_allclose(r["gain.y"], expected, atol=1e-12)
    # The slow integrator itself only changes at its own communication points.
    np.testing.assert_allclose(r["integ.y"][::4], 0.4 * np.arange(len(r["time"][::4])), atol=1e-12)


def test_multirate_linear_extrapolation_is_exact_for_a_ramp(fmus):
    r = simulate(multirate_system(fmus, Extrapolation.LINEAR))
    steps = np.arange(len(r["time"]) - 1)  # the step k after which each row (but the first) is taken
    held = steps < 4  # before two publications exist, the value is held
    expected = np.where(held, 0.0, 0.1 * steps)
    np.testing.assert_allclose(r["gain.y"][1:], expected, atol=1e-12)
